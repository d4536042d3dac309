//! Contacts between bodies: thermal contact conductance at joints, and the
//! gap rule for bodies that lie within a kernel support of each other
//! without touching.
//!
//! Particles of two different bodies within 2h of each other are ordinary
//! conduction pairs with the harmonic-mean pair conductivity (docs/method.md,
//! "Contacts"). This module changes that where the scene says so:
//!
//! - **A declared `[[contact]]`** with conductance h_c: the pair (i, j)
//!   conducts through the series path of its normal depths below each
//!   body's surface, d_i/k_i + 1/h_c + d_j/k_j (the resistances of a planar
//!   joint in series, Carslaw & Jaeger §1.9). With d = |r_ij·n| the pair's
//!   normal separation, n the joint's normal (n_i − n_j normalised, from the
//!   two bodies' outward normals where the segment leaves i's body and
//!   enters j's: n_i on a planar joint), and d_i = t_out d, d_j = (1 − t_in)
//!   d from where the segment leaves i's body and enters j's (a gap between
//!   them is left to h_c, an overlap of the shapes split at its middle),
//!   its pair conductivity becomes κ' = 2 / (t_out/k_i + (1 − t_in)/k_j + 1/(h_c d)),
//!   which is the harmonic mean 4 k_i k_j/(k_i + k_j) for a midway contact
//!   and h_c → ∞. For the steady flux q through a planar joint, T_i − T_j =
//!   q (d_i/k_i + 1/h_c + d_j/k_j) and every crossing pair carries exactly
//!   what it carries without the resistance, so the jump q/h_c comes out
//!   exact.
//! - **`gaps = "insulate"`** without a declared contact: a pair whose
//!   joining segment leaves both bodies (they do not touch there) stops
//!   conducting, and each particle sees the other's lattice point as a ghost
//!   of its own body, mirrored through its own surface, so that its support
//!   stays closed.
//!
//! Both are corrections of the lattice's matrix-free conduction, added to
//! the closure operator pair by pair, each pair computed once for both of
//! its rows, so K stays symmetric with zero row sums and energy is conserved
//! exactly.

use rayon::prelude::*;

use super::assembly::Assembler;
use crate::geometry::Geometry;
use crate::scene::{GapRule, Setup};

/// Points along a pair's segment tested for lying inside either body.
const SEGMENT_SAMPLES: usize = 8;

/// Bisection steps locating a surface on a pair's segment (2⁻⁴⁰ of its length).
const BISECTIONS: usize = 40;

/// The t ∈ [0, 1] where `inside(t)` turns from true (at 0) to false (at 1).
pub(crate) fn crossing(inside: impl Fn(f64) -> bool) -> f64 {
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..BISECTIONS {
        let m = 0.5 * (lo + hi);
        if inside(m) {
            lo = m;
        } else {
            hi = m;
        }
    }
    0.5 * (lo + hi)
}

/// The pair conductivity κ' = 2 d / (d_i/k_i + d_j/k_j + 1/h_c) [W/(m K)]
/// of a pair of normal separation d [m] across a joint of conductance `h`
/// [W/(m² K)], with normal depths d_i and d_j [m] below the two faces (see
/// the module docs); 0 for a pair with no normal separation.
pub(crate) fn series_conductivity(ki: f64, kj: f64, h: f64, d: f64, di: f64, dj: f64) -> f64 {
    if d > 0.0 {
        2.0 * d / (di / ki + dj / kj + 1.0 / h)
    } else {
        0.0
    }
}

/// What to change for one pair.
enum Change {
    /// Change the pair (i, j)'s conductance by Δ [W/K] (both rows).
    Conductance(u32, u32, f64),
    /// Make a lattice cell a ghost of particle i with closure conductance
    /// G [W/K].
    Ghost(u32, [i64; 3], f64),
}

