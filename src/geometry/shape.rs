//! Shapes: containment, the nearest surface point, the mirror of an outside
//! point through the surface, and an exact-area quadrature of every face.

use glam::DVec3;
use std::f64::consts::PI;
use std::path::Path;

use crate::error::{CalorError, Result};
use crate::scene::ShapeSpec;

/// A point on a face of a shape.
#[derive(Debug, Clone, Copy)]
pub struct FacePoint {
    /// Index of the face in [`ShapeSpec::face_names`].
    pub face: u8,
    /// The point on the surface \[m\].
    pub point: DVec3,
    /// Outward unit normal there.
    pub normal: DVec3,
    /// Distance from the query point to the surface along the normal \[m\]:
    /// positive outside, negative inside.
    pub depth: f64,
}

impl FacePoint {
    /// Whether `other` lies on another face than this point: another of the
    /// shape's faces, or beyond a sharp edge of a mesh (normals more than
    /// 30° apart, [`super::EDGE_COSINE`]).
    pub(crate) fn on_other_face(&self, other: &FacePoint) -> bool {
        self.face != other.face || self.normal.dot(other.normal) < super::EDGE_COSINE
    }
}

/// A quadrature sample of a face: the areas of a face's samples sum to its
/// exact area (up to round-off) for boxes, cylinders, spheres and triangles.
#[derive(Debug, Clone, Copy)]
pub struct SurfaceSample {
    /// Sample point on the surface \[m\].
    pub point: DVec3,
    /// Outward unit normal.
    pub normal: DVec3,
    /// Area represented \[m²\].
    pub area: f64,
    /// Face index.
    pub face: u8,
}

/// A closed triangle mesh (outward-oriented).
#[derive(Debug, Clone)]
pub struct Mesh {
    tris: Vec<[DVec3; 3]>,
    normals: Vec<DVec3>,
    lo: DVec3,
    hi: DVec3,
    /// Enclosed volume \[m³\].
    volume: f64,
}

/// A body's geometry.
#[derive(Debug, Clone)]
pub enum Shape {
    /// Axis-aligned box.
    Box {
        /// Lower corner \[m\].
        lo: DVec3,
        /// Upper corner \[m\].
        hi: DVec3,
    },
    /// Cylinder from `base` along unit `axis` for `length`.
    Cylinder {
        /// Base centre \[m\].
        base: DVec3,
        /// Unit axis.
        axis: DVec3,
        /// Length \[m\].
        length: f64,
        /// Radius \[m\].
        radius: f64,
    },
    /// Sphere.
    Sphere {
        /// Centre \[m\].
        center: DVec3,
        /// Radius \[m\].
        radius: f64,
    },
    /// STL mesh.
    Mesh(Mesh),
}

fn v(a: [f64; 3]) -> DVec3 {
    DVec3::from_array(a)
}

/// Two unit vectors perpendicular to `a` and to each other.
fn frame(a: DVec3) -> (DVec3, DVec3) {
    let t = if a.x.abs() < 0.9 { DVec3::X } else { DVec3::Y };
    let u = a.cross(t).normalize();
    (u, a.cross(u))
}

impl Shape {
    /// Builds a shape from its scene spec (reads STL files relative to `base_dir`).
    pub(crate) fn from_spec(spec: &ShapeSpec, base_dir: &Path, body: &str) -> Result<Shape> {
        Ok(match spec {
            ShapeSpec::Box { min, max } => Shape::Box { lo: v(*min), hi: v(*max) },
            ShapeSpec::Cylinder { base, axis, radius } => {
                let a = v(*axis);
                Shape::Cylinder { base: v(*base), axis: a.normalize(), length: a.length(), radius: *radius }
            }
            ShapeSpec::Sphere { center, radius } => Shape::Sphere { center: v(*center), radius: *radius },
            ShapeSpec::Stl { path, scale } => Shape::Mesh(Mesh::read(&base_dir.join(path), path, *scale, body)?),
        })
    }

