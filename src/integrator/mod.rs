//! Time integration: the step-size policy (stability bound, subcycling,
//! landing exactly on requested times) over a backend's primitives.

use crate::backend::{Backend, Cancel};
use crate::error::{CalorError, Result};
use crate::scene::{IntegratorKind, Numerics, TimeStep};

/// What an advance did.
#[derive(Debug, Clone, Copy, Default)]
pub struct AdvanceStats {
    /// Steps taken (explicit substeps included).
    pub steps: u64,
    /// Heat that entered \[J\].
    pub heat_in: f64,
    /// Conjugate-gradient iterations (implicit).
    pub cg_iterations: u64,
}

/// The stepping policy of a domain.
#[derive(Debug, Clone)]
pub struct Stepper {
    /// Integrator.
    pub kind: IntegratorKind,
    /// Forward Euler's Gershgorin bound \[s\].
    pub dt_bound: f64,
    /// Safety factor on the bound [-] (see [`Numerics::safety_factor`]).
    pub safety: f64,
    /// The scene's time step.
    pub requested: TimeStep,
    /// CG tolerance and iteration limit.
    pub tol: f64,
    /// CG iteration limit.
    pub max_iter: usize,
    warned: bool,
}

impl Stepper {
    /// The policy for `numerics` on an operator with explicit bound `dt_bound`.
    pub fn new(num: &Numerics, dt_bound: f64) -> Self {
        Stepper {
            kind: num.integrator,
            dt_bound,
            safety: num.safety_factor,
            requested: num.time_step,
            tol: num.solver_tolerance(),
            max_iter: num.solver_max_iterations,
            warned: false,
        }
    }

    /// The step the integrator takes \[s\]: `auto` is safety × bound; an
    /// explicit step above the bound is split in substeps of at most
    /// safety × bound (see [`Stepper::advance`]).
    pub fn step(&self) -> f64 {
        match self.requested {
            TimeStep::Auto => self.safety * self.dt_bound,
            TimeStep::Fixed(dt) => dt,
        }
    }

    /// Explicit substeps for a step of `dt`: 1 when within the bound.
    pub fn substeps(&self, dt: f64) -> usize {
        if self.kind != IntegratorKind::Explicit || dt <= self.dt_bound {
            1
        } else {
            (dt / (self.safety * self.dt_bound)).ceil() as usize
        }
    }

    /// Advances `backend` from `t0` to exactly `t1` \[s\].
    ///
    /// `time` and `st` are updated as steps complete, so that after an error
    /// (a CG solve that did not converge) they describe the state the backend
    /// is left in: the steps before the failed one. A set `cancel` stops it
    /// with [`CalorError::Cancelled`] at the next step or CG check; the state
    /// is then partly advanced and the caller puts back a saved one.
    pub fn advance(
        &mut self,
        backend: &mut dyn Backend,
        time: &mut f64,
        t1: f64,
        st: &mut AdvanceStats,
        cancel: &Cancel,
    ) -> Result<()> {
        let at = |t: f64| {
            move |e: CalorError| match e {
                CalorError::Cancelled { .. } => CalorError::Cancelled { time: t },
                e => e,
            }
        };
        let t0 = *time;
        if t1 <= t0 {
            return Ok(());
        }
        let dt = self.step();
        let span = t1 - t0;
        // Whole steps, then one shorter step to land on t1 (no sliver below 1e-9 dt).
        let mut whole = (span / dt).floor() as u64;
        let mut rest = span - whole as f64 * dt;
        if rest < 1e-9 * dt && whole > 0 {
            whole -= 1;
            rest += dt;
        }
        for (len, count) in [(dt, whole), (rest, 1)] {
            if count == 0 || len <= 0.0 {
                continue;
            }
            match self.kind {
                IntegratorKind::Explicit => {
                    let sub = self.substeps(len);
                    if sub > 1 && !self.warned {
                        tracing::warn!(
                            requested = len,
                            bound = self.dt_bound,
                            substeps = sub,
                            "time step above the explicit stability bound: subcycling"
                        );
                        self.warned = true;
                    }
                    let n = count as usize * sub;
                    st.heat_in += backend.explicit_steps(len / sub as f64, n, cancel).map_err(at(*time))?;
                    st.steps += n as u64;
                    *time += len * count as f64;
                }
                _ => {
                    for _ in 0..count {
                        let r = backend.theta_step(len, self.kind.theta(), self.tol, self.max_iter, cancel).map_err(
                            |e| match e {
                                CalorError::SolverDiverged { iterations, residual, tolerance, .. } => {
                                    CalorError::SolverDiverged { iterations, residual, tolerance, time: *time }
                                }
                                e => at(*time)(e),
                            },
                        )?;
                        *time += len;
                        st.heat_in += r.heat_in;
                        st.steps += 1;
                        st.cg_iterations += r.iterations as u64;
                    }
                }
            }
        }
        *time = t1;
        Ok(())
    }
}
