//! The wgpu backend: the whole state resident on the device, every step run
//! there, and only read-outs and a few scalars (CG residuals, boundary-power
//! records, energy sums) read back. Shaders are in `shaders/`, one file per
//! stage, over the same split operator as the CPU reference
//! ([`crate::model::Operator`]).
//!
//! - `context`: the adapter and its device;
//! - [`kernels`]: the stages, their declared bindings and the constants shared with WGSL;
//! - `buffers`: named device buffers, allocation, the counted read-back path;
//! - this module: the backend, which records the stages in order.
//!
//! The state is kept as 64-bit fixed point (2⁻⁴⁸ K units, integer adds), so
//! that no increment is lost in f32 whatever the shader compiler folds; a real
//! copy of it feeds the operator.
//!
//! Precision: f32 everywhere; f64 where the adapter has SHADER_F64. Shader
//! variants are chosen from the scene with override constants: a single
//! material, or a scene without closure rows, runs no code for them, and
//! buffers the scene does not need are 4-byte placeholders.

mod buffers;
mod context;
pub mod kernels;

use std::sync::atomic::{AtomicU64, Ordering};

use bytemuck::Pod;

use buffers::{fixed, from_fixed, map_read, to_fixed, wide_value, Buffers, FIXED_UNIT, STORAGE};
use context::unavailable;
pub use context::GpuContext;
use kernels::*;

use super::{Backend, Cancel, ReadoutId, Real, Rkl2Stages, Slot, SolveReport, RKL2_MAX_STAGES};
use crate::error::{CalorError, Result};
use crate::model::{jacobi_inverse, FoldedLoad, Model, Readout};
use crate::scene::Precision;

/// CG iterations between two residual checks on the host.
const CHECK_EVERY: usize = 8;

/// Reduction variants: (mode, slot, which partial buffer).
const REDUCE_VARIANTS: [(u32, usize, &str); 6] = [
    (0, S_RZ, "partial_a"), // r·z at start
    (0, S_BB, "partial_b"),
    (2, 0, "partial_a"), // p·Ap → α
    (1, 0, "partial_a"), // new r·z → β, S_RZ
    (0, S_RR, "partial_b"),
    (3, 0, "partial_a"), // boundary-power record (one per explicit step; one per implicit step)
];
const R_RZ0: usize = 0;
const R_BB: usize = 1;
const R_ALPHA: usize = 2;
const R_BETA: usize = 3;
const R_RR: usize = 4;
const R_RECORD: usize = 5;

/// The compiled stages.
struct Stages {
    apply: Kernel,
    update: Kernel,
    increment: Kernel,
    sink: Kernel,
    reduce: [Kernel; 6],
    cg_init: Kernel,
    cg_ap: Kernel,
    cg_step: Kernel,
    cg_dir: Kernel,
    readout: Kernel,
    energy_partial: Kernel,
    energy_total: Kernel,
    rkl2_first: Kernel,
    rkl2_stage: Kernel,
    rkl2_next: Kernel,
}

/// The increments D_k of an RKL2 step live in these three work buffers
/// (shared with conjugate gradients), D_k in `RKL2_D[k % 3]`; L(Y₀) in `r`.
const RKL2_D: [&str; 3] = ["x", "p", "z"];

/// Bind groups of the stages over the domain's buffers.
struct Groups {
    apply_state: wgpu::BindGroup,
    apply_p: wgpu::BindGroup,
    update: wgpu::BindGroup,
    increment: wgpu::BindGroup,
    sink: wgpu::BindGroup,
    reduce: [wgpu::BindGroup; 6],
    cg_init: wgpu::BindGroup,
    cg_ap: wgpu::BindGroup,
    cg_step: wgpu::BindGroup,
    cg_dir: wgpu::BindGroup,
    energy_partial: wgpu::BindGroup,
    energy_total: wgpu::BindGroup,
    rkl2_first: wgpu::BindGroup,
    /// Per k % 3: the apply on D_k, its sink power, the stage that makes
    /// D_{k+1} from it, and the increment that ends a step at D_k.
    rkl2_apply: [wgpu::BindGroup; 3],
    rkl2_sink: [wgpu::BindGroup; 3],
    rkl2_stage: [wgpu::BindGroup; 3],
    rkl2_increment: [wgpu::BindGroup; 3],
    rkl2_next: wgpu::BindGroup,
}

/// A read-out's rows on the device.
struct DeviceReadout {
    rows: usize,
    /// Bytes its buffers take.
    bytes: usize,
    group: wgpu::BindGroup,
    out: wgpu::Buffer,
    staging: wgpu::Buffer,
}

