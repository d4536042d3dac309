//! Ghost conductances that make a flat face's closure exact on the fields
//! its mirror passes unchanged.
//!
//! A linear field u = c·x with c in the plane of a flat face (c·n = 0) has
//! no gradient across the face: the face's plain mirror (insulated, flux,
//! convection and coupled faces) passes it unchanged, so the face's closure
//! should bring each row what real particles at its ghost points would,
//! Σ_g G (u_r − u(g)) over the row's own ghosts, and nothing else. The
//! closure is symmetric, K += (G/2) v vᵀ with v = e_i − φ
//! ([`super::boundary`]): row r receives half of its own ghosts' exchanges
//! and, weighted by φ_r, half of those of the pairs whose mirror stencil
//! holds r. On a lattice-aligned face those are the mirror partners of its
//! own, and the two halves make the whole; across a face that no lattice
//! plane follows they are not, and the row keeps a residual of the order of
//! G |∇u| dx. Beside the tilted insulated end of a cylinder heated through
//! its side, at 20 particles per radius, the side's radial field (in the
//! end's plane) leaves rows two to four spacings under the side with up to
//! 1.3 times their heat rate, of either sign, and the wall beside the rims
//! runs up to 0.5 % of the rise warm (1.0 % at Fo 0.02).
//!
//! The ghost conductances G_p of these closures are free in a symmetric
//! closure (any G_p ≥ 0 keeps K symmetric positive semi-definite with zero
//! row sums), so they are scaled, G_p (1 + ε_p), to cancel the residual
//! D_r(u) = Σ_{p touching r} (G_p/2) v_p,r (v_p·u) − Σ_{own ghosts} G (u_r − u(g))
//! for the two in-plane directions of every row the face's closures touch,
//! unless the row has ghosts beyond another face (the rows a heated side's
//! closure reaches: their shares and volumes follow their rows as they are,
//! [`super::boundary::consistent_flux`], `capacity`). A ε = −b is
//! underdetermined (4.5 unknowns per equation on the tilted cylinder at 20
//! per radius), and solved in the
//! Tikhonov-regularised least-norm sense,
//! ε = −Aᵀ (A Aᵀ + μ I)⁻¹ b (Golub & Van Loan, *Matrix Computations*, 4th
//! ed., 2013, §6.1.4), by conjugate gradients on A Aᵀ + μ I. On
//! lattice-aligned faces D_r is zero and nothing changes.
//!
//! μ, relative to the mean diagonal of A Aᵀ, is the scene's
//! `flat_face_regularization`. Smaller meets the rows more closely, with
//! larger scalings, and makes the heated rows beside such a face hold less
//! heat for their rows to stay exact on uniformly heating fields
//! (`capacity`), which shortens the explicit step. On the tilted cylinder
//! at 10 / 20 / 30 particles per radius (wall error over the whole side at
//! Fo 0.1, in % of the rise; explicit steps to Fo 0.1): closure as built
//! 0.757 / 0.503 / 0.326 % (43 / 170 / 395 steps); μ = 1 (the default)
//! 0.757 / 0.371 / 0.247 % (42 / 162 / 413); μ = 0.3 0.717 / 0.335 / 0.211 %
//! (42 / 172 / 523); μ = 0.1 – / 0.300 / 0.173 % (– / 182 / 652); μ = 0.01
//! 0.645 / 0.230 / 0.139 % (43 / 199 / 679), in about 350 iterations
//! against 40 at μ = 1.

use glam::DVec3;
use rayon::prelude::*;

use super::assembly::Buckets;
use super::boundary::{tangents, Closure};
use crate::geometry::Geometry;

/// One equation of the fit: its coefficients (unknown, value [W/K]) and
/// the residual D_r(u) \[W/K\] it cancels.
type Equation = (Vec<(u32, f64)>, f64);

/// Most conjugate-gradient iterations [-].
const ITERATIONS: usize = 3000;

/// Relative residual ‖r‖/‖b‖ at which the iterations stop [-].
const TOLERANCE: f64 = 1e-12;

