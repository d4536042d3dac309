// First stage of the energy sums: per material m and workgroup, the exact
// 96-bit sum of w_i θ_i over the workgroup's particles of material m (θ_i
// the fixed-point state, w_i < 128 the integer volume weight), at
// energy_partial[3 (m · groups + workgroup) + 0..3].
override MULTI_MATERIAL: bool = false;

@group(0) @binding(0) var<uniform> sz: Sizes;
@group(0) @binding(1) var<storage, read> material: array<u32>;
@group(0) @binding(2) var<storage, read> volume_weight: array<u32>;
@group(0) @binding(3) var<storage, read> hi: array<i32>;
@group(0) @binding(4) var<storage, read> lo: array<u32>;
@group(0) @binding(5) var<storage, read_write> energy_partial: array<u32>;

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(local_invocation_index) li: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = gid.x;
    for (var m = 0u; m < sz.materials; m++) {
        var v = vec3<u32>(0u, 0u, 0u);
        if (i < sz.n && (!MULTI_MATERIAL || material[i] == m)) {
            v = wide_mul_small(wide(Fixed(hi[i], lo[i])), volume_weight[i]);
        }
        let t = workgroup_wide_sum(li, v);
        if (li == 0u) {
            let k = 3u * (m * sz.groups + wid.x);
            energy_partial[k] = t.x;
            energy_partial[k + 1u] = t.y;
            energy_partial[k + 2u] = t.z;
        }
    }
}
