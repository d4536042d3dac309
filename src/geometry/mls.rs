//! Moving-least-squares interpolation from a body's particles.
//!
//! The weights φ_j of a point p reproduce every polynomial of the chosen
//! degree exactly: Σ φ_j P(x_j) = P(p) (Lancaster & Šalkauskas, Math. Comp.
//! 37, 1981). With the basis P = (1, u, u⊗u) of u = (x − p)/dx and a
//! Wendland C2 weight w_j = w(|u_j| / R), φ_j = w_j P(u_j)·c where
//! (Σ_j w_j P(u_j) P(u_j)ᵀ) c = P(0) = e₀. Near a surface, where a
//! trilinear cell would be incomplete, the fit still uses only particles of
//! the body, so a wall-temperature sample next to the wall keeps the order
//! of the interpolation instead of dropping to a constant.

use glam::DVec3;

use super::Geometry;

/// Number of basis functions of the quadratic basis in 3D.
const QUADRATIC: usize = 10;

/// Radius R of the weight, in lattice spacings \[dx\]: the smallest that gives
/// every point within a spacing of a flat, convex or concave wall at least
/// 14 well-spread neighbours for the 10 quadratic coefficients.
const RADIUS: f64 = 2.3;

fn basis(u: DVec3, order: usize) -> [f64; QUADRATIC] {
    let mut p = [0.0; QUADRATIC];
    p[0] = 1.0;
    p[1] = u.x;
    p[2] = u.y;
    p[3] = u.z;
    if order >= 2 {
        p[4] = u.x * u.x;
        p[5] = u.y * u.y;
        p[6] = u.z * u.z;
        p[7] = u.x * u.y;
        p[8] = u.x * u.z;
        p[9] = u.y * u.z;
    }
    p
}

/// Solves the symmetric positive definite system `a x = e₀` of size `m` by
/// Cholesky; None when a pivot falls below `1e-10` of the largest diagonal
/// (too few or too flat neighbours for the basis).
fn solve_spd(mut a: [[f64; QUADRATIC]; QUADRATIC], m: usize) -> Option<[f64; QUADRATIC]> {
    let scale = (0..m).map(|i| a[i][i]).fold(0.0, f64::max);
    for j in 0..m {
        let d = a[j][j] - a[j][..j].iter().map(|x| x * x).sum::<f64>();
        if d <= 1e-10 * scale {
            return None;
        }
        let d = d.sqrt();
        a[j][j] = d;
        for i in j + 1..m {
            let s = a[i][j] - a[i][..j].iter().zip(&a[j][..j]).map(|(x, y)| x * y).sum::<f64>();
            a[i][j] = s / d;
        }
    }
    let mut y = [0.0; QUADRATIC];
    for i in 0..m {
        let mut s = if i == 0 { 1.0 } else { 0.0 };
        for k in 0..i {
            s -= a[i][k] * y[k];
        }
        y[i] = s / a[i][i];
    }
    for i in (0..m).rev() {
        let mut s = y[i];
        for k in i + 1..m {
            s -= a[k][i] * y[k];
        }
        y[i] = s / a[i][i];
    }
    Some(y)
}

impl Geometry {
    /// Interpolation weights at `p` from the particles of body `b` (all
    /// bodies when None): the particle itself when `p` is a lattice point
    /// of the body, else the quadratic moving-least-squares fit, else the
    /// linear one where the neighbours cannot carry a quadratic. None when
    /// not even a linear fit is possible.
    pub(crate) fn mls(&self, p: DVec3, b: Option<u32>) -> Option<Vec<(u32, f64)>> {
        let dx = self.lattice.dx;
        let c = self.lattice.cell_of(p);
        if let Some(j) = self.lattice.particle_at(c) {
            if b.is_none_or(|b| self.body[j as usize] == b) && (self.position[j as usize] - p).length() < 1e-9 * dx {
                return Some(vec![(j, 1.0)]);
            }
        }
        let reach = RADIUS.ceil() as i64;
        let mut near: Vec<(u32, DVec3, f64)> = Vec::with_capacity(64);
        for dz in -reach..=reach {
            for dy in -reach..=reach {
                for dxi in -reach..=reach {
                    let Some(j) = self.lattice.particle_at([c[0] + dxi, c[1] + dy, c[2] + dz]) else { continue };
                    if b.is_some_and(|b| self.body[j as usize] != b) {
                        continue;
                    }
                    let u = (self.position[j as usize] - p) / dx;
                    let r = u.length() / RADIUS;
                    if r < 1.0 {
                        // Wendland C2 (Wendland 1995).
                        near.push((j, u, (1.0 - r).powi(4) * (1.0 + 4.0 * r)));
                    }
                }
            }
        }
        for (order, m) in [(2, QUADRATIC), (1, 4)] {
            let mut a = [[0.0; QUADRATIC]; QUADRATIC];
            for &(_, u, w) in &near {
                let q = basis(u, order);
                for r in 0..m {
                    for s in 0..m {
                        a[r][s] += w * q[r] * q[s];
                    }
                }
            }
            if let Some(coef) = solve_spd(a, m) {
                let out: Vec<(u32, f64)> = near
                    .iter()
                    .map(|&(j, u, w)| {
                        (j, w * basis(u, order).iter().zip(&coef).take(m).map(|(x, y)| x * y).sum::<f64>())
                    })
                    .filter(|x| x.1 != 0.0)
                    .collect();
                return Some(out);
            }
        }
        None
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::scene::Scene;

    /// A sphere of radius 0.1 m at spacing 0.01 m.
    pub(crate) fn sphere() -> Geometry {
        let text = "[numerics]\nspacing = 0.01\n[[material]]\nname = \"m\"\ndensity = 1.0\nspecific_heat = 1.0\nconductivity = 1.0\n\
                    [[body]]\nname = \"s\"\nmaterial = \"m\"\ninitial_temperature = 300.0\nshape = { type = \"sphere\", center = [0.0, 0.0, 0.0], radius = 0.1 }\n";
        Geometry::build(&Scene::parse(text, std::path::Path::new(".")).unwrap().setup()).unwrap()
    }

    #[test]
    fn reproduces_quadratics_next_to_a_curved_wall() {
        // Points half a spacing inside the sphere's surface, where a trilinear
        // cell is incomplete: the fit is exact on quadratics to round-off.
        let g = sphere();
        let f = |x: DVec3| 1.0 + 2.0 * x.x - 3.0 * x.y + x.z + 40.0 * x.x * x.x - 7.0 * x.y * x.z + 11.0 * x.z * x.z;
        for k in 0..50 {
            let th = 0.37 * k as f64;
            let ph = 0.11 * k as f64;
            let n = DVec3::new(th.cos() * ph.sin(), th.sin() * ph.sin(), ph.cos());
            let p = n * (0.1 - 0.005);
            let w = g.mls(p, Some(0)).expect("enough neighbours");
            let v: f64 = w.iter().map(|&(j, c)| c * f(g.position[j as usize])).sum();
            // Round-off of a 10 × 10 solve with entries up to ~10 (dx units).
            assert!((v - f(p)).abs() < 1e-10, "{k}: {v} vs {}", f(p));
        }
    }

    #[test]
    fn is_the_particle_on_a_lattice_point() {
        let g = sphere();
        let j = 123;
        assert_eq!(g.mls(g.position[j], Some(0)), Some(vec![(j as u32, 1.0)]));
    }
}
