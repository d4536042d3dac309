//! Triangle meshes (STL bodies): reading and checking them, and the
//! queries the fill, the closures and the read-outs make of them (inside,
//! closest point, the planes beyond an outside point, the cells of a lattice
//! row inside) on a bounding-volume hierarchy.
//!
//! The hierarchy is `parry3d-f64`'s [`Bvh`]: a binned-SAH tree (Wald 2007)
//! over one box per triangle, with best-first closest-leaf search and
//! predicate-pruned leaf iteration. It is the maintained spatial index of
//! the Dimforge geometry crates (parry, rapier), in f64, and its traversals
//! take our own closures, so the exact tests stay Calor's (Möller–Trumbore,
//! Ericson's closest point) and every answer equals the brute-force scan
//! over all triangles: each triangle's box is padded by 10⁻⁹ of the mesh's
//! diagonal, so a box test never discards a triangle the exact test would
//! keep. A query costs O(log T + the triangles near it) for T triangles,
//! where the scan cost O(T).

use glam::DVec3;
use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::partitioning::{Bvh, BvhBuildStrategy};
use parry3d_f64::query::{PointQuery, Ray};
use std::path::Path;

use crate::error::{CalorError, Result};

/// The direction of the inside test's ray, before it is turned onto the
/// mesh's thinnest axis: irrational-ish, so that a ray from a lattice point
/// does not run along the edges or faces of a mesh aligned with the lattice.
const RAY: DVec3 = DVec3::new(0.000_123_7, 0.000_311_9, 1.0);

/// Padding of each triangle's box, relative to the mesh's diagonal [-]:
/// far above the rounding of a box test (10⁻¹⁶) and far below any spacing.
const BOX_PAD: f64 = 1e-9;

/// A closed triangle mesh (outward-oriented), with its hierarchy.
#[derive(Clone)]
pub struct Mesh {
    pub(super) tris: Vec<[DVec3; 3]>,
    pub(super) normals: Vec<DVec3>,
    pub(super) lo: DVec3,
    pub(super) hi: DVec3,
    /// Enclosed volume \[m³\].
    volume: f64,
    bvh: Bvh,
    /// Area of the triangles whose normal is a lattice axis \[m²\].
    aligned_area: f64,
    /// The axis the inside test's rays run along: the box's thinnest (the
    /// last of equals), where a ray meets the fewest boxes.
    ray_axis: usize,
}

impl std::fmt::Debug for Mesh {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Mesh")
            .field("triangles", &self.tris.len())
            .field("lo", &self.lo)
            .field("hi", &self.hi)
            .field("volume", &self.volume)
            .finish_non_exhaustive()
    }
}

/// glam 0.29 (Calor's) to parry's vector.
fn pv(p: DVec3) -> parry3d_f64::math::Vector {
    parry3d_f64::math::Vector::new(p.x, p.y, p.z)
}

