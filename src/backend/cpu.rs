//! The CPU reference backend (rayon), generic over the storage precision.
//!
//! Temperatures are stored relative to the model's reference temperature as
//! a compensated pair (hi + lo, Kahan 1965): an f32 state keeps increments
//! far below its ulp, so 300 K + 1e-6 K is not lost. Dot products and the
//! energy audit accumulate in f64.

use rayon::prelude::*;

use super::{Backend, Cancel, ReadoutId, Real, Rkl2Stages, Slot, SolveReport};
use crate::error::{CalorError, Result};
use crate::geometry::EMPTY;
use crate::model::{jacobi_inverse, FoldedLoad, Model, Readout};
use crate::scene::Precision;

fn conv<R: Real>(v: &[f64]) -> Vec<R> {
    v.iter().map(|&x| R::from_f64(x)).collect()
}

/// Rows per parallel task of the operator's application [-].
const APPLY_CHUNK: usize = 512;

/// Terms per parallel part of a sum [-].
const SUM_CHUNK: usize = 4096;

/// `part` of each range of `SUM_CHUNK` consecutive indices below `n`, in
/// parallel, returned in index order: the parts of a sum whose order is
/// fixed by `n` alone.
fn parts<T: Send>(n: usize, part: impl Fn(std::ops::Range<usize>) -> T + Sync) -> Vec<T> {
    (0..n.div_ceil(SUM_CHUNK)).into_par_iter().map(|c| part(c * SUM_CHUNK..((c + 1) * SUM_CHUNK).min(n))).collect()
}

/// Σ_{i < n} f(i) in f64, in an order fixed by n alone: the [`parts`] summed
/// in order. rayon's own `sum` splits where threads steal work, so its
/// rounding, and with it the heat in and the CG iterates, would change from
/// run to run.
fn ordered_sum(n: usize, f: impl Fn(usize) -> f64 + Sync) -> f64 {
    parts(n, |r| r.map(&f).sum::<f64>()).iter().sum()
}

/// (hi, lo) + d with compensation (Kahan 1965): the new (hi, lo).
#[inline(always)]
fn compensated<R: Real>(h: R, l: R, d: R) -> (R, R) {
    let y = d.sub(l);
    let t = h.add(y);
    (t, t.sub(h).sub(y))
}

/// The CPU backend.
pub(crate) struct CpuBackend<R: Real> {
    grid: Vec<u32>,
    cell: Vec<u32>,
    offsets: Vec<i32>,
    weights: Vec<R>,
    material: Vec<u32>,
    pair_k: Vec<R>,
    materials: usize,
    /// [`crate::model::Operator::run`]: from each particle, how many
    /// particles take the lattice sum of [`Self::block`] together.
    run: Vec<u8>,
    row_ptr: Vec<u32>,
    col: Vec<u32>,
    val: Vec<R>,
    capacity: Vec<f64>,
    /// Volume weights w_i of the energy sums (`Model::volume_weight`).
    volume_weight: Vec<u32>,
    cap_r: Vec<R>,
    inv_cap: Vec<R>,
    theta_origin: f64,
    theta0: Vec<f64>,
    /// Power in θ form [W], in the precision of the state.
    power: Vec<R>,
    /// d + D [W/K].
    sink: Vec<R>,
    /// Whether any sink is non-zero (else the boundary power is Σ power).
    has_sink: bool,
    /// Σ power in f64, in the order of [`ordered_sum`].
    power_sum: f64,
    /// M⁻¹ dp/dt [K/s²] and Σ dp/dt [W/s] within RKL2 steps
    /// ([`Backend::set_power_rate`]); `None` for a constant power.
    power_rate: Option<(Vec<R>, f64)>,
    /// K_ii + D_i [W/K] (the Jacobi diagonal's).
    diagonal: Vec<f64>,
    hi: Vec<R>,
    lo: Vec<R>,
    rate: Vec<R>,
    /// The spare low half of the state, which each explicit step writes whole.
    spare: Vec<R>,
    readouts: Vec<Readout>,
    checkpoint: [Option<(Vec<R>, Vec<R>)>; 2],
}

