//! Time integration: the step-size policy (stability bound, subcycling,
//! landing exactly on requested times) over a backend's primitives.

pub(crate) mod rkl2;

use crate::backend::{Backend, Cancel};
use crate::error::{CalorError, Result};
use crate::scene::{IntegratorKind, Numerics, TimeStep};

/// A clock and its counters: simulated time and what it took to get there.
/// The one record of them, kept by a domain, its checkpoints and snapshots,
/// and reported by `calor run`, the batch runs and the service; an advance
/// answers the span it took as one ([`Clock::since`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Clock {
    /// Simulated time \[s\].
    pub time: f64,
    /// Integrator steps taken, explicit substeps included [-].
    pub steps: u64,
    /// Heat that entered through boundaries and sources \[J\].
    pub heat_in: f64,
    /// Conjugate-gradient iterations (implicit integrators) [-].
    pub cg_iterations: u64,
    /// RKL2 stages, each one operator application [-].
    pub stages: u64,
}

impl Clock {
    /// What was done from `earlier` to this clock: the time span and the
    /// counts in between.
    pub fn since(&self, earlier: &Clock) -> Clock {
        Clock {
            time: self.time - earlier.time,
            steps: self.steps - earlier.steps,
            heat_in: self.heat_in - earlier.heat_in,
            cg_iterations: self.cg_iterations - earlier.cg_iterations,
            stages: self.stages - earlier.stages,
        }
    }