/// Refuses a triangle soup that does not bound a volume the inside test
/// and the wall normals can trust, naming the first offender in file order
/// (triangles numbered from 0, as the file lists them; vertices \[m\]):
/// - a degenerate triangle: a repeated vertex, or an area below 10⁻¹² of
///   its longest edge squared (collinear to round-off);
/// - an open edge (one triangle only): the mesh is not closed;
/// - an edge of three or more triangles: not manifold;
/// - an edge its two triangles run the same way: inconsistently oriented
///   (the normals of a patch would point inward);
/// - a vertex where sheets touch only at that point: not manifold
///   ([`check_vertex_fans`]).
///
/// Vertices are shared where the file repeats them exactly (`stl_io`'s index).
fn check_topology(vert: &[DVec3], faces: &[[usize; 3]]) -> std::result::Result<(), String> {
    let at = |v: usize| {
        let p = vert[v];
        format!("({:.6}, {:.6}, {:.6}) m", p.x, p.y, p.z)
    };
    for (i, f) in faces.iter().enumerate() {
        let [a, b, c] = f.map(|v| vert[v]);
        let longest = (b - a).length_squared().max((c - b).length_squared()).max((a - c).length_squared());
        if f[0] == f[1] || f[1] == f[2] || f[0] == f[2] || (b - a).cross(c - a).length() <= 1e-12 * longest {
            return Err(format!(
                "triangle {i} is degenerate (no area): vertices {}, {}, {}",
                at(f[0]),
                at(f[1]),
                at(f[2])
            ));
        }
    }
    // Each undirected edge with the triangle that uses it and the way it
    // runs it, sorted so that an edge's uses lie together.
    let mut edges: Vec<((usize, usize), usize, bool)> = Vec::with_capacity(faces.len() * 3);
    for (i, f) in faces.iter().enumerate() {
        for k in 0..3 {
            let (u, v) = (f[k], f[(k + 1) % 3]);
            edges.push(((u.min(v), u.max(v)), i, u < v));
        }
    }
    edges.sort_unstable();
    let mut worst: Option<(usize, String)> = None;
    for uses in edges.chunk_by(|a, b| a.0 == b.0) {
        let (u, v) = uses[0].0;
        let first = uses[0].1;
        let why = match uses {
            [(_, i, _)] => format!(
                "the mesh is not closed: the edge {} – {} of triangle {i} has no neighbouring triangle",
                at(u),
                at(v)
            ),
            [(_, i, a), (_, j, b)] if a == b => format!(
                "the mesh is inconsistently oriented: triangles {} and {} run their shared edge {} – {} the same way",
                i.min(j),
                i.max(j),
                at(u),
                at(v)
            ),
            [_, _] => continue,
            more => format!(
                "the mesh is not manifold: the edge {} – {} is shared by {} triangles ({})",
                at(u),
                at(v),
                more.len(),
                more.iter().map(|(_, i, _)| i.to_string()).collect::<Vec<_>>().join(", ")
            ),
        };
        if worst.as_ref().is_none_or(|(w, _)| first < *w) {
            worst = Some((first, why));
        }
    }
    if let Some((_, why)) = worst {
        return Err(why);
    }
    check_vertex_fans(faces, &at)
}

/// Refuses a vertex where sheets meet only at that point (two cones tip to
/// tip, two cubes sharing a corner): with every edge shared by exactly two
/// triangles, the triangles around a vertex of a manifold mesh form one fan,
/// their far edges one cycle. Names the vertex and the first triangle of
/// each fan after the first, by the first such vertex in triangle order.
fn check_vertex_fans(faces: &[[usize; 3]], at: &dyn Fn(usize) -> String) -> std::result::Result<(), String> {
    // Each vertex's far edges (the two other corners of each triangle at it).
    let mut link: Vec<(usize, usize, usize, usize)> = Vec::with_capacity(faces.len() * 3);
    for (i, f) in faces.iter().enumerate() {
        for k in 0..3 {
            link.push((f[k], i, f[(k + 1) % 3], f[(k + 2) % 3]));
        }
    }
    link.sort_unstable();
    let mut worst: Option<(usize, String)> = None;
    for fan in link.chunk_by(|a, b| a.0 == b.0) {
        // Walk the cycle from the first triangle: each far edge's end is the
        // next one's start (the orientation is consistent by now).
        let next: std::collections::HashMap<usize, usize> = fan.iter().map(|&(_, _, b, c)| (b, c)).collect();
        let start = fan[0].2;
        let (mut at_v, mut steps) = (next[&start], 1);
        while at_v != start && steps <= fan.len() {
            at_v = next.get(&at_v).copied().unwrap_or(start);
            steps += 1;
        }
        if steps < fan.len() {
            let first = fan.iter().map(|x| x.1).min().unwrap_or(0);
            let why = format!(
                "the mesh is not manifold: {} triangles meet at the vertex {} but only {steps} of them \
                 form its fan (sheets touching at a point; triangle {first} is one of them)",
                fan.len(),
                at(fan[0].0)
            );
            if worst.as_ref().is_none_or(|(w, _)| first < *w) {
                worst = Some((first, why));
            }
        }
    }
    worst.map_or(Ok(()), |(_, why)| Err(why))
}