/// The resident domain on a device.
pub(crate) struct GpuBackend<R: Real + Pod> {
    ctx: GpuContext,
    n: usize,
    groups: u32,
    materials: usize,
    has_sink: bool,
    theta_origin: f64,
    capacity: Vec<f64>,
    /// K_ii + D_i [W/K] of the current load.
    diagonal: Vec<f64>,
    /// Σ of the uploaded power (as rounded to R) [W].
    power_sum: f64,
    /// M⁻¹ dp/dt [K/s²] and Σ dp/dt [W/s] within RKL2 steps
    /// ([`Backend::set_power_rate`]), uploaded into `minv` by each RKL2
    /// step; `None` for a constant power.
    power_rate: Option<(Vec<R>, f64)>,
    /// Per material, Σ of the initial fixed-point state (the energy's zero).
    theta0_sums: Vec<i128>,
    bufs: Buffers,
    stages: Stages,
    bg: Groups,
    staging: wgpu::Buffer,
    stage_flag: wgpu::Buffer,
    stage_state: wgpu::Buffer,
    stage_energy: wgpu::Buffer,
    readouts: Vec<DeviceReadout>,
    /// Device copies of hi, lo and th (see [`Backend::save_checkpoint`]).
    checkpoint: [Option<[wgpu::Buffer; 3]>; 2],
    readback: AtomicU64,
    _marker: std::marker::PhantomData<R>,
}

