//! Geometry: the particle lattice that fills the bodies, and the surface
//! elements (area, normal, face, boundary) that carry boundary conditions.
//!
//! All bodies share one cubic lattice of spacing dx; a lattice point belongs
//! to the last body (in scene order) that contains it. The lattice extends a
//! margin beyond the bodies so that the kernel support of every particle,
//! including the empty points beyond a free surface (the ghosts of the
//! boundary treatment), can be addressed by integer offsets.

pub mod cost;
mod index;
mod lagrange;
pub mod mesh;
mod mls;
pub(crate) mod ray;
pub mod shape;
mod volume;

use glam::DVec3;
use rayon::prelude::*;
use std::collections::HashMap;

use crate::error::{CalorError, Result};
use crate::scene::Setup;
pub use cost::BuildCost;
pub(crate) use index::PointIndex;
pub use shape::{FacePoint, Shape, SurfaceSample};
pub(crate) use volume::VOLUME_UNITS;

/// Cosine of the angle between two surface normals beyond which two pieces
/// of a body's surface under one particle belong to different faces that
/// meet at an edge (30° \[-\]: a smooth wall turns by dx/R between a
/// particle's pieces, 3° at 20 particles per radius; a box's, a cylinder's
/// or an STL part's sharp edges by 90° or so). A mesh is one face, and its
/// sharp edges are found this way.
pub(crate) const EDGE_COSINE: f64 = 0.866;

/// The faces that weighted pieces of surface (weight, unit normal) make:
/// the pieces clustered by normals within [`EDGE_COSINE`] of a cluster's
/// mean, each face's normal its pieces' weighted mean (unit).
pub(crate) fn faces_of(pieces: impl IntoIterator<Item = (f64, DVec3)>) -> Vec<DVec3> {
    let mut faces: Vec<DVec3> = Vec::with_capacity(3);
    for (w, n) in pieces {
        match faces.iter_mut().find(|f| f.normalize().dot(n) >= EDGE_COSINE) {
            Some(f) => *f += n * w,
            None => faces.push(n * w),
        }
    }
    faces.iter().map(|f| f.normalize()).collect()
}

/// Marker of an empty lattice point.
pub const EMPTY: u32 = u32::MAX;

/// The regular lattice and its occupancy (a cell list with cells of size dx
/// holding at most one particle each).
#[derive(Debug, Clone)]
pub struct Lattice {
    /// Corner of cell (0,0,0) \[m\]; point (i,j,k) sits at origin + (i+½, j+½, k+½)·dx.
    pub origin: DVec3,
    /// Spacing dx \[m\].
    pub dx: f64,
    /// Cells per axis.
    pub dims: [usize; 3],
    occupant: Vec<u32>,
}