/// Scales the conductances of the flat-face closures in `closures`
/// (`Closure::flat`) so that the rows they touch are exact on in-plane
/// linear fields (module docs), with the Tikhonov weight μ =
/// `regularization` [-] times the mean diagonal of A Aᵀ
/// ([`crate::scene::Numerics::flat_face_regularization`]).
pub(crate) fn in_plane_exact(geo: &Geometry, closures: &mut [Closure], regularization: f64) {
    if closures.iter().all(|c| c.flat.is_none()) {
        return;
    }
    let n = geo.len();
    let dx = geo.lattice.dx;
    // Per row: the entries (closure, pair, v_r) of flat closures that touch
    // it; and whether it has a ghost pair of another closure.
    let mut touch: Vec<Vec<(u32, u32, f64)>> = vec![Vec::new(); n];
    let mut other = vec![false; n];
    let mut base = vec![usize::MAX; closures.len()];
    let mut unknowns = 0;
    for (c, cl) in closures.iter().enumerate() {
        if cl.flat.is_none() {
            for &(i, _) in &cl.pairs {
                other[i as usize] = true;
            }
            continue;
        }
        base[c] = unknowns;
        unknowns += cl.pairs.len();
        for (p, &(i, _)) in cl.pairs.iter().enumerate() {
            touch[i as usize].push((c as u32, p as u32, 1.0));
            for &(j, w) in &cl.phi {
                touch[j as usize].push((c as u32, p as u32, -w));
            }
        }
    }
    // The equations of each row touched by flat closures of one normal and
    // with no ghost beyond another face: per in-plane direction t, with
    // u = t·(x − x_r)/dx, the coefficients (unknown, (G_p/2) v_r (v_p·u))
    // and D_r(u).
    let closures_ref = &*closures;
    let equations: Vec<Vec<Equation>> = (0..n)
        .into_par_iter()
        .map(|r| {
            let entries = &touch[r];
            let Some(&(c0, _, _)) = entries.first() else { return Vec::new() };
            let nr = closures_ref[c0 as usize].flat.expect("a flat closure");
            if other[r] || entries.iter().any(|e| closures_ref[e.0 as usize].flat.expect("flat").dot(nr) < 1.0 - 1e-9) {
                return Vec::new();
            }
            let xr = geo.position[r];
            let (t1, t2) = tangents(nr);
            [t1, t2]
                .iter()
                .map(|&t| {
                    let u = |x: DVec3| t.dot(x - xr) / dx;
                    let mut a = Vec::with_capacity(entries.len());
                    let mut d = 0.0;
                    for &(c, p, v) in entries {
                        let cl = &closures_ref[c as usize];
                        let (i, g) = cl.pairs[p as usize];
                        let image: f64 = cl.phi.iter().map(|&(j, w)| w * u(geo.position[j as usize])).sum();
                        let coef = 0.5 * g * v * (u(geo.position[i as usize]) - image);
                        a.push(((base[c as usize] + p as usize) as u32, coef));
                        d += coef;
                        if v == 1.0 && i as usize == r {
                            // Its own ghost: the exchange G (u_r − u(g)) that
                            // a particle at g would bring, with u_r = 0.
                            d += g * u(cl.point);
                        }
                    }
                    (a, d)
                })
                .collect()
        })
        .collect();
    // A as rows (CSR) and as columns (its transpose), for gathers in
    // parallel whose sums keep one order.
    let (mut ptr, mut col, mut val, mut b) = (vec![0usize], Vec::new(), Vec::new(), Vec::new());
    for (a, d) in equations.into_iter().flatten() {
        col.extend(a.iter().map(|x| x.0));
        val.extend(a.iter().map(|x| x.1));
        ptr.push(col.len());
        b.push(-d);
    }
    let m = b.len();
    if m == 0 {
        return;
    }
    let (rows_of, col_of, val_of) = (&ptr, &col, &val);
    let columns = Buckets::new(
        unknowns,
        (0..m).flat_map(|k| (rows_of[k]..rows_of[k + 1]).map(move |q| (col_of[q], (k as u32, val_of[q])))),
    );
    let at = |x: &[f64], out: &mut [f64]| {
        out.par_iter_mut()
            .enumerate()
            .for_each(|(u, o)| *o = columns.row(u).iter().map(|&(k, v)| v * x[k as usize]).sum());
    };
    let mean_diag = val.iter().map(|x| x * x).sum::<f64>() / m as f64;
    let mu = regularization * mean_diag;
    let normal_op = |x: &[f64], tmp: &mut [f64], out: &mut [f64]| {
        at(x, tmp);
        out.par_iter_mut().enumerate().for_each(|(k, o)| {
            *o = (ptr[k]..ptr[k + 1]).map(|q| val[q] * tmp[col[q] as usize]).sum::<f64>() + mu * x[k]
        });
    };
    let dot = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(a, b)| a * b).sum::<f64>();
    // Conjugate gradients on (A Aᵀ + μ I) λ = b (Hestenes & Stiefel, 1952).
    let mut lambda = vec![0.0; m];
    let mut res = b.clone();
    let mut dir = res.clone();
    let (mut tmp, mut q) = (vec![0.0; unknowns], vec![0.0; m]);
    let mut rr = dot(&res, &res);
    let stop = TOLERANCE * TOLERANCE * rr;
    let mut iterations = 0;
    while iterations < ITERATIONS && rr > stop {
        normal_op(&dir, &mut tmp, &mut q);
        let alpha = rr / dot(&dir, &q);
        for k in 0..m {
            lambda[k] += alpha * dir[k];
            res[k] -= alpha * q[k];
        }
        let next = dot(&res, &res);
        let beta = next / rr;
        rr = next;
        for k in 0..m {
            dir[k] = res[k] + beta * dir[k];
        }
        iterations += 1;
    }
    let mut eps = vec![0.0; unknowns];
    at(&lambda, &mut eps);
    let clamped = eps.iter().filter(|&&e| e < -1.0).count();
    tracing::debug!(
        equations = m,
        pairs = unknowns,
        iterations,
        residual = (rr / dot(&b, &b)).sqrt(),
        clamped,
        "flat-face closures made exact in their planes"
    );
    for (c, cl) in closures.iter_mut().enumerate() {
        if cl.flat.is_some() {
            for (p, x) in cl.pairs.iter_mut().enumerate() {
                // A conductance stays ≥ 0, so K stays positive semi-definite.
                x.1 *= (1.0 + eps[base[c] + p]).max(0.0);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use glam::DVec3;

    use crate::scene::Scene;
    use crate::{geometry::Geometry, model::Model};

    /// Largest |(K u)_r| / (K_rr dx |∇u|) of the in-plane linear field u of
    /// the base of an insulated cylinder (radius 0.1 m, 10 spacings; 0.2 m
    /// long) with its axis along `axis`, over the rows within three spacings
    /// of the base and more than four under the side (no ghost beyond the
    /// side), and the K of that model; `numerics` adds lines to its
    /// `[numerics]`.
    fn end_rows_residual(axis: DVec3, numerics: &str) -> (f64, Model) {
        let text = format!(
            "[numerics]\nspacing = 0.01\n{numerics}\n[[material]]\nname = \"steel\"\ndensity = 7850.0\nspecific_heat = 460.0\nconductivity = 45.0\n\
             [[body]]\nname = \"c\"\nmaterial = \"steel\"\ninitial_temperature = 300.0\nshape = {{ type = \"cylinder\", base = [0.0, 0.0, 0.0], axis = {:?}, radius = 0.1 }}\n",
            (axis * 0.2).to_array()
        );
        let scene = Scene::parse(&text, std::path::Path::new(".")).unwrap();
        let geo = Geometry::build(&scene.setup()).unwrap();
        let m = Model::build(&scene.setup(), &geo).unwrap();
        let dx = 0.01;
        // In the base's plane: perpendicular to the axis.
        let t = axis.cross(DVec3::Y).try_normalize().unwrap_or(DVec3::X);
        let u: Vec<f64> = geo.position.iter().map(|x| t.dot(*x)).collect();
        let mut y = vec![0.0; u.len()];
        m.op.apply(&u, &mut y);
        let mut worst: f64 = 0.0;
        for (r, x) in geo.position.iter().enumerate() {
            let s = x.dot(axis);
            let rho = (*x - axis * s).length();
            if s < 3.0 * dx && rho < 0.1 - 4.0 * dx {
                worst = worst.max(y[r].abs() / (m.op.diag[r] * dx));
            }
        }
        (worst, m)
    }

    #[test]
    fn rows_beside_a_tilted_flat_face_are_exact_in_its_plane() {
        // Axis 30° off z: the base is a plane no lattice plane follows.
        // Measured 0.0197 with the default regularisation and 0.0062 at
        // 0.01 (what the regularisation leaves), 0.076 with the closure's
        // own conductances; bounds the measured + 15 %.
        let tilted = DVec3::new(0.5, 0.0, 0.75f64.sqrt());
        let (worst, _) = end_rows_residual(tilted, "");
        assert!(worst < 0.0227, "{worst}");
        let (worst, m) = end_rows_residual(tilted, "flat_face_regularization = 0.01");
        assert!(worst < 7.1e-3, "{worst}");
        // Energy is still conserved: zero row sums.
        assert!(m.op.excess.iter().zip(&m.op.diag).all(|(e, d)| e.abs() <= 1e-12 * d));
        // Along a lattice axis the base is a lattice plane: exact as built.
        let (worst, _) = end_rows_residual(DVec3::Z, "");
        assert!(worst < 1e-12, "{worst}");
    }
}