impl<R: Real + Pod> GpuBackend<R> {
    /// Uploads a model onto `ctx`'s device.
    pub(crate) fn new(ctx: GpuContext, model: &Model) -> Result<Self> {
        let precision = R::PRECISION;
        if precision == Precision::F64 && !ctx.f64 {
            return Err(unavailable(format!("adapter {} has no SHADER_F64; use precision = \"f32\"", ctx.info.name)));
        }
        let op = &model.op;
        let n = model.len();
        let theta0 = model.theta0();
        let spread = theta0.iter().map(|t| t.abs()).fold(0.0, f64::max);
        if spread >= RANGE {
            return Err(unavailable(format!(
                "initial temperatures reach {spread:.0} K from their mean {:.1} K; the GPU state holds ±32 000 K",
                model.theta_origin
            )));
        }
        let groups = (n as u32).div_ceil(WG);
        if groups > ctx.limits.max_compute_workgroups_per_dimension {
            return Err(unavailable(format!(
                "{n} particles exceed one dispatch ({} workgroups of {WG})",
                ctx.limits.max_compute_workgroups_per_dimension
            )));
        }
        let rv = |v: &[f64]| -> Vec<R> { v.iter().map(|&x| R::from_f64(x)).collect() };
        let zeros = vec![R::default(); n];
        let zb: &[u8] = bytemuck::cast_slice(&zeros);
        let multi = op.materials > 1;
        let has_closure = !op.col.is_empty();
        let sizes = Sizes { n: n as u32, n_offsets: op.offsets.len() as u32, materials: op.materials as u32, groups };
        let mut bufs = Buffers::new();
        let c = &ctx;
        bufs.add(c, "sz", bytemuck::bytes_of(&sizes), wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST)?;
        bufs.add(c, "grid", bytemuck::cast_slice(&op.grid), STORAGE)?;
        bufs.add(c, "cell", bytemuck::cast_slice(&op.cell), STORAGE)?;
        bufs.add(c, "offsets", bytemuck::cast_slice(&op.offsets), STORAGE)?;
        bufs.add(c, "weights", bytemuck::cast_slice(&rv(&op.weights)), STORAGE)?;
        bufs.add(c, "material", if multi { bytemuck::cast_slice(&op.material) } else { &[] }, STORAGE)?;
        bufs.add(c, "pair_k", bytemuck::cast_slice(&rv(&op.pair_k)), STORAGE)?;
        let row_ptr: Vec<u32> = op.row_ptr.iter().map(|&x| x as u32).collect();
        bufs.add(c, "row_ptr", if has_closure { bytemuck::cast_slice(&row_ptr) } else { &[] }, STORAGE)?;
        bufs.add(c, "col", bytemuck::cast_slice(&op.col), STORAGE)?;
        bufs.add(c, "val", bytemuck::cast_slice(&rv(&op.val)), STORAGE)?;
        let inv_cap: Vec<f64> = model.capacity.iter().map(|c| 1.0 / c).collect();
        bufs.add(c, "inv_cap", bytemuck::cast_slice(&rv(&inv_cap)), STORAGE)?;
        bufs.add(c, "cap", bytemuck::cast_slice(&rv(&model.capacity)), STORAGE)?;
        bufs.add(c, "volume_weight", bytemuck::cast_slice(&model.volume_weight), STORAGE)?;
        let (hi, lo) = to_fixed(&theta0);
        bufs.add(c, "hi", bytemuck::cast_slice(&hi), STORAGE)?;
        bufs.add(c, "lo", bytemuck::cast_slice(&lo), STORAGE)?;
        bufs.add(c, "th", bytemuck::cast_slice(&rv(&theta0)), STORAGE)?;
        for name in ["sink", "power", "minv", "y", "x", "r", "p", "z", "ap"] {
            bufs.add(c, name, zb, STORAGE)?;
        }
        let pz = vec![R::default(); groups as usize];
        bufs.add(c, "partial_a", bytemuck::cast_slice(&pz), STORAGE)?;
        bufs.add(c, "partial_b", bytemuck::cast_slice(&pz), STORAGE)?;
        let scal = vec![R::default(); S_RECORD + BATCH];
        bufs.add(c, "scal", bytemuck::cast_slice(&scal), STORAGE)?;
        bufs.add(c, "counter", &[0u8; 4 * COUNTER_WORDS], STORAGE)?;
        bufs.add(c, "rkl2_coef", bytemuck::cast_slice(&[R::default(); 5 * RKL2_MAX_STAGES]), STORAGE)?;
        let nm = op.materials;
        bufs.add(c, "energy_partial", &vec![0u8; 12 * nm * groups as usize], STORAGE)?;
        bufs.add(c, "energy_out", &vec![0u8; 12 * nm], STORAGE)?;
        let sz = std::mem::size_of::<R>() as u64;
        let staging = bufs.staging(c, "staging", (S_RECORD + BATCH) as u64 * sz);
        let stage_flag = bufs.staging(c, "staging_flag", 4 * COUNTER_WORDS as u64);
        let stage_state = bufs.staging(c, "staging_state", 8 * n as u64);
        let stage_energy = bufs.staging(c, "staging_energy", 12 * nm as u64);

        let flag = |b: bool| if b { 1.0 } else { 0.0 };
        let stages = Stages {
            apply: Kernel::new(
                c,
                APPLY,
                precision,
                &[("MULTI_MATERIAL", flag(multi)), ("HAS_CLOSURE", flag(has_closure))],
            ),
            update: Kernel::new(c, EXPLICIT_UPDATE, precision, &[]),
            increment: Kernel::new(c, ADD_INCREMENT, precision, &[]),
            sink: Kernel::new(c, SINK_POWER, precision, &[]),
            reduce: REDUCE_VARIANTS.map(|(mode, slot, _)| {
                Kernel::new(c, REDUCE, precision, &[("MODE", mode as f64), ("SLOT", slot as f64)])
            }),
            cg_init: Kernel::new(c, CG_INIT, precision, &[]),
            cg_ap: Kernel::new(c, CG_AP, precision, &[]),
            cg_step: Kernel::new(c, CG_STEP, precision, &[]),
            cg_dir: Kernel::new(c, CG_DIRECTION, precision, &[]),
            readout: Kernel::new(c, READOUT, precision, &[]),
            energy_partial: Kernel::new(c, ENERGY_PARTIAL, precision, &[("MULTI_MATERIAL", flag(multi))]),
            energy_total: Kernel::new(c, ENERGY_TOTAL, precision, &[]),
            rkl2_first: Kernel::new(c, RKL2_FIRST, precision, &[]),
            rkl2_stage: Kernel::new(c, RKL2_STAGE, precision, &[]),
            rkl2_next: Kernel::new(c, RKL2_NEXT, precision, &[]),
        };
        let d = |k: usize| bufs.get(RKL2_D[k % 3]);
        let (pa, pb) = (bufs.get("partial_a"), bufs.get("partial_b"));
        let partials = [("partial_rz", pa), ("partial_rr", pb)];
        let bg = Groups {
            apply_state: stages.apply.bind(c, bufs.with(&[("x", bufs.get("th"))])),
            apply_p: stages.apply.bind(c, bufs.with(&[("x", bufs.get("p"))])),
            update: stages.update.bind(c, bufs.with(&[])),
            increment: stages.increment.bind(c, bufs.with(&[])),
            sink: stages.sink.bind(c, bufs.with(&[("partial", pa)])),
            reduce: std::array::from_fn(|k| {
                stages.reduce[k].bind(c, bufs.with(&[("partial", bufs.get(REDUCE_VARIANTS[k].2))]))
            }),
            cg_init: stages.cg_init.bind(c, bufs.with(&partials)),
            cg_ap: stages.cg_ap.bind(c, bufs.with(&[("partial", pa)])),
            cg_step: stages.cg_step.bind(c, bufs.with(&partials)),
            cg_dir: stages.cg_dir.bind(c, bufs.with(&[])),
            energy_partial: stages.energy_partial.bind(c, bufs.with(&[])),
            energy_total: stages.energy_total.bind(c, bufs.with(&[])),
            rkl2_first: stages.rkl2_first.bind(
                c,
                bufs.with(&[("coef", bufs.get("rkl2_coef")), ("l0", bufs.get("r")), ("d0", d(0)), ("d1", d(1))]),
            ),
            rkl2_apply: std::array::from_fn(|k| stages.apply.bind(c, bufs.with(&[("x", d(k))]))),
            rkl2_sink: std::array::from_fn(|k| {
                stages.sink.bind(c, bufs.with(&[("th", d(k)), ("x", d(k)), ("partial", pa)]))
            }),
            rkl2_stage: std::array::from_fn(|k| {
                stages.rkl2_stage.bind(
                    c,
                    bufs.with(&[
                        ("coef", bufs.get("rkl2_coef")),
                        ("l0", bufs.get("r")),
                        ("d1", d(k)),
                        ("d2", d(k + 2)),
                        ("d", d(k + 1)),
                        // M⁻¹ dp/dt, in the CG preconditioner's buffer (unused by RKL2).
                        ("rate", bufs.get("minv")),
                    ]),
                )
            }),
            rkl2_increment: std::array::from_fn(|k| stages.increment.bind(c, bufs.with(&[("x", d(k))]))),
            rkl2_next: stages.rkl2_next.bind(c, bufs.with(&[])),
        };
        let mut theta0_sums = vec![0i128; nm];
        for (i, &t) in theta0.iter().enumerate() {
            theta0_sums[op.material[i] as usize] += model.volume_weight[i] as i128 * fixed(t) as i128;
        }
        let mut b = GpuBackend {
            n,
            groups,
            materials: nm,
            has_sink: false,
            theta_origin: model.theta_origin,
            capacity: model.capacity.clone(),
            diagonal: vec![0.0; n],
            power_sum: 0.0,
            power_rate: None,
            theta0_sums,
            bufs,
            stages,
            bg,
            staging,
            stage_flag,
            stage_state,
            stage_energy,
            readouts: Vec::new(),
            checkpoint: [None, None],
            readback: AtomicU64::new(0),
            ctx,
            _marker: std::marker::PhantomData,
        };
        b.set_load(&model.fold());
        Ok(b)
    }

