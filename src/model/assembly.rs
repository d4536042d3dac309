//! Assembly of the sparse closure part of the operator.
//!
//! Contributions come in two kinds: pair rows (the pair corrections
//! of contacts and gaps) and ghost-point closures K += Σ_i (G_i/2) v_i v_iᵀ
//! ([`super::boundary`]). A closure is kept whole until the end, and each
//! row is then gathered from the closures that touch it, in parallel over
//! rows. Every (row, column) entry is the sum of its contributions in one
//! fixed order (pair rows first, then the closures in ghost-point
//! order, each in the order of its own expansion), so the operator's bits
//! depend on neither the thread count nor the split of the work; no list
//! of every contribution (a few per ghost pair) is ever built.

use rayon::prelude::*;

use super::Operator;

/// One ghost point's closure: pairs (particle i, conductance G_i [W/K]),
/// stencil φ (particle j, weight w_j [-]) and sign s of v_i = e_i + s φ.
struct Closure {
    pairs: Vec<(u32, f64)>,
    phi: Vec<(u32, f64)>,
    sign: f64,
}

impl Closure {
    /// Contributions (column, v) of K_rk += v to row `r`, in the order of
    /// the expansion: for each pair (i, G), K_ii += G/2 and, for each
    /// (j, w) of φ, K_ij and K_ji += (G/2) s w; then K_jk += (ΣG/2) w_j w_k.
    fn row(&self, r: u32, out: &mut Vec<(u32, f64)>) {
        let s = self.sign;
        if !self.phi.iter().any(|x| x.0 == r) {
            // A pair particle only: its own pair's terms (pairs come
            // sorted by particle from the ghost points).
            let found = match self.pairs.binary_search_by_key(&r, |x| x.0) {
                Ok(k) => Some(k),
                Err(_) => self.pairs.iter().position(|x| x.0 == r),
            };
            if let Some(g) = found.map(|k| self.pairs[k].1) {
                out.push((r, 0.5 * g));
                out.extend(self.phi.iter().map(|&(j, w)| (j, 0.5 * g * s * w)));
            }
            return;
        }
        for &(i, g) in &self.pairs {
            if i == r {
                out.push((r, 0.5 * g));
            }
            for &(j, w) in &self.phi {
                if i == r {
                    out.push((j, 0.5 * g * s * w));
                }
                if j == r {
                    out.push((i, 0.5 * g * s * w));
                }
            }
        }
        let total: f64 = self.pairs.iter().map(|x| x.1).sum();
        for &(j, wj) in &self.phi {
            if j == r {
                out.extend(self.phi.iter().map(|&(k, wk)| (k, 0.5 * total * wj * wk)));
            }
        }
    }
}

/// Accumulates the symmetric closure operator.
pub(crate) struct Assembler {
    n: usize,
    /// Pair rows (i, j, Δ) of K_ii += Δ, K_ij −= Δ, in the order added (each
    /// pair's two rows together).
    pairs: Vec<(u32, u32, f64)>,
    closures: Vec<Closure>,
}

/// Rows gathered per parallel task.
const ROWS_PER_TASK: usize = 1024;

impl Assembler {
    /// An empty operator on n particles.
    pub(crate) fn new(n: usize) -> Self {
        Assembler { n, pairs: Vec::new(), closures: Vec::new() }
    }

    /// A conduction pair's change, both of its rows: K_ii += Δ, K_ij −= Δ,
    /// K_jj += Δ, K_ji −= Δ (symmetric, zero row sums).
    pub(crate) fn pair(&mut self, i: u32, j: u32, delta: f64) {
        self.pairs.extend([(i, j, delta), (j, i, delta)]);
    }

    /// The closures of one ghost point: K += Σ_i (G_i/2) v_i v_iᵀ over its
    /// pairs (i, G_i), with v_i = e_i + s φ (s = −1 mirror, +1 antisymmetric
    /// image).
    pub(crate) fn ghost(&mut self, pairs: Vec<(u32, f64)>, phi: Vec<(u32, f64)>, sign: f64) {
        self.closures.push(Closure { pairs, phi, sign });
    }

    /// The closure CSR with its diagonal and row sums (the conduction part
    /// of the operator is added by [`Operator::finish_conduction`]): row by
    /// row, the contributions in the order of the module docs, stably
    /// sorted by column and summed.
    pub(crate) fn finish(self) -> Operator {
        let n = self.n;
        let pairs = Buckets::new(n, self.pairs.iter().map(|&(i, j, d)| (i, (j, d))));
        let touched = Buckets::new(
            n,
            self.closures
                .iter()
                .enumerate()
                .flat_map(|(c, cl)| cl.pairs.iter().chain(&cl.phi).map(move |x| (x.0, c as u32))),
        );
        let blocks: Vec<Block> = (0..n.div_ceil(ROWS_PER_TASK))
            .into_par_iter()
            .map(|b| {
                let mut block = Block::default();
                let (mut buf, mut merged) = (Vec::new(), Vec::new());
                for r in b * ROWS_PER_TASK..((b + 1) * ROWS_PER_TASK).min(n) {
                    buf.clear();
                    for &(j, d) in pairs.row(r) {
                        buf.extend([(r as u32, d), (j, -d)]);
                    }
                    let paired = buf.len();
                    let mut last = None;
                    for &k in touched.row(r) {
                        // A particle both a pair and in φ of one closure lists it twice.
                        if last != Some(k) {
                            self.closures[k as usize].row(r as u32, &mut buf);
                            last = Some(k);
                        }
                    }
                    block.push_row(r as u32, &buf, paired, &mut merged);
                }
                block
            })
            .collect();
        let mut op = Operator { row_ptr: Vec::with_capacity(n + 1), ..Default::default() };
        op.row_ptr.push(0);
        op.diag.reserve(n);
        op.excess.reserve(n);
        for b in blocks {
            for len in b.len {
                op.row_ptr.push(op.row_ptr.last().expect("one start") + len);
            }
            op.diag.extend(b.diag);
            op.excess.extend(b.excess);
            op.col.extend(b.col);
            op.val.extend(b.val);
        }
        op
    }
}

