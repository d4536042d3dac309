//! Triquadratic Lagrange interpolation on the particle lattice.
//!
//! The weights at a point p are the tensor product of the 1D quadratic
//! Lagrange polynomials through three consecutive lattice nodes per axis,
//! L₀ = (f − 1)(f − 2)/2, L₁ = −f (f − 2), L₂ = f (f − 1)/2 at the
//! coordinate f of p from the first node in spacings (Abramowitz & Stegun,
//! *Handbook of Mathematical Functions*, 1964, 25.2.2). They reproduce
//! every polynomial of degree two in each coordinate exactly, so the
//! interpolation error is O(dx³) against the (dx²/8)·∂²T/∂x² per axis of
//! trilinear weights, and they interpolate: on a lattice plane (line,
//! point) they reduce to the plane's own biquadratic (the line's quadratic,
//! the particle itself). Each axis takes the three nodes centred on the
//! node nearest p; where that block of 27 is not all particles of the body
//! (next to a surface) it shifts by one node per axis, away from the
//! surface, extrapolating at most half a spacing.

use glam::DVec3;

use super::Geometry;

/// 1D quadratic Lagrange weights at `f` [spacings] from the first of
/// three nodes at 0, 1, 2.
fn weights_1d(f: f64) -> [f64; 3] {
    [0.5 * (f - 1.0) * (f - 2.0), -f * (f - 2.0), 0.5 * f * (f - 1.0)]
}

impl Geometry {
    /// Triquadratic interpolation weights at `p` from 27 particles of body
    /// `b` around it: the block centred on the nearest lattice node, else
    /// the nearest block shifted by one node per axis that is all
    /// particles of `b`. None when no such block exists (thin parts, sharp
    /// corners).
    pub(crate) fn triquadratic(&self, p: DVec3, b: u32) -> Option<Vec<(u32, f64)>> {
        let f = (p - self.lattice.origin) / self.lattice.dx - 0.5;
        let f = [f.x, f.y, f.z];
        let near = f.map(|x| x.round() as i64);
        // Per axis, the first node of each candidate block (centred first,
        // then shifted towards p's side, then away from it).
        let firsts = |a: usize| -> [i64; 3] {
            let c = near[a] - 1;
            if f[a] >= near[a] as f64 {
                [c, c + 1, c - 1]
            } else {
                [c, c - 1, c + 1]
            }
        };
        let (fx, fy, fz) = (firsts(0), firsts(1), firsts(2));
        let mut blocks: Vec<([i64; 3], usize)> = Vec::with_capacity(27);
        for (i, &x) in fx.iter().enumerate() {
            for (j, &y) in fy.iter().enumerate() {
                for (k, &z) in fz.iter().enumerate() {
                    blocks.push(([x, y, z], (i > 0) as usize + (j > 0) as usize + (k > 0) as usize));
                }
            }
        }
        // Fewest shifted axes first; stable, so the centred side first.
        blocks.sort_by_key(|x| x.1);
        'block: for (first, _) in blocks {
            let mut ids = [0u32; 27];
            for (n, id) in ids.iter_mut().enumerate() {
                let c = [first[0] + (n % 3) as i64, first[1] + ((n / 3) % 3) as i64, first[2] + (n / 9) as i64];
                match self.lattice.particle_at(c) {
                    Some(j) if self.body[j as usize] == b => *id = j,
                    _ => continue 'block,
                }
            }
            let w = [0, 1, 2].map(|a| weights_1d(f[a] - first[a] as f64));
            let out: Vec<(u32, f64)> = ids
                .iter()
                .enumerate()
                .map(|(n, &j)| (j, w[0][n % 3] * w[1][(n / 3) % 3] * w[2][n / 9]))
                .filter(|x| x.1 != 0.0)
                .collect();
            return Some(out);
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::mls::tests::sphere;

    #[test]
    fn reproduces_triquadratics_inside_and_next_to_a_curved_wall() {
        let g = sphere();
        // Degree two in each coordinate, with every cross term.
        let f = |x: DVec3| {
            1.0 + 2.0 * x.x - 3.0 * x.y + x.z + 40.0 * x.x * x.x - 7.0 * x.y * x.z
                + 11.0 * x.z * x.z
                + 300.0 * x.x * x.x * x.y * x.y * x.z * x.z
                + 90.0 * x.x * x.y * x.z
        };
        let mut shifted = 0;
        for k in 0..60 {
            let th = 0.37 * k as f64;
            let ph = 0.11 * k as f64;
            let n = DVec3::new(th.cos() * ph.sin(), th.sin() * ph.sin(), ph.cos());
            // Deep inside, and 1.5 and 0.8 spacings inside the surface, where
            // the centred block may reach beyond it.
            for depth in [0.05, 0.015, 0.008] {
                let p = n * (0.1 - depth);
                let w = g.triquadratic(p, 0).expect("a block of particles");
                let sum: f64 = w.iter().map(|x| x.1).sum();
                let v: f64 = w.iter().map(|&(j, c)| c * f(g.position[j as usize])).sum();
                // Round-off of 27 products of weights below 2 with values below 2.
                assert!((sum - 1.0).abs() < 1e-13 && (v - f(p)).abs() < 1e-12, "{k} {depth}: {v} vs {}", f(p));
                // The centred block's outermost node along the axis of n's
                // largest component lies outside the body: the block shifted.
                let a = (0..3).max_by(|&x, &y| n[x].abs().total_cmp(&n[y].abs())).unwrap();
                let mut c = g.lattice.cell_of(p);
                let f = (p[a] - g.lattice.origin[a]) / 0.01 - 0.5;
                c[a] = f.round() as i64 + n[a].signum() as i64;
                shifted += g.lattice.particle_at(c).is_none() as usize;
            }
        }
        assert!(shifted > 0, "no point next to the surface needed a shifted block");
    }

    #[test]
    fn interpolates_on_lattice_points_and_lines() {
        let g = sphere();
        let j = 123;
        let x = g.position[j];
        assert_eq!(g.triquadratic(x, 0), Some(vec![(j as u32, 1.0)]));
        // Half-way between two particles along x: only that line's nodes.
        let w = g.triquadratic(x + DVec3::X * 0.005, 0).unwrap();
        assert!(w.iter().all(|&(i, _)| {
            let d = g.position[i as usize] - x;
            d.y.abs() < 1e-12 && d.z.abs() < 1e-12
        }));
        assert_eq!(w.len(), 3);
    }
}
