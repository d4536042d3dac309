// Conjugate gradients: Ap = M p + θ dt (K + D) p with y = (K + D) p, and
// partial sums of p·Ap.
@group(0) @binding(0) var<uniform> sz: Sizes;
@group(0) @binding(1) var<storage, read> scal: array<real>;
@group(0) @binding(2) var<storage, read> cap: array<real>;
@group(0) @binding(3) var<storage, read> p: array<real>;
@group(0) @binding(4) var<storage, read> y: array<real>;
@group(0) @binding(5) var<storage, read_write> ap: array<real>;
@group(0) @binding(6) var<storage, read_write> partial: array<real>;

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(local_invocation_index) li: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = gid.x;
    var v = real(0.0);
    if (i < sz.n) {
        let a = cap[i] * p[i] + scal[S_THETA_DT] * y[i];
        ap[i] = a;
        v = p[i] * a;
    }
    workgroup_sum(li, v);
    if (li == 0u) {
        partial[wid.x] = wg_a[0];
    }
}
