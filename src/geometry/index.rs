//! A uniform hash grid over points, for the nearest-point and radius queries
//! of the interface maps (built once per interface) and of the enclosures'
//! rays (which surface element a ray meets).

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use glam::DVec3;

/// A multiply-rotate hash of a cell's three coordinates (the Fx hash of
/// rustc): a query visits up to dozens of cells, and SipHash, std's
/// default, made those lookups most of an enclosure's ray casting.
#[derive(Default)]
struct CellHasher(u64);

impl Hasher for CellHasher {
    fn write(&mut self, bytes: &[u8]) {
        for chunk in bytes.chunks(8) {
            let mut w = [0u8; 8];
            w[..chunk.len()].copy_from_slice(chunk);
            self.write_u64(u64::from_le_bytes(w));
        }
    }
    fn write_u64(&mut self, x: u64) {
        self.0 = (self.0.rotate_left(5) ^ x).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
    fn write_i64(&mut self, x: i64) {
        self.write_u64(x as u64);
    }
    fn finish(&self) -> u64 {
        self.0
    }
}

/// Points bucketed by cell.
pub(crate) struct PointIndex<'a> {
    points: &'a [DVec3],
    cell: f64,
    buckets: HashMap<[i64; 3], Vec<u32>, BuildHasherDefault<CellHasher>>,
}

impl<'a> PointIndex<'a> {
    /// Buckets `points` in cubes of side `cell` \[m\] (> 0).
    pub fn new(points: &'a [DVec3], cell: f64) -> Self {
        assert!(cell > 0.0 && cell.is_finite(), "cell size {cell}");
        let mut buckets: HashMap<[i64; 3], Vec<u32>, BuildHasherDefault<CellHasher>> = HashMap::default();
        for (i, &p) in points.iter().enumerate() {
            buckets.entry(key(p, cell)).or_default().push(i as u32);
        }
        PointIndex { points, cell, buckets }
    }

    /// The nearest point within `max_r` \[m\] of `p` and its distance
    /// (ties go to the lower index, so the answer does not depend on hashing).
    pub fn nearest(&self, p: DVec3, max_r: f64) -> Option<(u32, f64)> {
        let c = key(p, self.cell);
        let mut best: Option<(u32, f64)> = None;
        let shells = (max_r / self.cell).ceil().min(1e6) as i64 + 1;
        for s in 0..=shells {
            // Every point of shell s + 1 is at least s cells away.
            if let Some((_, d)) = best {
                if d <= (s - 1).max(0) as f64 * self.cell {
                    break;
                }
            }
            for_shell(c, s, |k| {
                if let Some(ids) = self.buckets.get(&k) {
                    for &i in ids {
                        let d = self.points[i as usize].distance(p);
                        let better = match best {
                            None => true,
                            Some((j, bd)) => d < bd || (d == bd && i < j),
                        };
                        if better && d <= max_r {
                            best = Some((i, d));
                        }
                    }
                }
            });
        }
        best
    }

    /// Every point within `r` \[m\] of `p`, in index order.
    pub fn within(&self, p: DVec3, r: f64) -> Vec<u32> {
        let c = key(p, self.cell);
        let n = (r / self.cell).ceil() as i64;
        let mut out = Vec::new();
        for i in -n..=n {
            for j in -n..=n {
                for k in -n..=n {
                    if let Some(ids) = self.buckets.get(&[c[0] + i, c[1] + j, c[2] + k]) {
                        out.extend(ids.iter().copied().filter(|&q| self.points[q as usize].distance(p) <= r));
                    }
                }
            }
        }
        out.sort_unstable();
        out
    }
}

fn key(p: DVec3, cell: f64) -> [i64; 3] {
    let q = (p / cell).floor();
    [q.x as i64, q.y as i64, q.z as i64]
}

/// Calls `f` for every cell on the surface of the cube of half-width `s` around `c`.
fn for_shell(c: [i64; 3], s: i64, mut f: impl FnMut([i64; 3])) {
    for i in -s..=s {
        for j in -s..=s {
            let on_side = i.abs() == s || j.abs() == s;
            let ks: Vec<i64> = if on_side { (-s..=s).collect() } else { vec![-s, s] };
            for k in ks {
                f([c[0] + i, c[1] + j, c[2] + k]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_and_within_agree_with_brute_force() {
        let pts: Vec<DVec3> = (0..500)
            .map(|i| {
                let x = (i as f64 * 0.618_033_988_7).fract();
                let y = (i as f64 * 0.414_213_562_3).fract();
                let z = (i as f64 * 0.732_050_807_5).fract();
                DVec3::new(x, y, z)
            })
            .collect();
        let idx = PointIndex::new(&pts, 0.07);
        for q in 0..50 {
            let p = DVec3::new(q as f64 * 0.021, 0.5 - q as f64 * 0.01, 0.3);
            let brute = pts
                .iter()
                .enumerate()
                .map(|(i, x)| (i as u32, x.distance(p)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap();
            assert_eq!(idx.nearest(p, 10.0).unwrap().0, brute.0);
            let mut w: Vec<u32> = (0..pts.len() as u32).filter(|&i| pts[i as usize].distance(p) <= 0.15).collect();
            w.sort_unstable();
            assert_eq!(idx.within(p, 0.15), w);
        }
        assert!(idx.nearest(DVec3::splat(5.0), 1.0).is_none());
    }
}