impl<R: Real> CpuBackend<R> {
    /// Uploads a model (with its current load).
    pub(crate) fn new(model: &Model) -> Self {
        let op = &model.op;
        let n = model.len();
        let theta0 = model.theta0();
        let mut b = CpuBackend {
            grid: op.grid.clone(),
            cell: op.cell.clone(),
            offsets: op.offsets.clone(),
            weights: conv(&op.weights),
            material: op.material.clone(),
            pair_k: conv(&op.pair_k),
            materials: op.materials,
            run: op.run.clone(),
            row_ptr: op.row_ptr.iter().map(|&x| x as u32).collect(),
            col: op.col.clone(),
            val: conv(&op.val),
            capacity: model.capacity.clone(),
            volume_weight: model.volume_weight.clone(),
            cap_r: conv(&model.capacity),
            inv_cap: model.capacity.iter().map(|&c| R::from_f64(1.0 / c)).collect(),
            theta_origin: model.theta_origin,
            hi: conv(&theta0),
            lo: theta0.iter().map(|&t| R::from_f64(t - R::from_f64(t).to_f64())).collect(),
            theta0,
            power: vec![R::default(); n],
            sink: vec![R::default(); n],
            has_sink: false,
            power_sum: 0.0,
            power_rate: None,
            diagonal: vec![0.0; n],
            rate: vec![R::default(); n],
            spare: vec![R::default(); n],
            readouts: Vec::new(),
            checkpoint: [None, None],
        };
        b.set_load(&model.fold());
        b
    }

    /// y = (K + D) x over state-precision vectors, in split form (see
    /// [`crate::model::Operator`]): lattice conduction, then the closure rows.
    fn apply(&self, x: &[R], y: &mut [R]) {
        // Rows in chunks, each a plain loop: the per-row work is then one
        // inlined loop body rather than a closure call per row (measured
        // 1.6–1.9× faster on 10⁵ particles in f32). Each row’s arithmetic is
        // the same whatever the chunking, so results are bit-identical for
        // any thread count.
        y.par_chunks_mut(APPLY_CHUNK).enumerate().for_each(|(c, rows)| self.rows(c * APPLY_CHUNK, x, rows));
    }

    /// out[q] = row first + q of (K + D) x: runs by [`Self::block`],
    /// the other rows one by one ([`Self::row`]), with the same bits.
    #[inline(always)]
    fn rows(&self, first: usize, x: &[R], out: &mut [R]) {
        let mut q = 0;
        while q < out.len() {
            let i = first + q;
            let len = (self.run[i] as usize).min(out.len() - q);
            if len > 1 {
                self.block(i, x, &mut out[q..q + len]);
                q += len;
            } else {
                out[q] = self.row(i, x);
                q += 1;
            }
        }
    }

    /// Rows first..first + out.len() of (K + D) x, a run ([`crate::model::Operator::run`]):
    /// a support offset o of row first + q holds particle grid[cell_first +
    /// o] + q, of the row's material, or is empty for every row, so the
    /// lattice sum runs over offsets with the rows as lanes (contiguous reads
    /// the compiler vectorises, one occupancy test per offset for all rows).
    /// Per lane the terms are those of [`Self::row`] in its order, so the
    /// bits are the same.
    #[inline(always)]
    fn block(&self, first: usize, x: &[R], out: &mut [R]) {
        let len = out.len();
        let c = self.cell[first] as i64;
        let xs = &x[first..first + len];
        let single = self.materials == 1;
        let m = self.material[first] as usize;
        let k = self.pair_k[m * self.materials + m];
        if single {
            out.fill(R::default());
        } else {
            for ((a, &xi), &d) in out.iter_mut().zip(xs).zip(&self.sink[first..first + len]) {
                *a = d.mul(xi);
            }
        }
        for (&o, &w) in self.offsets.iter().zip(&self.weights) {
            let j = self.grid[(c + o as i64) as usize];
            if j == EMPTY {
                continue;
            }
            let j = j as usize;
            let wk = if single { w } else { w.mul(k) };
            for ((a, &xi), &xj) in out.iter_mut().zip(xs).zip(&x[j..j + len]) {
                *a = a.add(wk.mul(xi.sub(xj)));
            }
        }
        for (q, a) in out.iter_mut().enumerate() {
            let i = first + q;
            let s = if single { self.sink[i].mul(xs[q]).add(k.mul(*a)) } else { *a };
            *a = self.closure(i, x, s);
        }
    }

