//! A domain: a scene's bodies built, assembled and resident on a backend,
//! with its clock and energy account.

use glam::DVec3;

use crate::backend::{self, Backend, Cancel, ReadoutId};
use crate::error::{CalorError, Result};
use crate::geometry::cost::Plan;
use crate::geometry::Geometry;
pub use crate::integrator::Clock;
use crate::integrator::Stepper;
use crate::model::enclosure::Aitken;
use crate::model::readout::WallCondition;
use crate::model::{
    ElementLoad, FoldedLoad, Irradiated, Linearised, Model, PointStencil, Readout, WallForm, WallStencil,
};
use crate::scene::{BackendKind, IntegratorKind, Precision, Scene, Setup};

/// A probe's points and their stencils.
#[derive(Debug, Clone)]
pub struct ProbeSet {
    /// Probe name.
    pub name: String,
    /// Points \[m\].
    pub points: Vec<DVec3>,
    /// One stencil per point.
    pub stencils: Vec<PointStencil>,
}

/// |e − q| / max(|e|, |q|), 0 when both vanish: how far an energy change `e`
/// is from the heat `q` that caused it [-].
pub(crate) fn relative_balance(e: f64, q: f64) -> f64 {
    balance_within(e, q, 0.0)
}

/// |e − q| / max(|e|, |q|, `floor`), 0 when all vanish [-].
fn balance_within(e: f64, q: f64, floor: f64) -> f64 {
    let s = e.abs().max(q.abs()).max(floor);
    if s > 0.0 {
        (e - q).abs() / s
    } else {
        0.0
    }
}

/// A domain's state as it was at one moment, to roll back to (a tentative
/// coupling step's starting point): loads, clock and energy account here;
/// the state itself stays where it lives, copied by the backend
/// ([`Backend::save_checkpoint`]), so nothing of it crosses to the host.
#[derive(Debug, Clone)]
pub struct Checkpoint {
    loads: Vec<ElementLoad>,
    /// The coupled walls' irradiation ([`crate::model::Radiating::irradiated`]).
    irradiated: Vec<Option<Irradiated>>,
    /// [`Domain::radiated_heat`] per radiating wall \[J\].
    radiated: Vec<f64>,
    /// The enclosures' irradiations ([`crate::model::Radiating`]'s), the
    /// next linearisation's start.
    irradiations: Vec<f64>,
    clock: Clock,
    energy: f64,
    generation: u64,
}

impl Checkpoint {
    /// Simulated time of the state \[s\].
    pub fn time(&self) -> f64 {
        self.clock.time
    }
    /// Integrator steps since t = 0 of the state [-].
    pub fn steps(&self) -> u64 {
        self.clock.steps
    }
    /// Thermal energy of the state \[J\] (see [`Domain::thermal_energy`]).
    pub fn energy(&self) -> f64 {
        self.energy
    }
}

/// Why boundary `boundary`, which declares no emissivity, refuses an irradiation.
pub(crate) fn no_emissivity(boundary: &str) -> String {
    format!(
        "boundary `{boundary}` declares no emissivity, so it absorbs and emits nothing: \
         add `emissivity` to its [[boundary]], or send the net radiative flux"
    )
}

/// What a coupled code sent one `coupled` boundary, element by element
/// ([`Domain::set_coupled_many`]).
#[derive(Debug, Clone, Copy)]
pub struct CoupledLoads<'a> {
    /// The boundary's name.
    pub boundary: &'a str,
    /// The convective part q + h (T_ref − T_w) of each element's load.
    pub loads: &'a [ElementLoad],
    /// With an irradiation: each element's G [W/m²] (none for an element no
    /// face feeds), which a boundary with an emissivity absorbs (ε G) and
    /// emits against (ε σ T_w⁴); none: no irradiation.
    pub irradiation: Option<&'a [Option<f64>]>,
}

/// The owned form of [`CoupledLoads`]: what a `coupled` boundary was sent
/// ([`Domain::coupled_loads`]).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Sent {
    pub loads: Vec<ElementLoad>,
    pub irradiation: Option<Vec<Option<f64>>>,
}

impl Sent {
    /// As [`Domain::set_coupled_many`] takes it, on boundary `boundary`.
    pub(crate) fn on<'a>(&'a self, boundary: &'a str) -> CoupledLoads<'a> {
        CoupledLoads { boundary, loads: &self.loads, irradiation: self.irradiation.as_deref() }
    }
}

/// The wall temperatures of one boundary: its elements, their stencils and
/// [`WallForm`]s (rebuilt when a convective load's h changes), and the
/// forms' rows on the backend.
struct Walls {
    elements: Vec<usize>,
    stencils: Vec<WallStencil>,
    keys: Vec<Option<u64>>,
    forms: Vec<WallForm>,
    rows: Readout,
    id: ReadoutId,
}

