// Stage j = k + 1 ≥ 2 of an RKL2 step (src/integrator/rkl2.rs), k =
// counter[C_STAGE]: with y = (K + D) D_{j−1},
// D_j = μ_j D_{j−1} + ν_j D_{j−2} + τ μ̃_j (−M⁻¹ y) + τ base_j l0
//       + τ² μ̃_j c_{j−1} rate,
// rate = M⁻¹ dp/dt (the load at the stage state's time, 0 for a constant
// load). coef holds (μ, ν, τ μ̃, τ base, τ² μ̃ c) per stage.
@group(0) @binding(0) var<uniform> sz: Sizes;
@group(0) @binding(1) var<storage, read> coef: array<real>;
@group(0) @binding(2) var<storage, read> counter: array<u32>;
@group(0) @binding(3) var<storage, read> inv_cap: array<real>;
@group(0) @binding(4) var<storage, read> y: array<real>;
@group(0) @binding(5) var<storage, read> l0: array<real>;
@group(0) @binding(6) var<storage, read> d1: array<real>;
@group(0) @binding(7) var<storage, read> d2: array<real>;
@group(0) @binding(8) var<storage, read_write> d: array<real>;
@group(0) @binding(9) var<storage, read> rate: array<real>;

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= sz.n) {
        return;
    }
    let c = 5u * counter[C_STAGE];
    let g = -(inv_cap[i] * y[i]);
    d[i] = coef[c] * d1[i] + coef[c + 1u] * d2[i] + coef[c + 2u] * g + coef[c + 3u] * l0[i] + coef[c + 4u] * rate[i];
}