impl Lattice {
    /// Centre of cell `c` \[m\].
    pub fn point(&self, c: [i64; 3]) -> DVec3 {
        self.origin + (DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64) + 0.5) * self.dx
    }
    /// The cell whose centre is nearest to `p`.
    pub(crate) fn cell_of(&self, p: DVec3) -> [i64; 3] {
        let f = (p - self.origin) / self.dx;
        [f.x.floor() as i64, f.y.floor() as i64, f.z.floor() as i64]
    }
    /// The cell at linear index `i` (x fastest), the inverse of `linear`.
    pub(crate) fn cell(&self, i: usize) -> [i64; 3] {
        let d = self.dims;
        [(i % d[0]) as i64, ((i / d[0]) % d[1]) as i64, (i / (d[0] * d[1])) as i64]
    }
    fn linear(&self, c: [i64; 3]) -> Option<usize> {
        if (0..3).all(|a| c[a] >= 0 && (c[a] as usize) < self.dims[a]) {
            Some(c[0] as usize + self.dims[0] * (c[1] as usize + self.dims[1] * c[2] as usize))
        } else {
            None
        }
    }
    /// The occupancy of every cell, x fastest: particle index or [`EMPTY`].
    pub(crate) fn occupancy(&self) -> &[u32] {
        &self.occupant
    }
    /// The particle at cell `c`, if any.
    pub(crate) fn particle_at(&self, c: [i64; 3]) -> Option<u32> {
        self.linear(c).map(|i| self.occupant[i]).filter(|&p| p != EMPTY)
    }

    /// `values` (one per cell, x fastest) combined over the box of
    /// half-width `reach` cells around each cell, within the lattice:
    /// `combine` is applied along x, then y, then z, so it must be
    /// associative and commutative (or, min, max).
    pub(crate) fn box_filter<T: Copy + Send + Sync>(
        &self,
        mut values: Vec<T>,
        reach: i64,
        combine: impl Fn(T, T) -> T + Sync,
    ) -> Vec<T> {
        let [d0, d1, _] = self.dims;
        let stride = [1, d0, d0 * d1];
        for a in 0..3 {
            let prev = values;
            let mut out = prev.clone();
            // One z plane per task; the coordinates are counted, not divided out.
            out.par_chunks_mut(d0 * d1).enumerate().for_each(|(z, plane)| {
                for y in 0..d1 {
                    for x in 0..d0 {
                        let along = [x, y, z][a] as i64;
                        let (lo, hi) = ((along - reach).max(0), (along + reach).min(self.dims[a] as i64 - 1));
                        let base = (x + d0 * (y + d1 * z)) as i64 - along * stride[a] as i64;
                        let at = |t: i64| prev[(base + t * stride[a] as i64) as usize];
                        plane[x + d0 * y] = (lo + 1..=hi).fold(at(lo), |acc, t| combine(acc, at(t)));
                    }
                }
            });
            values = out;
        }
        values
    }
}

/// Where a surface sample goes: `None` on a contact, else the particle it
/// goes to (`None` beyond reach) and the boundary that claims it.
type Placement = Option<(Option<u32>, Option<u32>)>;

/// A piece of a free surface represented by one particle: the quadrature
/// samples of one face (and one boundary) nearest to that particle.
#[derive(Debug, Clone, Copy)]
pub struct Element {
    /// The particle that represents it.
    pub particle: u32,
    /// Body index.
    pub body: u32,
    /// Face index in the body's shape.
    pub face: u8,
    /// The boundary that claims it, or `None` (insulated).
    pub boundary: Option<u32>,
    /// Area \[m²\].
    pub area: f64,
    /// Area-weighted centroid of its samples, on the surface \[m\].
    pub point: DVec3,
    /// Area-weighted mean outward unit normal.
    pub normal: DVec3,
}

/// The filled lattice and the surface elements.
#[derive(Debug, Clone)]
pub struct Geometry {
    /// Lattice and occupancy.
    pub lattice: Lattice,
    /// One shape per body.
    pub shapes: Vec<Shape>,
    /// Particle centres \[m\].
    pub position: Vec<DVec3>,
    /// Particle lattice cells.
    pub cell: Vec<[i64; 3]>,
    /// Body index per particle.
    pub body: Vec<u32>,
    /// Free-surface elements.
    pub elements: Vec<Element>,
    /// Element ids of each particle.
    pub elements_of: HashMap<u32, Vec<u32>>,
    /// Quadrature area lost because no particle of the body was near a sample
    /// (a body thinner than the lattice resolves) \[m²\].
    pub unassigned_area: f64,
    /// The quadrature samples of the free surface, each with its element.
    pub samples: Vec<(u32, SurfaceSample)>,
}

/// The body owning point `p`: the last of `shapes` that contains it, or
/// [`EMPTY`].
pub(crate) fn owner(shapes: &[Shape], p: DVec3) -> u32 {
    shapes.iter().rposition(|s| s.contains(p)).map_or(EMPTY, |b| b as u32)
}