/// A resident domain. Its parts are read through methods; what changes them
/// ([`Domain::advance_to`], [`Domain::set_coupled`], [`Domain::set_temperature`],
/// [`Domain::set_time_step`], [`Domain::rollback`]) keeps the model, the
/// backend's load, the stable step and the clock consistent.
pub struct Domain {
    scene: Scene,
    /// The scene in indices, what the geometry and the model were built from.
    setup: Setup,
    geometry: Geometry,
    model: Model,
    backend: Box<dyn Backend>,
    stepper: Stepper,
    clock: Clock,
    probes: Vec<ProbeSet>,
    /// The probes' stencil rows, in probe and point order, and their id on the backend.
    probe_readout: (Readout, ReadoutId),
    /// Wall temperatures of the boundaries asked for so far, per boundary index.
    walls: std::collections::HashMap<usize, Walls>,
    /// Which backend checkpoint is the latest (see [`Domain::checkpoint`]).
    generation: u64,
    /// The folded power without the tabled values, where those change no
    /// sink: a step then sends only its power ([`Domain::upload_scheduled`]).
    power_base: Option<Vec<f64>>,
    /// The read-out of the radiating walls' particles
    /// ([`crate::model::Radiating::readout`]), with radiation.
    radiation_readout: Option<ReadoutId>,
    /// With radiation: the folded load without the radiating walls
    /// (`Model::fold_without_radiation`), the explicit bound of its
    /// diagonal \[s\], and the load on the backend (that base with the
    /// walls' rows, `Model::fold_radiating_rows`).
    radiation_fold: Option<(FoldedLoad, f64, FoldedLoad)>,
    /// Per radiating wall, the net radiative heat into it since the domain
    /// was built or restored, as each step applied it \[J\].
    radiated: Vec<f64>,
    /// Looked at by every advance (see [`Domain::set_cancel`]).
    cancel: Cancel,
}

/// What one more domain may cost in a daemon: particles per domain, and
/// the memory left under its limit.
#[derive(Debug, Clone, Copy)]
pub struct Budget {
    /// Particles per domain (`--max-particles`).
    pub max_particles: u64,
    /// Memory of all domains (`--max-memory`) \[bytes\].
    pub max_memory: u64,
    /// Memory the domains already held take \[bytes\].
    pub used_memory: u64,
}

impl Budget {
    /// No daemon limits: the scene's own ([`crate::scene::MAX_PARTICLES`]) still hold.
    pub const UNLIMITED: Budget = Budget { max_particles: u64::MAX, max_memory: u64::MAX, used_memory: 0 };

    /// Refuses `particles` or `bytes` \[bytes\] beyond the budget with
    /// [`CalorError::Limit`], naming the `calor serve` flag.
    pub fn check(&self, particles: u64, bytes: u64) -> Result<()> {
        if particles > self.max_particles {
            return Err(CalorError::Limit {
                what: "particles per domain",
                value: particles,
                limit: self.max_particles,
                flag: "--max-particles",
            });
        }
        let total = self.used_memory.saturating_add(bytes);
        if total > self.max_memory {
            return Err(CalorError::Limit {
                what: "memory of all domains [bytes]",
                value: total,
                limit: self.max_memory,
                flag: "--max-memory",
            });
        }
        Ok(())
    }
}

impl Domain {
    /// Builds a domain; `backend` and `precision` override the scene's when given.
    pub fn new(scene: Scene, backend: Option<BackendKind>, precision: Option<Precision>) -> Result<Domain> {
        Self::new_within(scene, backend, precision, Budget::UNLIMITED, &Cancel::default())
    }

    /// [`Domain::new`] within a `budget` (a daemon's limits): the [`BuildCost`](crate::geometry::BuildCost) is
    /// checked against it before anything large is allocated (its particle
    /// count is exact, its memory an estimate that counts the surface). A set `cancel` stops the build between its
    /// phases (fill, assembly, backend) with [`CalorError::Cancelled`].
    pub fn new_within(
        scene: Scene,
        backend: Option<BackendKind>,
        precision: Option<Precision>,
        budget: Budget,
        cancel: &Cancel,
    ) -> Result<Domain> {
        Self::build(scene, (backend, precision), budget, cancel, None)
    }

    /// [`Domain::new_within`] with the enclosures' view factors given (a
    /// snapshot's) instead of cast.
    pub(crate) fn build(
        scene: Scene,
        (backend, precision): (Option<BackendKind>, Option<Precision>),
        budget: Budget,
        cancel: &Cancel,
        views: Option<Vec<crate::model::enclosure::ViewFactors>>,
    ) -> Result<Domain> {
        let precision = precision.unwrap_or(scene.numerics.precision);
        let clock = std::time::Instant::now();
        let lap = |phase: &str| tracing::debug!(phase, seconds = clock.elapsed().as_secs_f64(), "domain build");
        let setup = scene.setup();
        let plan = Plan::of(&setup)?;
        budget.check(plan.cost.particles, plan.cost.bytes(precision))?;
        cancel.check()?;
        let geometry = Geometry::fill(&setup, plan)?;
        lap("fill");
        budget.check(geometry.len() as u64, 0)?;
        cancel.check()?;
        let model = Model::build_with(&setup, &geometry, views)?;
        lap("model");
        cancel.check()?;
        let kind = backend.unwrap_or(scene.numerics.backend);
        let mut be = backend::create(kind, precision, &model)?;
        lap("backend");
        let stepper = Stepper::new(&scene.numerics, model.stable_dt(&model.fold().diagonal));
        let mut probes = Vec::new();
        for (i, (p, points)) in scene.probes.iter().zip(&setup.probes).enumerate() {
            let stencils = points
                .iter()
                .map(|&x| model.point_stencil(&setup, &geometry, x, &format!("probe[{i}]")))
                .collect::<Result<Vec<_>>>()?;
            probes.push(ProbeSet { name: p.name.clone(), points: points.clone(), stencils });
        }
        let rows = Readout::new(probes.iter().flat_map(|p| p.stencils.iter().flat_map(|s| s.rows())));
        let id = be.add_readout(&rows)?;
        lap("probes");
        let probe_readout = (rows, id);
        let power_base = Self::power_base(&model);
        let radiation_readout =
            if model.radiation.is_empty() { None } else { Some(be.add_readout(&model.radiation.readout())?) };
        let radiated = vec![0.0; model.radiation.walls.len()];
        Ok(Domain {
            scene,
            setup,
            geometry,
            model,
            backend: be,
            stepper,
            clock: Clock::default(),
            probes,
            probe_readout,
            walls: Default::default(),
            generation: 0,
            power_base,
            radiation_readout,
            radiation_fold: None,
            radiated,
            cancel: Cancel::default(),
        })
    }

