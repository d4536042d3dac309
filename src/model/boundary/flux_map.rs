//! The flux map: each flux-carrying element's power q A_e spread, sample by
//! sample of its quadrature, to the particles below it at their own depths,
//! as their mirrored ghosts would bring it.

use rayon::prelude::*;

use super::{merge, tangents};
use crate::geometry::Geometry;
use crate::model::FluxMap;
use crate::scene::Setup;

/// The mirrored-ghost flux of particles below a plane: for the outward
/// normal n, the ghost offsets of the kernel support as (o·n dx, V 4 F(o) γ)
/// with o·n > 0, sorted, and their prefix sums, so that the ghost flux of a
/// particle at depth δ, per unit flux and column area dx²,
/// raw(δ) = Σ_{o·n dx > δ} V 4 F(o) γ (o·n dx − δ) / dx², costs one search.
///
/// A ghost of the particle beyond the plane lies (o·n dx − δ) outside it, at
/// twice that from its mirror image; the prescribed-flux part of its value,
/// (q/k)·2 (o·n dx − δ), times the pair conductance G = V 2 k F γ, is the
/// power it brings (pair conductivity 2k for equal k).
pub(crate) struct PlaneFlux {
    /// (o·n dx \[m\], V 4 F(o) γ / dx² [1/m]), by decreasing o·n.
    reach: Vec<(f64, f64)>,
    /// Σ of the weights and of weight × o·n dx over the first k entries.
    prefix: Vec<(f64, f64)>,
}

impl PlaneFlux {
    pub(crate) fn new(offsets: &[([i64; 3], glam::DVec3, f64)], gamma: f64, dx: f64, n: glam::DVec3) -> Self {
        let vol = dx.powi(3);
        let mut reach: Vec<(f64, f64)> = offsets
            .iter()
            .filter_map(|(o, _, f)| {
                let on = (o[0] as f64 * n.x + o[1] as f64 * n.y + o[2] as f64 * n.z) * dx;
                (on > 0.0).then_some((on, vol * 4.0 * f * gamma / (dx * dx)))
            })
            .collect();
        reach.sort_by(|a, b| b.0.total_cmp(&a.0));
        let mut prefix = vec![(0.0, 0.0)];
        for &(on, w) in &reach {
            let (s0, s1) = *prefix.last().expect("one entry");
            prefix.push((s0 + w, s1 + w * on));
        }
        PlaneFlux { reach, prefix }
    }

    /// The depth below which no ghost is reached \[m\].
    pub(crate) fn depth(&self) -> f64 {
        self.reach.first().map_or(0.0, |x| x.0)
    }

    /// raw(δ) for a particle at depth `delta` ≥ 0 \[m\] below the plane.
    pub(crate) fn raw(&self, delta: f64) -> f64 {
        let k = self.reach.partition_point(|x| x.0 > delta);
        let (s0, s1) = self.prefix[k];
        s1 - delta * s0
    }
}

/// The mirrored-ghost flux profile of a flat lattice-aligned face: share
/// f_r of a column's flux that goes to row r = 1, 2, … (depth (r − ½) dx),
/// and the sum of the raw shares before normalisation (the ghost
/// treatment's own power over q A; close to 1 when the pair weights are
/// consistent). It is [`PlaneFlux`] of an aligned plane, whose particles
/// lie at depths (r − ½) dx.
pub fn flux_profile(offsets: &[([i64; 3], glam::DVec3, f64)], gamma: f64, dx: f64) -> (Vec<f64>, f64) {
    let plane = PlaneFlux::new(offsets, gamma, dx, -glam::DVec3::X);
    let mut f: Vec<f64> = Vec::new();
    for r in 1.. {
        let delta = (r as f64 - 0.5) * dx;
        if delta >= plane.depth() {
            break;
        }
        f.push(plane.raw(delta));
    }
    let total: f64 = f.iter().sum();
    for x in &mut f {
        *x /= total;
    }
    (f, total)
}

