// Conjugate gradients, start: b = dt (f − (K + D) θⁿ) with y = (K + D) θⁿ;
// x = 0, r = b, z = M⁻¹ r, p = z; partial sums of r·z and b·b.
@group(0) @binding(0) var<uniform> sz: Sizes;
@group(0) @binding(1) var<storage, read> scal: array<real>;
@group(0) @binding(2) var<storage, read> power: array<real>;
@group(0) @binding(3) var<storage, read> y: array<real>;
@group(0) @binding(4) var<storage, read> minv: array<real>;
@group(0) @binding(5) var<storage, read_write> x: array<real>;
@group(0) @binding(6) var<storage, read_write> r: array<real>;
@group(0) @binding(7) var<storage, read_write> p: array<real>;
@group(0) @binding(8) var<storage, read_write> partial_rz: array<real>;
@group(0) @binding(9) var<storage, read_write> partial_rr: array<real>;

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(local_invocation_index) li: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = gid.x;
    var rz = real(0.0);
    var bb = real(0.0);
    if (i < sz.n) {
        let b = scal[S_DT] * (power[i] - y[i]);
        x[i] = real(0.0);
        r[i] = b;
        let z = minv[i] * b;
        p[i] = z;
        rz = b * z;
        bb = b * b;
    }
    workgroup_sum2(li, rz, bb);
    if (li == 0u) {
        partial_rz[wid.x] = wg_a[0];
        partial_rr[wid.x] = wg_b[0];
    }
}
