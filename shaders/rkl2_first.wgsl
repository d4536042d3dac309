// First stage of an RKL2 step (src/integrator/rkl2.rs): with y = (K + D) θ,
// l0 = L(Y₀) = M⁻¹ (f − (K + D) θ), the first increment D₁ = τ base₁ l0,
// and D₀ = 0 for the second stage's ν₂ D₀.
@group(0) @binding(0) var<uniform> sz: Sizes;
@group(0) @binding(1) var<storage, read> coef: array<real>;
@group(0) @binding(2) var<storage, read> inv_cap: array<real>;
@group(0) @binding(3) var<storage, read> power: array<real>;
@group(0) @binding(4) var<storage, read> y: array<real>;
@group(0) @binding(5) var<storage, read_write> l0: array<real>;
@group(0) @binding(6) var<storage, read_write> d0: array<real>;
@group(0) @binding(7) var<storage, read_write> d1: array<real>;

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= sz.n) {
        return;
    }
    let l = inv_cap[i] * (power[i] - y[i]);
    l0[i] = l;
    d0[i] = real(0.0);
    d1[i] = coef[3] * l;
}