impl Mesh {
    /// Reads an STL file (ASCII or binary) with `stl_io`, scaled to metres,
    /// checks that it is closed, manifold, consistently oriented and free of
    /// degenerate triangles (`check_topology`), orients it outward (positive
    /// enclosed volume) and builds its hierarchy. Messages name the file as
    /// `shown` (the path as the scene wrote it), never the full path.
    pub fn read(full: &Path, shown: &Path, scale: f64, body: &str) -> Result<Mesh> {
        let err = |reason: String| CalorError::Geometry { body: body.to_string(), reason };
        let mut f = std::fs::File::open(full).map_err(|e| err(format!("{}: {e}", shown.display())))?;
        let stl = stl_io::read_stl(&mut f).map_err(|e| err(format!("{}: not a readable STL: {e}", shown.display())))?;
        let vert: Vec<DVec3> =
            stl.vertices.iter().map(|p| DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64) * scale).collect();
        let faces: Vec<[usize; 3]> = stl.faces.iter().map(|f| f.vertices).collect();
        Mesh::new(&vert, &faces).map_err(|why| err(format!("{}: {why}", shown.display())))
    }

    /// A mesh of the triangles `faces` (indices into `vert` \[m\]), checked
    /// as [`Mesh::read`] checks a file; the reason when it is refused.
    pub(crate) fn new(vert: &[DVec3], faces: &[[usize; 3]]) -> std::result::Result<Mesh, String> {
        check_topology(vert, faces)?;
        let mut tris: Vec<[DVec3; 3]> = faces.iter().map(|f| [vert[f[0]], vert[f[1]], vert[f[2]]]).collect();
        if tris.len() < 4 {
            return Err(format!("{} non-degenerate triangles cannot close a volume", tris.len()));
        }
        let volume: f64 = tris.iter().map(|t| t[0].dot(t[1].cross(t[2])) / 6.0).sum();
        if volume.abs() <= 0.0 || !volume.is_finite() {
            return Err("the mesh encloses no volume".into());
        }
        if volume < 0.0 {
            for t in &mut tris {
                t.swap(1, 2);
            }
        }
        let normals = tris.iter().map(|t| (t[1] - t[0]).cross(t[2] - t[0]).normalize()).collect();
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for t in &tris {
            for p in t {
                lo = lo.min(*p);
                hi = hi.max(*p);
            }
        }
        let pad = BOX_PAD * (hi - lo).length();
        let boxes: Vec<Aabb> = tris
            .iter()
            .map(|t| {
                let (l, h) = (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2]));
                Aabb::new(pv(l - DVec3::splat(pad)), pv(h + DVec3::splat(pad)))
            })
            .collect();
        let bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &boxes);
        let e = hi - lo;
        let ray_axis = (0..3).rev().min_by(|&a, &b| e[a].total_cmp(&e[b])).expect("three axes");
        let aligned_area = tris
            .iter()
            .zip(&normals)
            .filter(|(_, n): &(_, &DVec3)| n.abs().max_element() > 1.0 - 1e-9)
            .map(|(t, _)| 0.5 * (t[1] - t[0]).cross(t[2] - t[0]).length())
            .sum();
        Ok(Mesh { tris, normals, lo, hi, volume: volume.abs(), bvh, aligned_area, ray_axis })
    }

    /// Enclosed volume, Σ a·(b × c)/6 over the outward triangles \[m³\].
    pub fn volume(&self) -> f64 {
        self.volume
    }

    /// Number of (non-degenerate) triangles.
    pub fn triangles(&self) -> usize {
        self.tris.len()
    }

    /// Surface area, Σ |(b − a) × (c − a)|/2 \[m²\].
    pub fn area(&self) -> f64 {
        self.tris.iter().map(|t| 0.5 * (t[1] - t[0]).cross(t[2] - t[0]).length()).sum()
    }

    /// Area of the triangles whose normal is a lattice axis, whose walls
    /// close as a box's faces do \[m²\].
    pub(crate) fn aligned_area(&self) -> f64 {
        self.aligned_area
    }

    /// Host bytes of the triangles, their normals and the hierarchy.
    pub(crate) fn heap_bytes(&self) -> usize {
        std::mem::size_of_val(self.tris.as_slice())
            + std::mem::size_of_val(self.normals.as_slice())
            + self.bvh.heap_memory_size()
    }

    /// Quadrature samples of every triangle at spacing at most `ds` \[m\]:
    /// each triangle is split at the midpoint of its longest edge (Rivara's
    /// longest-edge bisection) until no edge is longer than √2 ds, the
    /// diagonal of the ds × ds cell an analytic face's sample stands for,
    /// and each piece gives its centroid, with its exact area. A sliver,
    /// long and narrow as CAD meshes' are, so takes about √2 L / ds pieces
    /// for its length L, where a k × k split would take (L / ds)².
    pub(super) fn samples(&self, ds: f64, out: &mut Vec<super::SurfaceSample>) {
        let limit = 2.0 * ds * ds * (1.0 + 1e-9);
        let mut stack: Vec<[DVec3; 3]> = Vec::new();
        for (t, n) in self.tris.iter().zip(&self.normals) {
            stack.push(*t);
            while let Some(t) = stack.pop() {
                let e =
                    [(t[1] - t[0]).length_squared(), (t[2] - t[1]).length_squared(), (t[0] - t[2]).length_squared()];
                let k = (0..3).max_by(|&a, &b| e[a].total_cmp(&e[b])).expect("three edges");
                if e[k] <= limit {
                    let area = 0.5 * (t[1] - t[0]).cross(t[2] - t[0]).length();
                    out.push(super::SurfaceSample { point: (t[0] + t[1] + t[2]) / 3.0, normal: *n, area, face: 0 });
                    continue;
                }
                // Edge k runs from t[k] to t[k + 1]; the opposite vertex is t[k + 2].
                let (a, b, c) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
                let m = (a + b) * 0.5;
                stack.push([a, m, c]);
                stack.push([m, b, c]);
            }
        }
    }

    /// Whether the ray from `p` along `d` crosses triangle `t`
    /// (Möller–Trumbore, its far side counted: w > 0).
    fn crosses(t: &[DVec3; 3], p: DVec3, d: DVec3) -> bool {
        Self::crossing(t, p, d).is_some_and(|t| t > 0.0)
    }

    /// Where the line p + t d meets triangle `t` (Möller–Trumbore), if it does.
    fn crossing(t: &[DVec3; 3], p: DVec3, d: DVec3) -> Option<f64> {
        let (e1, e2) = (t[1] - t[0], t[2] - t[0]);
        let pv = d.cross(e2);
        let det = e1.dot(pv);
        if det.abs() < 1e-300 {
            return None;
        }
        let inv = 1.0 / det;
        let tv = p - t[0];
        let u = tv.dot(pv) * inv;
        if !(0.0..=1.0).contains(&u) {
            return None;
        }
        let q = tv.cross(e1);
        let w = d.dot(q) * inv;
        if w < 0.0 || u + w > 1.0 {
            return None;
        }
        Some(e2.dot(q) * inv)
    }

    /// The inside test's ray from `p`: [`RAY`] turned onto the thinnest
    /// axis, towards the nearer side of the box (the shorter way out).
    fn ray(&self, p: DVec3) -> DVec3 {
        let k = self.ray_axis;
        let mut d = DVec3::ZERO;
        for j in 0..3 {
            d[(k + 1 + j) % 3] = RAY[j];
        }
        if p[k] - self.lo[k] < self.hi[k] - p[k] {
            d[k] = -d[k];
        }
        d.normalize()
    }

    /// The nearest t > `t_min` at which the ray p + t d meets a triangle
    /// (over the triangles whose boxes it meets) \[m\].
    pub(super) fn cast(&self, p: DVec3, d: DVec3, t_min: f64) -> Option<f64> {
        let ray = Ray::new(pv(p), pv(d));
        self.bvh
            .leaves(|n| n.cast_ray(&ray, f64::MAX) < f64::MAX)
            .filter_map(|i| Self::crossing(&self.tris[i as usize], p, d))
            .filter(|&t| t > t_min)
            .min_by(f64::total_cmp)
    }

    /// Parity of the crossings of the ray from `p` ([`Mesh::ray`]), over
    /// the triangles whose boxes the ray meets.
    pub(super) fn contains(&self, p: DVec3) -> bool {
        if p.cmplt(self.lo).any() || p.cmpgt(self.hi).any() {
            return false;
        }
        let d = self.ray(p);
        let ray = Ray::new(pv(p), pv(d));
        let mut inside = false;
        for i in self.bvh.leaves(|n| n.cast_ray(&ray, f64::MAX) < f64::MAX) {
            inside ^= Self::crosses(&self.tris[i as usize], p, d);
        }
        inside
    }

    /// The triangles nearest to `p` with their distances, within a
    /// relative 10⁻⁹ (plus 10⁻¹⁵ m) of the nearest, in triangle order: the
    /// best-first search finds the nearest distance, and a second pass the
    /// triangles whose padded boxes lie within the tolerance of it.
    fn nearest_triangles(&self, p: DVec3) -> Vec<(usize, f64, DVec3)> {
        let dist = |i: u32| {
            let t = &self.tris[i as usize];
            let q = closest_on_triangle(p, t[0], t[1], t[2]);
            ((p - q).length(), q)
        };
        let x = pv(p);
        let Some((_, best)) =
            self.bvh.find_best(f64::MAX, |n, _| n.aabb().distance_to_local_point(x, true), |i, _| Some(dist(i).0))
        else {
            return Vec::new();
        };
        let tol = best * (1.0 + 1e-9) + 1e-15;
        let mut near: Vec<(usize, f64, DVec3)> = self
            .bvh
            .leaves(|n| n.aabb().distance_to_local_point(x, true) <= tol)
            .filter_map(|i| {
                let (d, q) = dist(i);
                (d <= tol).then_some((i as usize, d, q))
            })
            .collect();
        near.sort_unstable_by_key(|c| c.0);
        near
    }

    /// For an outside point g: its closest point p, and the offset g − p
    /// split over the distinct planes that meet at p (one at a face, two at
    /// a sharp edge, three at a corner) as (normal, depth) with depths ≥ 0,
    /// as a box's per-face parts. Planes within 30° of each other are one
    /// (a tessellated curved surface is one face; [`super::faces_of`]).
    pub(super) fn beyond(&self, g: DVec3) -> (DVec3, Vec<(DVec3, f64)>) {
        let close = self.nearest_triangles(g);
        let p = close[0].2;
        let off = g - p;
        let planes =
            super::faces_of(close.iter().map(|c| self.normals[c.0]).filter(|n| n.dot(off) > 0.0).map(|n| (1.0, n)));
        if planes.len() <= 1 {
            let n = planes.first().copied().unwrap_or_else(|| off.normalize_or_zero());
            return (p, vec![(n, off.length())]);
        }
        // Least squares off = Σ c_k n_k (normal equations), depths clamped at 0.
        let k = planes.len().min(3);
        let mut a = [[0.0; 3]; 3];
        let mut b = [0.0; 3];
        for r in 0..k {
            for c in 0..k {
                a[r][c] = planes[r].dot(planes[c]);
            }
            b[r] = planes[r].dot(off);
        }
        let c = solve3(a, b, k);
        (p, (0..k).map(|r| (planes[r], c[r].max(0.0))).collect())
    }

    /// The closest point on the mesh to `p`, its triangle's normal, and the
    /// signed distance (negative inside). Where the closest point lies
    /// inside its triangle (not on an edge or at a vertex, to 10⁻⁹ of the
    /// triangle in barycentric terms) that triangle's plane decides the side,
    /// exactly for a closed manifold mesh; elsewhere the inside test does.
    pub(super) fn nearest(&self, p: DVec3) -> (DVec3, DVec3, f64) {
        let (q, n, d, k) = self.closest(p);
        let t = &self.tris[k];
        let (e0, e1, e2) = (t[1] - t[0], t[2] - t[0], q - t[0]);
        let (d00, d01, d11, d20, d21) = (e0.dot(e0), e0.dot(e1), e1.dot(e1), e2.dot(e0), e2.dot(e1));
        let den = d00 * d11 - d01 * d01;
        let (v, w) = ((d11 * d20 - d01 * d21) / den, (d00 * d21 - d01 * d20) / den);
        let interior = v > 1e-9 && w > 1e-9 && 1.0 - v - w > 1e-9;
        let off = (p - q).dot(n);
        let inside =
            if interior && off.abs() > 1e-12 * d.max(f64::MIN_POSITIVE) { off < 0.0 } else { self.contains(p) };
        (q, n, if inside { -d } else { d })
    }

    /// The closest point on the mesh to `p`, its triangle's normal and the
    /// unsigned distance.
    pub(super) fn project(&self, p: DVec3) -> (DVec3, DVec3, f64) {
        let (q, n, d, _) = self.closest(p);
        (q, n, d)
    }

    /// The closest point, its triangle's normal, the distance and the
    /// triangle (the first in file order where several are as close).
    fn closest(&self, p: DVec3) -> (DVec3, DVec3, f64, usize) {
        let near = self.nearest_triangles(p);
        let best = near.iter().min_by(|a, b| a.1.total_cmp(&b.1)).expect("a mesh has triangles");
        (best.2, self.normals[best.0], best.1, best.0)
    }

    /// The cells of a lattice row inside the mesh, as inclusive index spans
    /// in increasing order: the row runs along axis `a`, cell i (for i in
    /// 0..n) centred at `point(i)`, whose coordinate `a` is about
    /// `point(0)[a] + i·dx` (the exact point is the caller's, so that the
    /// settling test sees the very points the fill makes). The row's crossings with the triangles whose boxes it meets
    /// give the spans, and a cell at a crossing is settled with
    /// [`Mesh::contains`], the test every other query uses, so the spans are
    /// the per-cell test's answer at a cost of O(log T + crossings) per row
    /// instead of O(n log T). A row that grazes an edge
    /// or a vertex, or lies in a face's plane, is tested cell by cell.
    pub(crate) fn row_spans(&self, a: usize, n: i64, dx: f64, point: impl Fn(i64) -> DVec3) -> Vec<(i64, i64)> {
        let (b, c) = ((a + 1) % 3, (a + 2) % 3);
        let mut out = Vec::new();
        let q = point(0);
        let x0 = q[a];
        if q[b] < self.lo[b] || q[b] > self.hi[b] || q[c] < self.lo[c] || q[c] > self.hi[c] || n <= 0 {
            return out;
        }
        let (mut l, mut h) = (q, q);
        l[a] = self.lo[a];
        h[a] = self.hi[a];
        let query = Aabb::new(pv(l), pv(h));
        let mut xs: Vec<f64> = Vec::new();
        let mut graze = false;
        for i in self.bvh.intersect_aabb(&query) {
            let t = &self.tris[i as usize];
            // Edge functions of the row's point in the triangle's projection on (b, c).
            let e = |u: DVec3, v: DVec3| (v[b] - u[b]) * (q[c] - u[c]) - (v[c] - u[c]) * (q[b] - u[b]);
            let w = [e(t[1], t[2]), e(t[2], t[0]), e(t[0], t[1])];
            let area = w[0] + w[1] + w[2];
            let scale = (t[1] - t[0]).length_squared().max((t[2] - t[0]).length_squared());
            let eps = 1e-10 * scale;
            if w.iter().any(|x| x.abs() <= eps) || area.abs() <= eps {
                // On an edge, at a vertex, or the row in the triangle's plane:
                // only a row that meets the triangle's closed projection is grazing.
                let inside = w.iter().all(|&x| x >= -eps) || w.iter().all(|&x| x <= eps);
                graze |= inside;
                continue;
            }
            if w.iter().all(|&x| x > 0.0) || w.iter().all(|&x| x < 0.0) {
                xs.push((w[0] * t[0][a] + w[1] * t[1][a] + w[2] * t[2][a]) / area);
            }
        }
        let index = |x: f64| ((x - x0) / dx).floor() as i64;
        // A cell within 10⁻⁶ dx of a crossing (along the row) is settled by
        // the cell test; one farther off lies as far from the surface as
        // rounding allows, where the row's crossings and the cell test's ray
        // agree (they can differ only where that ray runs through an edge,
        // and there the crossings are right).
        let delta = 1e-6 * dx;
        let near = |i: i64, x: f64| (0..n).contains(&i) && (point(i)[a] - x).abs() <= delta;
        if graze || xs.len() % 2 == 1 {
            let (i0, i1) = (index(self.lo[a]).max(0), (index(self.hi[a]) + 1).min(n - 1));
            let mut run: Option<(i64, i64)> = None;
            for i in i0..=i1 {
                if self.contains(point(i)) {
                    run = Some(run.map_or((i, i), |(s, _)| (s, i)));
                } else if let Some(r) = run.take() {
                    out.push(r);
                }
            }
            out.extend(run);
            return out;
        }
        xs.sort_unstable_by(f64::total_cmp);
        for pair in xs.chunks_exact(2) {
            // Cells strictly between the crossings, each end settled.
            let (mut s, mut e) = (index(pair[0]) + 1, index(pair[1]));
            if near(s - 1, pair[0]) && self.contains(point(s - 1)) {
                s -= 1;
            } else if s <= e && near(s, pair[0]) && !self.contains(point(s)) {
                s += 1;
            }
            if near(e + 1, pair[1]) && self.contains(point(e + 1)) {
                e += 1;
            } else if e >= s && near(e, pair[1]) && !self.contains(point(e)) {
                e -= 1;
            }
            let (s, e) = (s.max(0), e.min(n - 1));
            if s <= e {
                match out.last_mut() {
                    Some(last) if s <= last.1 + 1 => last.1 = last.1.max(e),
                    _ => out.push((s, e)),
                }
            }
        }
        out
    }
}