    /// The scene it was built from.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The scene in indices ([`Setup::resolve`]), what it was built from.
    pub fn setup(&self) -> &Setup {
        &self.setup
    }
    /// Particles and surface elements.
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }
    /// The assembled physics.
    pub fn model(&self) -> &Model {
        &self.model
    }
    /// The step policy.
    pub fn stepper(&self) -> &Stepper {
        &self.stepper
    }
    /// Clock and energy account.
    pub fn clock(&self) -> Clock {
        self.clock
    }
    /// Simulated time \[s\].
    pub fn time(&self) -> f64 {
        self.clock.time
    }
    /// Integrator steps taken, substeps included.
    pub fn steps(&self) -> u64 {
        self.clock.steps
    }
    /// Heat that entered through boundaries and sources since t = 0 \[J\].
    pub fn heat_in(&self) -> f64 {
        self.clock.heat_in
    }
    /// CG iterations taken.
    pub fn cg_iterations(&self) -> u64 {
        self.clock.cg_iterations
    }
    /// RKL2 stages taken.
    pub fn stages(&self) -> u64 {
        self.clock.stages
    }
    /// The scene's probes.
    pub fn probes(&self) -> &[ProbeSet] {
        &self.probes
    }

    /// Sets the integrator's step: `auto`, or a fixed step \[s\], finite and > 0
    /// (an explicit step above the stable bound is subcycled).
    pub fn set_time_step(&mut self, step: crate::scene::TimeStep) -> Result<()> {
        if let crate::scene::TimeStep::Fixed(dt) = step {
            if !(dt.is_finite() && dt > 0.0) {
                return Err(CalorError::InvalidArgument {
                    field: "time_step".into(),
                    reason: format!("{dt} is not a finite step > 0 s"),
                });
            }
        }
        self.stepper.requested = step;
        Ok(())
    }

    /// The backend's name and precision.
    pub fn backend_info(&self) -> (&'static str, Precision) {
        (self.backend.name(), self.backend.precision())
    }

    /// Bytes held by the backend.
    pub fn memory_bytes(&self) -> usize {
        self.backend.memory_bytes()
    }

    /// Bytes held on the host by the geometry and the model (the backend's
    /// own, [`Domain::memory_bytes`], come on top; on the CPU backend they
    /// are host bytes too).
    pub fn host_bytes(&self) -> usize {
        self.geometry.heap_bytes() + self.model.heap_bytes()
    }

    /// Makes later advances stop at their next integrator step or CG check
    /// once `cancel` is set (one token per request; a fresh domain has one
    /// that is never set).
    pub fn set_cancel(&mut self, cancel: Cancel) {
        self.cancel = cancel;
    }

    /// Advances to time `t` \[s\] (exactly). On a solver failure the domain is
    /// left after the last step that succeeded, with its clock and energy
    /// account consistent with it. Cancelled ([`CalorError::Cancelled`], see
    /// [`Domain::set_cancel`]), the state may be partly advanced past the
    /// clock: put back a checkpoint (the coupling session does).
    pub fn advance_to(&mut self, t: f64) -> Result<Clock> {
        if !t.is_finite() || t < self.clock.time {
            return Err(CalorError::InvalidArgument {
                field: "time".into(),
                reason: format!("{t} is not a finite time at or after the current {}", self.clock.time),
            });
        }
        let (t0, mut st) = (self.clock.time, Clock::default());
        let r = if !self.model.radiation.is_empty() {
            self.advance_radiating(t, &mut st)
        } else if self.model.schedule.is_empty() {
            self.stepper.advance(self.backend.as_mut(), &mut self.clock.time, t, &mut st, &self.cancel)
        } else {
            self.advance_scheduled(t, &mut st)
        };
        st.time = self.clock.time - t0;
        self.clock.add_counts(&st);
        r?;
        Ok(st)
    }

    /// [`Domain::advance_to`] with values in time (`model::schedule`): the
    /// span is cut at every breakpoint; where every value holds one value
    /// the span is one advance with that load, elsewhere each step applies
    /// the values' means over itself. At the end the loads are the values
    /// at `t`, which read-outs at `t` report.
    fn advance_scheduled(&mut self, t: f64, st: &mut Clock) -> Result<()> {
        let breaks = self.model.schedule.breakpoints();
        let r = (|| {
            while self.clock.time < t {
                let now = self.clock.time;
                self.stepper.transient_origin = Self::transient_origin(&breaks, now);
                let stop = breaks.iter().copied().find(|&b| b > now && b < t).unwrap_or(t);
                let end = if self.model.schedule.is_constant_over(now, stop) {
                    stop
                } else {
                    self.stepper.step_end_times(now, stop).next().unwrap_or(stop)
                };
                // RKL2 evaluates a power that changes linearly over the step
                // at each stage's time; every other integrator, and RKL2
                // where a sink changes or the step is cut in substeps,
                // applies the step's mean.
                let staged = self.stepper.kind == crate::scene::IntegratorKind::Rkl2
                    && end > now
                    && !self.model.schedule.is_constant_over(now, end)
                    && self.stepper.substeps(end - now) == 1;
                match (&self.power_base, staged) {
                    (Some(base), true) => {
                        let (schedule, map) = (&mut self.model.schedule, &self.model.flux_map);
                        schedule.apply_at(end, true, &mut self.model.loads);
                        let p1 = schedule.power(base, &self.model.loads, map);
                        schedule.apply_at(now, false, &mut self.model.loads);
                        let p0 = schedule.power(base, &self.model.loads, map);
                        let rate: Vec<f64> = p1.iter().zip(&p0).map(|(b, a)| (b - a) / (end - now)).collect();
                        self.backend.set_power(&p0);
                        self.backend.set_power_rate(Some(&rate));
                    }
                    _ => {
                        self.model.schedule.apply(now, end, &mut self.model.loads);
                        self.upload_scheduled();
                    }
                }
                let r = self.stepper.advance(self.backend.as_mut(), &mut self.clock.time, end, st, &self.cancel);
                self.backend.set_power_rate(None);
                r?;
            }
            Ok(())
        })();
        self.refresh_loads();
        r
    }

    /// [`Domain::advance_to`] with radiating walls (`model::radiation`): one
    /// step at a time, each with the radiation linearised about the state
    /// at its start (explicit, RKL2: forward Euler's rate is then exactly
    /// the non-linear law's) or about the step's θ-mean iterated to
    /// convergence (implicit integrators, [`Domain::newton_step`]). Values
    /// in time are cut at their breakpoints and applied as step means, as
    /// in [`Domain::advance_scheduled`].
    fn advance_radiating(&mut self, t: f64, st: &mut Clock) -> Result<()> {
        let mut breaks = self.model.schedule.breakpoints();
        breaks.extend(self.model.radiation.breakpoints());
        breaks.sort_by(f64::total_cmp);
        breaks.dedup();
        let varies = !self.model.schedule.is_empty() || self.model.radiation.varies();
        let r = (|| {
            while self.clock.time < t {
                let now = self.clock.time;
                self.stepper.transient_origin = Self::transient_origin(&breaks, now);
                let stop = breaks.iter().copied().find(|&b| b > now && b < t).unwrap_or(t);
                let start = self.radiating_temperatures()?;
                // The stable step at the state now, then the step it allows
                // (one substep of a step the integrator would split).
                let mut lin = self.linearise(&start, (now, now))?;
                self.upload_radiation();
                let first = self.stepper.step_end_times(now, stop).next().unwrap_or(stop);
                let sub = self.stepper.substeps(first - now);
                let mut end = if sub > 1 { now + (first - now) / sub as f64 } else { first };
                if matches!(self.stepper.kind, IntegratorKind::Implicit | IntegratorKind::CrankNicolson) {
                    // In equal parts of at most the exchange time.
                    let parts = ((end - now) / self.exchange_time()).ceil();
                    if parts > 1.0 {
                        end = now + (end - now) / parts;
                    }
                }
                if varies {
                    lin = self.linearise(&start, (now, end))?;
                    if self.model.schedule.is_empty() {
                        self.upload_radiation();
                    } else {
                        // The other tabled loads change the base.
                        self.model.schedule.apply(now, end, &mut self.model.loads);
                        self.upload_loads();
                    }
                }
                let applied = match self.stepper.kind {
                    IntegratorKind::Explicit | IntegratorKind::Rkl2 => {
                        self.stepper.advance(self.backend.as_mut(), &mut self.clock.time, end, st, &self.cancel)?;
                        lin.radiated
                    }
                    IntegratorKind::Implicit | IntegratorKind::CrankNicolson => {
                        self.newton_step(&start, lin, now, end, st)?
                    }
                };
                self.radiated.iter_mut().zip(applied).for_each(|(q, p)| *q += p * (end - now));
            }
            Ok(())
        })();
        self.refresh_loads();
        r
    }

    /// One θ-method step from `now` to `end` with radiating walls, the
    /// radiation linearised about the wall temperatures of the step's
    /// θ-mean state θ T¹ + (1 − θ) T⁰, and solved again from the same start
    /// until those move by at most the tolerance (Newton's iteration,
    /// `model::radiation`).
    /// The first solve takes the linearisation the caller set, about T⁰,
    /// whose wall temperatures are `walls` \[K\]. `start` holds T⁰ of the
    /// radiating walls' particles \[K\]. Returns each wall's radiative power
    /// in the step \[W\] (at its converged linearisation). On failure the
    /// state is the step's start.
    fn newton_step(
        &mut self,
        start: &[f64],
        mut lin: Linearised,
        now: f64,
        end: f64,
        st: &mut Clock,
    ) -> Result<Vec<f64>> {
        let theta = self.stepper.kind.theta();
        let (tol, max) = (self.stepper.radiation_tol, self.stepper.radiation_max_iter);
        self.backend.save_checkpoint(backend::Slot::Step);
        let mut cg = 0;
        // With enclosures the exchange between walls is iterated with the
        // linearisation, relaxed (`model::enclosure::Aitken`) from the
        // point each solve was linearised about to the θ-mean it reached.
        let mut aitken = self.model.radiation.has_enclosures().then(Aitken::default);
        let mut point = start.to_vec();
        for iteration in 1..=max {
            let (mut span, mut time) = (Clock::default(), now);
            let r = self.stepper.advance(self.backend.as_mut(), &mut time, end, &mut span, &self.cancel);
            cg += span.cg_iterations;
            let fail = |d: &mut Domain, st: &mut Clock, e| {
                d.backend.restore_checkpoint(backend::Slot::Step);
                st.cg_iterations += cg;
                Err(e)
            };
            if let Err(e) = r {
                return fail(self, st, e);
            }
            let reached = self.radiating_temperatures()?;
            let mean: Vec<f64> = reached.iter().zip(start).map(|(b, a)| theta * b + (1.0 - theta) * a).collect();
            let mean = match &mut aitken {
                Some(a) => a.next(&point, &mean),
                None => mean,
            };
            let next = match self.linearise(&mean, (now, end)) {
                Ok(next) => next,
                Err(e) => return fail(self, st, e),
            };
            let change = lin.walls.iter().zip(&next.walls).map(|(a, b)| ((b - a) / b).abs()).fold(0.0, f64::max);
            // The step applied the last linearisation's loads.
            let applied = std::mem::replace(&mut lin, next).radiated;
            tracing::trace!(iteration, change, time = now, "radiation Newton iteration");
            point = mean;
            if change <= tol {
                span.cg_iterations = cg;
                st.add_counts(&span);
                self.clock.time = end;
                return Ok(applied);
            }
            if iteration == max {
                let e = CalorError::RadiationDiverged { iterations: iteration, change, tolerance: tol, time: now };
                return fail(self, st, e);
            }
            self.upload_radiation();
            self.backend.restore_checkpoint(backend::Slot::Step);
        }
        unreachable!("the last iteration returns")
    }

    /// The temperatures of the radiating walls' particles \[K\]
    /// ([`crate::model::Radiating::particles`]; one value per particle crosses).
    fn radiating_temperatures(&self) -> Result<Vec<f64>> {
        let id = self.radiation_readout.ok_or_else(|| CalorError::Internal { reason: "no radiating walls".into() })?;
        let o = self.model.theta_origin;
        Ok(self.backend.readout(id)?.into_iter().map(|v| v + o).collect())
    }

    /// Linearises the radiating walls about the temperatures `t` of their
    /// particles, with the values in time of the span ([`crate::model::Radiating`]),
    /// in the model's loads (not yet sent to the backend); returns the wall
    /// temperatures they are linearised about and the walls' radiative power there.
    fn linearise(&mut self, t: &[f64], span: (f64, f64)) -> Result<Linearised> {
        let m = &mut self.model;
        m.radiation.linearise(&m.flux_map, &m.conductivity, t, span, &mut m.loads)
    }

    /// Where RKL2's transient starts at time `now` \[s\]: the last
    /// breakpoint at or before it (the loads change there), else 0.
    fn transient_origin(breaks: &[f64], now: f64) -> f64 {
        breaks.iter().copied().filter(|&b| b <= now).fold(0.0, f64::max)
    }

    /// Sets the tabled loads to their values at the clock's time and the
    /// radiating walls' to their linearisation about the state (after an
    /// advance, a rollback or a restore: the loads read-outs then report),
    /// and sends them to the backend.
    fn refresh_loads(&mut self) {
        let now = self.clock.time;
        if !self.model.schedule.is_empty() {
            self.stepper.transient_origin = Self::transient_origin(&self.model.schedule.breakpoints(), now);
            self.model.schedule.apply(now, now, &mut self.model.loads);
        }
        if !self.model.radiation.is_empty() {
            // A read-out that fails leaves the linearisation as it was.
            if let Ok(t) = self.radiating_temperatures() {
                let _ = self.linearise(&t, (now, now));
            }
        }
        if !self.model.schedule.is_empty() || !self.model.radiation.is_empty() {
            self.upload_scheduled();
        }
    }

    /// Temperatures \[K\].
    pub fn temperature(&self) -> Vec<f64> {
        self.backend.temperature()
    }

    /// Replaces the temperatures \[K\] (one per particle).
    pub fn set_temperature(&mut self, t: &[f64]) -> Result<()> {
        if t.len() != self.geometry.len() {
            return Err(CalorError::InvalidArgument {
                field: "temperature".into(),
                reason: format!("{} values for {} particles", t.len(), self.geometry.len()),
            });
        }
        // Absolute temperatures: finite and > 0 K, as every temperature input.
        if let Some(i) = t.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(CalorError::InvalidArgument {
                field: format!("temperature[{i}]"),
                reason: format!("{} K is not a finite temperature > 0 K", t[i]),
            });
        }
        self.backend.set_temperature(t);
        Ok(())
    }

    /// The backend's own state (see [`crate::backend::Backend::raw_state`]).
    pub(crate) fn raw_state(&self) -> (String, Vec<u8>) {
        self.backend.raw_state()
    }

    /// Puts back a saved state: loads, the backend state (bit-exact when the
    /// layout is this backend's, else the temperatures), clock, energy
    /// account and step.
    pub(crate) fn restore_state(
        &mut self,
        loads: &[ElementLoad],
        (irradiated, irradiations): (&[Option<Irradiated>], &[f64]),
        raw: (&str, &[u8]),
        temperature: &[f64],
        clock: Clock,
        step: crate::scene::TimeStep,
    ) -> Result<()> {
        if loads.len() != self.model.loads.len() {
            return Err(CalorError::InvalidArgument {
                field: "loads".into(),
                reason: format!("{} loads for {} surface elements", loads.len(), self.model.loads.len()),
            });
        }
        let patches = self.model.radiation.irradiations().len();
        if irradiations.len() != patches {
            return Err(CalorError::InvalidArgument {
                field: "irradiation".into(),
                reason: format!("{} enclosure irradiations for {patches} patches", irradiations.len()),
            });
        }
        if !self.model.radiation.set_irradiated(irradiated) {
            return Err(CalorError::InvalidArgument {
                field: "irradiation".into(),
                reason: format!(
                    "{} irradiated elements for {} of this scene's radiating coupled walls",
                    irradiated.len(),
                    self.model.radiation.irradiated().len()
                ),
            });
        }
        self.model.radiation.set_irradiations(irradiations);
        self.model.loads = loads.to_vec();
        self.upload_loads();
        if !self.backend.set_raw_state(raw.0, raw.1) {
            self.set_temperature(temperature)?;
        }
        self.clock = clock;
        self.stepper.requested = step;
        self.refresh_loads();
        Ok(())
    }

    /// The current state, to [`Domain::rollback`] to. The backend keeps one
    /// copy of the state: a later checkpoint replaces it, and rolling back to
    /// an earlier one is refused.
    pub fn checkpoint(&mut self) -> Checkpoint {
        self.backend.save_checkpoint(backend::Slot::Rollback);
        self.generation += 1;
        Checkpoint {
            loads: self.model.loads.clone(),
            irradiated: self.model.radiation.irradiated(),
            radiated: self.radiated.clone(),
            irradiations: self.model.radiation.irradiations(),
            clock: self.clock,
            energy: self.thermal_energy(),
            generation: self.generation,
        }
    }

    /// Puts back a [`Domain::checkpoint`] of this domain, bit for bit.
    pub fn rollback(&mut self, c: &Checkpoint) -> Result<()> {
        if c.generation != self.generation {
            return Err(CalorError::Internal {
                reason: format!("checkpoint {} is not the latest ({})", c.generation, self.generation),
            });
        }
        if c.loads.len() != self.model.loads.len()
            || c.irradiated.len() != self.model.radiation.irradiated().len()
            || !self.backend.restore_checkpoint(backend::Slot::Rollback)
        {
            return Err(CalorError::Internal { reason: "the checkpoint does not belong to this domain".into() });
        }
        self.model.loads.clone_from(&c.loads);
        self.model.radiation.set_irradiated(&c.irradiated);
        self.radiated.clone_from(&c.radiated);
        self.model.radiation.set_irradiations(&c.irradiations);
        self.upload_loads();
        self.clock = c.clock;
        self.refresh_loads();
        Ok(())
    }

    /// Device→host bytes the backend has read back since it was built.
    pub fn readback_bytes(&self) -> u64 {
        self.backend.readback_bytes()
    }

    /// Checks that every temperature is finite.
    pub(crate) fn check_finite(&self, t: &[f64]) -> Result<()> {
        match t.iter().position(|v| !v.is_finite()) {
            Some(i) => Err(CalorError::NonFinite { particle: i, time: self.clock.time }),
            None => Ok(()),
        }
    }

    /// Σ m c (T − T_initial) \[J\] (summed where the state lives: on a
    /// device, exactly, and only the per-material sums cross).
    pub fn thermal_energy(&self) -> f64 {
        self.model.thermal_energy(&self.backend.theta_sums())
    }

    /// |E − Q| / max(|E|, |Q|): the relative energy balance error (0 when
    /// both vanish). With enclosures the scale also counts the heat their
    /// walls exchanged, Σ_w |Q_w| of each wall's net radiative heat since
    /// the domain was built or restored ([`Domain::radiated_heat`]): a closed
    /// enclosure moves heat between its walls with no net heat in, so that
    /// E and Q alone are both near zero.
    pub fn energy_error(&self) -> f64 {
        let r = &self.model.radiation;
        let exchanged: f64 =
            r.enclosures.iter().flat_map(|enc| enc.walls.iter()).map(|&w| self.radiated[w].abs()).sum();
        balance_within(self.thermal_energy(), self.clock.heat_in, exchanged)
    }

    /// Probe values at the current state, one vector per probe. Before the
    /// first step the field is the initial condition, which no wall flux has
    /// acted on yet: surface points then report it without flux extrapolation.
    pub fn probe_values(&self, t: &[f64]) -> Vec<Vec<f64>> {
        let loads = self.probe_loads();
        self.probes.iter().map(|p| p.stencils.iter().map(|s| s.eval(t, &loads)).collect()).collect()
    }

    /// The loads probes see: none before the first step (see [`Domain::probe_values`]).
    fn probe_loads(&self) -> std::borrow::Cow<'_, [ElementLoad]> {
        if self.clock.steps == 0 {
            std::borrow::Cow::Owned(vec![ElementLoad::None; self.model.loads.len()])
        } else {
            std::borrow::Cow::Borrowed(&self.model.loads)
        }
    }

    /// Probe values read out on the backend (one value per stencil row crosses).
    pub fn probe_values_gathered(&self) -> Result<Vec<Vec<f64>>> {
        let (rows, id) = &self.probe_readout;
        let v = rows.temperatures(self.model.theta_origin, &self.backend.readout(*id)?);
        let loads = self.probe_loads();
        let mut k = 0;
        Ok(self
            .probes
            .iter()
            .map(|p| {
                p.stencils
                    .iter()
                    .map(|s| {
                        let m = s.rows().len();
                        k += m;
                        s.eval_rows(&v[k - m..k], &loads)
                    })
                    .collect()
            })
            .collect())
    }

    /// Wall temperatures of the elements of a boundary, in element order \[K\]:
    /// each element's [`WallForm`], the one its load is computed from (see
    /// [`crate::model::readout`]). The forms' rows are evaluated where the
    /// state lives; one value per element crosses.
    pub fn wall_temperatures(&mut self, boundary: &str) -> Result<Vec<f64>> {
        let k = self.boundary_index(boundary)?;
        if !self.walls.contains_key(&k) {
            let spec = &self.setup.boundaries[k];
            let (elements, stencils): (Vec<usize>, Vec<WallStencil>) = self
                .geometry
                .boundary_elements(k as u32)
                .map(|(id, e)| {
                    let cond = match spec.condition.fixed_temperature() {
                        Some(t_w) => WallCondition::Temperature(t_w.at(0.0), Some(id as u32)),
                        None => WallCondition::Element(id as u32),
                    };
                    let kmat = self.setup.material_of(e.body).conductivity;
                    (id, WallStencil::new(&self.geometry, e.body, e.point, e.normal, kmat, cond))
                })
                .unzip();
            let forms: Vec<WallForm> =
                elements.iter().zip(&stencils).map(|(&e, s)| self.model.wall_form(e, s)).collect();
            let rows = Readout::new(forms.iter().map(|f| f.row()));
            let id = self.backend.add_readout(&rows)?;
            let keys = elements.iter().map(|&e| WallForm::key(self.model.loads[e])).collect();
            self.walls.insert(k, Walls { elements, stencils, keys, forms, rows, id });
        }
        let w = self.walls.get_mut(&k).expect("inserted");
        let keys: Vec<Option<u64>> = w.elements.iter().map(|&e| WallForm::key(self.model.loads[e])).collect();
        if keys != w.keys {
            w.forms = w.elements.iter().zip(&w.stencils).map(|(&e, s)| self.model.wall_form(e, s)).collect();
            w.rows = Readout::new(w.forms.iter().map(|f| f.row()));
            self.backend.replace_readout(w.id, &w.rows)?;
            w.keys = keys;
        }
        let v = w.rows.temperatures(self.model.theta_origin, &self.backend.readout(w.id)?);
        Ok(w.forms.iter().zip(&w.elements).zip(v).map(|((f, &e), v)| f.value(v, self.model.loads[e])).collect())
    }

    /// The temperature at an arbitrary point (a surface point gets the wall value) \[K\].
    pub fn temperature_at(&self, p: DVec3) -> Result<f64> {
        let s = self.model.point_stencil(&self.setup, &self.geometry, p, "point")?;
        Ok(s.eval(&self.temperature(), &self.model.loads))
    }

    /// The loads a `coupled` boundary was sent, in element order: per
    /// element its convective part, and the irradiations where it was
    /// irradiated (see [`CoupledLoads`]).
    pub(crate) fn coupled_loads(&self, boundary: &str) -> Result<Sent> {
        let k = self.boundary_index(boundary)?;
        if let Some(sent) = self.model.radiation.sent(k as u32, &self.model.loads) {
            let irradiated = sent.iter().any(|s| s.1.is_some());
            let (loads, g): (Vec<ElementLoad>, Vec<Option<f64>>) = sent.into_iter().unzip();
            return Ok(Sent { loads, irradiation: irradiated.then_some(g) });
        }
        let loads = self.geometry.boundary_elements(k as u32).map(|(e, _)| self.model.loads[e]).collect();
        Ok(Sent { loads, irradiation: None })
    }

    /// Sets the per-element values of a `coupled` boundary (in element order),
    /// without radiation.
    pub fn set_coupled(&mut self, boundary: &str, values: &[ElementLoad]) -> Result<()> {
        self.set_coupled_many(&[CoupledLoads { boundary, loads: values, irradiation: None }])
    }

    /// [`Domain::set_coupled`] for several boundaries, with irradiations, and
    /// one upload of the loads to the backend. All or nothing: on an error
    /// no load changes.
    pub fn set_coupled_many(&mut self, sets: &[CoupledLoads<'_>]) -> Result<()> {
        let (saved, irradiated) = (self.model.loads.clone(), self.model.radiation.irradiated());
        let r = sets.iter().try_for_each(|set| {
            let boundary = set.boundary;
            let k = self.boundary_index(boundary)?;
            if !self.scene.boundaries[k].condition.is_coupled() {
                return Err(CalorError::InvalidArgument {
                    field: "boundary".into(),
                    reason: format!("`{boundary}` is not a coupled boundary"),
                });
            }
            self.model.set_boundary_loads(&self.geometry, k as u32, set.loads)?;
            if let Some(g) = set.irradiation {
                if g.len() != set.loads.len() {
                    return Err(CalorError::InvalidArgument {
                        field: "irradiation".into(),
                        reason: format!("{} values for {} elements", g.len(), set.loads.len()),
                    });
                }
            }
            let m = &mut self.model;
            if !m.radiation.irradiate(k as u32, &m.loads, set.irradiation) && set.irradiation.is_some() {
                return Err(CalorError::InvalidArgument {
                    field: "irradiation".into(),
                    reason: no_emissivity(boundary),
                });
            }
            Ok(())
        });
        if r.is_err() {
            self.model.loads = saved;
            self.model.radiation.set_irradiated(&irradiated);
            return r;
        }
        if self.model.radiation.is_empty() {
            self.upload_loads();
        } else {
            // The irradiated elements linearised about the state now, and sent.
            self.refresh_loads();
        }
        Ok(())
    }

    /// The view factor F_AB [-] from enclosure surface `from` to surface
    /// `to` of the same `[[enclosure]]` (boundary names), or to what `from`
    /// sees outside its enclosure (`to` none): the patches' view factors,
    /// weighted by their areas (docs/method.md, "Enclosures").
    pub fn view_factor(&self, from: &str, to: Option<&str>) -> Result<f64> {
        let a = self.boundary_index(from)? as u32;
        let b = to.map(|t| self.boundary_index(t)).transpose()?.map(|b| b as u32);
        self.model.radiation.view_factor(a, b).ok_or_else(|| CalorError::InvalidArgument {
            field: "boundary".into(),
            reason: format!("`{from}` and {to:?} are not surfaces of one enclosure"),
        })
    }

    /// Whether boundary `boundary` radiates (a scene's radiating wall, or a
    /// coupled one with an emissivity, which may be irradiated).
    pub fn radiates(&self, boundary: &str) -> bool {
        self.boundary_index(boundary).is_ok_and(|k| self.model.radiation.wall_of(k as u32).is_some())
    }

    /// The net radiative heat into radiating boundary `boundary` since the
    /// domain was built or restored, as each step applied it: Σ over steps
    /// of dt Σ_e A_e ε(T_w*) σ (T_sur⁴ − T_w*⁴) at the step's linearisation
    /// (for a coupled wall σ T_sur⁴ = G) \[J\]; 0 for a boundary that does not
    /// radiate. Exact for forward Euler and for the implicit integrators'
    /// converged steps; RKL2's stages evaluate the linearised load away from
    /// T_w*, to the step's truncation error.
    pub fn radiated_heat(&self, boundary: &str) -> Result<f64> {
        let k = self.boundary_index(boundary)? as u32;
        Ok(self.model.radiation.wall_of(k).map_or(0.0, |w| self.radiated[w]))
    }

    /// The scene index of boundary `name`.
    fn boundary_index(&self, name: &str) -> Result<usize> {
        self.scene.boundaries.iter().position(|b| b.name == name).ok_or_else(|| CalorError::InvalidArgument {
            field: "boundary".into(),
            reason: format!("no boundary is named `{name}`"),
        })
    }

    /// Sends the model's loads to the backend and updates the stable step.
    /// With radiating walls the load is their base and their rows
    /// (`Domain::upload_radiation` then sends the rows alone).
    fn upload_loads(&mut self) {
        if self.model.radiation.is_empty() {
            let load = self.model.fold();
            self.backend.set_load(&load);
            self.stepper.dt_bound = self.model.stable_dt(&load.diagonal);
            self.power_base = Self::power_base(&self.model);
            return;
        }
        let base = self.model.fold_without_radiation();
        let bound = self.model.stable_dt(&base.diagonal);
        let mut load = base.clone();
        self.model.fold_radiating_rows(&base, &mut load);
        self.backend.set_load(&load);
        self.radiation_fold = Some((base, bound, load));
        self.radiation_bound();
    }

    /// Sends the radiating walls' rows of the load after they were
    /// linearised again, the rest of the load as the last
    /// [`Domain::upload_loads`] folded it, and updates the stable step.
    fn upload_radiation(&mut self) {
        let Some((base, _, load)) = &mut self.radiation_fold else { return self.upload_loads() };
        self.model.fold_radiating_rows(base, load);
        self.backend.set_load_rows(load, &self.model.radiation.particles);
        self.radiation_bound();
    }

    /// The explicit bound with radiating walls: the least of the base's
    /// (whose rows' rates are at most the loaded ones) and the walls' rows'.
    ///
    /// An enclosure couples its patches' rows to each other through their
    /// irradiations, explicitly within a step; by Gershgorin those rows'
    /// couplings sum to at most their own radiative conductance D_i (what a
    /// patch emits, the others absorb), so their diagonal counts D_i twice.
    fn radiation_bound(&mut self) {
        if let Some((_, bound, load)) = &self.radiation_fold {
            let rows = &self.model.radiation.particles;
            let enclosed = self.model.enclosure_conductance();
            let walls = if enclosed.is_empty() {
                self.model.stable_dt_rows(&load.diagonal, rows)
            } else {
                let mut diagonal = load.diagonal.clone();
                enclosed.iter().for_each(|&(i, d)| diagonal[i as usize] += d);
                self.model.stable_dt_rows(&diagonal, rows)
            };
            self.stepper.dt_bound = bound.min(walls);
        }
    }

    /// The longest step an implicit integrator takes with enclosures \[s\]:
    /// the patches' radiative time min_i m_i c_i / D_i (D_i from
    /// `Model::enclosure_conductance`). The exchange between patches is
    /// lagged within a step and iterated with its Newton iteration; over a
    /// longer step a hot wall's emission returns from the cold ones nearly
    /// whole each iteration and the iteration stalls (measured: a 3000 K
    /// black wall two particles thick in a 300 K cavity at 10³ times the
    /// explicit bound still moved 2e-4 after 50 iterations). Infinite
    /// without enclosures.
    fn exchange_time(&self) -> f64 {
        let c = &self.model.capacity;
        self.model.enclosure_conductance().iter().map(|&(i, d)| c[i as usize] / d).fold(f64::INFINITY, f64::min)
    }

    /// The base of [`Domain::upload_scheduled`]'s power: the folded power
    /// without the tabled values, for a schedule whose values change no sink.
    fn power_base(model: &Model) -> Option<Vec<f64>> {
        (!model.schedule.is_empty() && !model.schedule.changes_sinks() && model.radiation.is_empty())
            .then(|| model.unscheduled_power())
    }

    /// Sends the loads the schedule has just set: only the power where no
    /// tabled value changes a sink (the sink, the diagonal and the stable
    /// step stay), else the whole load.
    fn upload_scheduled(&mut self) {
        match &self.power_base {
            Some(base) => {
                let p = self.model.schedule.power(base, &self.model.loads, &self.model.flux_map);
                self.backend.set_power(&p);
            }
            None => self.upload_loads(),
        }
    }
}
