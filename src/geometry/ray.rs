//! Rays against the scene's bodies: the first surface a ray from outside
//! meets, with its body and face (the view factors of enclosures,
//! `model::enclosure`, cast them).
//!
//! Every shape is intersected exactly: a box by its slabs (Kay & Kajiya
//! 1986), a sphere and a cylinder's side by their quadratics, a
//! cylinder's ends by their planes, and an STL mesh triangle by triangle
//! (Möller & Trumbore 1997) over its bounding-volume hierarchy.

use glam::DVec3;

use super::{Geometry, Shape};

/// Where a ray meets the scene first.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Hit {
    /// Distance along the (unit) ray \[m\].
    pub t: f64,
    /// The body it meets.
    pub body: u32,
    /// The face of that body's shape.
    pub face: u8,
}

impl Shape {
    /// The nearest t > `t_min` \[m\] at which the ray o + t d (d a unit
    /// vector) enters the shape through its surface, and the face there;
    /// none if it misses. A ray that starts inside meets no surface from
    /// outside, except a mesh's inner side, which is reported as a mesh's
    /// every crossing is.
    pub(crate) fn cast(&self, o: DVec3, d: DVec3, t_min: f64) -> Option<(f64, u8)> {
        match self {
            Shape::Box { lo, hi } => {
                let (near, far, face) = slabs(o, d, *lo, *hi, f64::INFINITY)?;
                (near <= far && near > t_min).then_some((near, face))
            }
            Shape::Sphere { center, radius } => {
                let oc = o - *center;
                let b = oc.dot(d);
                let disc = b * b - (oc.length_squared() - radius * radius);
                if disc < 0.0 {
                    return None;
                }
                let t = -b - disc.sqrt();
                (t > t_min).then_some((t, 0))
            }
            Shape::Cylinder { base, axis, length, radius } => {
                let mut best: Option<(f64, u8)> = None;
                let mut keep = |t: f64, face: u8| {
                    if t > t_min && best.is_none_or(|b| t < b.0) {
                        best = Some((t, face));
                    }
                };
                // The side: |(o + t d − base)⊥| = r, entering where the
                // perpendicular distance falls through r.
                let (w, dp) = (o - *base, d - *axis * d.dot(*axis));
                let wp = w - *axis * w.dot(*axis);
                let (a, b, c) = (dp.length_squared(), wp.dot(dp), wp.length_squared() - radius * radius);
                if a > 0.0 {
                    let disc = b * b - a * c;
                    if disc >= 0.0 {
                        let t = (-b - disc.sqrt()) / a;
                        let s = (w + d * t).dot(*axis);
                        if (0.0..=*length).contains(&s) {
                            keep(t, 0);
                        }
                    }
                }
                // The ends: base (face 1, outward −axis) and top (face 2), met from outside.
                let dn = d.dot(*axis);
                if dn != 0.0 {
                    for (face, s0, outward) in [(1u8, 0.0, -1.0), (2u8, *length, 1.0)] {
                        if dn * outward < 0.0 {
                            let t = (s0 - w.dot(*axis)) / dn;
                            let q = w + d * t;
                            if (q - *axis * q.dot(*axis)).length_squared() <= radius * radius {
                                keep(t, face);
                            }
                        }
                    }
                }
                best
            }
            Shape::Mesh(m) => m.cast(o, d, t_min).map(|t| (t, 0)),
        }
    }
}

impl Geometry {
    /// The first body surface the ray o + t d (d a unit vector) meets beyond
    /// t_min \[m\], over every body.
    pub(crate) fn cast(&self, o: DVec3, d: DVec3, t_min: f64) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        for (b, shape) in self.shapes.iter().enumerate() {
            let (lo, hi) = shape.bounds();
            if !slab_meets(o, d, lo, hi, best.map_or(f64::INFINITY, |h| h.t)) {
                continue;
            }
            if let Some((t, face)) = shape.cast(o, d, t_min) {
                if best.is_none_or(|h| t < h.t) {
                    best = Some(Hit { t, body: b as u32, face });
                }
            }
        }
        best
    }
}

/// Whether the ray meets the box [lo, hi] before `t_max` (a cheap
/// rejection before a shape's own test).
fn slab_meets(o: DVec3, d: DVec3, lo: DVec3, hi: DVec3, t_max: f64) -> bool {
    slabs(o, d, lo, hi, t_max).is_some_and(|(near, far, _)| near <= far && far >= 0.0)
}

