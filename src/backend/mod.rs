//! Backends: where the state lives and the steps run. The CPU backend
//! (rayon) is the reference; the wgpu backend implements the same trait.

pub mod cpu;
pub mod gpu;

use crate::error::Result;
use crate::model::Model;
use crate::scene::{BackendKind, Precision};

/// What one implicit step did.
#[derive(Debug, Clone, Copy, Default)]
pub struct SolveReport {
    /// Heat that entered through boundaries and sources during the step [J].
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

/// The operations an integrator needs from a backend.
pub trait Backend: Send {
    /// A short description for logs and result files, e.g. `cpu`.
    fn name(&self) -> &'static str;
    /// Storage precision.
    fn precision(&self) -> Precision;
    /// Replaces the load: power f [W] and convective diagonal D [W/K]
    /// (see [`Model::load`]).
    fn set_load(&mut self, power: &[f64], robin: &[f64]);
    /// `n` forward-Euler steps of `dt` [s]; returns the heat that entered [J].
    fn explicit_steps(&mut self, dt: f64, n: usize) -> Result<f64>;
    /// One θ-method step of `dt` [s] solved with Jacobi-preconditioned
    /// conjugate gradients to relative residual `tol` within `max_iter`
    /// iterations. On failure the state is left as it was.
    fn theta_step(&mut self, dt: f64, theta: f64, tol: f64, max_iter: usize) -> Result<SolveReport>;
    /// Temperatures [K].
    fn temperature(&self) -> Vec<f64>;
    /// Temperatures of the listed particles [K]; a device backend reads only these.
    fn gather(&self, indices: &[u32]) -> Vec<f64> {
        let t = self.temperature();
        indices.iter().map(|&i| t[i as usize]).collect()
    }
    /// Replaces the temperatures [K].
    fn set_temperature(&mut self, t: &[f64]);
    /// Thermal energy Σ m c (T − T_initial) [J], accumulated in f64.
    fn thermal_energy(&self) -> f64;
    /// Bytes the backend holds for the domain.
    fn memory_bytes(&self) -> usize;
    /// The backend's own state representation, for bit-exact restarts:
    /// a layout name and its bytes.
    fn raw_state(&self) -> (String, Vec<u8>);
    /// Restores a [`Backend::raw_state`]; false (and nothing changed) when
    /// the layout is not this backend's or the size does not match.
    fn set_raw_state(&mut self, layout: &str, bytes: &[u8]) -> bool;
}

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
