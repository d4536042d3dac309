//! The volume each particle stands for in the heat balance.
//!
//! A particle's volume weight is first its part of the body
//! (`geometry::volume`: the 4 × 4 × 4 sub-cells of its lattice cell inside the
//! body, plus those of empty cells it is nearest to). Under a heated wall
//! that is not what its row of the operator assumes. The semi-discrete
//! equation C_i dT_i/dt = (K T)_i + Σ_e f_ie q_e is exact for a field heating
//! uniformly, T = a t + (a/α) P with ∇²P = 1 and the wall flux q = k n·∇T,
//! only if C_i = ρc W_i with
//!
//!   W_i = (K P)_i / k_i + Σ_e f_ie n_e·∇P(x_e),
//!
//! the conduction and closure entries of the row applied to P plus the flux
//! shares f_ie ([`super::boundary::consistent_flux`]) of P's own wall flux.
//! The linear part of T drops out because the shares make the row exact on
//! linear fields, so P may be centred on the particle. It is the wall's own
//! quadratic, P = (n·(x − x_i))²/2 along the normal n its flux share was
//! taken along: it has no gradient across insulated faces parallel to n (a
//! box's side faces, a cylinder's ends), whose mirrors it passes unchanged,
//! so the rows of lattice-aligned faces are exact on it already and keep
//! their volumes; and it is the shape of the field under a wall at early
//! times. Where the share was taken through several faces, of one boundary
//! or of several (an edge, a corner, a cylinder's rim), P is the mean of their quadratics,
//! Σ_f (n_f·(x − x_i))²/2m over its m faces, whose Laplacian is still 1: on
//! a cylinder heated through its side and ends, at 20 particles per radius,
//! the rims read 0.99 % of the rise off at Fo 0.02 with their parts of the
//! body as their volumes and 0.27 % with these, and the explicit step grew
//! by 27 %. (The isotropic |x − x_i|²/6 moves aligned faces' volumes wherever a side face
//! mirrors it; on the sphere below it gives 0.81 % at Fo 0.02, 0.09 % at
//! Fo 0.1.) This
//! is the quadratic patch test (Irons & Razzaque, 1972) applied to the
//! capacity, the lumped mass that a consistent mass matrix would give the
//! row (Zienkiewicz & Taylor, *The Finite Element Method*, vol. 1, 5th ed.,
//! 2000, §16.2.4, for lumping that keeps a row's consistency). Where the
//! lattice cell is cut by a curved or tilted wall, W_i differs from the
//! particle's part of the body by up to ±50 %: on a sphere at 20 particles
//! per radius, heated through its surface, the wall temperatures were off
//! by up to 1.43 % of the rise at Fo 0.02 and 0.49 % at Fo 0.1 (outermost
//! particles of 1.23 cells 1.35 % cold), and with these volumes by 0.36 %
//! and 0.22 %.
//!
//! The weights stay integers in units of 1/64 cell, so that the energy sums
//! of the backends stay exact, and each body's total is kept: the W_i of a
//! body's heated-wall particles are scaled to their weights' sum and
//! rounded, the rounding's remainder going to the largest residuals.

use glam::DVec3;

use super::Operator;
use crate::geometry::{Geometry, VOLUME_UNITS};

use super::FluxMap;

/// Ratio W_i / V_i outside which a particle keeps its part of the body [-]
/// (measured on spheres and cylinders from 10 to 40 particles per radius:
/// 0.8 to 1.6; outside [0.5, 2] the row is not a wall row the quadratic
/// describes).
const RATIO_RANGE: (f64, f64) = (0.5, 2.0);