/// The slab test of the box [lo, hi] (Kay & Kajiya): where the ray enters
/// the three slabs' intersection, where it leaves it (at most `t_max`), and
/// the face it enters by (2a for the lower side of axis a when moving up,
/// 2a + 1 for the upper); none when it runs beside a slab, outside it.
fn slabs(o: DVec3, d: DVec3, lo: DVec3, hi: DVec3, t_max: f64) -> Option<(f64, f64, u8)> {
    let (mut near, mut far, mut face) = (f64::NEG_INFINITY, t_max, 0u8);
    for a in 0..3 {
        if d[a] == 0.0 {
            if o[a] < lo[a] || o[a] > hi[a] {
                return None;
            }
            continue;
        }
        let (t0, t1) = ((lo[a] - o[a]) / d[a], (hi[a] - o[a]) / d[a]);
        let (enter, exit, f) = if t0 < t1 { (t0, t1, 2 * a) } else { (t1, t0, 2 * a + 1) };
        if enter > near {
            near = enter;
            face = f as u8;
        }
        far = far.min(exit);
    }
    Some((near, far, face))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each shape is met where it is, through the face it is met by, and
    /// missed where it is not.
    #[test]
    fn rays_meet_each_shape_through_its_face() {
        let b = Shape::Box { lo: DVec3::ZERO, hi: DVec3::new(1.0, 2.0, 3.0) };
        assert_eq!(b.cast(DVec3::new(-1.0, 1.0, 1.0), DVec3::X, 0.0), Some((1.0, 0)));
        assert_eq!(b.cast(DVec3::new(0.5, 1.0, 5.0), -DVec3::Z, 0.0), Some((2.0, 5)));
        assert_eq!(b.cast(DVec3::new(-1.0, 5.0, 1.0), DVec3::X, 0.0), None);
        let s = Shape::Sphere { center: DVec3::new(0.0, 0.0, 4.0), radius: 1.0 };
        let (t, f) = s.cast(DVec3::ZERO, DVec3::Z, 0.0).unwrap();
        assert!((t - 3.0).abs() < 1e-15 && f == 0);
        assert_eq!(s.cast(DVec3::ZERO, DVec3::X, 0.0), None);
        let axis = DVec3::new(1.0, 1.0, 0.0).normalize();
        let c = Shape::Cylinder { base: DVec3::ZERO, axis, length: 2.0, radius: 0.5 };
        // Along the axis from below: the base disc at distance 1.
        let (t, f) = c.cast(-axis, axis, 0.0).unwrap();
        assert!((t - 1.0).abs() < 1e-14 && f == 1, "{t} {f}");
        // Across the axis at its middle: the side at distance 2 − 0.5.
        let across = DVec3::Z;
        let (t, f) = c.cast(axis - across * 2.0, across, 0.0).unwrap();
        assert!((t - 1.5).abs() < 1e-14 && f == 0, "{t} {f}");
        // Down onto the top end from beyond it.
        let (t, f) = c.cast(axis * 3.0, -axis, 0.0).unwrap();
        assert!((t - 1.0).abs() < 1e-14 && f == 2, "{t} {f}");
        // A unit cube as a mesh: met as the box is, and missed beside it.
        let v: Vec<DVec3> =
            (0..8).map(|i| DVec3::new((i & 1) as f64, ((i >> 1) & 1) as f64, (i >> 2) as f64)).collect();
        let f = [
            [0, 2, 1],
            [1, 2, 3],
            [4, 5, 6],
            [5, 7, 6],
            [0, 1, 4],
            [1, 5, 4],
            [2, 6, 3],
            [3, 6, 7],
            [0, 4, 2],
            [2, 4, 6],
            [1, 3, 5],
            [3, 7, 5],
        ];
        let m = Shape::Mesh(crate::geometry::mesh::Mesh::new(&v, &f).unwrap());
        let (t, _) = m.cast(DVec3::new(-2.0, 0.3, 0.6), DVec3::X, 0.0).unwrap();
        assert!((t - 2.0).abs() < 1e-14, "{t}");
        assert_eq!(m.cast(DVec3::new(-2.0, 1.3, 0.6), DVec3::X, 0.0), None);
    }
}