/// The body owning each cell of `lattice` (x fastest), as [`owner`] of its
/// centre, row by row along x: a mesh's cells of a row from the row's
/// crossings ([`mesh::Mesh::row_spans`]), an analytic shape's by its test
/// over the cells its bounds can hold.
fn owners(shapes: &[Shape], lattice: &Lattice) -> Vec<u32> {
    let [nx, ny, _] = lattice.dims;
    let mut out = vec![EMPTY; lattice.occupant.len()];
    out.par_chunks_mut(nx).enumerate().for_each(|(r, row)| {
        let (j, k) = ((r % ny) as i64, (r / ny) as i64);
        let point = |i: i64| lattice.point([i, j, k]);
        for (b, s) in shapes.iter().enumerate() {
            if let Shape::Mesh(m) = s {
                for (s0, e0) in m.row_spans(0, nx as i64, lattice.dx, point) {
                    row[s0 as usize..=e0 as usize].fill(b as u32);
                }
                continue;
            }
            let (lo, hi) = s.bounds();
            let c = |p: DVec3| lattice.cell_of(p);
            let (cl, ch) = (c(lo), c(hi));
            if j + 1 < cl[1] || j > ch[1] + 1 || k + 1 < cl[2] || k > ch[2] + 1 {
                continue;
            }
            let (i0, i1) = ((cl[0] - 1).max(0), (ch[0] + 1).min(nx as i64 - 1));
            for i in i0..=i1 {
                if s.contains(point(i)) {
                    row[i as usize] = b as u32;
                }
            }
        }
    });
    out
}

/// Lattice cells the lattice extends beyond the bodies: the kernel support
/// 2h plus two cells for mirror stencils.
pub(crate) fn margin_cells(h_over_dx: f64) -> i64 {
    (2.0 * h_over_dx).ceil() as i64 + 2
}

