//! The ghost points of the bodies, found by ghost point.
//!
//! A ghost point of body b is a lattice point inside the kernel support of
//! b's particles that b does not hold: an empty lattice point (a free
//! surface's ghost), or, under `gaps = "insulate"`, a point that another
//! body holds across a gap ([`super::contact`]). Its closure needs all of
//! its pairs at once (one mirror stencil for all of them, see
//! [`super::boundary`]), so the ghosts are gathered per point: the empty
//! points near a body are found by a dilation of the occupancy, and each
//! one collects its pairs from the support offsets around it. That is one
//! pass over the surface shell, with no per-pair list to sort.
//!
//! Order, which fixes the order of the closure sums (and so the operator's
//! rounding): points by body, then by cell with x the slowest coordinate;
//! the pairs of a point by particle index.

use rayon::prelude::*;

use crate::geometry::{Geometry, EMPTY};

/// A ghost point: (body, lattice cell).
pub(crate) type GhostPoint = (u32, [i64; 3]);

/// Ghost points with their pairs (particle, conductance [W/K]).
#[derive(Debug, Default, Clone, PartialEq)]
pub(crate) struct Ghosts {
    /// The points, in the order of the module docs.
    points: Vec<GhostPoint>,
    /// Start of each point's pairs in `pairs`; one more than `points`.
    start: Vec<usize>,
    /// (particle, conductance [W/K]), by particle within a point.
    pairs: Vec<(u32, f64)>,
}

/// Sort key of a ghost point: body, then the cell's coordinates, x first.
fn order(p: &GhostPoint) -> (u32, i64, i64, i64) {
    (p.0, p.1[0], p.1[1], p.1[2])
}

/// A slab's ghost points (each with its pair count) and their pairs.
type Slab = (Vec<(GhostPoint, usize)>, Vec<(u32, f64)>);

impl Ghosts {
    /// The empty lattice points inside the support of each body's
    /// particles. `offsets` are the support offsets; the pair of particle i
    /// with its ghost at offset k has conductance `conductance(i, k)`.
    pub(crate) fn of_surfaces(
        geo: &Geometry,
        offsets: &[[i64; 3]],
        conductance: impl Fn(usize, usize) -> f64 + Sync,
    ) -> Ghosts {
        let lat = &geo.lattice;
        let dims = lat.dims;
        let reach = super::support_reach(offsets);
        let occupant = lat.occupancy();
        let linear: Vec<i64> = offsets.iter().map(|o| o[0] + dims[0] as i64 * (o[1] + dims[1] as i64 * o[2])).collect();
        let occupied = occupant.iter().map(|&p| p != EMPTY).collect();
        let near = lat.box_filter(occupied, reach, |a, b| a || b);
        // Slabs of constant x, in parallel; each returns its points (with
        // their pair counts) and pairs in order.
        let slabs: Vec<Slab> = (0..dims[0] as i64)
            .into_par_iter()
            .map(|x| {
                let (mut points, mut pairs) = (Vec::new(), Vec::new());
                let mut found: Vec<(u32, u32, f64)> = Vec::new();
                for y in 0..dims[1] as i64 {
                    for z in 0..dims[2] as i64 {
                        let c = [x, y, z];
                        let at = x as usize + dims[0] * (y as usize + dims[1] * z as usize);
                        if !near[at] || lat.particle_at(c).is_some() {
                            continue;
                        }
                        found.clear();
                        let mut take = |k: usize, i: u32| {
                            if i != EMPTY {
                                found.push((geo.body[i as usize], i, conductance(i as usize, k)));
                            }
                        };
                        if (0..3).all(|a| c[a] >= reach && c[a] + reach < dims[a] as i64) {
                            // The support lies inside the lattice: index it directly.
                            for (k, &o) in linear.iter().enumerate() {
                                take(k, occupant[(at as i64 - o) as usize]);
                            }
                        } else {
                            for (k, o) in offsets.iter().enumerate() {
                                take(k, lat.particle_at([c[0] - o[0], c[1] - o[1], c[2] - o[2]]).unwrap_or(EMPTY));
                            }
                        }
                        found.sort_unstable_by_key(|f| (f.0, f.1));
                        for group in found.chunk_by(|a, b| a.0 == b.0) {
                            points.push(((group[0].0, c), group.len()));
                            pairs.extend(group.iter().map(|f| (f.1, f.2)));
                        }
                    }
                }
                (points, pairs)
            })
            .collect();
        let mut ghosts = Ghosts { start: vec![0], ..Default::default() };
        for (points, pairs) in slabs {
            for (p, len) in points {
                ghosts.points.push(p);
                ghosts.start.push(ghosts.start.last().expect("one start") + len);
            }
            ghosts.pairs.extend(pairs);
        }
        if geo.shapes.len() > 1 {
            ghosts = ghosts.sorted();
        }
        ghosts
    }

    /// Adds single ghost pairs (particle, cell, conductance [W/K]) of points
    /// not yet listed (the gap ghosts of [`super::contact::join_bodies`],
    /// whose cells another body holds), keeping the order.
    pub(crate) fn add(self, geo: &Geometry, extra: Vec<(u32, [i64; 3], f64)>) -> Ghosts {
        if extra.is_empty() {
            return self;
        }
        let mut more = Ghosts { start: vec![0], ..Default::default() };
        for (i, c, g) in extra {
            more.points.push((geo.body[i as usize], c));
            more.pairs.push((i, g));
            more.start.push(more.pairs.len());
        }
        let mut all = self;
        all.points.extend(more.points);
        let base = *all.start.last().expect("one start");
        all.start.extend(more.start[1..].iter().map(|s| s + base));
        all.pairs.extend(more.pairs);
        all.sorted()
    }