/// Items bucketed by row, each row's items in the order they came (a
/// counting sort).
pub(crate) struct Buckets<T> {
    start: Vec<usize>,
    items: Vec<T>,
}

impl<T: Copy + Default> Buckets<T> {
    /// The `items` (row, item) in `n` rows.
    pub(crate) fn new(n: usize, items: impl Iterator<Item = (u32, T)> + Clone) -> Self {
        let mut start = vec![0usize; n + 1];
        for (r, _) in items.clone() {
            start[r as usize + 1] += 1;
        }
        for r in 0..n {
            start[r + 1] += start[r];
        }
        let mut next = start.clone();
        let mut out = vec![T::default(); start[n]];
        for (r, t) in items {
            out[next[r as usize]] = t;
            next[r as usize] += 1;
        }
        Buckets { start, items: out }
    }

    /// Row `r`'s items.
    pub(crate) fn row(&self, r: usize) -> &[T] {
        &self.items[self.start[r]..self.start[r + 1]]
    }
}

/// Merged rows of a run of consecutive rows.
#[derive(Default)]
struct Block {
    diag: Vec<f64>,
    excess: Vec<f64>,
    len: Vec<usize>,
    col: Vec<u32>,
    val: Vec<f64>,
}

impl Block {
    /// Row r from its contributions (column, v) of K_rk += v in order: the
    /// diagonal and the row sum summed in that order, the off-diagonal
    /// entries L_rk = −K_rk merged per column in that order. The first
    /// `paired` contributions are pair rows (Δ, −Δ), which add nothing to
    /// the row sum: it is left out of their rounding, so that a row without
    /// fixed temperatures sums to exactly zero.
    fn push_row(&mut self, r: u32, buf: &[(u32, f64)], paired: usize, merged: &mut Vec<(u32, f64)>) {
        let (mut diag, mut excess) = (0.0, 0.0);
        for (q, &(k, v)) in buf.iter().enumerate() {
            if k == r {
                diag += v;
            }
            if q >= paired {
                excess += v;
            }
        }
        self.diag.push(diag);
        self.excess.push(excess);
        // Each column's contributions summed in their order (the few
        // columns of a row are searched from the latest), then the columns
        // sorted.
        merged.clear();
        for &(k, v) in buf.iter().filter(|x| x.0 != r) {
            match merged.iter_mut().rev().find(|m| m.0 == k) {
                Some(m) => m.1 += -v,
                None => merged.push((k, -v)),
            }
        }
        merged.sort_unstable_by_key(|m| m.0);
        let before = self.col.len();
        self.col.extend(merged.iter().map(|m| m.0));
        self.val.extend(merged.iter().map(|m| m.1));
        self.len.push(self.col.len() - before);
    }
}

impl Operator {
    /// Adds the conduction pairs' share of the diagonal and of the
    /// Gershgorin sums, with conduction and closure entries of a row merged.
    pub(crate) fn finish_conduction(&mut self) {
        /// Rows per parallel task [-].
        const ROWS: usize = 1024;
        let n = self.cell.len();
        let (mut diag, mut off) = (vec![0.0; n], vec![0.0; n]);
        diag.par_chunks_mut(ROWS).zip(off.par_chunks_mut(ROWS)).enumerate().for_each(|(c, (d, o))| {
            // A row without closure entries that continues the run of the
            // row before (`Operator::run`) has its neighbours shifted by one,
            // with the same weights and conductivities in the same order:
            // its sums are the same numbers.
            let mut prev: Option<(f64, f64)> = None;
            for (q, (d, o)) in d.iter_mut().zip(o.iter_mut()).enumerate() {
                let i = c * ROWS + q;
                let plain = self.row_ptr[i] == self.row_ptr[i + 1];
                let continues = q > 0 && self.run.get(i - 1).is_some_and(|&r| r > 1);
                let (cond, sum) = match prev {
                    Some(p) if plain && continues => p,
                    _ => self.conduction_sums(i),
                };
                prev = plain.then_some((cond, sum));
                (*d, *o) = (self.diag[i] + cond, sum);
            }
        });
        self.diag = diag;
        self.offdiag_abs = off;
    }

    /// Row i's conduction sum Σ g and its Gershgorin sum Σ_{j≠i} |K_ij|.
    fn conduction_sums(&self, i: usize) -> (f64, f64) {
        // The closure columns of a row are sorted and unique
        // (Assembler::finish), the conduction neighbours unique: a
        // neighbour's entry meets at most one closure entry, found by
        // bisection, and a row without closure entries (the bulk) is summed
        // without building it.
        let (lo, hi) = (self.row_ptr[i], self.row_ptr[i + 1]);
        let cols = &self.col[lo..hi];
        let mut met = vec![false; cols.len()];
        let (mut cond, mut off) = (0.0, 0.0);
        for (j, g) in self.neighbours(i) {
            cond += g;
            off += match cols.binary_search(&(j as u32)) {
                Ok(k) => {
                    met[k] = true;
                    (g + self.val[lo + k]).abs()
                }
                Err(_) => g.abs(),
            };
        }
        off += met.iter().zip(&self.val[lo..hi]).filter(|(m, _)| !**m).map(|(_, v)| v.abs()).sum::<f64>();
        (cond, off)
    }
}