/// Solves the leading k×k block of a x = b by Gaussian elimination with
/// partial pivoting (k ≤ 3; a is symmetric positive definite here).
fn solve3(mut a: [[f64; 3]; 3], mut b: [f64; 3], k: usize) -> [f64; 3] {
    for col in 0..k {
        let piv = (col..k).max_by(|&x, &y| a[x][col].abs().total_cmp(&a[y][col].abs())).expect("rows");
        a.swap(col, piv);
        b.swap(col, piv);
        for r in col + 1..k {
            let f = a[r][col] / a[col][col];
            let pivot_row = a[col];
            for (c, v) in a[r].iter_mut().enumerate().take(k).skip(col) {
                *v -= f * pivot_row[c];
            }
            b[r] -= f * b[col];
        }
    }
    let mut x = [0.0; 3];
    for r in (0..k).rev() {
        let s: f64 = (r + 1..k).map(|c| a[r][c] * x[c]).sum();
        x[r] = (b[r] - s) / a[r][r];
    }
    x
}

/// Closest point on triangle abc to p (Ericson, Real-Time Collision Detection, §5.1.5).
fn closest_on_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> DVec3 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    a + ab * (vb * denom) + ac * (vc * denom)
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    /// A unit cube: 8 corners, 12 outward triangles.
    fn cube() -> (Vec<DVec3>, Vec<[usize; 3]>) {
        let v = (0..8).map(|i| DVec3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64)).collect();
        let quads = [[0, 2, 6, 4], [1, 5, 7, 3], [0, 4, 5, 1], [2, 3, 7, 6], [0, 1, 3, 2], [4, 6, 7, 5]];
        let f = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
        (v, f)
    }

    #[test]
    fn a_closed_manifold_mesh_passes_and_each_defect_is_named_with_its_triangle() {
        let (v, f) = cube();
        assert_eq!(check_topology(&v, &f), Ok(()));
        // A triangle removed: open edges; the message names the first triangle beside the hole.
        let open: Vec<_> = f[1..].to_vec();
        let e = check_topology(&v, &open).unwrap_err();
        assert!(e.contains("not closed") && e.contains("triangle 0 "), "{e}");
        // One triangle flipped: its edges run the same way as its neighbours'.
        let mut flipped = f.clone();
        flipped[5].swap(1, 2);
        let e = check_topology(&v, &flipped).unwrap_err();
        assert!(e.contains("inconsistently oriented") && e.contains("triangles"), "{e}");
        // A fin on an edge: three triangles share it.
        let mut fin = f.clone();
        let mut vf = v.clone();
        vf.push(DVec3::new(0.5, -1.0, 0.5));
        fin.push([0, 1, 8]);
        let e = check_topology(&vf, &fin).unwrap_err();
        assert!(e.contains("not manifold") && e.contains("3 triangles"), "{e}");
        // Two cubes sharing only a corner: every edge has two triangles, but
        // the corner's triangles form two fans.
        let mut two = v.clone();
        two.extend(v.iter().map(|p| *p + DVec3::ONE));
        let mut faces2 = f.clone();
        faces2.extend(f.iter().map(|t| t.map(|k| if k == 0 { 7 } else { k + 8 })));
        let e = check_topology(&two, &faces2).unwrap_err();
        assert!(e.contains("not manifold") && e.contains("vertex (1.000000, 1.000000, 1.000000) m"), "{e}");
        // A repeated vertex and a collinear triangle: degenerate, by number.
        let mut degenerate = f.clone();
        degenerate[7] = [3, 3, 5];
        let e = check_topology(&v, &degenerate).unwrap_err();
        assert!(e.starts_with("triangle 7 is degenerate"), "{e}");
        let mut line = v.clone();
        line.push(DVec3::new(2.0, 0.0, 0.0));
        let mut collinear = f.clone();
        collinear.insert(0, [0, 1, 8]);
        let e = check_topology(&line, &collinear).unwrap_err();
        assert!(e.starts_with("triangle 0 is degenerate"), "{e}");
    }

    /// A torus about z (radii `r0` > `r1` \[m\]) of 2·n·m triangles, centred
    /// at `c` and tilted off the lattice.
    pub(crate) fn torus(c: DVec3, r0: f64, r1: f64, n: usize, m: usize) -> Mesh {
        let rot = glam::DQuat::from_euler(glam::EulerRot::XYZ, 0.31, 0.17, 0.05);
        let mut vert = Vec::with_capacity(n * m);
        for i in 0..n {
            let u = std::f64::consts::TAU * i as f64 / n as f64;
            for j in 0..m {
                let v = std::f64::consts::TAU * j as f64 / m as f64;
                let r = r0 + r1 * v.cos();
                vert.push(c + rot * DVec3::new(r * u.cos(), r * u.sin(), r1 * v.sin()));
            }
        }
        let id = |i: usize, j: usize| (i % n) * m + j % m;
        let mut faces = Vec::with_capacity(2 * n * m);
        for i in 0..n {
            for j in 0..m {
                faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        Mesh::new(&vert, &faces).unwrap()
    }

    /// The brute-force answers the hierarchy replaces: every triangle tested.
    fn contains_scan(m: &Mesh, p: DVec3) -> bool {
        if p.cmplt(m.lo).any() || p.cmpgt(m.hi).any() {
            return false;
        }
        let d = m.ray(p);
        m.tris.iter().fold(false, |inside, t| inside ^ Mesh::crosses(t, p, d))
    }

    fn closest_scan(m: &Mesh, p: DVec3) -> (DVec3, DVec3) {
        let mut best = (f64::INFINITY, DVec3::ZERO, DVec3::Z);
        for (t, n) in m.tris.iter().zip(&m.normals) {
            let q = closest_on_triangle(p, t[0], t[1], t[2]);
            let d = (p - q).length();
            if d < best.0 {
                best = (d, q, *n);
            }
        }
        (best.1, best.2)
    }

    /// Points spread over the mesh's box and a margin, some on the surface.
    fn probes(m: &Mesh, count: usize) -> Vec<DVec3> {
        let (lo, hi) = (m.lo - 0.1 * (m.hi - m.lo), m.hi + 0.1 * (m.hi - m.lo));
        // A Halton sequence in bases 2, 3, 5: deterministic and space-filling.
        let halton = |mut i: usize, b: usize| {
            let (mut f, mut r) = (1.0, 0.0);
            while i > 0 {
                f /= b as f64;
                r += f * (i % b) as f64;
                i /= b;
            }
            r
        };
        let mut out: Vec<DVec3> =
            (1..=count).map(|i| lo + (hi - lo) * DVec3::new(halton(i, 2), halton(i, 3), halton(i, 5))).collect();
        out.extend(m.tris.iter().step_by(7).map(|t| t[0]));
        out.extend(m.tris.iter().step_by(5).map(|t| (t[0] + t[1]) * 0.5));
        out
    }

    #[test]
    fn the_hierarchys_answers_are_the_brute_force_scans() {
        let m = torus(DVec3::new(0.3, -0.2, 0.1), 0.5, 0.2, 48, 24);
        for p in probes(&m, 4000) {
            let inside = contains_scan(&m, p);
            assert_eq!(m.contains(p), inside, "inside test at {p}");
            let ((q, n, _), (qs, ns)) = (m.nearest(p), closest_scan(&m, p));
            assert!(q == qs && n == ns, "closest point to {p}: {q} {n} against {qs} {ns}");
            // The signed distance's side is the inside test's off the surface.
            let (_, _, depth) = m.nearest(p);
            assert!(depth == 0.0 || (depth < 0.0) == inside, "side of {p}: depth {depth}, inside {inside}");
        }
    }

    /// Every cell of every row, against the cell test, on lattices whose
    /// rows graze the mesh's edges and vertices: a unit cube exactly on the
    /// cells' planes and through their centres, and the tilted torus.
    #[test]
    fn row_spans_are_the_cell_test_cell_by_cell() {
        let (v, f) = cube();
        let cube = Mesh::new(&v, &f).unwrap();
        let torus = torus(DVec3::ZERO, 0.5, 0.2, 40, 20);
        for (m, dx, x0) in [(&cube, 0.125, -0.25), (&cube, 0.1, -0.25), (&torus, 0.037, -0.8), (&torus, 0.05, -0.775)] {
            let n = ((1.6 / dx) as i64).max(8);
            for a in 0..3 {
                let (b, c) = ((a + 1) % 3, (a + 2) % 3);
                for jb in 0..n {
                    for jc in 0..n {
                        let mut q = DVec3::ZERO;
                        q[b] = x0 + jb as f64 * dx;
                        q[c] = x0 + jc as f64 * dx;
                        let point = |i: i64| {
                            let mut p = q;
                            p[a] = x0 + i as f64 * dx;
                            p
                        };
                        let spans = m.row_spans(a, n, dx, point);
                        for i in 0..n {
                            let p = point(i);
                            let by_span = spans.iter().any(|&(s, e)| (s..=e).contains(&i));
                            assert_eq!(by_span, m.contains(p), "cell {i} of row {a} {q}: {spans:?}");
                        }
                    }
                }
            }
        }
    }
}
