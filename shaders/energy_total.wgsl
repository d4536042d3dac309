// Second stage of the energy sums: one workgroup adds the first stage's
// partial sums of each material, exactly, into energy_out[3 m + 0..3].
@group(0) @binding(0) var<uniform> sz: Sizes;
@group(0) @binding(1) var<storage, read> energy_partial: array<u32>;
@group(0) @binding(2) var<storage, read_write> energy_out: array<u32>;

@compute @workgroup_size(256)
fn main(@builtin(local_invocation_index) li: u32) {
    for (var m = 0u; m < sz.materials; m++) {
        var v = vec3<u32>(0u, 0u, 0u);
        for (var g = li; g < sz.groups; g += WG) {
            let k = 3u * (m * sz.groups + g);
            v = wide_add(v, vec3<u32>(energy_partial[k], energy_partial[k + 1u], energy_partial[k + 2u]));
        }
        let t = workgroup_wide_sum(li, v);
        if (li == 0u) {
            energy_out[3u * m] = t.x;
            energy_out[3u * m + 1u] = t.y;
            energy_out[3u * m + 2u] = t.z;
        }
    }
}
