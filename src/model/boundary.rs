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
//! conserved to round-off. The prescribed flux part of a ghost,
//! T_g += (q/k_i)·|g − m(g)| per face beyond which g lies, is a source
//! G_ig (q/k_i) |g − m| into particle i (the mirrored-ghost flux treatment of
//! the measured facts). Each particle's weights go to the surface
//! element above it, and are scaled by one factor per (boundary, face) so that
//! the face delivers exactly q times its area; an element's flux area (the sum
//! of its weights) is therefore the ghost-consistent share of the face, which
//! the coupling map must use to stay conservative.

use rayon::prelude::*;
use std::collections::HashMap;

use super::{FluxMap, Operator};
use crate::error::Result;
use crate::geometry::Geometry;
use crate::scene::{BoundaryType, Scene};

/// Accumulates the symmetric operator.
pub struct Assembler {
    rows: Vec<Vec<(u32, f64)>>,
    diag: Vec<f64>,
    excess: Vec<f64>,
}

impl Assembler {
    /// An empty operator on n particles.
    pub fn new(n: usize) -> Self {
        Assembler {
            rows: vec![Vec::new(); n],
            diag: vec![0.0; n],
            excess: vec![0.0; n],
        }
    }

    /// Row i's half of a conduction pair of conductance g [W/K] (row j adds its own).
    pub fn conduct(&mut self, i: u32, j: u32, g: f64) {
        self.rows[i as usize].push((j, g));
        self.diag[i as usize] += g;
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

    /// Merges repeated entries into CSR.
    pub fn finish(self) -> Operator {
        let mut op = Operator {
            row_ptr: vec![0],
            diag: self.diag,
            excess: self.excess,
            ..Default::default()
        };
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

/// The closure of one ghost pair, computed independently of the others.
struct GhostClosure {
    g: f64,
    v: Vec<(u32, f64)>,
    /// Fixed wall temperature of an antisymmetric closure [K].
    wall: Option<f64>,
    /// (element, raw flux weight [m²]) for the flux parts.
    flux: Vec<(u32, f64)>,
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

fn is_flux_type(t: BoundaryType) -> bool {
    matches!(
        t,
        BoundaryType::HeatFlux | BoundaryType::Convection | BoundaryType::Coupled
    )
}

/// Adds the ghost closures to `asm` and the constant power of fixed-temperature
/// closures to `power`; returns the flux map and the range of the ratio of
/// ghost-delivered to exact element power before scaling.
pub fn close_surfaces(
    scene: &Scene,
    geo: &Geometry,
    ghosts: &[(u32, [i64; 3], f64)],
    conductivity: &[f64],
    asm: &mut Assembler,
    power: &mut [f64],
) -> Result<(FluxMap, (f64, f64))> {
    let closures: Vec<Result<Option<GhostClosure>>> = ghosts
        .par_iter()
        .map(|&(i, cell, g)| {
            let b = geo.body[i as usize];
            let shape = &geo.shapes[b as usize];
            let (parts, mirror) = shape.beyond(geo.lattice.point(cell));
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
            let mut wall: Option<(f64, f64)> = None;
            let mut flux = Vec::new();
            for p in &parts {
                let bc = Geometry::boundary_at(scene, b as usize, p.face, p.point)?;
                let Some(k) = bc else { continue };
                let spec = &scene.boundaries[k as usize];
                if spec.kind == BoundaryType::Temperature {
                    if wall.is_none_or(|(d, _)| p.depth > d) {
                        wall = Some((p.depth, spec.temperature.expect("validated")));
                    }
                } else if is_flux_type(spec.kind) {
                    // The flux a particle receives belongs to the element above
                    // it (its projection on the face), so that a face's
                    // elements share its flux evenly up to its edges.
                    let above = shape.project(geo.position[i as usize], p.face);
                    if let Some(e) = geo.element_near(above, b, p.face, bc) {
                        flux.push((e, g * 2.0 * p.depth / conductivity[i as usize]));
                    }
                }
            }
            let sign = if wall.is_some() { 1.0 } else { -1.0 };
            let mut v: Vec<(u32, f64)> = vec![(i, 1.0)];
            v.extend(phi.iter().map(|&(j, w)| (j, sign * w)));
            merge(&mut v);
            if wall.is_some() {
                flux.clear();
            }
            Ok(Some(GhostClosure {
                g,
                v,
                wall: wall.map(|w| w.1),
                flux,
            }))
        })
        .collect();

    let mut raw: HashMap<(u32, u32), f64> = HashMap::new();
    for (c, &(i, _, _)) in closures.into_iter().zip(ghosts) {
        let Some(c) = c? else { continue };
        if !c.v.is_empty() {
            asm.closure(c.g, &c.v);
        }
        if let Some(tw) = c.wall {
            for &(j, vj) in &c.v {
                power[j as usize] += c.g * tw * vj;
            }
        }
        for (e, w) in c.flux {
            *raw.entry((e, i)).or_insert(0.0) += w;
        }
    }

    // Scale per group (boundary, face): the ghost weights keep their local
    // distribution (that of the mirrored-ghost flux, second order on flat
    // faces) and the group delivers exactly q times its quadrature area.
    let ne = geo.elements.len();
    let mut per: Vec<Vec<(u32, f64)>> = vec![Vec::new(); ne];
    for ((e, i), w) in raw {
        per[e as usize].push((i, w));
    }
    let wanted = |e: usize| geo.elements[e].boundary.is_some_and(|b| is_flux_type(scene.boundaries[b as usize].kind));
    let mut groups: HashMap<(u32, u32, u8), (f64, f64)> = HashMap::new();
    for (e, list) in per.iter_mut().enumerate() {
        if !wanted(e) {
            continue;
        }
        let el = &geo.elements[e];
        list.sort_by_key(|x| x.0);
        let g = groups.entry((el.boundary.expect("wanted"), el.body, el.face)).or_insert((0.0, 0.0));
        g.0 += el.area;
        g.1 += list.iter().map(|x| x.1).sum::<f64>();
    }
    let mut map = FluxMap { ptr: vec![0], ..Default::default() };
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for &(area, rawsum) in groups.values() {
        if rawsum > 0.0 {
            lo = lo.min(rawsum / area);
            hi = hi.max(rawsum / area);
        }
    }
    for (e, list) in per.iter_mut().enumerate() {
        let el = &geo.elements[e];
        if wanted(e) {
            let (area, rawsum) = groups[&(el.boundary.expect("wanted"), el.body, el.face)];
            if rawsum > 0.0 {
                for x in list.iter_mut() {
                    x.1 *= area / rawsum;
                }
            } else {
                list.clear();
                list.push((el.particle, el.area));
            }
            for &(i, w) in list.iter() {
                let depth = (el.point - geo.position[i as usize]).dot(el.normal).max(0.0);
                map.particle.push(i);
                map.area.push(w);
                map.depth.push(depth);
            }
        }
        map.ptr.push(map.particle.len());
    }
    if lo > hi {
        (lo, hi) = (1.0, 1.0);
    }
    Ok((map, (lo, hi)))
}
