//! Backends: where the state lives and the steps run. The CPU backend
//! (rayon) is the reference; the wgpu backend implements the same trait.

pub(crate) mod cpu;
pub mod gpu;

use crate::error::{CalorError, Result};
use crate::model::{FoldedLoad, Model, Readout};
use crate::scene::{BackendKind, Precision};

/// What one implicit step did.
#[derive(Debug, Clone, Copy, Default)]
pub struct SolveReport {
    /// Heat that entered through boundaries and sources during the step \[J\].
    pub heat_in: f64,
    /// Conjugate-gradient iterations.
    pub iterations: usize,
    /// Final relative residual.
    pub residual: f64,
}

impl SolveReport {
    /// The error of a solve that stopped at relative residual `residual`
    /// after `iterations`, above `tol` (or not a number).
    pub fn check(iterations: usize, residual: f64, tol: f64) -> Result<()> {
        if residual.is_nan() || residual > tol {
            Err(crate::error::CalorError::SolverDiverged { iterations, residual, tolerance: tol, time: f64::NAN })
        } else {
            Ok(())
        }
    }
}

/// The stage recurrence of one RKL2 step, for a step of unit length
/// (computed by `crate::integrator::rkl2`): on increments D_j = Y_j − Y₀,
/// with D₀ = 0 and stage j = k + 1,
///
/// D_j = μ_j D_{j−1} + ν_j D_{j−2} + μ̃_j τ G(D_{j−1}) + base_j τ L(Y₀),
///
/// where L(Y) = M⁻¹ (f − (K + D) Y) is the forward-Euler rate and G(D) =
/// −M⁻¹ (K + D) D its linear part. The step ends at Y₀ + D_s. The heat that
/// entered is τ Σ_k heat_k P(Y_k), P the boundary and source power at
/// stage state Y_k = Y₀ + D_k.
#[derive(Debug, Clone, PartialEq)]
pub struct Rkl2Stages {
    /// μ_j per stage (0 for the first).
    pub mu: Vec<f64>,
    /// ν_j per stage (0 for the first).
    pub nu: Vec<f64>,
    /// μ̃_j per stage.
    pub mu_tilde: Vec<f64>,
    /// The weight of L(Y₀) per stage (μ̃₁ for the first, μ̃_j + γ̃_j after).
    pub base: Vec<f64>,
    /// Heat weights h_k of the stage states Y_k, k = 0 … s − 1 (they add up to 1).
    pub heat: Vec<f64>,
    /// Times c_k of the stage states Y_k over the step, k = 0 … s − 1
    /// (c₀ = 0; c_s = 1): where a load that changes within the step is
    /// evaluated ([`Backend::set_power_rate`]).
    pub time: Vec<f64>,
}

impl Rkl2Stages {
    /// Stages s.
    pub fn stages(&self) -> usize {
        self.mu.len()
    }

    /// Σ_k h_k c_k, the heat weights' mean stage time (½ for a
    /// second-order step): the step's heat from a power rate ṗ is
    /// τ² Σ_k h_k c_k Σ ṗ ([`Backend::set_power_rate`]).
    pub fn mean_time(&self) -> f64 {
        self.heat.iter().zip(&self.time).map(|(h, t)| h * t).sum()
    }
}

/// M⁻¹ dp/dt in the storage precision [K/s²], the per-particle rate a
/// backend keeps from [`Backend::set_power_rate`]'s dp/dt [W/s] and the
/// capacities m c [J/K].
pub(crate) fn rate_over_capacity<R: Real>(rate: &[f64], capacity: &[f64]) -> Vec<R> {
    rate.iter().zip(capacity).map(|(&x, &c)| R::from_f64(x / c)).collect()
}

/// The most stages a backend runs in one RKL2 step [-] (the GPU keeps one
/// boundary-power record per stage in its scalar buffer): the high end of
/// the scene's `max_stages` range.
pub(crate) const RKL2_MAX_STAGES: usize = *crate::scene::MAX_STAGES_RANGE.end();