    /// Row i of (K + D) x.
    #[inline(always)]
    fn row(&self, i: usize, x: &[R]) -> R {
        let xi = x[i];
        let c = self.cell[i] as i64;
        let mut s = self.sink[i].mul(xi);
        if self.materials == 1 {
            let k = self.pair_k[0];
            let mut c_sum = R::default();
            for (&o, &w) in self.offsets.iter().zip(&self.weights) {
                let j = self.grid[(c + o as i64) as usize];
                if j != EMPTY {
                    c_sum = c_sum.add(w.mul(xi.sub(x[j as usize])));
                }
            }
            s = s.add(k.mul(c_sum));
        } else {
            let mi = self.material[i] as usize * self.materials;
            for (&o, &w) in self.offsets.iter().zip(&self.weights) {
                let j = self.grid[(c + o as i64) as usize];
                if j != EMPTY {
                    let k = self.pair_k[mi + self.material[j as usize] as usize];
                    s = s.add(w.mul(k).mul(xi.sub(x[j as usize])));
                }
            }
        }
        self.closure(i, x, s)
    }

    /// s + row i's closure terms Σ_k L_ik (x_i − x_k), in column order.
    #[inline(always)]
    fn closure(&self, i: usize, x: &[R], mut s: R) -> R {
        let xi = x[i];
        for k in self.row_ptr[i] as usize..self.row_ptr[i + 1] as usize {
            s = s.add(self.val[k].mul(xi.sub(x[self.col[k] as usize])));
        }
        s
    }

    /// rate = f − (K + D) T at the current state, in θ form.
    fn compute_rate(&mut self) {
        let mut rate = std::mem::take(&mut self.rate);
        self.apply(&self.hi, &mut rate);
        rate.par_iter_mut().zip(&self.power).for_each(|(r, &p)| *r = p.sub(*r));
        self.rate = rate;
    }

    /// Boundary and source power at state x (+ `extra` θ-weighted increment) [W], f64.
    fn boundary_power(&self, dx: Option<(&[R], f64)>) -> f64 {
        if !self.has_sink {
            // The same terms, in the same order, with s θ = 0.
            return self.power_sum;
        }
        ordered_sum(self.hi.len(), |i| {
            let mut th = self.hi[i].to_f64() + self.lo[i].to_f64();
            if let Some((d, w)) = dx {
                th += w * d[i].to_f64();
            }
            self.power[i].to_f64() - self.sink[i].to_f64() * th
        })
    }

    /// Adds increments with compensation: hi + lo += delta.
    fn add_increment(&mut self, delta: &[R]) {
        self.hi.par_iter_mut().zip(self.lo.par_iter_mut()).zip(delta).for_each(|((h, l), &d)| {
            (*h, *l) = compensated(*h, *l, d);
        });
    }

    fn dot(a: &[R], b: &[R]) -> f64 {
        ordered_sum(a.len(), |i| a[i].to_f64() * b[i].to_f64())
    }
}