/// Replaces the volume weights of the particles whose flux shares follow
/// their rows (those with a normal in `normals`) by the volumes W_i that
/// make those rows exact on uniformly heating fields, body by body with each
/// body's total weight kept. `conductivity` [W/(m K)] per particle, `map`
/// the balanced flux map, `normals` the normals of the faces each such
/// particle's consistent share was taken through.
pub(crate) fn consistent_volumes(
    geo: &Geometry,
    op: &Operator,
    conductivity: &[f64],
    map: &FluxMap,
    normals: &[Option<Vec<DVec3>>],
    weights: &mut [u32],
) {
    let n = geo.len();
    let cell = geo.volume() / VOLUME_UNITS as f64;
    // P(x_i + d) = Σ_f (n_f·d)²/(2m) over the particle's m faces and its
    // gradient (zero where a particle has no consistent share).
    let faces = |i: usize| normals[i].as_deref().unwrap_or(&[]);
    let p = |i: usize, d: DVec3| {
        let f = faces(i);
        f.iter().map(|n| n.dot(d).powi(2)).sum::<f64>() / (2.0 * f.len().max(1) as f64)
    };
    let grad = |i: usize, d: DVec3| {
        let f = faces(i);
        f.iter().map(|n| *n * n.dot(d)).sum::<DVec3>() / f.len().max(1) as f64
    };
    // Σ_e f_ie n_e·∇P(x_e).
    let mut wall = vec![0.0; n];
    for e in 0..map.ptr.len() - 1 {
        let el = &geo.elements[e];
        for k in map.ptr[e]..map.ptr[e + 1] {
            let i = map.particle[k] as usize;
            wall[i] += map.flux[k] * el.normal.dot(grad(i, el.point - geo.position[i]));
        }
    }
    // Per body: (particle, target weight in units) of the rows that change.
    let bodies = geo.shapes.len();
    let mut rows: Vec<Vec<(usize, f64)>> = vec![Vec::new(); bodies];
    for i in (0..n).filter(|&i| normals[i].is_some() && weights[i] > 0) {
        let x = geo.position[i];
        let mut kp = 0.0;
        for (j, g) in op.neighbours(i) {
            kp += g * p(i, geo.position[j] - x);
        }
        for k in op.row_ptr[i]..op.row_ptr[i + 1] {
            kp += op.val[k] * p(i, geo.position[op.col[k] as usize] - x);
        }
        let w = (kp / conductivity[i] + wall[i]) / cell;
        let ratio = w / weights[i] as f64;
        if (RATIO_RANGE.0..=RATIO_RANGE.1).contains(&ratio) {
            rows[geo.body[i] as usize].push((i, w));
        }
    }
    for rows in rows {
        let kept: u64 = rows.iter().map(|&(i, _)| weights[i] as u64).sum();
        let sum: f64 = rows.iter().map(|x| x.1).sum();
        if rows.is_empty() || sum <= 0.0 {
            continue;
        }
        let scale = kept as f64 / sum;
        let mut rounded: Vec<(usize, i64, f64)> = rows
            .iter()
            .map(|&(i, w)| {
                let y = w * scale;
                let r = (y.round() as i64).max(1);
                (i, r, y - r as f64)
            })
            .collect();
        // Hamilton's largest-remainder rule puts the rounding's remainder
        // where it is closest to due, so the body's total stays exact.
        let mut left = kept as i64 - rounded.iter().map(|x| x.1).sum::<i64>();
        rounded.sort_by(|a, b| b.2.total_cmp(&a.2));
        let len = rounded.len();
        let mut k = 0;
        while left != 0 && k < 4 * len {
            let slot = if left > 0 { &mut rounded[k % len] } else { &mut rounded[len - 1 - k % len] };
            if left > 0 {
                slot.1 += 1;
                left -= 1;
            } else if slot.1 > 1 {
                slot.1 -= 1;
                left += 1;
            }
            k += 1;
        }
        for (i, r, _) in rounded {
            weights[i] = r as u32;
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::scene::Scene;
    use crate::{geometry::Geometry, model::Model};

    fn model(text: &str) -> (Geometry, Model) {
        let scene = Scene::parse(text, std::path::Path::new(".")).unwrap();
        let geo = Geometry::build(&scene.setup()).unwrap();
        let m = Model::build(&scene.setup(), &geo).unwrap();
        (geo, m)
    }

    const HEAD: &str = "[numerics]\nspacing = 0.01\n[[material]]\nname = \"steel\"\ndensity = 7850.0\nspecific_heat = 460.0\nconductivity = 45.0\n";

    #[test]
    fn aligned_faces_keep_their_volumes_and_spheres_keep_their_total() {
        // A box heated on a face: every row is already exact on the
        // quadratic (W_i = V_i to round-off), nothing changes. A sphere
        // heated over its surface: the weights move, their total stays.
        let boxed = format!(
            "{HEAD}[[body]]\nname = \"b\"\nmaterial = \"steel\"\ninitial_temperature = 300.0\nshape = {{ type = \"box\", min = [0.0, 0.0, 0.0], max = [0.1, 0.05, 0.05] }}\n\
             [[boundary]]\nname = \"f\"\nbody = \"b\"\nfaces = [\"x-\"]\ntype = \"heat_flux\"\nheat_flux = 1.0e4\n"
        );
        let (geo, m) = model(&boxed);
        assert_eq!(m.volume_weight, geo.volume_weights());
        let sphere = format!(
            "{HEAD}[[body]]\nname = \"s\"\nmaterial = \"steel\"\ninitial_temperature = 300.0\nshape = {{ type = \"sphere\", center = [0.0, 0.0, 0.0], radius = 0.1 }}\n\
             [[boundary]]\nname = \"f\"\nbody = \"s\"\nfaces = [\"surface\"]\ntype = \"heat_flux\"\nheat_flux = 1.0e4\n"
        );
        let (geo, m) = model(&sphere);
        let before = geo.volume_weights();
        let moved = before.iter().zip(&m.volume_weight).filter(|(a, b)| a != b).count();
        assert!(moved > before.len() / 10, "{moved} of {}", before.len());
        let sum = |w: &[u32]| w.iter().map(|&x| x as u64).sum::<u64>();
        assert_eq!(sum(&before), sum(&m.volume_weight));
        // Capacities follow the weights.
        let c = m.material_capacity[0] / 64.0;
        assert!(m.capacity.iter().zip(&m.volume_weight).all(|(&ci, &w)| (ci - c * w as f64).abs() < 1e-14 * ci));
    }
}