/// Where [`Backend::save_checkpoint`] keeps a copy of the state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Slot {
    /// A domain's checkpoint, to roll back to (a tentative coupling step).
    Rollback,
    /// The start of one step that is solved again (the Newton iteration of
    /// an implicit step with radiating walls); allocated only when used.
    Step,
}

impl Slot {
    pub(crate) fn index(self) -> usize {
        self as usize
    }
}

/// A read-out registered with [`Backend::add_readout`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ReadoutId(pub(crate) usize);

/// The operations an integrator and a coupling step need from a backend.
///
/// A backend executes what the model computed ([`crate::model::FoldedLoad`],
/// `jacobi_inverse`, `Model::theta0`, the capacities); it
/// computes no physics of its own. The state is θ = T − T_θ.
///
/// # Precision and accumulation
///
/// | | CPU (`cpu`) | GPU (`gpu`) |
/// |---|---|---|
/// | state θ | compensated pair hi + lo in the storage precision (Kahan 1965): increments below an ulp of hi are kept | 64-bit fixed point, 2⁻⁴⁸ K units, integer adds; \|θ\| < 32 000 K, else [`crate::CalorError::StateRange`] |
/// | operator and updates | storage precision | storage precision |
/// | CG dot products, residuals | accumulated in f64 | storage precision (tree sums per workgroup, then one workgroup) |
/// | heat in (boundary power) | accumulated in f64 | per-step device sum in the storage precision, accumulated in f64 on the host |
/// | energy sums Σ w (θ − θ₀) | f64 over hi + lo | exact: 96-bit integer sums of the fixed-point state times the integer volume weight |
/// | read-outs (probes, walls) | f64 over hi + lo | storage precision from the state's real copy |
///
/// Device→host traffic is counted ([`Backend::readback_bytes`]): a coupling
/// step reads back its read-outs and a few scalars, never the state.
pub trait Backend: Send {
    /// A short description for logs and result files, e.g. `cpu`.
    fn name(&self) -> &'static str;
    /// Storage precision.
    fn precision(&self) -> Precision;
    /// Replaces the load (see [`crate::model::FoldedLoad`]).
    fn set_load(&mut self, load: &FoldedLoad);
    /// Replaces rows `rows` of the load with `load`'s, a whole load whose
    /// other rows are those of the last [`Backend::set_load`] (the walls
    /// that radiate, linearised again each step, `model::radiation`). By
    /// default the whole load is sent again.
    fn set_load_rows(&mut self, load: &FoldedLoad, rows: &[u32]) {
        let _ = rows;
        self.set_load(load);
    }
    /// Replaces the power p only, the sink and the diagonal staying as the
    /// last [`Backend::set_load`] left them (values in time that change no
    /// sink, `model::schedule`) \[W\].
    fn set_power(&mut self, power: &[f64]);
    /// The rate of change of the power within the next RKL2 steps, dp/dt
    /// [W/s] (a value in time on a linear piece, `model::schedule`): each
    /// stage then evaluates the power at its own time, p + c_k τ dp/dt, and
    /// the step's heat integrates it. `None`: the power is constant, as it
    /// is for every other integrator.
    fn set_power_rate(&mut self, rate: Option<&[f64]>);
    /// `n` forward-Euler steps of `dt` \[s\]; returns the heat that entered
    /// \[J\]. Stops with [`CalorError::Cancelled`] before a step once `cancel`
    /// is set (the GPU checks between its batches of submitted steps), the
    /// state then partly advanced: the caller puts back a saved one.
    fn explicit_steps(&mut self, dt: f64, n: usize, cancel: &Cancel) -> Result<f64>;
    /// One RKL2 step of `dt` \[s\] ([`Rkl2Stages`]); returns the heat that
    /// entered \[J\]. The state is replaced only when the step ends; a set
    /// `cancel`, seen before a stage, leaves it as it was
    /// ([`CalorError::Cancelled`]).
    fn rkl2_step(&mut self, dt: f64, stages: &Rkl2Stages, cancel: &Cancel) -> Result<f64>;
    /// One θ-method step of `dt` \[s\] solved with Jacobi-preconditioned
    /// conjugate gradients to relative residual `tol` within `max_iter`
    /// iterations; a breakdown (p·Ap ≤ 0) stops the iteration where it is.
    /// On failure the state is left as it was; so it is when `cancel` is
    /// set, seen at a convergence check ([`CalorError::Cancelled`]).
    fn theta_step(&mut self, dt: f64, theta: f64, tol: f64, max_iter: usize, cancel: &Cancel) -> Result<SolveReport>;
    /// Temperatures \[K\] (the whole state crosses to the host).
    fn temperature(&self) -> Vec<f64>;
    /// Replaces the temperatures \[K\].
    fn set_temperature(&mut self, t: &[f64]);
    /// Keeps the rows of `readout` where the state lives, for [`Backend::readout`].
    fn add_readout(&mut self, readout: &Readout) -> Result<ReadoutId>;
    /// Replaces the rows of read-out `id` (the wall rows of a boundary whose
    /// convective loads changed).
    fn replace_readout(&mut self, id: ReadoutId, readout: &Readout) -> Result<()>;
    /// The θ values Σ w θ of a read-out's rows \[K\] (one value per row crosses).
    fn readout(&self, id: ReadoutId) -> Result<Vec<f64>>;
    /// Per material m, Σ_{i ∈ m} w_i (θ_i − θ₀_i) \[K\] with the integer volume
    /// weights w_i of [`Model::volume_weight`] (see [`Model::thermal_energy`]).
    fn theta_sums(&self) -> Vec<f64>;
    /// Copies the state where it lives into `slot`, for
    /// [`Backend::restore_checkpoint`] (one copy per slot: a later call
    /// replaces it).
    fn save_checkpoint(&mut self, slot: Slot);
    /// Puts back the state of the last [`Backend::save_checkpoint`] into
    /// `slot`, bit for bit; false (and nothing changed) when there is none.
    fn restore_checkpoint(&mut self, slot: Slot) -> bool;
    /// Bytes the backend holds for the domain.
    fn memory_bytes(&self) -> usize;
    /// Device→host bytes read back since the backend was built (0 on the CPU).
    fn readback_bytes(&self) -> u64;
    /// The backend's own state representation, for bit-exact restarts:
    /// a layout name and its bytes.
    fn raw_state(&self) -> (String, Vec<u8>);
    /// Restores a [`Backend::raw_state`]; false (and nothing changed) when
    /// the layout is not this backend's or the size does not match.
    fn set_raw_state(&mut self, layout: &str, bytes: &[u8]) -> bool;
}

