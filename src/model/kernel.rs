//! Smoothing kernels in 3D, both with compact support 2h.

use crate::scene::KernelKind;
use std::f64::consts::PI;

/// A kernel of smoothing length `h`.
#[derive(Debug, Clone, Copy)]
pub struct Kernel {
    /// Which kernel.
    pub kind: KernelKind,
    /// Smoothing length h \[m\].
    pub h: f64,
}

impl Kernel {
    /// Support radius 2h \[m\]: W and its derivative vanish at and beyond it.
    pub fn support(&self) -> f64 {
        2.0 * self.h
    }

    /// W(r) [1/m³].
    pub fn w(&self, r: f64) -> f64 {
        let q = r / self.h;
        let h3 = self.h.powi(3);
        match self.kind {
            // Wendland (1995) C2, 3D normalisation 21/(16π h³) (Dehnen & Aly 2012, Table 1 with support 2h).
            KernelKind::WendlandC2 => {
                if q >= 2.0 {
                    0.0
                } else {
                    21.0 / (16.0 * PI * h3) * (1.0 - 0.5 * q).powi(4) * (2.0 * q + 1.0)
                }
            }
            // Cubic B-spline M4 (Monaghan & Lattanzio 1985), 3D normalisation 1/(π h³).
            KernelKind::CubicSpline => {
                let s = 1.0 / (PI * h3);
                if q < 1.0 {
                    s * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
                } else if q < 2.0 {
                    s * 0.25 * (2.0 - q).powi(3)
                } else {
                    0.0
                }
            }
        }
    }

    /// dW/dr [1/m⁴] (≤ 0).
    pub(crate) fn dw_dr(&self, r: f64) -> f64 {
        let q = r / self.h;
        let h4 = self.h.powi(4);
        match self.kind {
            // d/dq[(1 − q/2)⁴(2q + 1)] = −5 q (1 − q/2)³.
            KernelKind::WendlandC2 => {
                if q >= 2.0 {
                    0.0
                } else {
                    -21.0 / (16.0 * PI * h4) * 5.0 * q * (1.0 - 0.5 * q).powi(3)
                }
            }
            KernelKind::CubicSpline => {
                let s = 1.0 / (PI * h4);
                if q < 1.0 {
                    s * (-3.0 * q + 2.25 * q * q)
                } else if q < 2.0 {
                    -s * 0.75 * (2.0 - q).powi(2)
                } else {
                    0.0
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn radial_integral(k: &Kernel, f: impl Fn(f64) -> f64) -> f64 {
        let n = 200_000;
        let dr = k.support() / n as f64;
        (0..n).map(|i| (i as f64 + 0.5) * dr).map(|r| 4.0 * PI * r * r * f(r) * dr).sum()
    }

    #[test]
    fn kernels_are_normalised_and_derivatives_match() {
        for kind in [KernelKind::WendlandC2, KernelKind::CubicSpline] {
            let k = Kernel { kind, h: 0.37 };
            let total = radial_integral(&k, |r| k.w(r));
            assert!((total - 1.0).abs() < 1e-8, "{kind:?}: ∫W = {total}");
            for r in [0.05, 0.3, 0.5, 0.7] {
                let e = 1e-6;
                let fd = (k.w(r + e) - k.w(r - e)) / (2.0 * e);
                assert!((fd - k.dw_dr(r)).abs() < 1e-6 * k.dw_dr(r).abs().max(1.0), "{kind:?} r={r}");
            }
            assert_eq!(k.w(k.support()), 0.0);
        }
    }
}