    /// Adds the counts of `span` (steps, heat, CG iterations, stages), not
    /// its time: the clock's time is kept by the stepper that advanced it.
    pub fn add_counts(&mut self, span: &Clock) {
        self.steps += span.steps;
        self.heat_in += span.heat_in;
        self.cg_iterations += span.cg_iterations;
        self.stages += span.stages;
    }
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
    /// RKL2's most stages per step (see [`Numerics::max_stages`]).
    pub max_stages: usize,
    /// RKL2's `auto` step over the time since the start [-] (see
    /// [`Numerics::step_fraction`]).
    pub step_fraction: f64,
    /// Where RKL2's `auto` steps measure their transient from \[s\]: 0, or
    /// the last breakpoint of a value in time, where the loads change
    /// and a new transient starts (`Domain::advance_scheduled`).
    pub transient_origin: f64,
    /// The radiation Newton iteration's tolerance [-] (see
    /// [`Numerics::radiation_tolerance`]).
    pub radiation_tol: f64,
    /// Its iteration limit [-].
    pub radiation_max_iter: usize,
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
            max_stages: num.max_stages,
            step_fraction: num.step_fraction,
            transient_origin: 0.0,
            radiation_tol: num.radiation_tolerance(),
            radiation_max_iter: num.radiation_max_iterations,
            warned: false,
        }
    }

    /// The stable step of an explicit stage: safety × bound \[s\].
    fn stage_bound(&self) -> f64 {
        self.safety * self.dt_bound
    }

    /// The stable step of `max_stages` RKL2 stages \[s\].
    fn rkl2_longest(&self) -> f64 {
        self.stage_bound() * rkl2::step_ratio(self.max_stages)
    }

    /// The step the integrator takes \[s\]: `auto` is safety × bound; an
    /// explicit step above the bound is split in substeps of at most
    /// safety × bound (see [`Stepper::advance`]).
    /// For RKL2, `auto` is the stable step of [`Stepper::max_stages`] stages
    /// (the longest step; [`Stepper::plan`] shortens it to land on stops).
    pub fn step(&self) -> f64 {
        match (self.requested, self.kind) {
            (TimeStep::Auto, IntegratorKind::Rkl2) => self.rkl2_longest(),
            (TimeStep::Auto, _) => self.stage_bound(),
            (TimeStep::Fixed(dt), _) => dt,
        }
    }

    /// Substeps for a step of `dt`: 1 when the integrator takes it whole.
    /// Explicit steps above the bound are split into steps of at most
    /// safety × bound; RKL2 steps that need more than `max_stages` into
    /// steps of at most `max_stages` stages.
    pub fn substeps(&self, dt: f64) -> usize {
        match self.kind {
            IntegratorKind::Explicit if dt > self.dt_bound => (dt / self.stage_bound()).ceil() as usize,
            IntegratorKind::Rkl2 => (dt / self.rkl2_longest()).ceil().max(1.0) as usize,
            _ => 1,
        }
    }

    /// RKL2 stages for a step of `dt` (within [`Stepper::substeps`]): the
    /// fewest that make it stable.
    pub fn stages(&self, dt: f64) -> usize {
        rkl2::stages_for(dt / self.stage_bound()).min(self.max_stages)
    }

    /// The steps from `t0` to `t1`: (length, count) runs, in order. With a
    /// fixed step, or `auto` for the single-step integrators, whole steps
    /// then one shorter step that lands on t1 (no sliver below 1e-9 of a
    /// step). RKL2 with `auto` takes steps that grow with the time since the
    /// start (or [`Stepper::transient_origin`]), each at most
    /// [`Stepper::step_fraction`] × that time, at least one
    /// explicit step and at most [`Stepper::step`], scaled to land on t1.
    pub fn plan(&self, t0: f64, t1: f64) -> Vec<(f64, u64)> {
        let span = t1 - t0;
        if span <= 0.0 {
            return Vec::new();
        }
        let dt = self.step();
        if self.kind == IntegratorKind::Rkl2 && self.requested == TimeStep::Auto {
            let (lo, hi) = (self.stage_bound(), dt);
            let mut lens = Vec::new();
            let mut t = t0;
            while t < t1 {
                let l = (self.step_fraction * (t - self.transient_origin)).clamp(lo, hi);
                lens.push(l);
                t += l;
            }
            let scale = span / lens.iter().sum::<f64>();
            return lens.into_iter().map(|l| (l * scale, 1)).collect();
        }
        let mut whole = (span / dt).floor() as u64;
        let mut rest = span - whole as f64 * dt;
        if rest < 1e-9 * dt && whole > 0 {
            whole -= 1;
            rest += dt;
        }
        [(dt, whole), (rest, 1)].into_iter().filter(|r| r.1 > 0 && r.0 > 0.0).collect()
    }

    /// Steps (substeps included) and operator applications (one per
    /// explicit step, s per RKL2 step; the θ-methods' CG iterations are
    /// not known before the solve and count as one) from `t0` to `t1`.
    pub fn work(&self, t0: f64, t1: f64) -> (u64, u64) {
        let (mut steps, mut applications) = (0, 0);
        for (len, count) in self.plan(t0, t1) {
            let sub = self.substeps(len) as u64;
            let per = if self.kind == IntegratorKind::Rkl2 { self.stages(len / sub as f64) as u64 } else { 1 };
            steps += count * sub;
            applications += count * sub * per;
        }
        (steps, applications)
    }

    /// The end times of the steps from `t0` to `t1` that [`Stepper::advance`]
    /// takes (substeps not listed), in order, lazily; the last is t1 itself.
    pub fn step_end_times(&self, t0: f64, t1: f64) -> impl Iterator<Item = f64> {
        let plan = self.plan(t0, t1);
        let total: u64 = plan.iter().map(|r| r.1).sum();
        plan.into_iter().flat_map(|(len, count)| std::iter::repeat_n(len, count as usize)).scan(
            (t0, 0u64),
            move |(t, k), len| {
                *t += len;
                *k += 1;
                Some(if *k == total { t1 } else { *t })
            },
        )
    }

    /// [`Stepper::step_end_times`], at most `limit` of them evenly picked
    /// when there are more (the last always): stops there cost no extra step.
    pub fn step_ends(&self, t0: f64, t1: f64, limit: usize) -> Vec<f64> {
        let total: u64 = self.plan(t0, t1).iter().map(|r| r.1).sum();
        let stride = total.div_ceil(limit.max(1) as u64).max(1);
        self.step_end_times(t0, t1)
            .enumerate()
            .filter(|&(k, _)| (k as u64 + 1) % stride == 0 || k as u64 + 1 == total)
            .map(|(_, t)| t)
            .collect()
    }

    /// Warns once that steps of `len` are split into `sub` substeps.
    fn warn_subcycling(&mut self, len: f64, sub: usize) {
        if sub > 1 && !self.warned {
            tracing::warn!(
                requested = len,
                explicit_bound = self.dt_bound,
                longest = self.step(),
                max_stages = self.max_stages,
                substeps = sub,
                integrator = ?self.kind,
                "time step above the integrator's stable step: subcycling"
            );
            self.warned = true;
        }
    }

    /// Advances `backend` from `t0` to exactly `t1` \[s\].
    ///
    /// `time` and the counts of `st` (the span so far; its `time` is the
    /// caller's to set) are updated as steps complete, so that after an error
    /// (a CG solve that did not converge) they describe the state the backend
    /// is left in: the steps before the failed one. A set `cancel` stops it
    /// with [`CalorError::Cancelled`] at the next step or CG check; the state
    /// is then partly advanced and the caller puts back a saved one.
    pub fn advance(
        &mut self,
        backend: &mut dyn Backend,
        time: &mut f64,
        t1: f64,
        st: &mut Clock,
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
        // plan() holds no empty run.
        for (len, count) in self.plan(t0, t1) {
            match self.kind {
                IntegratorKind::Explicit => {
                    let sub = self.substeps(len);
                    self.warn_subcycling(len, sub);
                    let n = count as usize * sub;
                    st.heat_in += backend.explicit_steps(len / sub as f64, n, cancel).map_err(at(*time))?;
                    st.steps += n as u64;
                    *time += len * count as f64;
                }
                IntegratorKind::Rkl2 => {
                    let sub = self.substeps(len);
                    self.warn_subcycling(len, sub);
                    let tau = len / sub as f64;
                    let s = self.stages(tau);
                    // O(s²) to compute, against s operator applications per step.
                    let c = rkl2::coefficients(s);
                    for _ in 0..count * sub as u64 {
                        st.heat_in += backend.rkl2_step(tau, &c, cancel).map_err(at(*time))?;
                        st.steps += 1;
                        st.stages += s as u64;
                        *time += tau;
                    }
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
