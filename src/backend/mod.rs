//! Backends: where the state lives and the steps run. The CPU backend
//! (rayon) is the reference; the wgpu backend implements the same trait.

pub mod cpu;

use crate::error::{CalorError, Result};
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
    fn explicit_steps(&mut self, dt: f64, n: usize) -> f64;
    /// One θ-method step of `dt` [s] solved with Jacobi-preconditioned
    /// conjugate gradients to relative residual `tol` within `max_iter`
    /// iterations. On failure the state is left as it was.
    fn theta_step(&mut self, dt: f64, theta: f64, tol: f64, max_iter: usize) -> Result<SolveReport>;
    /// Temperatures [K].
    fn temperature(&self) -> Vec<f64>;
    /// Replaces the temperatures [K].
    fn set_temperature(&mut self, t: &[f64]);
    /// Thermal energy Σ m c (T − T_initial) [J], accumulated in f64.
    fn thermal_energy(&self) -> f64;
    /// Bytes the backend holds for the domain.
    fn memory_bytes(&self) -> usize;
}

/// Picks and builds a backend. `auto` uses the CPU: this build has no GPU
/// backend yet, and it says so in the log.
pub fn create(kind: BackendKind, precision: Precision, model: &Model) -> Result<Box<dyn Backend>> {
    match kind {
        BackendKind::Gpu => Err(CalorError::BackendUnavailable {
            backend: "gpu".into(),
            reason: "this build has no wgpu backend yet; use backend = \"cpu\" or \"auto\"".into(),
        }),
        BackendKind::Auto | BackendKind::Cpu => {
            if kind == BackendKind::Auto {
                tracing::info!("backend auto: no GPU backend in this build, using the CPU (rayon) backend");
            }
            Ok(match precision {
                Precision::F32 => Box::new(cpu::CpuBackend::<f32>::new(model)),
                Precision::F64 => Box::new(cpu::CpuBackend::<f64>::new(model)),
            })
        }
    }
}
