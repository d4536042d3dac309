//! Surface closure: ghost points beyond free surfaces, and the distribution
//! of boundary fluxes to particles.
//!
//! A ghost g of particle i (an empty lattice point inside i's support) takes
//! the temperature of its mirror image m(g) through the body's surface,
//! interpolated trilinearly from the body's particles with weights φ:
//! T_g = φ·T (insulated, flux, convection, coupled faces), or the
//! antisymmetric image T_g = 2 T_w − φ·T about a fixed wall temperature.
//! With v = e_i ∓ φ the pair's exchange G_ig (T_i − T_g) is replaced by the
//! gradient of the energy (G_ig/4)(v·T − c)², i.e. K += (G/2) v vᵀ: on a
//! lattice-aligned flat face the pair and its mirror partner sum back to the
//! original exchange exactly, and everywhere K stays symmetric positive
//! semi-definite with rows that sum to zero on Neumann closures, so energy is
//! conserved to round-off.
//!
//! The prescribed-flux part of a mirrored ghost, T_g += (q/k)·|g − m(g)|, is
//! linear in q and therefore a source. On a flat lattice-aligned face it puts
//! into the particle of row r (depth (r − ½) dx) the share f_r of q dx² with
//! f_r = Σ_{ghost offsets o} V 4 F(o) γ d_o / dx² ([`flux_profile`]), which is
//! what makes that treatment second order (measured on flat faces). Each
//! surface element spreads its power q A_e along its inward normal with this
//! profile, sample by sample of its surface quadrature, point r at depth
//! (r − ½) dx going to the particles around it with trilinear weights: exact
//! on aligned faces, smooth on curved and STL surfaces (where the
//! per-particle ghost sums would follow the lattice staircase), and each
//! element receives exactly q A_e.

use rayon::prelude::*;

use super::{FluxMap, Operator};
use crate::error::Result;
use crate::geometry::Geometry;
use crate::scene::Scene;

/// Accumulates the symmetric operator.
pub(crate) struct Assembler {
    rows: Vec<Vec<(u32, f64)>>,
    diag: Vec<f64>,
    excess: Vec<f64>,
}

impl Assembler {
    /// An empty operator on n particles.
    pub fn new(n: usize) -> Self {
        Assembler { rows: vec![Vec::new(); n], diag: vec![0.0; n], excess: vec![0.0; n] }
    }

    /// K += (g/2) v vᵀ for a sparse v (no repeated indices).
    pub fn closure(&mut self, g: f64, v: &[(u32, f64)]) {
        let sum: f64 = v.iter().map(|x| x.1).sum();
        for &(j, vj) in v {
            self.diag[j as usize] += 0.5 * g * vj * vj;
            self.excess[j as usize] += 0.5 * g * vj * sum;
            for &(k, vk) in v {
                if k != j {
                    self.rows[j as usize].push((k, -0.5 * g * vj * vk));
                }
            }
        }
    }

    /// Merges repeated entries into the closure CSR (the conduction part of
    /// the operator is added by [`Operator::finish_conduction`]).
    pub(crate) fn finish(self) -> Operator {
        let mut op = Operator { row_ptr: vec![0], diag: self.diag, excess: self.excess, ..Default::default() };
        for mut row in self.rows {
            row.sort_by_key(|x| x.0);
            let mut last = u32::MAX;
            for (j, v) in row {
                if j == last {
                    *op.val.last_mut().expect("entry") += v;
                } else {
                    op.col.push(j);
                    op.val.push(v);
                    last = j;
                }
            }
            op.row_ptr.push(op.col.len());
        }
        op
    }
}

fn merge(v: &mut Vec<(u32, f64)>) {
    v.sort_by_key(|x| x.0);
    let mut out: Vec<(u32, f64)> = Vec::with_capacity(v.len());
    for &(j, w) in v.iter() {
        match out.last_mut() {
            Some(l) if l.0 == j => l.1 += w,
            _ => out.push((j, w)),
        }
    }
    out.retain(|x| x.1 != 0.0);
    *v = out;
}

/// One ghost pair's closure: conductance, closure vector, fixed wall temperature.
type Closure = (f64, Vec<(u32, f64)>, Option<f64>);

/// Adds the ghost closures to `asm`, and the constant power of
/// fixed-temperature closures to `power`.
pub(crate) fn close_surfaces(
    scene: &Scene,
    geo: &Geometry,
    ghosts: &[(u32, [i64; 3], f64)],
    asm: &mut Assembler,
    power: &mut [f64],
) -> Result<()> {
    let closures: Vec<Result<Option<Closure>>> = ghosts
        .par_iter()
        .map(|&(i, cell, g)| {
            let b = geo.body[i as usize];
            let (parts, mirror) = geo.shapes[b as usize].beyond(geo.lattice.point(cell));
            if parts.is_empty() {
                return Ok(None);
            }
            let (mut phi, present) = geo.trilinear(mirror, Some(b));
            if present < 1e-6 {
                match geo.nearest_particle(mirror, b, 2) {
                    Some(j) => phi = vec![(j, 1.0)],
                    None => return Ok(None),
                }
            }
            // Antisymmetric about T_w when the ghost lies beyond a fixed-temperature
            // face (the deepest such face at an edge), else a plain mirror.
            let mut wall: Option<(f64, f64)> = None;
            for p in &parts {
                if let Some(k) = Geometry::boundary_at(scene, b as usize, p.face, p.point)? {
                    if let Some(t_w) = scene.boundaries[k as usize].condition.fixed_temperature() {
                        if wall.is_none_or(|(d, _)| p.depth > d) {
                            wall = Some((p.depth, t_w));
                        }
                    }
                }
            }
            let sign = if wall.is_some() { 1.0 } else { -1.0 };
            let mut v: Vec<(u32, f64)> = vec![(i, 1.0)];
            v.extend(phi.iter().map(|&(j, w)| (j, sign * w)));
            merge(&mut v);
            Ok(Some((g, v, wall.map(|w| w.1))))
        })
        .collect();
    for c in closures {
        let Some((g, v, wall)) = c? else { continue };
        if !v.is_empty() {
            asm.closure(g, &v);
        }
        if let Some(tw) = wall {
            for &(j, vj) in &v {
                power[j as usize] += g * tw * vj;
            }
        }
    }
    Ok(())
}