    /// The points in the order of the module docs, with the pairs of equal
    /// points merged into one point, sorted by particle.
    fn sorted(self) -> Ghosts {
        let mut index: Vec<usize> = (0..self.points.len()).collect();
        index.par_sort_by_key(|&k| (order(&self.points[k]), self.pairs[self.start[k]].0));
        let mut out = Ghosts { start: vec![0], ..Default::default() };
        for k in index {
            let p = self.points[k];
            if out.points.last() != Some(&p) {
                if !out.points.is_empty() {
                    out.start.push(out.pairs.len());
                }
                out.points.push(p);
            }
            out.pairs.extend_from_slice(&self.pairs[self.start[k]..self.start[k + 1]]);
        }
        if !out.points.is_empty() {
            out.start.push(out.pairs.len());
        }
        // Merged points were listed one pair each, in particle order.
        debug_assert!(out.iter().all(|(_, pairs)| pairs.windows(2).all(|w| w[0].0 < w[1].0)));
        out
    }

    /// Number of ghost pairs.
    pub(crate) fn pair_count(&self) -> usize {
        self.pairs.len()
    }

    /// Number of ghost points.
    pub(crate) fn len(&self) -> usize {
        self.points.len()
    }

    /// Point `k` and its pairs.
    pub(crate) fn get(&self, k: usize) -> (GhostPoint, &[(u32, f64)]) {
        (self.points[k], &self.pairs[self.start[k]..self.start[k + 1]])
    }

    /// Every point with its pairs, in order.
    pub(crate) fn iter(&self) -> impl Iterator<Item = (GhostPoint, &[(u32, f64)])> + '_ {
        (0..self.len()).map(|k| self.get(k))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Scene;

    /// Every ghost pair by particle, as a direct definition: each particle's
    /// support offsets that land on an empty point.
    fn by_particle(geo: &Geometry, offsets: &[[i64; 3]]) -> Vec<(u32, [i64; 3], f64)> {
        let mut out = Vec::new();
        for i in 0..geo.len() {
            let c = geo.cell[i];
            for (k, o) in offsets.iter().enumerate() {
                let g = [c[0] + o[0], c[1] + o[1], c[2] + o[2]];
                if geo.lattice.particle_at(g).is_none() {
                    out.push((i as u32, g, (i * 1000 + k) as f64));
                }
            }
        }
        out
    }

    #[test]
    fn ghost_points_hold_every_ghost_pair_once_in_order() {
        // Two bodies a gap apart and a sphere: points shared by two bodies'
        // supports, curved staircases and the lattice margin.
        let text = "[numerics]\nspacing = 0.05\n[[material]]\nname = \"m\"\ndensity = 1.0\nspecific_heat = 1.0\n\
                    conductivity = 1.0\n[[body]]\nname = \"a\"\nmaterial = \"m\"\ninitial_temperature = 300.0\n\
                    shape = { type = \"box\", min = [0.0, 0.0, 0.0], max = [0.3, 0.2, 0.2] }\n\
                    [[body]]\nname = \"b\"\nmaterial = \"m\"\ninitial_temperature = 300.0\n\
                    shape = { type = \"sphere\", center = [0.5, 0.1, 0.1], radius = 0.14 }\n";
        let scene = Scene::parse(text, std::path::Path::new(".")).unwrap();
        let geo = Geometry::build(&scene.setup()).unwrap();
        let kernel = crate::model::Kernel { kind: scene.numerics.kernel, h: scene.numerics.smoothing_length() };
        let offsets: Vec<[i64; 3]> =
            crate::model::support_offsets(&kernel, geo.lattice.dx).iter().map(|o| o.0).collect();
        let ghosts = Ghosts::of_surfaces(&geo, &offsets, |i, k| (i * 1000 + k) as f64);
        let mut expected = by_particle(&geo, &offsets);
        expected.sort_by_key(|&(i, c, _)| (order(&(geo.body[i as usize], c)), i));
        let listed: Vec<(u32, [i64; 3], f64)> =
            ghosts.iter().flat_map(|((_, c), pairs)| pairs.iter().map(move |&(i, g)| (i, c, g))).collect();
        assert!(!expected.is_empty());
        assert_eq!(listed, expected);
        // Points are unique and each holds pairs of its own body only.
        for k in 1..ghosts.len() {
            assert!(order(&ghosts.get(k - 1).0) < order(&ghosts.get(k).0));
        }
        assert!(ghosts.iter().all(|((b, _), pairs)| pairs.iter().all(|&(i, _)| geo.body[i as usize] == b)));
        // Extra single pairs are merged into their points' places.
        let a = ghosts.get(3);
        let b = ghosts.get(7);
        let mut taken = ghosts.clone();
        let extra: Vec<(u32, [i64; 3], f64)> =
            [a, b].iter().flat_map(|((_, c), pairs)| pairs.iter().map(move |&(i, g)| (i, *c, g))).collect();
        let keep: Vec<usize> = (0..taken.len()).filter(|&k| k != 3 && k != 7).collect();
        let mut rest = Ghosts { start: vec![0], ..Default::default() };
        for k in keep {
            let (p, pairs) = taken.get(k);
            rest.points.push(p);
            rest.pairs.extend_from_slice(pairs);
            rest.start.push(rest.pairs.len());
        }
        taken = rest.add(&geo, extra);
        assert_eq!(taken, ghosts);
    }
}
