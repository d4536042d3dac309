//! RKL2: the second-order Runge–Kutta–Legendre super-time-stepping method
//! (Meyer, Balsara & Aslam, "A stabilized Runge–Kutta–Legendre method for
//! explicit super-time-stepping of parabolic and mixed equations", J.
//! Comput. Phys. 257 (2014) 594–626, eqs. 16–18 with the b_j of their
//! §3.3).
//!
//! An s-stage step of length τ applies the forward-Euler operator s times
//! and is stable for τ ≤ τ_FE (s² + s − 2)/4, where τ_FE is forward Euler's
//! own bound: the stability polynomial is R_s(z) = a_s + b_s P_s(1 + w₁ z)
//! with P_s the Legendre polynomial, bounded by a_s + b_s = 1 in magnitude
//! while 1 + w₁ z ∈ [−1, 1], and strictly below 1 inside. Each stage is a
//! linear combination of earlier stages and operator applications, with
//! no global reduction.
//!
//! The backends run the recurrence on the increments D_j = Y_j − Y₀
//! ([`crate::backend::Rkl2Stages`]), which keeps an f32 state's rounding at
//! the scale of the increment, as the explicit step's does.

use crate::backend::Rkl2Stages;

/// The fewest stages RKL2 is defined for [-] (the low end of the scene's
/// `max_stages` range).
pub(crate) const MIN_STAGES: usize = *crate::scene::MAX_STAGES_RANGE.start();

/// Stable step of an `s`-stage step over forward Euler's [-]: (s² + s − 2)/4
/// (Meyer et al. 2014, eq. 20).
pub(crate) fn step_ratio(s: usize) -> f64 {
    let s = s as f64;
    (s * s + s - 2.0) / 4.0
}

/// The fewest stages (at least [`MIN_STAGES`]) whose stable step covers
/// `ratio` = τ / τ_FE: the smallest s with (s² + s − 2)/4 ≥ ratio.
pub(crate) fn stages_for(ratio: f64) -> usize {
    let s = ((-1.0 + (9.0 + 16.0 * ratio.max(0.0)).sqrt()) / 2.0).ceil().max(MIN_STAGES as f64) as usize;
    // The root can round one either way; settle it on the inequality itself.
    let mut s = s.max(MIN_STAGES);
    while s > MIN_STAGES && step_ratio(s - 1) >= ratio {
        s -= 1;
    }
    while step_ratio(s) < ratio {
        s += 1;
    }
    s
}