    fn buf(&self, name: &str) -> &wgpu::Buffer {
        self.bufs.get(name)
    }

    fn write_scalars(&self, values: &[(usize, f64)]) {
        for &(slot, v) in values {
            let r = R::from_f64(v);
            self.ctx.queue.write_buffer(
                self.buf("scal"),
                (slot * std::mem::size_of::<R>()) as u64,
                bytemuck::bytes_of(&r),
            );
        }
    }

    fn write_counter(&self, word: usize, v: u32) {
        self.ctx.queue.write_buffer(self.buf("counter"), 4 * word as u64, bytemuck::bytes_of(&v));
    }

    fn read(&self, buf: &wgpu::Buffer, size: u64) -> Vec<u8> {
        map_read(&self.ctx, &self.readback, buf, size)
    }

    /// Submits `encoder` (or nothing) and reads `count` scalars of `scal`
    /// from slot 0 and the counter words (range and breakdown flags); a state
    /// out of range is an error.
    fn read_scalars(
        &self,
        encoder: Option<wgpu::CommandEncoder>,
        count: usize,
    ) -> Result<(Vec<f64>, [u32; COUNTER_WORDS])> {
        let sz = std::mem::size_of::<R>() as u64;
        let mut enc = encoder.unwrap_or_else(|| self.ctx.device.create_command_encoder(&Default::default()));
        let bytes = count as u64 * sz;
        if bytes > 0 {
            enc.copy_buffer_to_buffer(self.buf("scal"), 0, &self.staging, 0, bytes);
        }
        let cw = 4 * COUNTER_WORDS as u64;
        enc.copy_buffer_to_buffer(self.buf("counter"), 0, &self.stage_flag, 0, cw);
        self.ctx.queue.submit([enc.finish()]);
        let raw = self.read(&self.stage_flag, cw);
        let words: [u32; COUNTER_WORDS] = bytemuck::pod_read_unaligned(&raw);
        if words[C_RANGE] != 0 {
            return Err(CalorError::StateRange { limit: RANGE, theta_origin: self.theta_origin });
        }
        if bytes == 0 {
            return Ok((Vec::new(), words));
        }
        let out = self.read(&self.staging, bytes);
        let v: &[R] = bytemuck::cast_slice(&out);
        Ok((v.iter().map(|x| x.to_f64()).collect(), words))
    }

