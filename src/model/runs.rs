//! Runs of rows: particles whose lattice neighbourhoods are the same up to a
//! shift along x, so that a backend can evaluate their conduction rows
//! together, with the rows as lanes.
//!
//! Particles are numbered in lattice-cell order (x fastest), so two occupied
//! cells next to each other along x hold consecutive particles. Particle i
//! continues the run of particle i − 1 when it sits in the next cell and no
//! cell of its support changes occupancy from its x-neighbour (for every
//! offset o, cells c_i + o and c_i + o − 1 are both empty or both occupied),
//! so that along a run grid[c_first + q + o] = grid[c_first + o] + q where
//! the offset is occupied, and every row of the run has the same empty
//! offsets. A row whose support holds another material is in no run.

use rayon::prelude::*;

use crate::geometry::{Lattice, EMPTY};

/// From each particle i, the length (at most 255) of its run: the particles
/// i, i + 1, … that each continue the run of the one before (see the module
/// docs); 0 where i's support holds another material.
///
/// `cell` is each particle's linear cell, `material` its material index, and
/// `reach` the largest component of a support offset [cells]. The test is
/// over the box of half-width `reach` around each cell (a box filter,
/// linear in the cells), which holds the support: a run is never wrong, and
/// it ends at most a few rows early beside a curved surface.
pub(crate) fn lattice_runs(lattice: &Lattice, cell: &[u32], material: &[u32], reach: i64) -> Vec<u8> {
    let occupant = lattice.occupancy();
    let occupied = |c: usize| occupant[c] != EMPTY;
    // Whether a cell's occupancy differs from its x-neighbour's.
    let edge: Vec<bool> =
        (0..occupant.len()).into_par_iter().map(|c| c > 0 && occupied(c) != occupied(c - 1)).collect();
    let edge = lattice.box_filter(edge, reach, |a, b| a || b);
    // The least and the greatest material in each cell's box.
    let uniform: Vec<bool> = if material.iter().all(|&m| m == material[0]) {
        vec![true; cell.len()]
    } else {
        let span: Vec<(u32, u32)> = occupant
            .par_iter()
            .map(|&j| if j == EMPTY { (u32::MAX, 0) } else { (material[j as usize], material[j as usize]) })
            .collect();
        let span = lattice.box_filter(span, reach, |a, b| (a.0.min(b.0), a.1.max(b.1)));
        cell.par_iter().zip(material).map(|(&c, &m)| span[c as usize] == (m, m)).collect()
    };
    let n = cell.len();
    let mut run = vec![0u8; n];
    for i in (0..n).rev() {
        if uniform[i] {
            let follows = i + 1 < n && uniform[i + 1] && cell[i + 1] == cell[i] + 1 && !edge[cell[i + 1] as usize];
            run[i] = if follows { run[i + 1].saturating_add(1) } else { 1 };
        }
    }
    run
}

#[cfg(test)]
mod tests {
    use crate::geometry::{Geometry, EMPTY};
    use crate::scene::Scene;

    /// On a sphere and a box of two materials in contact, every run is what
    /// it claims: each row of it has the first row's neighbours shifted by
    /// its place in the run, empty where the first's are empty, all of its
    /// own material. And runs cover most of the particles.
    #[test]
    fn runs_are_rows_whose_neighbours_lie_alike() {
        let text = "[numerics]\nspacing = 0.02\n\
             [[material]]\nname='a'\ndensity=1.0\nspecific_heat=1.0\nconductivity=2.0\n\
             [[material]]\nname='b'\ndensity=1.0\nspecific_heat=1.0\nconductivity=5.0\n\
             [[body]]\nname='box'\nmaterial='a'\ninitial_temperature=300.0\nshape = { type = 'box', min = [-0.3, -0.3, -0.5], max = [0.3, 0.3, -0.1] }\n\
             [[body]]\nname='s'\nmaterial='b'\ninitial_temperature=300.0\nshape = { type = 'sphere', center = [0.0, 0.0, 0.0], radius = 0.2 }\n";
        let s = Scene::parse(text, std::path::Path::new(".")).unwrap();
        let g = Geometry::build(&s.setup()).unwrap();
        let m = crate::model::Model::build(&s.setup(), &g).unwrap();
        let op = &m.op;
        let at = |i: usize, o: i32| op.grid[(op.cell[i] as i64 + o as i64) as usize];
        for i in 0..m.len() {
            let len = op.run[i] as usize;
            for q in 0..len {
                assert_eq!(
                    op.cell[i + q],
                    op.cell[i] + q as u32,
                    "run of {i}: particle {} is not the next cell",
                    i + q
                );
                for &o in &op.offsets {
                    let (first, here) = (at(i, o), at(i + q, o));
                    if first == EMPTY {
                        assert_eq!(here, EMPTY, "run of {i}: offset {o} of row {} is occupied", i + q);
                    } else {
                        assert_eq!(here, first + q as u32, "run of {i}: offset {o} of row {}", i + q);
                        assert_eq!(op.material[here as usize], op.material[i + q], "run of {i}: another material");
                    }
                }
            }
        }
        // Runs end at x-faces and material joints only; most rows of these
        // bodies (16 to 30 particles across) are in runs longer than one.
        let long = (0..m.len()).filter(|&i| op.run[i] > 1).count();
        assert!(long * 10 > m.len() * 6, "{long} of {} rows in runs longer than one", m.len());
    }
}