/// The coefficients of an `s`-stage RKL2 step, for a step of unit length.
///
/// With b₀ = b₁ = b₂ = 1/3, b_j = (j² + j − 2)/(2j(j + 1)), a_j = 1 − b_j,
/// w₁ = 4/(s² + s − 2):
/// - stage 1: Y₁ = Y₀ + μ̃₁ τ L(Y₀), μ̃₁ = b₁ w₁;
/// - stage j ≥ 2: Y_j = μ_j Y_{j−1} + ν_j Y_{j−2} + (1 − μ_j − ν_j) Y₀ +
///   μ̃_j τ L(Y_{j−1}) + γ̃_j τ L(Y₀), with μ_j = (2j − 1)/j · b_j/b_{j−1},
///   ν_j = −(j − 1)/j · b_j/b_{j−2}, μ̃_j = μ_j w₁, γ̃_j = −a_{j−1} μ̃_j.
///
/// In increments D_j = Y_j − Y₀ and with L(Y) = L(Y₀) + G(Y − Y₀), G the
/// linear part of L: D_j = μ_j D_{j−1} + ν_j D_{j−2} + μ̃_j τ G(D_{j−1}) +
/// (μ̃_j + γ̃_j) τ L(Y₀). The heat weights h_k follow from the same
/// recurrence: D_s = τ Σ_k h_k L(Y_k), so the heat that enters is
/// τ Σ_k h_k P(Y_k) for the boundary power P, exactly as the stages add it.
pub(crate) fn coefficients(s: usize) -> Rkl2Stages {
    assert!(s >= MIN_STAGES, "RKL2 needs at least {MIN_STAGES} stages, got {s}");
    let b = |j: usize| -> f64 {
        if j <= 2 {
            1.0 / 3.0
        } else {
            let j = j as f64;
            (j * j + j - 2.0) / (2.0 * j * (j + 1.0))
        }
    };
    let w1 = 1.0 / step_ratio(s);
    let mut mu = vec![0.0; s];
    let mut nu = vec![0.0; s];
    let mut mu_tilde = vec![0.0; s];
    let mut base = vec![0.0; s];
    mu_tilde[0] = b(1) * w1;
    base[0] = mu_tilde[0];
    // a[j][k]: D_j = Σ_k a[j][k] L(Y_k) (unit τ), for the heat weights.
    let mut a_prev2 = vec![0.0; s];
    let mut a_prev = vec![0.0; s];
    a_prev[0] = mu_tilde[0];
    for j in 2..=s {
        let jf = j as f64;
        let m = (2.0 * jf - 1.0) / jf * b(j) / b(j - 1);
        let n = -(jf - 1.0) / jf * b(j) / b(j - 2);
        let mt = m * w1;
        let gt = -(1.0 - b(j - 1)) * mt;
        let k = j - 1;
        mu[k] = m;
        nu[k] = n;
        mu_tilde[k] = mt;
        base[k] = mt + gt;
        let mut a = vec![0.0; s];
        for i in 0..s {
            a[i] = m * a_prev[i] + n * a_prev2[i];
        }
        a[j - 1] += mt;
        a[0] += gt;
        a_prev2 = std::mem::replace(&mut a_prev, a);
    }
    // The stage states' times: the recurrence on y' = 1 (L ≡ 1, G = 0),
    // c_j = μ_j c_{j−1} + ν_j c_{j−2} + base_j, with c_0 = 0 and c_s = 1.
    let mut time = vec![0.0; s + 1];
    for j in 1..=s {
        let k = j - 1;
        time[j] = mu[k] * time[j - 1] + nu[k] * if j >= 2 { time[j - 2] } else { 0.0 } + base[k];
    }
    time.truncate(s);
    Rkl2Stages { mu, nu, mu_tilde, base, heat: a_prev, time }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// R_s(z): the step's amplification of y' = λ y at z = λτ, by running the
    /// stages on the scalar problem (τ = 1, G(D) = z D, L(Y₀) = z).
    fn amplification(c: &Rkl2Stages, z: f64) -> f64 {
        let (mut d2, mut d1) = (0.0, c.base[0] * z);
        for k in 1..c.mu.len() {
            let d = c.mu[k] * d1 + c.nu[k] * d2 + c.mu_tilde[k] * z * d1 + c.base[k] * z;
            d2 = d1;
            d1 = d;
        }
        1.0 + d1
    }

    /// The stage times end the step at 1 and weight the heat at its mean
    /// time: Σ h_k c_k = 1/2, so a load linear in time enters exactly.
    #[test]
    fn stage_times_end_at_one_and_integrate_a_linear_load() {
        for s in [2, 3, 4, 7, 10, 25, 64, 200] {
            let c = coefficients(s);
            // D_s for y' = 1: the recurrence once more from the last two times.
            let k = s - 1;
            let prev2 = if s >= 2 { c.time[s - 2] } else { 0.0 };
            let end = c.mu[k] * c.time[s - 1] + c.nu[k] * prev2 + c.base[k];
            assert!((end - 1.0).abs() < 1e-12, "s = {s}: c_s = {end}");
            let mean = c.mean_time();
            assert!((mean - 0.5).abs() < 1e-12, "s = {s}: Σ h c = {mean}");
        }
    }

    #[test]
    fn second_order_and_stable_up_to_the_bound() {
        for s in [2, 3, 4, 7, 10, 25, 64, 200] {
            let c = coefficients(s);
            // R_s(z) = 1 + z + z²/2 + O(z³): the error over e^z at z = ±1e-3
            // is then below z³ (1/6 and the next Taylor terms, with room).
            for z in [1e-3, -1e-3] {
                let e = (amplification(&c, z) - f64::exp(z)).abs();
                assert!(e < 1e-9, "s = {s}: |R − e^z| = {e:e} at z = {z}");
            }
            // |R_s| ≤ 1 on [−2 (s² + s − 2)/4, 0]: forward Euler's [−2, 0]
            // stretched by the step ratio (1e-12 for the rounding of the
            // recurrence, well above it up to 200 stages).
            let zmax = 2.0 * step_ratio(s);
            for k in 0..=2000 {
                let z = -zmax * k as f64 / 2000.0;
                let r = amplification(&c, z);
                assert!(r.abs() <= 1.0 + 1e-12, "s = {s}: R({z}) = {r}");
            }
        }
    }

    #[test]
    fn heat_weights_add_up_to_one_and_reproduce_the_increment() {
        for s in [2, 5, 16, 100] {
            let c = coefficients(s);
            let sum: f64 = c.heat.iter().sum();
            assert!((sum - 1.0).abs() < 1e-12, "s = {s}: Σ h = {sum}");
            // On y' = z y the stages' operator values are z Y_k; the heat
            // weights must rebuild D_s from them.
            let z = -0.3 * step_ratio(s);
            let mut ys = vec![1.0, 1.0 + c.base[0] * z];
            let (mut d2, mut d1) = (0.0, c.base[0] * z);
            for k in 1..s {
                let d = c.mu[k] * d1 + c.nu[k] * d2 + c.mu_tilde[k] * z * d1 + c.base[k] * z;
                d2 = d1;
                d1 = d;
                ys.push(1.0 + d);
            }
            let rebuilt: f64 = (0..s).map(|k| c.heat[k] * z * ys[k]).sum();
            assert!((rebuilt - d1).abs() < 1e-10 * d1.abs().max(1.0), "s = {s}: {rebuilt} vs {d1}");
        }
    }

    #[test]
    fn stage_counts_cover_the_step() {
        assert_eq!(stages_for(0.0), 2);
        assert_eq!(stages_for(1.0), 2);
        assert_eq!(stages_for(1.0001), 3);
        for s in 3..300 {
            assert_eq!(stages_for(step_ratio(s)), s);
            assert_eq!(stages_for(step_ratio(s) + 1e-9), s + 1);
        }
    }
}
