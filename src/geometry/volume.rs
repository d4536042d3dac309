//! The volume each particle stands for.
//!
//! A particle stands for the part of its body nearest to it: its lattice
//! cell (the Voronoi cell of a cubic lattice) clipped to the body, plus the
//! parts of the body inside empty neighbour cells. Inside a body that is the
//! whole cell, dx³. At a curved or tilted wall the cells are cut, and
//! counting dx³ for every particle gives the lattice the staircase's volume
//! instead of the body's: a cylinder of 20 particles per radius holds 0.6 %
//! too much, which shows as a common bias of its wall temperatures. The
//! heat capacity and the volumetric sources of each particle use this
//! volume (`Model::capacity`).
//!
//! The clipped volume is counted on the points of a cut cell that a
//! three-dimensional Kronecker sequence places (the R₂ sequence of Roberts,
//! "The unreasonable effectiveness of quasirandom sequences", 2018: point k
//! at frac((k + ½) α), α_a = g⁻ᵃ with g = 1.2207… the real root of
//! g⁴ = g + 1). Its projections on the axes are themselves low-discrepancy,
//! so a face parallel to a cell face is counted to 1.7 % of a cell with 512
//! points (a regular 8³ grid counts it to 1/16, with a bias that repeats in
//! every cell of the face). A cell whose eight corners (taken 10⁻⁶ of a cell
//! inside it) all have the same owner is taken as uncut: a smooth wall of
//! radius R that passes through a cell face without reaching a corner
//! encloses at most dx/(8R) of the cell (the sagitta), below the resolution
//! of the result.

use rayon::prelude::*;

use super::{Geometry, Shape, EMPTY};

/// Units of the volume weights: a weight w stands for w / `VOLUME_UNITS` of
/// dx³ [-]. 64 keeps every weighted fixed-point energy sum of the GPU
/// backend exact (Σ_i w_i < 2³² for up to 6.7·10⁷ whole cells, beyond the
/// scene limit of 5·10⁷ particles).
pub(crate) const VOLUME_UNITS: u32 = 64;

/// Smallest weight \[1/`VOLUME_UNITS` dx³\]: a quarter cell. A particle whose
/// own part of the body is smaller (the tip of a sharp convex edge) keeps a
/// quarter cell, so that its stable time step, ∝ its capacity, does not fall
/// below a quarter of the bulk's.
pub(crate) const MIN_WEIGHT: u32 = VOLUME_UNITS / 4;

/// Largest weight \[1/`VOLUME_UNITS` dx³\]: just under two cells, the bound of
/// the exact-sum argument above.
pub(crate) const MAX_WEIGHT: u32 = 2 * VOLUME_UNITS - 1;

/// Points per cut cell for analytic shapes and for STL meshes, whose point
/// test runs over every triangle [-].
const POINTS_ANALYTIC: usize = 512;
const POINTS_MESH: usize = 64;

/// The R₂ sequence's generator g, the real root of g⁴ = g + 1.
const R2_G: f64 = 1.220_744_084_605_759_5;

/// Point `k` of the R₂ sequence in the unit cube.
fn r2(k: usize) -> [f64; 3] {
    let x = k as f64 + 0.5;
    [1.0 / R2_G, 1.0 / (R2_G * R2_G), 1.0 / (R2_G * R2_G * R2_G)].map(|a| (x * a).fract())
}

/// Inset of the corner test from the cell's corners [cells].
const CORNER_INSET: f64 = 1e-6;