/// A cancellation flag shared between a request and the work it started:
/// the backends look at it before every integrator step and at every CG
/// convergence check, and stop with [`CalorError::Cancelled`] once it is
/// set. Clones share the flag.
#[derive(Debug, Clone, Default)]
pub struct Cancel(std::sync::Arc<std::sync::atomic::AtomicBool>);

impl Cancel {
    /// Sets the flag: the work stops at its next check.
    pub fn cancel(&self) {
        self.0.store(true, std::sync::atomic::Ordering::Relaxed);
    }

    /// Whether the flag is set.
    pub fn is_cancelled(&self) -> bool {
        self.0.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// `Err(Cancelled)` once the flag is set (at t = 0; the integrator puts in the time).
    pub(crate) fn check(&self) -> Result<()> {
        if self.is_cancelled() {
            Err(CalorError::Cancelled { time: 0.0 })
        } else {
            Ok(())
        }
    }

    /// A guard that sets the flag when dropped, unless disarmed: held by a
    /// request's future, it cancels the work when the future is dropped
    /// (the caller gone, its deadline passed).
    pub(crate) fn on_drop(&self) -> CancelOnDrop {
        CancelOnDrop(Some(self.clone()))
    }
}

/// See [`Cancel::on_drop`].
pub(crate) struct CancelOnDrop(Option<Cancel>);

impl CancelOnDrop {
    /// The request ended normally: dropping the guard cancels nothing.
    pub(crate) fn disarm(mut self) {
        self.0 = None;
    }
}

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        if let Some(c) = &self.0 {
            c.cancel();
        }
    }
}