    /// Host bytes of a mesh's triangles and normals (0 for analytic shapes).
    pub(crate) fn heap_bytes(&self) -> usize {
        match self {
            Shape::Mesh(m) => std::mem::size_of_val(m.tris.as_slice()) + std::mem::size_of_val(m.normals.as_slice()),
            _ => 0,
        }
    }

    /// Bounding box (lo, hi) \[m\].
    pub fn bounds(&self) -> (DVec3, DVec3) {
        match self {
            Shape::Box { lo, hi } => (*lo, *hi),
            Shape::Cylinder { base, axis, length, radius } => {
                let top = *base + *axis * *length;
                // Extent of a disk of radius r with normal a along axis k: r·sqrt(1 − a_k²).
                let e = DVec3::new(
                    (1.0 - axis.x * axis.x).max(0.0).sqrt(),
                    (1.0 - axis.y * axis.y).max(0.0).sqrt(),
                    (1.0 - axis.z * axis.z).max(0.0).sqrt(),
                ) * *radius;
                (base.min(top) - e, base.max(top) + e)
            }
            Shape::Sphere { center, radius } => (*center - DVec3::splat(*radius), *center + DVec3::splat(*radius)),
            Shape::Mesh(m) => (m.lo, m.hi),
        }
    }

    /// Whether `p` is inside or on the surface.
    pub fn contains(&self, p: DVec3) -> bool {
        match self {
            Shape::Box { lo, hi } => p.cmpge(*lo).all() && p.cmple(*hi).all(),
            Shape::Cylinder { base, axis, length, radius } => {
                let d = p - *base;
                let s = d.dot(*axis);
                let rho = (d - *axis * s).length();
                (0.0..=*length).contains(&s) && rho <= *radius
            }
            Shape::Sphere { center, radius } => (p - *center).length() <= *radius,
            Shape::Mesh(m) => m.contains(p),
        }
    }

    /// The parts of the surface that an outside point lies beyond, one per
    /// face (a point beyond a box edge is beyond two faces), each with the
    /// face point it projects to and its distance beyond that face; and the
    /// mirror of `g` through the surface (reflected in each such face).
    pub(crate) fn beyond(&self, g: DVec3) -> (Vec<FacePoint>, DVec3) {
        match self {
            Shape::Box { lo, hi } => {
                let c = g.clamp(*lo, *hi);
                let mut parts = Vec::new();
                let mut m = g;
                for a in 0..3 {
                    let (face, plane, sign) = if g[a] < lo[a] {
                        (2 * a, lo[a], -1.0)
                    } else if g[a] > hi[a] {
                        (2 * a + 1, hi[a], 1.0)
                    } else {
                        continue;
                    };
                    let mut p = c;
                    p[a] = plane;
                    let mut n = DVec3::ZERO;
                    n[a] = sign;
                    parts.push(FacePoint { face: face as u8, point: p, normal: n, depth: (g[a] - plane).abs() });
                    m[a] = 2.0 * plane - g[a];
                }
                (parts, m)
            }
            Shape::Cylinder { base, axis, length, radius } => {
                let d = g - *base;
                let s = d.dot(*axis);
                let radial = d - *axis * s;
                let rho = radial.length();
                let rhat = if rho > 0.0 { radial / rho } else { frame(*axis).0 };
                let sc = s.clamp(0.0, *length);
                let rc = rho.min(*radius);
                let mut parts = Vec::new();
                let (mut ms, mut mr) = (s, rho);
                if rho > *radius {
                    parts.push(FacePoint {
                        face: 0,
                        point: *base + *axis * sc + rhat * *radius,
                        normal: rhat,
                        depth: rho - radius,
                    });
                    mr = 2.0 * radius - rho;
                }
                if s < 0.0 {
                    parts.push(FacePoint { face: 1, point: *base + rhat * rc, normal: -*axis, depth: -s });
                    ms = -s;
                } else if s > *length {
                    parts.push(FacePoint {
                        face: 2,
                        point: *base + *axis * *length + rhat * rc,
                        normal: *axis,
                        depth: s - length,
                    });
                    ms = 2.0 * length - s;
                }
                (parts, *base + *axis * ms + rhat * mr)
            }
            Shape::Sphere { center, radius } => {
                let d = g - *center;
                let r = d.length();
                let n = if r > 0.0 { d / r } else { DVec3::X };
                if r <= *radius {
                    return (Vec::new(), g);
                }
                let p = *center + n * *radius;
                (vec![FacePoint { face: 0, point: p, normal: n, depth: r - radius }], *center + n * (2.0 * radius - r))
            }
            Shape::Mesh(m) => {
                if m.contains(g) {
                    return (Vec::new(), g);
                }
                let (p, parts) = m.beyond(g);
                let parts =
                    parts.into_iter().map(|(normal, depth)| FacePoint { face: 0, point: p, normal, depth }).collect();
                (parts, 2.0 * p - g)
            }
        }
    }