/// Spreads every flux-carrying element's power below its surface, sample by
/// sample of its quadrature: sample s (point p, outward normal n, area a)
/// gives particle j of the body the share
/// w_j ∝ raw(δ_j) L(t_j) of q a, with δ_j = (p − x_j)·n its depth below the
/// sample's tangent plane, raw the ghost flux a particle at that depth
/// receives below that plane ([`PlaneFlux`]), and L the bilinear tent
/// (1 − |t₁|/dx)(1 − |t₂|/dx) of its offset in the plane. So each particle
/// receives the flux its own mirrored ghosts would bring it, at its own
/// depth: on an aligned face that is the profile of [`flux_profile`]
/// exactly, and on curved, tilted and STL surfaces a particle that lies
/// close under the surface receives more than one deeper down, as its
/// ghosts are closer. The shares of a sample sum to one, so every element
/// receives exactly q A_e.
pub(crate) fn flux_map(setup: &Setup, geo: &Geometry, offsets: &[([i64; 3], glam::DVec3, f64)], gamma: f64) -> FluxMap {
    let dx = geo.lattice.dx;
    let wanted = |e: u32| geo.elements[e as usize].boundary.is_some_and(|k| setup.condition(k).is_flux());
    let spread: Vec<(u32, Vec<(u32, f64)>)> = geo
        .samples
        .par_iter()
        .filter(|(e, _)| wanted(*e))
        .map_init(
            || None::<(glam::DVec3, PlaneFlux)>,
            |cached, &(e, s)| {
                let body = geo.elements[e as usize].body;
                let n = s.normal;
                // Neighbouring samples of a flat face share their normal, and so their plane.
                if cached.as_ref().is_none_or(|c| c.0 != n) {
                    *cached = Some((n, PlaneFlux::new(offsets, gamma, dx, n)));
                }
                let plane = &cached.as_ref().expect("just set").1;
                let (t1, t2) = tangents(n);
                // Cells around the segment from dx above to `depth` below the sample.
                let (lo, hi) = {
                    let (p0, p1) = (s.point + n * dx, s.point - n * plane.depth());
                    (geo.lattice.cell_of(p0.min(p1) - 1.5 * dx), geo.lattice.cell_of(p0.max(p1) + 1.5 * dx))
                };
                let mut list = Vec::new();
                for cz in lo[2]..=hi[2] {
                    for cy in lo[1]..=hi[1] {
                        // Along x, the tent is nonzero where |r·t₁| < dx and
                        // |r·t₂| < dx, r linear in cx: only that interval,
                        // padded by a cell for rounding, is visited.
                        let r0 = geo.lattice.point([0, cy, cz]) - s.point;
                        let (mut x0, mut x1) = (lo[0] as f64, hi[0] as f64);
                        for t in [t1, t2] {
                            let (f0, g) = (r0.dot(t), t.x * dx);
                            if g.abs() > 1e-12 * dx {
                                let (a, b) = ((-dx - f0) / g, (dx - f0) / g);
                                x0 = x0.max(a.min(b) - 1.0);
                                x1 = x1.min(a.max(b) + 1.0);
                            } else if f0.abs() >= dx {
                                x1 = x0 - 1.0;
                            }
                        }
                        if x1 < x0 {
                            continue;
                        }
                        for cx in (x0.floor() as i64).max(lo[0])..=(x1.ceil() as i64).min(hi[0]) {
                            // The tent first: particles sit at their cells' centres.
                            let c = [cx, cy, cz];
                            let r = geo.lattice.point(c) - s.point;
                            let l = (1.0 - r.dot(t1).abs() / dx).max(0.0) * (1.0 - r.dot(t2).abs() / dx).max(0.0);
                            if l <= 0.0 {
                                continue;
                            }
                            let Some(j) = geo.lattice.particle_at(c) else { continue };
                            if geo.body[j as usize] != body {
                                continue;
                            }
                            debug_assert_eq!(geo.position[j as usize], geo.lattice.point(c));
                            // A particle just outside the sample's tangent plane (a
                            // staircase corner of a curved surface) counts at depth 0.
                            let w = l * plane.raw((-r.dot(n)).max(0.0));
                            if w > 0.0 {
                                list.push((j, w));
                            }
                        }
                    }
                }
                let total: f64 = list.iter().map(|x| x.1).sum();
                if total <= 0.0 {
                    list = vec![(geo.elements[e as usize].particle, 1.0)];
                } else {
                    for x in &mut list {
                        x.1 /= total;
                    }
                }
                for x in &mut list {
                    x.1 *= s.area;
                }
                (e, list)
            },
        )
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