impl Geometry {
    /// The elements of boundary `k` (its index in the scene) with their ids,
    /// in element order: the order of every per-element array of a boundary.
    pub fn boundary_elements(&self, k: u32) -> impl Iterator<Item = (usize, &Element)> + '_ {
        self.elements.iter().enumerate().filter(move |(_, e)| e.boundary == Some(k))
    }

    /// Fills the bodies of a resolved scene and builds their surface
    /// elements; the cost check ([`BuildCost`]) refuses lattices and particle
    /// counts beyond the scene limits before anything is allocated.
    ///
    /// Two refusals depend on the lattice and so come from the fill: a body
    /// that holds no particle at the scene's spacing, and a source whose
    /// region holds no particle of its body.
    pub fn build(setup: &Setup) -> Result<Geometry> {
        Self::fill(setup, cost::Plan::of(setup)?)
    }

    /// [`Geometry::build`] from its checked plan.
    pub(crate) fn fill(setup: &Setup, plan: cost::Plan) -> Result<Geometry> {
        let dx = setup.numerics.spacing;
        let cost::Plan { shapes, origin, dims, .. } = plan;
        let ncell = dims[0] * dims[1] * dims[2];
        let mut lattice = Lattice { origin, dx, dims, occupant: vec![EMPTY; ncell] };
        let owners = owners(&shapes, &lattice);
        let count = owners.iter().filter(|&&o| o != EMPTY).count();
        let (mut position, mut cell, mut body) =
            (Vec::with_capacity(count), Vec::with_capacity(count), Vec::with_capacity(count));
        for (i, &o) in owners.iter().enumerate() {
            if o != EMPTY {
                let c = lattice.cell(i);
                lattice.occupant[i] = position.len() as u32;
                position.push(lattice.point(c));
                cell.push(c);
                body.push(o);
            }
        }
        for (b, spec) in setup.bodies.iter().enumerate() {
            if !body.contains(&(b as u32)) {
                return Err(CalorError::Geometry {
                    body: spec.label.clone(),
                    reason: format!("holds no particle at spacing {dx} m (too thin, or covered by a later body)"),
                });
            }
        }
        for (k, src) in setup.sources.iter().enumerate() {
            if !position.iter().zip(&body).any(|(&p, &b)| src.holds(b, p, dx)) {
                return Err(CalorError::invalid(format!("source[{k}]"), "region", "contains no particle of the body"));
            }
        }
        let mut g = Geometry {
            lattice,
            shapes,
            position,
            cell,
            body,
            elements: Vec::new(),
            elements_of: HashMap::new(),
            unassigned_area: 0.0,
            samples: Vec::new(),
        };
        g.build_elements(setup);
        Ok(g)
    }

    /// Host bytes held by the arrays of the lattice, the particles and the
    /// elements (capacities; the shapes' meshes included).
    pub(crate) fn heap_bytes(&self) -> usize {
        use std::mem::size_of_val;
        let meshes: usize = self.shapes.iter().map(Shape::heap_bytes).sum();
        size_of_val(self.lattice.occupant.as_slice())
            + size_of_val(self.position.as_slice())
            + size_of_val(self.cell.as_slice())
            + size_of_val(self.body.as_slice())
            + size_of_val(self.elements.as_slice())
            + size_of_val(self.samples.as_slice())
            + self.elements_of.len() * (std::mem::size_of::<(u32, Vec<u32>)>() + 8)
            + meshes
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.position.len()
    }
    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }
    /// Particle volume dx³ \[m³\].
    pub fn volume(&self) -> f64 {
        self.lattice.dx.powi(3)
    }

    /// The particle of body `b` nearest to `p` within `reach` cells.
    pub(crate) fn nearest_particle(&self, p: DVec3, b: u32, reach: i64) -> Option<u32> {
        let c = self.lattice.cell_of(p);
        // Rings of growing radius r: a particle (at its cell's centre) of a
        // cell more than r cells away along an axis is at least (r + 1/2) dx
        // from p, so a best distance below that ends the search with the
        // same answer, ties included, as the whole cube of `reach` (the cube
        // is scanned in the same z, y, x order).
        let mut best: Option<(f64, u32)> = None;
        let dims = self.lattice.dims;
        for r in 1..=reach.max(1) {
            best = None;
            let mut consider = |j: u32| {
                if j != EMPTY && self.body[j as usize] == b {
                    let d = (self.position[j as usize] - p).length_squared();
                    if best.is_none_or(|(bd, _)| d < bd) {
                        best = Some((d, j));
                    }
                }
            };
            if (0..3).all(|a| c[a] - r >= 0 && c[a] + r < dims[a] as i64) {
                // The cube lies inside the lattice: index it directly.
                let (s1, s2) = (dims[0] as i64, (dims[0] * dims[1]) as i64);
                let centre = c[0] + s1 * c[1] + s2 * c[2];
                for dz in -r..=r {
                    for dy in -r..=r {
                        let row = centre + s1 * dy + s2 * dz;
                        for &j in &self.lattice.occupant[(row - r) as usize..=(row + r) as usize] {
                            consider(j);
                        }
                    }
                }
            } else {
                for dz in -r..=r {
                    for dy in -r..=r {
                        for dxi in -r..=r {
                            consider(self.lattice.particle_at([c[0] + dxi, c[1] + dy, c[2] + dz]).unwrap_or(EMPTY));
                        }
                    }
                }
            }
            let bound = (r as f64 + 0.5) * self.lattice.dx;
            if best.is_some_and(|(d, _)| d < bound * bound) {
                break;
            }
        }
        best.map(|(_, j)| j)
    }

    fn build_elements(&mut self, setup: &Setup) {
        let dx = self.lattice.dx;
        // The elements of each particle as a chain through `acc`: the first
        // element of particle j, then each element's next one (a particle
        // has a few: one per face and boundary it represents).
        let mut first = vec![EMPTY; self.len()];
        let mut next: Vec<u32> = Vec::new();
        let mut acc: Vec<(Element, DVec3, DVec3)> = Vec::new();
        for (b, shape) in self.shapes.iter().enumerate() {
            // Per sample, in parallel: None on a contact, else the particle
            // it goes to (None beyond reach) and its boundary.
            let samples = shape.samples(dx / 3.0);
            let placed: Vec<Placement> = samples
                .par_iter()
                .map(|s| {
                    if self.is_contact(s.point, s.normal, b as u32) {
                        return None;
                    }
                    let j = self
                        .nearest_particle(s.point - s.normal * (0.5 * dx), b as u32, 2)
                        .filter(|&j| (self.position[j as usize] - s.point).length() <= 2.0 * dx);
                    let bc = j.and_then(|_| setup.boundary_at(b as u32, s.face, s.point));
                    Some((j, bc))
                })
                .collect();
            self.samples.reserve(samples.len());
            for (s, place) in samples.into_iter().zip(placed) {
                let Some((j, bc)) = place else { continue };
                let Some(j) = j else {
                    self.unassigned_area += s.area;
                    continue;
                };
                // One element per particle, face and boundary, and per side
                // of a sharp edge within a face (a mesh's).
                let same = |a: &(Element, DVec3, DVec3)| {
                    (a.0.face, a.0.boundary) == (s.face, bc) && a.2.normalize_or_zero().dot(s.normal) >= EDGE_COSINE
                };
                let mut link = first[j as usize];
                while link != EMPTY && !same(&acc[link as usize]) {
                    link = next[link as usize];
                }
                let e = if link != EMPTY {
                    link as usize
                } else {
                    acc.push((
                        Element {
                            particle: j,
                            body: b as u32,
                            face: s.face,
                            boundary: bc,
                            area: 0.0,
                            point: DVec3::ZERO,
                            normal: DVec3::ZERO,
                        },
                        DVec3::ZERO,
                        DVec3::ZERO,
                    ));
                    next.push(first[j as usize]);
                    first[j as usize] = (acc.len() - 1) as u32;
                    acc.len() - 1
                };
                self.samples.push((e as u32, s));
                acc[e].0.area += s.area;
                acc[e].1 += s.point * s.area;
                acc[e].2 += s.normal * s.area;
            }
        }
        for (mut e, pa, na) in acc {
            e.point = pa / e.area;
            e.normal = na.normalize_or_zero();
            // Centroids of curved pieces fall slightly inside: put them back on the surface.
            let fp = self.shapes[e.body as usize].project(e.point);
            e.point = fp.point;
            let id = self.elements.len() as u32;
            self.elements_of.entry(e.particle).or_default().push(id);
            self.elements.push(e);
        }
    }

    /// Whether surface point `p` (outward normal `n`) of body `b` touches
    /// another body: a particle of another body just beyond it. A particle
    /// of the same body there is the lattice staircase of a curved surface,
    /// which stays free.
    pub(crate) fn is_contact(&self, p: DVec3, n: DVec3, b: u32) -> bool {
        let beyond = self.lattice.cell_of(p + n * (0.5 * self.lattice.dx));
        self.lattice.particle_at(beyond).is_some_and(|j| self.body[j as usize] != b)
    }

    /// The element of body `b`, face `face`, boundary `bc` nearest to the surface point `p`.
    pub(crate) fn element_near(&self, p: DVec3, b: u32, face: u8, bc: Option<u32>) -> Option<u32> {
        let c = self.lattice.cell_of(p);
        let mut best: Option<(f64, u32)> = None;
        let r = 3;
        for dz in -r..=r {
            for dy in -r..=r {
                for dxi in -r..=r {
                    let Some(j) = self.lattice.particle_at([c[0] + dxi, c[1] + dy, c[2] + dz]) else {
                        continue;
                    };
                    let Some(ids) = self.elements_of.get(&j) else {
                        continue;
                    };
                    for &id in ids {
                        let e = &self.elements[id as usize];
                        if e.body == b && e.face == face && e.boundary == bc {
                            let d = (e.point - p).length_squared();
                            if best.is_none_or(|(bd, _)| d < bd) {
                                best = Some((d, id));
                            }
                        }
                    }
                }
            }
        }
        best.map(|(_, id)| id)
    }

    /// Trilinear interpolation weights at `p` from the particles around it
    /// (of body `b` only, or of any body when `b` is `None`); returns the
    /// weights (summing to one) and the share of the full stencil present.
    pub fn trilinear(&self, p: DVec3, b: Option<u32>) -> (Vec<(u32, f64)>, f64) {
        let f = (p - self.lattice.origin) / self.lattice.dx - 0.5;
        let c0 = [f.x.floor() as i64, f.y.floor() as i64, f.z.floor() as i64];
        let t = [f.x - c0[0] as f64, f.y - c0[1] as f64, f.z - c0[2] as f64];
        let mut out = Vec::with_capacity(8);
        let mut present = 0.0;
        for corner in 0..8 {
            let o = [corner & 1, (corner >> 1) & 1, (corner >> 2) & 1];
            let w: f64 = (0..3).map(|a| if o[a] == 1 { t[a] } else { 1.0 - t[a] }).product();
            if w < 1e-12 {
                continue;
            }
            let c = [c0[0] + o[0] as i64, c0[1] + o[1] as i64, c0[2] + o[2] as i64];
            if let Some(j) = self.lattice.particle_at(c) {
                if b.is_none_or(|b| self.body[j as usize] == b) {
                    out.push((j, w));
                    present += w;
                }
            }
        }
        if present > 0.0 {
            for x in &mut out {
                x.1 /= present;
            }
        }
        (out, present)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Scene;

    fn scene(shape: &str, dx: f64) -> Scene {
        let text = format!(
            "[numerics]\nspacing = {dx}\n[[material]]\nname='m'\ndensity=1.0\nspecific_heat=1.0\nconductivity=1.0\n\
             [[body]]\nname='b'\nmaterial='m'\ninitial_temperature=300.0\nshape = {shape}\n"
        );
        Scene::parse(&text, Path::new(".")).unwrap()
    }
    use std::path::Path;

    #[test]
    fn dilation_reaches_a_box_of_cells() {
        let lattice = Lattice { origin: DVec3::ZERO, dx: 1.0, dims: [7, 5, 6], occupant: Vec::new() };
        let mut mask = vec![false; 7 * 5 * 6];
        mask[3 + 7 * (2 + 5 * 3)] = true;
        let d = lattice.box_filter(mask, 2, |a, b| a || b);
        for z in 0..6 {
            for y in 0..5 {
                for x in 0..7 {
                    let inside = (x as i64 - 3).abs() <= 2 && (y as i64 - 2).abs() <= 2 && (z as i64 - 3).abs() <= 2;
                    assert_eq!(d[x + 7 * (y + 5 * z)], inside, "{x} {y} {z}");
                }
            }
        }
    }

    #[test]
    fn box_faces_sum_exactly() {
        let s = scene("{ type = 'box', min = [0.0, 0.0, 0.0], max = [0.3, 0.2, 0.1] }", 0.02);
        let g = Geometry::build(&s.setup()).unwrap();
        assert_eq!(g.len(), 15 * 10 * 5);
        for f in 0..6u8 {
            let sum: f64 = g.elements.iter().filter(|e| e.face == f).map(|e| e.area).sum();
            assert!((sum / g.shapes[0].face_area(f) - 1.0).abs() < 1e-12, "face {f}: {sum}");
        }
    }

    #[test]
    fn cylinder_and_sphere_areas_at_20_per_radius() {
        // 20 particles per radius: dx = r/20. The element areas come from an
        // exact-area quadrature, so only samples left without a particle can
        // make the sum fall short; the required bound is 0.5 %.
        for shape in [
            "{ type = 'cylinder', base = [0.0, 0.0, 0.0], axis = [0.0, 0.0, 1.0], radius = 0.5 }",
            "{ type = 'sphere', center = [0.0, 0.0, 0.0], radius = 0.5 }",
        ] {
            let s = scene(shape, 0.025);
            let g = Geometry::build(&s.setup()).unwrap();
            let faces = s.bodies[0].shape.face_names().len() as u8;
            for f in 0..faces {
                let sum: f64 = g.elements.iter().filter(|e| e.face == f).map(|e| e.area).sum();
                let exact = g.shapes[0].face_area(f);
                assert!((sum / exact - 1.0).abs() < 5e-3, "{shape} face {f}: {sum} vs {exact}");
            }
            assert_eq!(g.unassigned_area, 0.0);
        }
    }

    #[test]
    fn a_mesh_s_sharp_edges_split_its_elements() {
        // An STL cube is one face: each particle along an edge or at a
        // corner has one element per side of the edge, on that side's
        // plane and with its normal, as a box's faces give (one element
        // with the mean normal put the wall profile on the diagonal: 2 % of
        // the rise cold along the edges of a cube heated through all faces).
        let dir = tempfile::tempdir().unwrap();
        let c = |i: usize| [i & 1, (i >> 1) & 1, (i >> 2) & 1].map(|b| 0.1 + 0.2 * b as f64);
        let mut stl = String::from("solid c\n");
        for q in [[0, 2, 6, 4], [1, 5, 7, 3], [0, 4, 5, 1], [2, 3, 7, 6], [0, 1, 3, 2], [4, 6, 7, 5]] {
            for t in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
                stl += "facet normal 0 0 0\nouter loop\n";
                for v in t {
                    stl += &format!("vertex {} {} {}\n", c(v)[0], c(v)[1], c(v)[2]);
                }
                stl += "endloop\nendfacet\n";
            }
        }
        std::fs::write(dir.path().join("c.stl"), stl + "endsolid c\n").unwrap();
        let text =
            "[numerics]\nspacing = 0.02\n[[material]]\nname='m'\ndensity=1.0\nspecific_heat=1.0\nconductivity=1.0\n\
             [[body]]\nname='b'\nmaterial='m'\ninitial_temperature=300.0\nshape = { type = 'stl', path = 'c.stl' }\n";
        let g = Geometry::build(&Scene::parse(text, dir.path()).unwrap().setup()).unwrap();
        let mut area = [0.0; 6];
        for e in &g.elements {
            let a = (0..3).max_by(|&a, &b| e.normal[a].abs().total_cmp(&e.normal[b].abs())).unwrap();
            assert!((e.normal[a].abs() - 1.0).abs() < 1e-12, "normal {}", e.normal);
            let plane = if e.normal[a] > 0.0 { 0.3 } else { 0.1 };
            // STL vertices are f32: 0.3 is 0.3 + 1.2e-8.
            assert!((e.point[a] - plane).abs() < 1e-7, "point {} normal {}", e.point, e.normal);
            area[2 * a + (e.normal[a] > 0.0) as usize] += e.area;
        }
        for a in area {
            assert!((a / 0.04 - 1.0).abs() < 1e-6, "{area:?}");
        }
    }

    #[test]
    fn touching_boxes_have_no_free_surface_between() {
        let text = "[numerics]\nspacing = 0.1\n[[material]]\nname='m'\ndensity=1.0\nspecific_heat=1.0\nconductivity=1.0\n\
             [[body]]\nname='a'\nmaterial='m'\ninitial_temperature=300.0\nshape = { type='box', min=[0.0,0.0,0.0], max=[1.0,1.0,1.0] }\n\
             [[body]]\nname='b'\nmaterial='m'\ninitial_temperature=300.0\nshape = { type='box', min=[1.0,0.0,0.0], max=[2.0,1.0,1.0] }\n";
        let s = Scene::parse(text, Path::new(".")).unwrap();
        let g = Geometry::build(&s.setup()).unwrap();
        assert!(!g.elements.iter().any(|e| e.body == 0 && e.face == 1));
        assert!(!g.elements.iter().any(|e| e.body == 1 && e.face == 0));
        assert_eq!(g.len(), 2000);
    }
}