    /// θ = T − T_θ of every particle, from the fixed-point state.
    fn state(&self) -> Vec<f64> {
        let sz = (self.n * 4) as u64;
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(self.buf("hi"), 0, &self.stage_state, 0, sz);
        enc.copy_buffer_to_buffer(self.buf("lo"), 0, &self.stage_state, sz, sz);
        self.ctx.queue.submit([enc.finish()]);
        let raw = self.read(&self.stage_state, 2 * sz);
        let hi: &[i32] = bytemuck::cast_slice(&raw[..sz as usize]);
        let lo: &[u32] = bytemuck::cast_slice(&raw[sz as usize..]);
        hi.iter().zip(lo).map(|(&h, &l)| from_fixed(h, l)).collect()
    }

    fn state_buffers(&self) -> [&wgpu::Buffer; 3] {
        [self.buf("hi"), self.buf("lo"), self.buf("th")]
    }
}

impl<R: Real + Pod> Backend for GpuBackend<R> {
    fn name(&self) -> &'static str {
        "gpu"
    }
    fn precision(&self) -> Precision {
        R::PRECISION
    }

    fn set_load(&mut self, load: &FoldedLoad) {
        let sink: Vec<R> = load.sink.iter().map(|&x| R::from_f64(x)).collect();
        self.has_sink = load.has_sink;
        self.diagonal.clone_from(&load.diagonal);
        self.ctx.queue.write_buffer(self.buf("sink"), 0, bytemuck::cast_slice(&sink));
        self.set_power(&load.power);
    }

    fn set_power(&mut self, power: &[f64]) {
        let pw: Vec<R> = power.iter().map(|&x| R::from_f64(x)).collect();
        self.power_sum = pw.iter().map(|x| x.to_f64()).sum();
        self.ctx.queue.write_buffer(self.buf("power"), 0, bytemuck::cast_slice(&pw));
    }

    fn set_power_rate(&mut self, rate: Option<&[f64]>) {
        self.power_rate = rate.map(|r| (super::rate_over_capacity(r, &self.capacity), r.iter().sum()));
    }

    fn explicit_steps(&mut self, dt: f64, n: usize, cancel: &Cancel) -> Result<f64> {
        let mut heat = 0.0;
        let mut left = n;
        self.write_scalars(&[(S_DT, dt), (S_THETA, 0.0)]);
        let (st, bg) = (&self.stages, &self.bg);
        while left > 0 {
            cancel.check()?;
            let k = left.min(BATCH);
            self.write_counter(C_RECORD, 0);
            let mut enc = self.ctx.device.create_command_encoder(&Default::default());
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                for _ in 0..k {
                    st.apply.dispatch(&mut pass, &bg.apply_state, self.groups);
                    if self.has_sink {
                        st.sink.dispatch(&mut pass, &bg.sink, self.groups);
                        st.reduce[R_RECORD].dispatch(&mut pass, &bg.reduce[R_RECORD], 1);
                    }
                    st.update.dispatch(&mut pass, &bg.update, self.groups);
                }
            }
            let (rec, _) = self.read_scalars(Some(enc), if self.has_sink { S_RECORD + k } else { 0 })?;
            if self.has_sink {
                heat += rec[S_RECORD..].iter().map(|s| dt * (self.power_sum - s)).sum::<f64>();
            } else {
                heat += k as f64 * dt * self.power_sum;
            }
            left -= k;
        }
        Ok(heat)
    }

    fn rkl2_step(&mut self, dt: f64, c: &Rkl2Stages, cancel: &Cancel) -> Result<f64> {
        let s = c.stages();
        if s > RKL2_MAX_STAGES {
            return Err(CalorError::Internal { reason: format!("{s} RKL2 stages, above {RKL2_MAX_STAGES}") });
        }
        cancel.check()?;
        // The rate term's coefficient τ² μ̃_j c_{j−1} is 0 for a constant power.
        let rated = self.power_rate.is_some();
        let coef: Vec<R> = (0..s)
            .flat_map(|k| {
                let e = if rated { dt * dt * c.mu_tilde[k] * c.time[k] } else { 0.0 };
                [c.mu[k], c.nu[k], dt * c.mu_tilde[k], dt * c.base[k], e]
            })
            .map(R::from_f64)
            .collect();
        self.ctx.queue.write_buffer(self.buf("rkl2_coef"), 0, bytemuck::cast_slice(&coef));
        if let Some((rate, _)) = &self.power_rate {
            self.ctx.queue.write_buffer(self.buf("minv"), 0, bytemuck::cast_slice(rate));
        }
        self.write_scalars(&[(S_THETA, 0.0)]);
        self.write_counter(C_RECORD, 0);
        self.write_counter(C_STAGE, 1);
        let (st, bg) = (&self.stages, &self.bg);
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            // Record 0: Σ sink θ at Y₀; then one per stage state D_k.
            if self.has_sink {
                st.sink.dispatch(&mut pass, &bg.sink, self.groups);
                st.reduce[R_RECORD].dispatch(&mut pass, &bg.reduce[R_RECORD], 1);
            }
            st.apply.dispatch(&mut pass, &bg.apply_state, self.groups);
            st.rkl2_first.dispatch(&mut pass, &bg.rkl2_first, self.groups);
            for k in 1..s {
                if self.has_sink {
                    st.sink.dispatch(&mut pass, &bg.rkl2_sink[k % 3], self.groups);
                    st.reduce[R_RECORD].dispatch(&mut pass, &bg.reduce[R_RECORD], 1);
                }
                st.apply.dispatch(&mut pass, &bg.rkl2_apply[k % 3], self.groups);
                st.rkl2_stage.dispatch(&mut pass, &bg.rkl2_stage[k % 3], self.groups);
                st.rkl2_next.dispatch(&mut pass, &bg.rkl2_next, 1);
            }
            st.increment.dispatch(&mut pass, &bg.rkl2_increment[s % 3], self.groups);
        }
        // P(Y_k) = Σ power − Σ sink θ₀ − S_k with S_k = Σ sink D_k (S₀ = 0),
        // recorded in order from S_RECORD.
        let (rec, _) = self.read_scalars(Some(enc), if self.has_sink { S_RECORD + s } else { 0 })?;
        let h: f64 = c.heat.iter().sum();
        // τ Σ_k h_k c_k τ Σ dp/dt: the power's part at the stage times.
        let rated = self.power_rate.as_ref().map_or(0.0, |(_, sum)| dt * dt * c.mean_time() * sum);
        if !self.has_sink {
            return Ok(dt * h * self.power_sum + rated);
        }
        let sunk: f64 = (1..s).map(|k| c.heat[k] * rec[S_RECORD + k]).sum();
        Ok(dt * (h * (self.power_sum - rec[S_RECORD]) - sunk) + rated)
    }

    fn theta_step(&mut self, dt: f64, theta: f64, tol: f64, max_iter: usize, cancel: &Cancel) -> Result<SolveReport> {
        let minv: Vec<R> =
            jacobi_inverse(&self.capacity, &self.diagonal, theta * dt).into_iter().map(R::from_f64).collect();
        self.ctx.queue.write_buffer(self.buf("minv"), 0, bytemuck::cast_slice(&minv));
        self.write_scalars(&[(S_DT, dt), (S_THETA_DT, theta * dt), (S_THETA, theta)]);
        self.write_counter(C_BREAKDOWN, 0);
        let (st, bg) = (&self.stages, &self.bg);
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            st.apply.dispatch(&mut pass, &bg.apply_state, self.groups);
            st.cg_init.dispatch(&mut pass, &bg.cg_init, self.groups);
            st.reduce[R_RZ0].dispatch(&mut pass, &bg.reduce[R_RZ0], 1);
            st.reduce[R_BB].dispatch(&mut pass, &bg.reduce[R_BB], 1);
        }
        let (s, _) = self.read_scalars(Some(enc), S_RECORD)?;
        let bb = s[S_BB];
        let mut report = SolveReport::default();
        if bb > 0.0 {
            let mut it = 0;
            let mut res = 1.0;
            while it < max_iter {
                // x is added to the state only after the solve.
                cancel.check()?;
                let k = CHECK_EVERY.min(max_iter - it);
                let mut enc = self.ctx.device.create_command_encoder(&Default::default());
                {
                    let mut pass = enc.begin_compute_pass(&Default::default());
                    for _ in 0..k {
                        st.apply.dispatch(&mut pass, &bg.apply_p, self.groups);
                        st.cg_ap.dispatch(&mut pass, &bg.cg_ap, self.groups);
                        st.reduce[R_ALPHA].dispatch(&mut pass, &bg.reduce[R_ALPHA], 1);
                        st.cg_step.dispatch(&mut pass, &bg.cg_step, self.groups);
                        st.reduce[R_BETA].dispatch(&mut pass, &bg.reduce[R_BETA], 1);
                        st.reduce[R_RR].dispatch(&mut pass, &bg.reduce[R_RR], 1);
                        st.cg_dir.dispatch(&mut pass, &bg.cg_dir, self.groups);
                    }
                }
                it += k;
                let (s, words) = self.read_scalars(Some(enc), S_RECORD)?;
                res = (s[S_RR] / bb).sqrt();
                // A breakdown froze x and r where it happened: the residual is
                // that of the last good iterate, checked below like the CPU's.
                if res <= tol || !res.is_finite() || words[C_BREAKDOWN] != 0 {
                    break;
                }
            }
            report.iterations = it;
            report.residual = res;
            SolveReport::check(it, res, tol)?;
        }
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        let sink = if self.has_sink {
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                st.sink.dispatch(&mut pass, &bg.sink, self.groups);
            }
            // One record: the counter is reset so that it lands at S_RECORD.
            self.write_counter(C_RECORD, 0);
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                st.reduce[R_RECORD].dispatch(&mut pass, &bg.reduce[R_RECORD], 1);
            }
            let (s, _) = self.read_scalars(Some(enc), S_RECORD + 1)?;
            enc = self.ctx.device.create_command_encoder(&Default::default());
            s[S_RECORD]
        } else {
            0.0
        };
        report.heat_in = dt * (self.power_sum - sink);
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            st.increment.dispatch(&mut pass, &bg.increment, self.groups);
        }
        self.read_scalars(Some(enc), 0)?;
        Ok(report)
    }

    fn temperature(&self) -> Vec<f64> {
        self.state().into_iter().map(|th| self.theta_origin + th).collect()
    }

    fn set_temperature(&mut self, t: &[f64]) {
        let theta: Vec<f64> = t.iter().map(|&x| x - self.theta_origin).collect();
        let (hi, lo) = to_fixed(&theta);
        let th: Vec<R> = theta.iter().map(|&x| R::from_f64(x)).collect();
        self.ctx.queue.write_buffer(self.buf("hi"), 0, bytemuck::cast_slice(&hi));
        self.ctx.queue.write_buffer(self.buf("lo"), 0, bytemuck::cast_slice(&lo));
        self.ctx.queue.write_buffer(self.buf("th"), 0, bytemuck::cast_slice(&th));
    }

    fn add_readout(&mut self, r: &Readout) -> Result<ReadoutId> {
        if let Some(&p) = r.particle.iter().find(|&&p| p as usize >= self.n) {
            return Err(CalorError::Internal { reason: format!("read-out of particle {p} of {}", self.n) });
        }
        let c = &self.ctx;
        let rs = std::mem::size_of::<R>() as u64;
        let before = self.bufs.bytes;
        let w: Vec<R> = r.weight.iter().map(|&x| R::from_f64(x)).collect();
        let ptr = self.bufs.create(c, "ro_ptr", bytemuck::cast_slice(&r.ptr), STORAGE)?;
        let particle = self.bufs.create(c, "ro_particle", bytemuck::cast_slice(&r.particle), STORAGE)?;
        let weight = self.bufs.create(c, "ro_weight", bytemuck::cast_slice(&w), STORAGE)?;
        let out = self.bufs.create(c, "ro_out", &vec![0u8; r.rows() * rs as usize], STORAGE)?;
        let staging = self.bufs.staging(c, "ro_staging", r.rows() as u64 * rs);
        let group = self.stages.readout.bind(
            c,
            self.bufs.with(&[("ro_ptr", &ptr), ("ro_particle", &particle), ("ro_weight", &weight), ("ro_out", &out)]),
        );
        let bytes = self.bufs.bytes - before;
        self.readouts.push(DeviceReadout { rows: r.rows(), bytes, group, out, staging });
        Ok(ReadoutId(self.readouts.len() - 1))
    }

    fn replace_readout(&mut self, id: ReadoutId, readout: &Readout) -> Result<()> {
        if id.0 >= self.readouts.len() {
            return Err(CalorError::Internal { reason: format!("no read-out {id:?}") });
        }
        let r = self.add_readout(readout)?;
        let new = self.readouts.pop().expect("just added");
        let old = std::mem::replace(&mut self.readouts[id.0], new);
        self.bufs.bytes -= old.bytes;
        debug_assert_eq!(r.0, self.readouts.len());
        Ok(())
    }

    fn readout(&self, id: ReadoutId) -> Result<Vec<f64>> {
        let r =
            self.readouts.get(id.0).ok_or_else(|| CalorError::Internal { reason: format!("no read-out {id:?}") })?;
        if r.rows == 0 {
            return Ok(Vec::new());
        }
        let bytes = (r.rows * std::mem::size_of::<R>()) as u64;
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.stages.readout.dispatch(&mut pass, &r.group, (r.rows as u32).div_ceil(WG));
        }
        enc.copy_buffer_to_buffer(&r.out, 0, &r.staging, 0, bytes);
        self.ctx.queue.submit([enc.finish()]);
        let raw = self.read(&r.staging, bytes);
        Ok(bytemuck::cast_slice::<u8, R>(&raw).iter().map(|x| x.to_f64()).collect())
    }

    fn theta_sums(&self) -> Vec<f64> {
        let bytes = 12 * self.materials as u64;
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.stages.energy_partial.dispatch(&mut pass, &self.bg.energy_partial, self.groups);
            self.stages.energy_total.dispatch(&mut pass, &self.bg.energy_total, 1);
        }
        enc.copy_buffer_to_buffer(self.buf("energy_out"), 0, &self.stage_energy, 0, bytes);
        self.ctx.queue.submit([enc.finish()]);
        let raw = self.read(&self.stage_energy, bytes);
        let words: &[u32] = bytemuck::cast_slice(&raw);
        // The integer difference is exact; one rounding to f64 at the end.
        words.chunks(3).zip(&self.theta0_sums).map(|(w, s0)| (wide_value(w) - s0) as f64 * FIXED_UNIT).collect()
    }

    fn save_checkpoint(&mut self, slot: Slot) {
        if self.checkpoint[slot.index()].is_none() {
            let rs = std::mem::size_of::<R>();
            let mut make = |name, size: usize| {
                self.bufs.bytes += size;
                self.ctx.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some(name),
                    size: size.max(4).div_ceil(4) as u64 * 4,
                    usage: STORAGE,
                    mapped_at_creation: false,
                })
            };
            self.checkpoint[slot.index()] =
                Some([make("ck_hi", 4 * self.n), make("ck_lo", 4 * self.n), make("ck_th", rs * self.n)]);
        }
        let ck = self.checkpoint[slot.index()].as_ref().expect("allocated");
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        for (src, dst) in self.state_buffers().into_iter().zip(ck) {
            enc.copy_buffer_to_buffer(src, 0, dst, 0, src.size());
        }
        self.ctx.queue.submit([enc.finish()]);
    }

    fn restore_checkpoint(&mut self, slot: Slot) -> bool {
        let Some(ck) = &self.checkpoint[slot.index()] else { return false };
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        for (dst, src) in self.state_buffers().into_iter().zip(ck) {
            enc.copy_buffer_to_buffer(src, 0, dst, 0, src.size());
        }
        self.ctx.queue.submit([enc.finish()]);
        true
    }

    fn memory_bytes(&self) -> usize {
        self.bufs.bytes
    }

    fn readback_bytes(&self) -> u64 {
        self.readback.load(Ordering::Relaxed)
    }

    fn raw_state(&self) -> (String, Vec<u8>) {
        let n = self.n as u64;
        let rs = std::mem::size_of::<R>() as u64;
        let dev = &self.ctx.device;
        let read = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("raw_state"),
            size: ((8 + rs) * n).max(4),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = dev.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(self.buf("hi"), 0, &read, 0, 4 * n);
        enc.copy_buffer_to_buffer(self.buf("lo"), 0, &read, 4 * n, 4 * n);
        enc.copy_buffer_to_buffer(self.buf("th"), 0, &read, 8 * n, rs * n);
        self.ctx.queue.submit([enc.finish()]);
        (format!("gpu-{}-fixed48", R::PRECISION), self.read(&read, (8 + rs) * n))
    }

    fn set_raw_state(&mut self, layout: &str, bytes: &[u8]) -> bool {
        let n = self.n;
        let rs = std::mem::size_of::<R>();
        if layout != format!("gpu-{}-fixed48", R::PRECISION) || bytes.len() != (8 + rs) * n {
            return false;
        }
        self.ctx.queue.write_buffer(self.buf("hi"), 0, &bytes[..4 * n]);
        self.ctx.queue.write_buffer(self.buf("lo"), 0, &bytes[4 * n..8 * n]);
        self.ctx.queue.write_buffer(self.buf("th"), 0, &bytes[8 * n..]);
        true
    }
}
