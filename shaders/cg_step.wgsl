// Conjugate gradients: x += α p, r −= α Ap, z = M⁻¹ r (Jacobi), and partial
// sums of r·z and r·r.
@group(0) @binding(0) var<uniform> sz: Sizes;
@group(0) @binding(1) var<storage, read> scal: array<real>;
@group(0) @binding(2) var<storage, read> minv: array<real>;
@group(0) @binding(3) var<storage, read> p: array<real>;
@group(0) @binding(4) var<storage, read> ap: array<real>;
@group(0) @binding(5) var<storage, read_write> x: array<real>;
@group(0) @binding(6) var<storage, read_write> r: array<real>;
@group(0) @binding(7) var<storage, read_write> z: array<real>;
@group(0) @binding(8) var<storage, read_write> partial_rz: array<real>;
@group(0) @binding(9) var<storage, read_write> partial_rr: array<real>;

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(local_invocation_index) li: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = gid.x;
    var rz = real(0.0);
    var rr = real(0.0);
    if (i < sz.n) {
        let alpha = scal[S_ALPHA];
        x[i] += alpha * p[i];
        let ri = r[i] - alpha * ap[i];
        r[i] = ri;
        let zi = minv[i] * ri;
        z[i] = zi;
        rz = ri * zi;
        rr = ri * ri;
    }
    workgroup_sum2(li, rz, rr);
    if (li == 0u) {
        partial_rz[wid.x] = wg_a[0];
        partial_rr[wid.x] = wg_b[0];
    }
}