impl<R: Real> Backend for CpuBackend<R> {
    fn name(&self) -> &'static str {
        "cpu"
    }
    fn precision(&self) -> Precision {
        R::PRECISION
    }

    fn set_load(&mut self, load: &FoldedLoad) {
        self.sink = conv(&load.sink);
        self.set_power(&load.power);
        self.has_sink = self.sink.iter().any(|s| s.to_f64() != 0.0);
        self.diagonal.clone_from(&load.diagonal);
    }

    fn set_load_rows(&mut self, load: &FoldedLoad, rows: &[u32]) {
        for &i in rows {
            let i = i as usize;
            self.sink[i] = R::from_f64(load.sink[i]);
            self.power[i] = R::from_f64(load.power[i]);
            self.diagonal[i] = load.diagonal[i];
        }
        // A loaded row answers at once; else the whole sink, as `set_load`.
        self.has_sink =
            rows.iter().any(|&i| self.sink[i as usize].to_f64() != 0.0) || self.sink.iter().any(|s| s.to_f64() != 0.0);
        // The whole ordered sum again, as `set_power` takes it: the same
        // bits whichever way the rows arrived.
        self.power_sum = ordered_sum(self.power.len(), |i| self.power[i].to_f64());
    }

    fn set_power(&mut self, power: &[f64]) {
        self.power = conv(power);
        self.power_sum = ordered_sum(self.power.len(), |i| self.power[i].to_f64());
    }

    fn set_power_rate(&mut self, rate: Option<&[f64]>) {
        self.power_rate = rate.map(|r| (super::rate_over_capacity(r, &self.capacity), ordered_sum(r.len(), |i| r[i])));
    }

    fn explicit_steps(&mut self, dt: f64, n: usize, cancel: &Cancel) -> Result<f64> {
        let mut heat = 0.0;
        let dtr = R::from_f64(dt);
        // One pass per step: each row's rate, increment and compensated
        // update, into the spare state; the arithmetic of compute_rate and
        // add_increment, so the same bits.
        let mut new_hi = std::mem::take(&mut self.rate);
        let mut new_lo = std::mem::take(&mut self.spare);
        for _ in 0..n {
            if let Err(e) = cancel.check() {
                self.rate = new_hi;
                self.spare = new_lo;
                return Err(e);
            }
            heat += dt * self.boundary_power(None);
            new_hi.par_chunks_mut(APPLY_CHUNK).zip(new_lo.par_chunks_mut(APPLY_CHUNK)).enumerate().for_each(
                |(c, (hs, ls))| {
                    let mut op = [R::default(); APPLY_CHUNK];
                    let op = &mut op[..hs.len()];
                    self.rows(c * APPLY_CHUNK, &self.hi, op);
                    for (k, ((h, l), &ki)) in hs.iter_mut().zip(ls.iter_mut()).zip(op.iter()).enumerate() {
                        let i = c * APPLY_CHUNK + k;
                        let r = self.power[i].sub(ki);
                        let d = dtr.mul(self.inv_cap[i].mul(r));
                        (*h, *l) = compensated(self.hi[i], self.lo[i], d);
                    }
                },
            );
            std::mem::swap(&mut self.hi, &mut new_hi);
            std::mem::swap(&mut self.lo, &mut new_lo);
        }
        self.rate = new_hi;
        self.spare = new_lo;
        Ok(heat)
    }

    fn rkl2_step(&mut self, dt: f64, c: &Rkl2Stages, cancel: &Cancel) -> Result<f64> {
        cancel.check()?;
        let n = self.hi.len();
        let p0 = self.boundary_power(None);
        self.compute_rate();
        // L(Y₀) = M⁻¹ (f − (K + D) Y₀), then the stages on increments.
        let l0: Vec<R> = self.rate.par_iter().zip(&self.inv_cap).map(|(&r, &m)| m.mul(r)).collect();
        let b0 = R::from_f64(dt * c.base[0]);
        let mut d1: Vec<R> = l0.par_iter().map(|&l| b0.mul(l)).collect();
        let mut d2 = vec![R::default(); n];
        let mut next = vec![R::default(); n];
        // Σ_k h_k S_k with S_k = Σ_i sink_i D_k,i: the state-dependent part of the stages' power.
        let mut sunk = 0.0;
        for k in 1..c.stages() {
            cancel.check()?;
            if self.has_sink {
                sunk += c.heat[k] * ordered_sum(n, |i| self.sink[i].to_f64() * d1[i].to_f64());
            }
            let (mu, nu) = (R::from_f64(c.mu[k]), R::from_f64(c.nu[k]));
            let (mt, base) = (R::from_f64(dt * c.mu_tilde[k]), R::from_f64(dt * c.base[k]));
            // The load at stage state Y_k's time: + μ̃_j τ · c_k τ M⁻¹ dp/dt.
            let rate = self.power_rate.as_ref().map(|(r, _)| (r, R::from_f64(dt * dt * c.mu_tilde[k] * c.time[k])));
            let zero = R::default();
            // The operator's row and the stage's combination in one pass.
            next.par_chunks_mut(APPLY_CHUNK).enumerate().for_each(|(ch, rows)| {
                self.rows(ch * APPLY_CHUNK, &d1, rows);
                for (q, d) in rows.iter_mut().enumerate() {
                    let i = ch * APPLY_CHUNK + q;
                    let g = zero.sub(self.inv_cap[i].mul(*d));
                    *d = mu.mul(d1[i]).add(nu.mul(d2[i])).add(mt.mul(g)).add(base.mul(l0[i]));
                    if let Some((r, e)) = rate {
                        *d = d.add(e.mul(r[i]));
                    }
                }
            });
            std::mem::swap(&mut d2, &mut d1);
            std::mem::swap(&mut d1, &mut next);
        }
        let mut heat = dt * (c.heat.iter().sum::<f64>() * p0 - sunk);
        if let Some((_, sum)) = &self.power_rate {
            // τ Σ_k h_k c_k τ Σ dp/dt: the power's part at the stage times.
            heat += dt * dt * c.mean_time() * sum;
        }
        self.add_increment(&d1);
        Ok(heat)
    }

    fn theta_step(&mut self, dt: f64, theta: f64, tol: f64, max_iter: usize, cancel: &Cancel) -> Result<SolveReport> {
        // (M + θ dt (K + D)) Δ = dt (f − (K + D) Tⁿ), solved for the increment Δ.
        let n = self.hi.len();
        self.compute_rate();
        let tdt = R::from_f64(theta * dt);
        let dtr = R::from_f64(dt);
        let b: Vec<R> = self.rate.par_iter().map(|&r| dtr.mul(r)).collect();
        let precond: Vec<R> = conv(&jacobi_inverse(&self.capacity, &self.diagonal, theta * dt));
        let bnorm = Self::dot(&b, &b).sqrt();
        let mut x = vec![R::default(); n];
        let mut report = SolveReport::default();
        if bnorm > 0.0 {
            let mut r = b.clone();
            let mut z: Vec<R> = r.iter().zip(&precond).map(|(&a, &m)| a.mul(m)).collect();
            let mut p = z.clone();
            let mut rz = Self::dot(&r, &z);
            let mut ap = vec![R::default(); n];
            let mut it = 0;
            let mut res = 1.0;
            while it < max_iter {
                // The state is untouched until the solve ends: leaving here leaves it as it was.
                cancel.check()?;
                self.apply(&p, &mut ap);
                ap.par_iter_mut().zip(&p).zip(&self.cap_r).for_each(|((a, &pi), &c)| *a = c.mul(pi).add(tdt.mul(*a)));
                let pap = Self::dot(&p, &ap);
                if pap <= 0.0 {
                    break;
                }
                let alpha = R::from_f64(rz / pap);
                x.par_iter_mut().zip(&p).for_each(|(xi, &pi)| *xi = xi.add(alpha.mul(pi)));
                r.par_iter_mut().zip(&ap).for_each(|(ri, &a)| *ri = ri.sub(alpha.mul(a)));
                it += 1;
                res = Self::dot(&r, &r).sqrt() / bnorm;
                if res <= tol {
                    break;
                }
                z.par_iter_mut().zip(&r).zip(&precond).for_each(|((zi, &ri), &m)| *zi = ri.mul(m));
                let rz2 = Self::dot(&r, &z);
                let beta = R::from_f64(rz2 / rz);
                rz = rz2;
                p.par_iter_mut().zip(&z).for_each(|(pi, &zi)| *pi = zi.add(beta.mul(*pi)));
            }
            report.iterations = it;
            report.residual = res;
            SolveReport::check(it, res, tol)?;
        }
        report.heat_in = dt * self.boundary_power(Some((&x, theta)));
        self.add_increment(&x);
        Ok(report)
    }

    fn temperature(&self) -> Vec<f64> {
        self.hi.iter().zip(&self.lo).map(|(h, l)| self.theta_origin + h.to_f64() + l.to_f64()).collect()
    }

    fn set_temperature(&mut self, t: &[f64]) {
        for ((h, l), &ti) in self.hi.iter_mut().zip(self.lo.iter_mut()).zip(t) {
            let th = ti - self.theta_origin;
            *h = R::from_f64(th);
            *l = R::from_f64(th - h.to_f64());
        }
    }

    fn add_readout(&mut self, readout: &Readout) -> Result<ReadoutId> {
        if let Some(&p) = readout.particle.iter().find(|&&p| p as usize >= self.hi.len()) {
            return Err(CalorError::Internal { reason: format!("read-out of particle {p} of {}", self.hi.len()) });
        }
        self.readouts.push(readout.clone());
        Ok(ReadoutId(self.readouts.len() - 1))
    }

    fn replace_readout(&mut self, id: ReadoutId, readout: &Readout) -> Result<()> {
        let r = self.add_readout(readout)?;
        self.readouts.swap(id.0, r.0);
        self.readouts.pop();
        Ok(())
    }

    fn readout(&self, id: ReadoutId) -> Result<Vec<f64>> {
        let r =
            self.readouts.get(id.0).ok_or_else(|| CalorError::Internal { reason: format!("no read-out {id:?}") })?;
        Ok((0..r.rows())
            .map(|row| {
                (r.ptr[row] as usize..r.ptr[row + 1] as usize)
                    .map(|k| {
                        let i = r.particle[k] as usize;
                        r.weight[k] * (self.hi[i].to_f64() + self.lo[i].to_f64())
                    })
                    .sum()
            })
            .collect())
    }

    fn theta_sums(&self) -> Vec<f64> {
        let nm = self.materials;
        let chunks = parts(self.hi.len(), |r| {
            let mut acc = vec![0.0; nm];
            for i in r {
                acc[self.material[i] as usize] +=
                    self.volume_weight[i] as f64 * ((self.hi[i].to_f64() - self.theta0[i]) + self.lo[i].to_f64());
            }
            acc
        });
        let mut total = vec![0.0; nm];
        for p in chunks {
            total.iter_mut().zip(p).for_each(|(x, y)| *x += y);
        }
        total
    }

    fn save_checkpoint(&mut self, slot: Slot) {
        match &mut self.checkpoint[slot.index()] {
            Some((h, l)) => {
                h.clone_from(&self.hi);
                l.clone_from(&self.lo);
            }
            none => *none = Some((self.hi.clone(), self.lo.clone())),
        }
    }

    fn restore_checkpoint(&mut self, slot: Slot) -> bool {
        match &self.checkpoint[slot.index()] {
            Some((h, l)) => {
                self.hi.clone_from(h);
                self.lo.clone_from(l);
                true
            }
            None => false,
        }
    }

    fn readback_bytes(&self) -> u64 {
        0
    }

    fn raw_state(&self) -> (String, Vec<u8>) {
        let mut bytes = Vec::with_capacity(2 * self.hi.len() * std::mem::size_of::<R>());
        bytes.extend_from_slice(bytemuck::cast_slice(&self.hi));
        bytes.extend_from_slice(bytemuck::cast_slice(&self.lo));
        (format!("cpu-{}-compensated", R::PRECISION), bytes)
    }

    fn set_raw_state(&mut self, layout: &str, bytes: &[u8]) -> bool {
        let n = self.hi.len() * std::mem::size_of::<R>();
        if layout != self.raw_state().0 || bytes.len() != 2 * n {
            return false;
        }
        self.hi = bytemuck::pod_collect_to_vec(&bytes[..n]);
        self.lo = bytemuck::pod_collect_to_vec(&bytes[n..]);
        true
    }

    fn memory_bytes(&self) -> usize {
        let r = std::mem::size_of::<R>();
        let n = self.hi.len();
        let ck = self.checkpoint.iter().flatten().count() * 2 * n * r;
        let bulk = crate::geometry::cost::bulk_bytes(R::PRECISION, n as u64, self.grid.len() as u64) as usize;
        bulk + self.col.len() * (4 + r) + self.row_ptr.len() * 4 + self.run.len() + ck + self.spare.len() * r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Geometry;
    use crate::scene::Scene;

    /// The runs of rows give the bits of the row-by-row loop, on a scene with
    /// runs of every kind: a box's bulk and face layers, a tilted cylinder
    /// of another material in contact with it, convection (a sink) and a
    /// fixed temperature (closure rows with row sums), in f32 and f64.
    fn runs_match_rows<R: Real>() {
        let text = "[numerics]\nspacing = 0.04\n\
             [[material]]\nname='steel'\ndensity=7850.0\nspecific_heat=460.0\nconductivity=45.0\n\
             [[material]]\nname='copper'\ndensity=8900.0\nspecific_heat=385.0\nconductivity=400.0\n\
             [[body]]\nname='a'\nmaterial='steel'\ninitial_temperature=300.0\nshape = { type = 'box', min = [0.0, 0.0, 0.0], max = [0.8, 0.5, 0.5] }\n\
             [[body]]\nname='c'\nmaterial='copper'\ninitial_temperature=320.0\n\
             shape = { type = 'cylinder', base = [0.2, 0.25, 0.5], axis = [0.3, 0.1, 0.3], radius = 0.12 }\n\
             [[boundary]]\nname='cold'\nbody='a'\nfaces=['x+']\ntype='temperature'\ntemperature=280.0\n\
             [[boundary]]\nname='conv'\nbody='c'\nfaces=['side']\ntype='convection'\nheat_transfer_coefficient=50.0\nambient_temperature=290.0\n";
        let s = Scene::parse(text, std::path::Path::new(".")).unwrap();
        let g = Geometry::build(&s.setup()).unwrap();
        let m = Model::build(&s.setup(), &g).unwrap();
        let b = CpuBackend::<R>::new(&m);
        let n = m.len();
        assert!(b.has_sink, "the convection face gives a sink");
        let long = b.run.iter().filter(|&&r| r > 1).count();
        assert!(long * 2 > n, "{long} of {n} rows in runs longer than one");
        let mut state = 99u64;
        let x: Vec<R> = (0..n)
            .map(|_| {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                R::from_f64(((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 40.0)
            })
            .collect();
        let mut y = vec![R::default(); n];
        b.apply(&x, &mut y);
        for (i, &yi) in y.iter().enumerate() {
            let row = b.row(i, &x);
            assert_eq!(
                bytemuck::bytes_of(&yi),
                bytemuck::bytes_of(&row),
                "row {i} (run {}): {yi:?} against {row:?}",
                b.run[i]
            );
        }
    }

    #[test]
    fn runs_of_rows_give_the_bits_of_single_rows_f32() {
        runs_match_rows::<f32>();
    }

    #[test]
    fn runs_of_rows_give_the_bits_of_single_rows_f64() {
        runs_match_rows::<f64>();
    }
}