/// The mirrored-ghost flux profile of a flat lattice-aligned face: share
/// f_r of a column's flux that goes to row r = 1, 2, … (depth (r − ½) dx),
/// from the ghost offsets of the kernel support, and the sum of the raw
/// shares before normalisation (the ghost treatment's own power over q A;
/// close to 1 when the pair weights are consistent).
pub fn flux_profile(offsets: &[([i64; 3], glam::DVec3, f64)], gamma: f64, dx: f64) -> (Vec<f64>, f64) {
    let vol = dx.powi(3);
    let reach = offsets.iter().map(|(o, _, _)| o[0].abs()).max().unwrap_or(0);
    let mut f = Vec::new();
    for r in 1..=reach {
        // Particle at depth (r − ½) dx; a neighbour at offset o_x ≤ −r is a ghost
        // at (−(r − ½) − o_x) dx beyond the face, at 2× that from its mirror.
        let raw: f64 = offsets
            .iter()
            .filter(|(o, _, _)| o[0] <= -r)
            .map(|(o, _, fo)| {
                let beyond = (-(r as f64 - 0.5) - o[0] as f64) * dx;
                // G/k = V·2·F·γ (pair conductivity 2k for equal k), times 2·beyond.
                vol * 2.0 * fo * gamma * 2.0 * beyond
            })
            .sum();
        f.push(raw / (dx * dx));
    }
    let total: f64 = f.iter().sum();
    for x in &mut f {
        *x /= total;
    }
    (f, total)
}

/// Spreads every flux-carrying element along its inward normal with
/// `profile` (see the module docs), sample by sample, so that the
/// distribution follows the surface quadrature rather than the lattice.
pub(crate) fn flux_map(scene: &Scene, geo: &Geometry, profile: &[f64]) -> FluxMap {
    let dx = geo.lattice.dx;
    let wanted =
        |e: u32| geo.elements[e as usize].boundary.is_some_and(|b| scene.boundaries[b as usize].condition.is_flux());
    let spread: Vec<(u32, Vec<(u32, f64)>)> = geo
        .samples
        .par_iter()
        .filter(|(e, _)| wanted(*e))
        .map(|&(e, s)| {
            let body = geo.elements[e as usize].body;
            let mut list = Vec::new();
            let mut placed = 0.0;
            for (r, &fr) in profile.iter().enumerate() {
                let (w, present) = geo.trilinear(s.point - s.normal * ((r as f64 + 0.5) * dx), Some(body));
                if present > 0.0 {
                    list.extend(w.into_iter().map(|(j, wj)| (j, fr * wj)));
                    placed += fr;
                }
            }
            if placed <= 0.0 {
                list = vec![(geo.elements[e as usize].particle, 1.0)];
                placed = 1.0;
            }
            // Rows that fall outside a thin body hand their share to the others.
            for x in &mut list {
                x.1 *= s.area / placed;
            }
            (e, list)
        })
        .collect();
    let mut per: Vec<Vec<(u32, f64)>> = vec![Vec::new(); geo.elements.len()];
    for (e, list) in spread {
        per[e as usize].extend(list);
    }
    let mut map = FluxMap { ptr: vec![0], ..Default::default() };
    for (el, mut list) in geo.elements.iter().zip(per) {
        merge(&mut list);
        for (i, w) in list {
            map.particle.push(i);
            map.area.push(w);
            map.depth.push((el.point - geo.position[i as usize]).dot(el.normal).max(0.0));
        }
        map.ptr.push(map.particle.len());
    }
    map
}

impl Operator {
    /// Adds the conduction pairs' share of the diagonal and of the
    /// Gershgorin sums, with conduction and closure entries of a row merged.
    pub(crate) fn finish_conduction(&mut self) {
        let n = self.cell.len();
        let (diag, off): (Vec<f64>, Vec<f64>) = (0..n)
            .into_par_iter()
            .map(|i| {
                let mut row: Vec<(u32, f64)> = self.neighbours(i).map(|(j, g)| (j as u32, g)).collect();
                let cond: f64 = row.iter().map(|x| x.1).sum();
                row.extend((self.row_ptr[i]..self.row_ptr[i + 1]).map(|k| (self.col[k], self.val[k])));
                merge(&mut row);
                (self.diag[i] + cond, row.iter().map(|x| x.1.abs()).sum::<f64>())
            })
            .unzip();
        self.diag = diag;
        self.offdiag_abs = off;
    }
}