/// A storage precision of a backend's state and operator (f32 or f64),
/// shared by the CPU and the GPU backend.
pub(crate) trait Real: Copy + Send + Sync + Default + std::fmt::Debug + bytemuck::Pod + 'static {
    /// Which one.
    const PRECISION: Precision;
    /// From f64 (rounded).
    fn from_f64(v: f64) -> Self;
    /// To f64 (exact).
    fn to_f64(self) -> f64;
    /// a + b.
    fn add(self, b: Self) -> Self;
    /// a − b.
    fn sub(self, b: Self) -> Self;
    /// a · b.
    fn mul(self, b: Self) -> Self;
}

macro_rules! real {
    ($t:ty, $p:expr) => {
        impl Real for $t {
            const PRECISION: Precision = $p;
            fn from_f64(v: f64) -> Self {
                v as $t
            }
            fn to_f64(self) -> f64 {
                self as f64
            }
            fn add(self, b: Self) -> Self {
                self + b
            }
            fn sub(self, b: Self) -> Self {
                self - b
            }
            fn mul(self, b: Self) -> Self {
                self * b
            }
        }
    };
}
real!(f32, Precision::F32);
real!(f64, Precision::F64);

/// Picks and builds a backend. `auto` takes a hardware GPU adapter when
/// there is one and the CPU otherwise (a software adapter such as llvmpipe is
/// slower than the CPU backend on the same cores), and says which in the log.
/// `gpu` takes any adapter, software ones included (for conformance tests).
pub fn create(kind: BackendKind, precision: Precision, model: &Model) -> Result<Box<dyn Backend>> {
    let cpu = |why: &str| -> Box<dyn Backend> {
        tracing::info!("backend auto: {why}; using the CPU (rayon) backend");
        match precision {
            Precision::F32 => Box::new(cpu::CpuBackend::<f32>::new(model)),
            Precision::F64 => Box::new(cpu::CpuBackend::<f64>::new(model)),
        }
    };
    let gpu = |ctx: gpu::GpuContext| -> Result<Box<dyn Backend>> {
        tracing::info!(adapter = %ctx.info.name, software = ctx.is_software(), f64 = ctx.f64, "GPU backend");
        Ok(match precision {
            Precision::F32 => Box::new(gpu::GpuBackend::<f32>::new(ctx, model)?),
            Precision::F64 => Box::new(gpu::GpuBackend::<f64>::new(ctx, model)?),
        })
    };
    match kind {
        BackendKind::Cpu => Ok(match precision {
            Precision::F32 => Box::new(cpu::CpuBackend::<f32>::new(model)),
            Precision::F64 => Box::new(cpu::CpuBackend::<f64>::new(model)),
        }),
        BackendKind::Gpu => gpu(gpu::GpuContext::shared()?),
        BackendKind::Auto => match gpu::GpuContext::shared() {
            Err(e) => Ok(cpu(&format!("no GPU ({e})"))),
            Ok(ctx) if ctx.is_software() => Ok(cpu(&format!("the only adapter, {}, is a software one", ctx.info.name))),
            Ok(ctx) if precision == Precision::F64 && !ctx.f64 => {
                Ok(cpu(&format!("adapter {} has no f64 shaders", ctx.info.name)))
            }
            Ok(ctx) => gpu(ctx).or_else(|e| Ok(cpu(&format!("the GPU backend refused this domain ({e})")))),
        },
    }
}