    /// Whether face `face` is a plane (a box's faces, a cylinder's ends).
    pub(crate) fn is_flat(&self, face: u8) -> bool {
        match self {
            Shape::Box { .. } => true,
            Shape::Cylinder { .. } => face != 0,
            Shape::Sphere { .. } | Shape::Mesh(_) => false,
        }
    }

    /// The nearest surface point to `p` (inside or outside), its face and
    /// outward normal; `depth` is signed (negative inside).
    pub fn nearest(&self, p: DVec3) -> FacePoint {
        match self {
            Shape::Box { lo, hi } => {
                if !self.contains(p) {
                    let (parts, _) = self.beyond(p);
                    let c = p.clamp(*lo, *hi);
                    let best = parts.iter().max_by(|a, b| a.depth.total_cmp(&b.depth)).expect("outside");
                    return FacePoint { point: c, depth: (p - c).length(), ..*best };
                }
                let mut best = FacePoint { face: 0, point: p, normal: DVec3::ZERO, depth: f64::NEG_INFINITY };
                for a in 0..3 {
                    for (face, plane, sign) in [(2 * a, lo[a], -1.0), (2 * a + 1, hi[a], 1.0)] {
                        let dist = (p[a] - plane).abs();
                        if -dist > best.depth {
                            let mut q = p;
                            q[a] = plane;
                            let mut n = DVec3::ZERO;
                            n[a] = sign;
                            best = FacePoint { face: face as u8, point: q, normal: n, depth: -dist };
                        }
                    }
                }
                best
            }
            Shape::Cylinder { base, axis, length, radius } => {
                if !self.contains(p) {
                    let (parts, _) = self.beyond(p);
                    let best = parts.iter().max_by(|a, b| a.depth.total_cmp(&b.depth)).expect("outside");
                    return *best;
                }
                let d = p - *base;
                let s = d.dot(*axis);
                let radial = d - *axis * s;
                let rho = radial.length();
                let rhat = if rho > 0.0 { radial / rho } else { frame(*axis).0 };
                let cands = [
                    (radius - rho, 0u8, *base + *axis * s + rhat * *radius, rhat),
                    (s, 1, p - *axis * s, -*axis),
                    (length - s, 2, p + *axis * (length - s), *axis),
                ];
                let (dist, face, point, normal) =
                    cands.into_iter().min_by(|a, b| a.0.total_cmp(&b.0)).expect("three candidates");
                FacePoint { face, point, normal, depth: -dist }
            }
            Shape::Sphere { center, radius } => {
                let d = p - *center;
                let r = d.length();
                let n = if r > 0.0 { d / r } else { DVec3::X };
                FacePoint { face: 0, point: *center + n * *radius, normal: n, depth: r - radius }
            }
            Shape::Mesh(m) => {
                let (q, n) = m.closest(p);
                let dist = (p - q).length();
                FacePoint { face: 0, point: q, normal: n, depth: if m.contains(p) { -dist } else { dist } }
            }
        }
    }