impl Geometry {
    /// Volume weight of every particle, in units of dx³ / [`VOLUME_UNITS`],
    /// within [`MIN_WEIGHT`, `MAX_WEIGHT`]; exactly `VOLUME_UNITS` in a cell
    /// the body fills (every particle of a box whose faces lie on cell
    /// faces).
    pub(crate) fn volume_weights(&self) -> Vec<u32> {
        let np = if self.shapes.iter().any(|s| matches!(s, Shape::Mesh(_))) { POINTS_MESH } else { POINTS_ANALYTIC };
        let points: Vec<[f64; 3]> = (0..np).map(r2).collect();
        let s3 = np as u64;
        let dims = self.lattice.dims;
        let ncell = dims[0] * dims[1] * dims[2];
        let owner = |p: glam::DVec3| super::owner(&self.shapes, p);
        // A cell can be cut only where its owner differs from a neighbour's:
        // where the least or the largest owner around it is not its own.
        let own: Vec<u32> =
            self.lattice.occupancy().iter().map(|&p| if p == EMPTY { EMPTY } else { self.body[p as usize] }).collect();
        let lowest = self.lattice.box_filter(own.clone(), 1, u32::min);
        let highest = self.lattice.box_filter(own.clone(), 1, u32::max);
        let cut = |i: usize| lowest[i] != own[i] || highest[i] != own[i];
        let at = |c: [i64; 3], f: [f64; 3]| {
            self.lattice.origin
                + glam::DVec3::new(c[0] as f64 + f[0], c[1] as f64 + f[1], c[2] as f64 + f[2]) * self.lattice.dx
        };
        // (particle, sub-cell points) of every cut cell.
        let counted: Vec<(u32, u64)> = (0..ncell)
            .into_par_iter()
            .filter(|&i| cut(i))
            .flat_map_iter(|i| {
                let c = self.lattice.cell(i);
                let mut out: Vec<(u32, u64)> = Vec::new();
                let mut add = |p: glam::DVec3, o: u32, count: u64| {
                    if o == EMPTY {
                        return;
                    }
                    let own = self.lattice.particle_at(c).filter(|&j| self.body[j as usize] == o);
                    if let Some(j) = own.or_else(|| self.nearest_particle(p, o, 1)) {
                        match out.iter_mut().find(|(k, _)| *k == j) {
                            Some(e) => e.1 += count,
                            None => out.push((j, count)),
                        }
                    }
                };
                let corner = |k: usize| {
                    let f = |bit: usize| if bit == 1 { 1.0 - CORNER_INSET } else { CORNER_INSET };
                    at(c, [f(k & 1), f((k >> 1) & 1), f((k >> 2) & 1)])
                };
                let o0 = owner(corner(0));
                if (1..8).all(|k| owner(corner(k)) == o0) {
                    add(self.lattice.point(c), o0, s3);
                } else {
                    for f in &points {
                        let p = at(c, *f);
                        add(p, owner(p), 1);
                    }
                }
                out
            })
            .collect();
        let mut count = vec![s3; self.len()];
        let mut touched = vec![false; self.len()];
        for &(j, _) in &counted {
            if !touched[j as usize] {
                touched[j as usize] = true;
                count[j as usize] = 0;
            }
        }
        for (j, k) in counted {
            count[j as usize] += k;
        }
        count
            .iter()
            .map(|&p| {
                let w = (p * VOLUME_UNITS as u64 + s3 / 2) / s3;
                (w as u32).clamp(MIN_WEIGHT, MAX_WEIGHT)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Scene;

    fn geometry(shape: &str, spacing: f64) -> Geometry {
        let text = format!(
            "[numerics]\nspacing = {spacing}\n[[material]]\nname = \"m\"\ndensity = 1.0\nspecific_heat = 1.0\n\
             conductivity = 1.0\n[[body]]\nname = \"s\"\nmaterial = \"m\"\ninitial_temperature = 300.0\nshape = {shape}\n"
        );
        Geometry::build(&Scene::parse(&text, std::path::Path::new(".")).unwrap().setup()).unwrap()
    }

    #[test]
    fn a_box_on_cell_faces_is_whole_cells() {
        let g = geometry(r#"{ type = "box", min = [0.0, 0.0, 0.0], max = [0.2, 0.3, 0.1] }"#, 0.05);
        assert!(g.volume_weights().iter().all(|&w| w == VOLUME_UNITS));
    }

    #[test]
    fn weights_add_up_to_the_body_volume() {
        // A box whose faces fall mid-cell (0.33 / 0.05 = 6.6 cells), a
        // sphere and a tilted cylinder: the weights' total is the exact
        // volume to the point rule's error, where the lattice's whole cells
        // are 4.2 %, 0.84 % and 0.44 % off. Bounds: a face parallel to the
        // cells is counted to 1.7 % of a cell (the R₂ points' worst axis
        // discrepancy at 512 points), which for this box's three cut faces is
        // at most 0.017 dx (1/0.33 + 1/0.27 + 1/0.41) = 7.8e-3 of its volume
        // (measured 8.1e-4); a curved wall crosses its cells at every offset,
        // so the counting errors and the 64ths' rounding (±1/128 of a cell
        // per particle) take both signs: bound 1e-3 (measured 3.0e-4 and
        // 2.2e-4).
        let dx = 0.05;
        let cases = [
            (r#"{ type = "box", min = [0.0, 0.0, 0.0], max = [0.33, 0.27, 0.41] }"#, 0.33 * 0.27 * 0.41, 7.8e-3),
            (
                r#"{ type = "sphere", center = [0.0, 0.0, 0.0], radius = 0.5 }"#,
                4.0 / 3.0 * std::f64::consts::PI * 0.125,
                1e-3,
            ),
            (
                r#"{ type = "cylinder", base = [0.0, 0.0, 0.0], axis = [0.5, 0.0, 0.866], radius = 0.3 }"#,
                std::f64::consts::PI * 0.09 * (0.25f64 + 0.75).sqrt(),
                1e-3,
            ),
        ];
        for (shape, exact, bound) in cases {
            let g = geometry(shape, dx);
            let w = g.volume_weights();
            let v: f64 = w.iter().map(|&w| w as f64).sum::<f64>() / VOLUME_UNITS as f64 * dx.powi(3);
            let lattice = g.len() as f64 * dx.powi(3);
            let err = (v - exact).abs() / exact;
            assert!(err < bound, "{shape}: weights {v:.6} m³, exact {exact:.6}, lattice {lattice:.6}, error {err:.2e}");
            assert!(w.iter().all(|&w| (MIN_WEIGHT..=MAX_WEIGHT).contains(&w)));
        }
    }
}
