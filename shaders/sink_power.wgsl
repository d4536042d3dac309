// First stage of Σ_i s_i (θ_i + θ x_i), s = d + D: the part of the
// boundary power that depends on the state (only run when a scene has
// convection or fixed temperatures). Workgroup partial sums.
@group(0) @binding(0) var<uniform> sz: Sizes;
@group(0) @binding(1) var<storage, read> scal: array<real>;
@group(0) @binding(2) var<storage, read> sink: array<real>;
@group(0) @binding(3) var<storage, read> th: array<real>;
@group(0) @binding(4) var<storage, read> x: array<real>;
@group(0) @binding(5) var<storage, read_write> partial: array<real>;

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(local_invocation_index) li: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = gid.x;
    var v = real(0.0);
    if (i < sz.n) {
        v = sink[i] * (th[i] + scal[S_THETA] * x[i]);
    }
    workgroup_sum(li, v);
    if (li == 0u) {
        partial[wid.x] = wg_a[0];
    }
}