    /// Exact area of face `face` \[m²\] (the tests check the samples
    /// against it).
    #[cfg(test)]
    pub(crate) fn face_area(&self, face: u8) -> f64 {
        match self {
            Shape::Box { lo, hi } => {
                let e = *hi - *lo;
                let a = face as usize / 2;
                e[(a + 1) % 3] * e[(a + 2) % 3]
            }
            Shape::Cylinder { length, radius, .. } => match face {
                0 => 2.0 * PI * radius * length,
                _ => PI * radius * radius,
            },
            Shape::Sphere { radius, .. } => 4.0 * PI * radius * radius,
            Shape::Mesh(m) => m.tris.iter().map(|t| 0.5 * (t[1] - t[0]).cross(t[2] - t[0]).length()).sum(),
        }
    }

    /// Quadrature samples of every face at spacing at most `ds` \[m\], with
    /// exact areas (the samples of a face sum to the face's exact area).
    pub fn samples(&self, ds: f64) -> Vec<SurfaceSample> {
        let mut out = Vec::new();
        match self {
            Shape::Box { lo, hi } => {
                let per_axis = |l: f64| pieces(l, ds).max(1);
                let n = (hi - lo).to_array().map(per_axis);
                out.reserve(2 * (n[0] * n[1] + n[1] * n[2] + n[2] * n[0]));
                for a in 0..3 {
                    let (b, c) = ((a + 1) % 3, (a + 2) % 3);
                    let (lb, lc) = (hi[b] - lo[b], hi[c] - lo[c]);
                    let (nb, nc) = (n[b], n[c]);
                    let area = (lb / nb as f64) * (lc / nc as f64);
                    for (face, plane, sign) in [(2 * a, lo[a], -1.0), (2 * a + 1, hi[a], 1.0)] {
                        let mut n = DVec3::ZERO;
                        n[a] = sign;
                        for ib in 0..nb {
                            for ic in 0..nc {
                                let mut p = DVec3::ZERO;
                                p[a] = plane;
                                p[b] = lo[b] + (ib as f64 + 0.5) * lb / nb as f64;
                                p[c] = lo[c] + (ic as f64 + 0.5) * lc / nc as f64;
                                out.push(SurfaceSample { point: p, normal: n, area, face: face as u8 });
                            }
                        }
                    }
                }
            }
            Shape::Cylinder { base, axis, length, radius } => {
                let (u, w) = frame(*axis);
                let nt = pieces(2.0 * PI * radius, ds).max(8);
                let nz = pieces(*length, ds).max(1);
                let dth = 2.0 * PI / nt as f64;
                for it in 0..nt {
                    let th = (it as f64 + 0.5) * dth;
                    let n = u * th.cos() + w * th.sin();
                    for iz in 0..nz {
                        let s = (iz as f64 + 0.5) * length / nz as f64;
                        out.push(SurfaceSample {
                            point: *base + *axis * s + n * *radius,
                            normal: n,
                            area: radius * dth * length / nz as f64,
                            face: 0,
                        });
                    }
                }
                // Disks in rings of equal width; each ring split in arcs of length ≤ ds.
                let nr = pieces(*radius, ds).max(1);
                for (face, centre, normal) in [(1u8, *base, -*axis), (2u8, *base + *axis * *length, *axis)] {
                    for ir in 0..nr {
                        let (r0, r1) = (radius * ir as f64 / nr as f64, radius * (ir + 1) as f64 / nr as f64);
                        let rm = 0.5 * (r0 + r1);
                        let na = pieces(2.0 * PI * rm, ds).max(3);
                        let area = PI * (r1 * r1 - r0 * r0) / na as f64;
                        for ia in 0..na {
                            let th = (ia as f64 + 0.5) * 2.0 * PI / na as f64;
                            out.push(SurfaceSample {
                                point: centre + (u * th.cos() + w * th.sin()) * rm,
                                normal,
                                area,
                                face,
                            });
                        }
                    }
                }
            }
            Shape::Sphere { center, radius } => {
                // Bands of equal polar angle; band area 2πR²(cos θ0 − cos θ1), split in arcs.
                let nb = pieces(PI * radius, ds).max(2);
                for ib in 0..nb {
                    let (t0, t1) = (PI * ib as f64 / nb as f64, PI * (ib + 1) as f64 / nb as f64);
                    let tm = 0.5 * (t0 + t1);
                    let band = 2.0 * PI * radius * radius * (t0.cos() - t1.cos());
                    let na = pieces(2.0 * PI * radius * tm.sin(), ds).max(3);
                    for ia in 0..na {
                        let ph = (ia as f64 + 0.5) * 2.0 * PI / na as f64;
                        let n = DVec3::new(tm.sin() * ph.cos(), tm.sin() * ph.sin(), tm.cos());
                        out.push(SurfaceSample {
                            point: *center + n * *radius,
                            normal: n,
                            area: band / na as f64,
                            face: 0,
                        });
                    }
                }
            }
            Shape::Mesh(m) => {
                for (t, n) in m.tris.iter().zip(&m.normals) {
                    let e = [(t[1] - t[0]).length(), (t[2] - t[1]).length(), (t[0] - t[2]).length()];
                    let k = pieces(e[0].max(e[1]).max(e[2]), ds).max(1);
                    let area = 0.5 * (t[1] - t[0]).cross(t[2] - t[0]).length() / (k * k) as f64;
                    let (a, b) = ((t[1] - t[0]) / k as f64, (t[2] - t[0]) / k as f64);
                    for i in 0..k {
                        for j in 0..k - i {
                            let o = t[0] + a * i as f64 + b * j as f64;
                            out.push(SurfaceSample { point: o + (a + b) / 3.0, normal: *n, area, face: 0 });
                            if i + j + 1 < k {
                                out.push(SurfaceSample { point: o + (a + b) * (2.0 / 3.0), normal: *n, area, face: 0 });
                            }
                        }
                    }
                }
            }
        }
        out
    }
}

