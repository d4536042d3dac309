// Read-outs (probe and wall samples): out[r] = Σ_k weight[k] θ[particle[k]]
// over the row's entries, so that one value per row crosses to the host.
@group(0) @binding(0) var<uniform> sz: Sizes;
@group(0) @binding(1) var<storage, read> ro_ptr: array<u32>;
@group(0) @binding(2) var<storage, read> ro_particle: array<u32>;
@group(0) @binding(3) var<storage, read> ro_weight: array<real>;
@group(0) @binding(4) var<storage, read> th: array<real>;
@group(0) @binding(5) var<storage, read_write> ro_out: array<real>;

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let r = gid.x;
    if (r >= arrayLength(&ro_out)) {
        return;
    }
    var s = real(0.0);
    for (var k = ro_ptr[r]; k < ro_ptr[r + 1u]; k++) {
        s += ro_weight[k] * th[ro_particle[k]];
    }
    ro_out[r] = s;
}