/// Applies the contacts and the gap rule of `setup` to `asm`, and returns
/// the ghost pairs (particle, cell, conductance [W/K]) of insulated gaps.
///
/// `offsets` are the support offsets with their geometric factors,
/// `weight(o)` = V F(o) γ and `pair_k(i, j)` the default pair conductivity; a
/// ghost at offset o closes with conductance 2 k_i w_o, as the surface
/// ghosts do.
pub(crate) fn join_bodies(
    setup: &Setup,
    geo: &Geometry,
    offsets: &[([i64; 3], glam::DVec3, f64)],
    weight: impl Fn(usize) -> f64 + Sync,
    pair_k: impl Fn(u32, u32) -> f64 + Sync,
    asm: &mut Assembler,
) -> Vec<(u32, [i64; 3], f64)> {
    let mut ghosts = Vec::new();
    if setup.bodies.len() < 2 || (!setup.has_contacts() && setup.numerics.gaps == GapRule::Conduct) {
        return ghosts;
    }
    let nb = setup.bodies.len() as u32;
    let k: Vec<f64> = (0..nb).map(|b| setup.material_of(b).conductivity).collect();
    let touching = |i: u32, j: u32| {
        let (pi, pj) = (geo.position[i as usize], geo.position[j as usize]);
        let (si, sj) = (&geo.shapes[geo.body[i as usize] as usize], &geo.shapes[geo.body[j as usize] as usize]);
        (0..SEGMENT_SAMPLES).all(|s| {
            let x = pi.lerp(pj, (s as f64 + 0.5) / SEGMENT_SAMPLES as f64);
            si.contains(x) || sj.contains(x)
        })
    };
    // Each pair once, from its lower index i < j, for both of its rows: the
    // two rows then carry the same conductance to the bit, so K stays
    // symmetric where the two bodies' surfaces are not mirror images (a
    // tilted cylinder on a box), and energy is conserved.
    let changes: Vec<Change> = (0..geo.len())
        .into_par_iter()
        .flat_map_iter(|i| {
            let c = geo.cell[i];
            let bi = geo.body[i] as usize;
            let mut out = Vec::new();
            for (o, (off, _, _)) in offsets.iter().enumerate() {
                let cj = [c[0] + off[0], c[1] + off[1], c[2] + off[2]];
                let Some(j) = geo.lattice.particle_at(cj) else { continue };
                let bj = geo.body[j as usize] as usize;
                if bj == bi || (j as usize) < i {
                    continue;
                }
                let g = weight(o) * pair_k(i as u32, j);
                match setup.contact_conductance(bi as u32, bj as u32) {
                    Some(h) => {
                        let (pi, pj) = (geo.position[i], geo.position[j as usize]);
                        // Where the segment leaves i's body and enters j's
                        // (an overlap of the two shapes is split at its middle).
                        let t_out = crossing(|t| geo.shapes[bi].contains(pi.lerp(pj, t)));
                        let t_in = crossing(|t| !geo.shapes[bj].contains(pi.lerp(pj, t)));
                        let (t_out, t_in) =
                            if t_in < t_out { (0.5 * (t_in + t_out), 0.5 * (t_in + t_out)) } else { (t_out, t_in) };
                        // The joint's normal: the mean of the two bodies'
                        // outward normals, n_i − n_j (n_i for a planar joint).
                        let ni = geo.shapes[bi].project(pi.lerp(pj, t_out)).normal;
                        let nj = geo.shapes[bj].project(pi.lerp(pj, t_in)).normal;
                        let n = (ni - nj).try_normalize().unwrap_or(ni);
                        let d = (pj - pi).dot(n).abs();
                        let kappa = series_conductivity(k[bi], k[bj], h, d, t_out * d, (1.0 - t_in) * d);
                        out.push(Change::Conductance(i as u32, j, weight(o) * kappa - g));
                    }
                    None if setup.numerics.gaps == GapRule::Insulate && !touching(i as u32, j) => {
                        // The pair stops conducting; each one's cell becomes
                        // a ghost of the other.
                        out.push(Change::Conductance(i as u32, j, -g));
                        out.push(Change::Ghost(i as u32, cj, 2.0 * k[bi] * weight(o)));
                        out.push(Change::Ghost(j, c, 2.0 * k[bj] * weight(o)));
                    }
                    None => {}
                }
            }
            out
        })
        .collect();
    for ch in changes {
        match ch {
            Change::Conductance(i, j, delta) => asm.pair(i, j, delta),
            Change::Ghost(i, cell, ghost) => ghosts.push((i, cell, ghost)),
        }
    }
    ghosts
}