/// Refuses a triangle soup that does not bound a volume the inside test
/// and the wall normals can trust, naming the first offender in file order
/// (triangles numbered from 0, as the file lists them; vertices \[m\]):
/// - a degenerate triangle: a repeated vertex, or an area below 10⁻¹² of
///   its longest edge squared (collinear to round-off);
/// - an open edge (one triangle only): the mesh is not closed;
/// - an edge of three or more triangles: not manifold;
/// - an edge its two triangles run the same way: inconsistently oriented
///   (the normals of a patch would point inward).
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
    // Each undirected edge: the triangles that use it, and the way each runs it.
    let mut edges: std::collections::HashMap<(usize, usize), Vec<(usize, bool)>> =
        std::collections::HashMap::with_capacity(faces.len() * 3 / 2);
    for (i, f) in faces.iter().enumerate() {
        for k in 0..3 {
            let (u, v) = (f[k], f[(k + 1) % 3]);
            edges.entry((u.min(v), u.max(v))).or_default().push((i, u < v));
        }
    }
    let mut worst: Option<(usize, String)> = None;
    for (&(u, v), uses) in &edges {
        let first = uses.iter().map(|&(i, _)| i).min().unwrap_or(0);
        let why = match uses.as_slice() {
            [(i, _)] => format!(
                "the mesh is not closed: the edge {} – {} of triangle {i} has no neighbouring triangle",
                at(u),
                at(v)
            ),
            [(i, a), (j, b)] if a == b => format!(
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
                more.iter().map(|(i, _)| i.to_string()).collect::<Vec<_>>().join(", ")
            ),
        };
        if worst.as_ref().is_none_or(|(w, _)| first < *w) {
            worst = Some((first, why));
        }
    }
    worst.map_or(Ok(()), |(_, why)| Err(why))
}

impl Mesh {
    /// Reads an STL file (ASCII or binary) with `stl_io`, scaled to metres,
    /// checks that it is closed, manifold, consistently oriented and free of
    /// degenerate triangles (`check_topology`), and orients it outward
    /// (positive enclosed volume). Messages name the
    /// file as `shown` (the path as the scene wrote it), never the full path.
    pub fn read(full: &Path, shown: &Path, scale: f64, body: &str) -> Result<Mesh> {
        let err = |reason: String| CalorError::Geometry { body: body.to_string(), reason };
        let mut f = std::fs::File::open(full).map_err(|e| err(format!("{}: {e}", shown.display())))?;
        let stl = stl_io::read_stl(&mut f).map_err(|e| err(format!("{}: not a readable STL: {e}", shown.display())))?;
        let vert: Vec<DVec3> =
            stl.vertices.iter().map(|p| DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64) * scale).collect();
        let faces: Vec<[usize; 3]> = stl.faces.iter().map(|f| f.vertices).collect();
        check_topology(&vert, &faces).map_err(|why| err(format!("{}: {why}", shown.display())))?;
        let mut tris: Vec<[DVec3; 3]> = faces.iter().map(|f| [vert[f[0]], vert[f[1]], vert[f[2]]]).collect();
        if tris.len() < 4 {
            return Err(err(format!(
                "{}: {} non-degenerate triangles cannot close a volume",
                shown.display(),
                tris.len()
            )));
        }
        let volume: f64 = tris.iter().map(|t| t[0].dot(t[1].cross(t[2])) / 6.0).sum();
        if volume.abs() <= 0.0 || !volume.is_finite() {
            return Err(err(format!("{}: the mesh encloses no volume", shown.display())));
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
        Ok(Mesh { tris, normals, lo, hi, volume: volume.abs() })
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

    /// Parity of crossings of a ray from `p` in a fixed irrational-ish
    /// direction (avoids hitting edges of axis-aligned meshes exactly).
    fn contains(&self, p: DVec3) -> bool {
        if p.cmplt(self.lo).any() || p.cmpgt(self.hi).any() {
            return false;
        }
        let d = DVec3::new(0.000_123_7, 0.000_311_9, 1.0).normalize();
        let mut inside = false;
        for t in &self.tris {
            // Möller–Trumbore ray–triangle intersection.
            let (e1, e2) = (t[1] - t[0], t[2] - t[0]);
            let pv = d.cross(e2);
            let det = e1.dot(pv);
            if det.abs() < 1e-300 {
                continue;
            }
            let inv = 1.0 / det;
            let tv = p - t[0];
            let u = tv.dot(pv) * inv;
            if !(0.0..=1.0).contains(&u) {
                continue;
            }
            let q = tv.cross(e1);
            let w = d.dot(q) * inv;
            if w < 0.0 || u + w > 1.0 {
                continue;
            }
            if e2.dot(q) * inv > 0.0 {
                inside = !inside;
            }
        }
        inside
    }

    /// For an outside point g: its closest point p, and the offset g − p
    /// split over the distinct planes that meet at p (one at a face, two at
    /// a sharp edge, three at a corner) as (normal, depth) with depths ≥ 0,
    /// as a box's per-face parts. Planes within 30° of each other are one
    /// (a tessellated curved surface is one face; [`super::faces_of`]).
    fn beyond(&self, g: DVec3) -> (DVec3, Vec<(DVec3, f64)>) {
        let mut best = f64::INFINITY;
        let mut close: Vec<(f64, DVec3, DVec3)> = Vec::new();
        for (t, n) in self.tris.iter().zip(&self.normals) {
            let q = closest_on_triangle(g, t[0], t[1], t[2]);
            let d = (g - q).length();
            if d <= best * (1.0 + 1e-9) + 1e-15 {
                best = best.min(d);
                close.push((d, q, *n));
            }
        }
        close.retain(|c| c.0 <= best * (1.0 + 1e-9) + 1e-15);
        let p = close[0].1;
        let off = g - p;
        let planes = super::faces_of(close.iter().filter(|c| c.2.dot(off) > 0.0).map(|c| (1.0, c.2)));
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

    /// Closest point on the mesh to `p` and the normal of its triangle.
    fn closest(&self, p: DVec3) -> (DVec3, DVec3) {
        let mut best = (f64::INFINITY, DVec3::ZERO, DVec3::Z);
        for (t, n) in self.tris.iter().zip(&self.normals) {
            let q = closest_on_triangle(p, t[0], t[1], t[2]);
            let d = (p - q).length_squared();
            if d < best.0 {
                best = (d, q, *n);
            }
        }
        (best.1, best.2)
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

/// The number of pieces of length at most `ds` \[m\] that a length `l` \[m\]
/// splits into, a length within 1e-9 of a whole number of pieces counting
/// as that number: a box side written 0.1 + 0.2 is 0.30000000000000004 m,
/// and one piece more would put every element of the face off the
/// particles' half-spacing planes.
fn pieces(l: f64, ds: f64) -> usize {
    (l / ds * (1.0 - 1e-9)).ceil() as usize
}

#[cfg(test)]
mod tests {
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

    #[test]
    fn a_side_a_rounding_over_whole_spacings_keeps_their_count() {
        // 0.1 + 0.2 = 0.30000000000000004: still 40 elements of 0.005 m.
        let s = Shape::Box { lo: DVec3::splat(0.1), hi: DVec3::splat(0.1 + 0.2) };
        assert_eq!(s.samples(0.005).len(), 6 * 40 * 40);
        assert_eq!(pieces(0.2 * (1.0 + 1e-6), 0.005), 41);
    }

    #[test]
    fn sample_areas_are_exact() {
        let shapes = [
            Shape::Box { lo: DVec3::ZERO, hi: DVec3::new(1.0, 0.5, 0.25) },
            Shape::Cylinder { base: DVec3::ZERO, axis: DVec3::new(0.0, 0.6, 0.8), length: 2.0, radius: 0.3 },
            Shape::Sphere { center: DVec3::ONE, radius: 0.7 },
        ];
        for s in &shapes {
            let samples = s.samples(0.02);
            let faces = samples.iter().map(|x| x.face).max().unwrap() + 1;
            for f in 0..faces {
                let sum: f64 = samples.iter().filter(|x| x.face == f).map(|x| x.area).sum();
                assert!((sum / s.face_area(f) - 1.0).abs() < 1e-12, "{s:?} face {f}: {sum}");
            }
            for x in &samples {
                let fp = s.nearest(x.point);
                assert!(fp.depth.abs() < 1e-9, "sample off the surface by {}", fp.depth);
            }
        }
    }

    #[test]
    fn box_mirror_reflects_each_face() {
        let s = Shape::Box { lo: DVec3::ZERO, hi: DVec3::ONE };
        let (parts, m) = s.beyond(DVec3::new(-0.1, -0.2, 0.5));
        assert_eq!(parts.len(), 2);
        assert!((m - DVec3::new(0.1, 0.2, 0.5)).length() < 1e-15);
        assert_eq!(parts[0].face, 0);
        assert_eq!(parts[1].face, 2);
    }

    #[test]
    fn cylinder_nearest_and_mirror() {
        let s = Shape::Cylinder { base: DVec3::ZERO, axis: DVec3::Z, length: 1.0, radius: 0.5 };
        let (parts, m) = s.beyond(DVec3::new(0.6, 0.0, 0.5));
        assert_eq!(parts.len(), 1);
        assert!((parts[0].depth - 0.1).abs() < 1e-12);
        assert!((m - DVec3::new(0.4, 0.0, 0.5)).length() < 1e-12);
        let fp = s.nearest(DVec3::new(0.0, 0.0, 0.95));
        assert_eq!(fp.face, 2);
        assert!((fp.depth + 0.05).abs() < 1e-12);
    }
}
