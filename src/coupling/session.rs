//! A coupling session: one domain, its registered interfaces and the
//! tentative-step protocol, with the energy audit of every step. It is
//! synchronous and transport-free; the service holds one per domain behind
//! a lock ([`crate::service`]).
//!
//! Coupling steps follow ICoCo v2 / preCICE checkpointing: a tentative step
//! keeps a [`Checkpoint`] of the committed state (on the backend, where the
//! state lives); repeating it starts again from there; [`Session::commit`]
//! drops the checkpoint, [`Session::rollback`] restores it.
//! [`Session::undo_step`] takes back the latest step, plain or tentative
//! (the service's answer to a caller that is gone when the step ends).
//!
//! Retries are safe. A tentative step is recomputed from the committed state
//! each time, so a retry gives the same answer bit for bit. A plain step
//! carrying a `request_id` is remembered with its answer for the last
//! [`REPLAY_DEPTH`] plain steps: the same id again (with the same dt and
//! loads) answers the remembered result, marked `replayed`, and applies
//! nothing. A step with an `expected_time` runs only if the committed state is
//! at exactly that time, and is otherwise refused ([`CalorError::Stale`])
//! untouched: this holds also after a daemon restart, which forgets the ids.

use std::collections::{BTreeMap, VecDeque};
use std::time::Instant;

use crate::backend::Cancel;
use crate::coupling::acceleration::{Accelerator, Convergence};
use crate::coupling::exchange::Exchanger;
use crate::coupling::parts::{self, Part};
use crate::coupling::subcycle::Window;
use crate::coupling::{FaceLoads, InterfaceMap, InterfaceSpec, MapQuality};
use crate::domain::{no_emissivity, relative_balance, Checkpoint, CoupledLoads, Domain};
use crate::error::{CalorError, Result};
use crate::model::ElementLoad;
use crate::snapshot::Snapshot;

/// Loads for one interface in a step, as received.
#[derive(Debug, Clone)]
pub(crate) enum InterfaceValues {
    /// Heat flux per face [W/m²].
    Flux(Vec<f64>),
    /// h [W/(m² K)] and T_ref \[K\] per face.
    Robin(Vec<f64>, Vec<f64>),
    /// q [W/m²], h [W/(m² K)] and T_ref \[K\] per face: q + h (T_ref − T_wall).
    Mixed(Vec<f64>, Vec<f64>, Vec<f64>),
    /// `Mixed`'s q, h, T_ref and the net radiative flux q_rad [W/m²] per face.
    RadiativeFlux(Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>),
    /// `Mixed`'s q, h, T_ref and the irradiation G [W/m²] per face.
    Irradiation(Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>),
    /// No new load: the interface keeps the loads it had.
    Keep,
}

impl InterfaceValues {
    /// The face loads these values are (none for `Keep`).
    pub(crate) fn face_loads(&self) -> Option<FaceLoads<'_>> {
        match self {
            InterfaceValues::Flux(q) => Some(FaceLoads::Flux(q)),
            InterfaceValues::Robin(h, t) => Some(FaceLoads::Robin(h, t)),
            InterfaceValues::Mixed(q, h, t) => Some(FaceLoads::Mixed(q, h, t)),
            InterfaceValues::RadiativeFlux(q, h, t, r) => Some(FaceLoads::RadiativeFlux(q, h, t, r)),
            InterfaceValues::Irradiation(q, h, t, g) => Some(FaceLoads::Irradiation(q, h, t, g)),
            InterfaceValues::Keep => None,
        }
    }
}

/// One interface's loads of a step, mapped onto its boundary's elements.
struct Mapped {
    /// The interface (its boundary's name).
    name: String,
    /// Per element, the convective part (a radiative flux included).
    loads: Vec<ElementLoad>,
    /// Per element, an irradiation's G [W/m²] ([`InterfaceMap::element_irradiation`]).
    irradiation: Option<Vec<Option<f64>>>,
}

impl Mapped {
    /// What [`Domain::set_coupled_many`] sets.
    fn set(&self) -> CoupledLoads<'_> {
        CoupledLoads { boundary: &self.name, loads: &self.loads, irradiation: self.irradiation.as_deref() }
    }
}

/// Wall temperatures read with nothing advanced ([`Session::read_walls`]).
#[derive(Debug, Clone)]
pub(crate) struct WallReading {
    /// Simulated time of the state read \[s\].
    pub time: f64,
    /// Time of the committed state \[s\].
    pub committed_time: f64,
    /// Whether a tentative step is pending (its state was read).
    pub pending: bool,
    /// Per interface, its faces' wall temperatures \[K\].
    pub temperatures: Vec<(String, Vec<f64>)>,
    /// Asked for: per interface, its faces' solid conductances for a step
    /// ([`Session::response`]) \[W/(m² K)\]; empty otherwise.
    pub conductances: Vec<(String, Vec<f64>)>,
}

/// How many plain steps' answers a session remembers by request id [-].
pub(crate) const REPLAY_DEPTH: usize = 64;

/// A coupling step's request.
#[derive(Debug, Clone)]
pub(crate) struct StepInput {
    /// Client-chosen id that makes a retry of a plain step safe ("": none).
    pub request_id: String,
    /// Run only from a committed state at exactly this time \[s\].
    pub expected_time: Option<f64>,
    /// Step length \[s\], > 0.
    pub dt: f64,
    /// Whether the step awaits commit/rollback.
    pub tentative: bool,
    /// Loads per interface (boundary name); unlisted interfaces keep theirs.
    pub loads: Vec<(String, InterfaceValues)>,
    /// Also answer, per face of every interface loaded in this step, the
    /// solid's conductance h_s for this step ([`Session::step`]).
    pub response: bool,
    /// Sub-cycling: the solid's own step \[s\], ≥ dt; the step's fluxes are
    /// added to the open window, and the solid advances once the window's
    /// length reaches it ([`super::subcycle`]). `None`: the solid steps dt.
    pub solid_dt: Option<f64>,
}

/// A coupling step's answer.
#[derive(Debug, Clone)]
pub(crate) struct StepOutput {
    /// Time after the step \[s\].
    pub time: f64,
    /// Integrator steps taken.
    pub substeps: u64,
    /// Face wall temperatures per interface \[K\].
    pub temperatures: Vec<(String, Vec<f64>)>,
    /// With [`StepInput::response`]: per interface loaded in the step, each
    /// face's solid conductance h_s = δq / δT_w for this step
    /// \[W/(m² K)\] (∞ for a face the solid does not see).
    pub conductances: Vec<(String, Vec<f64>)>,
    /// Per accelerated interface, where its iteration stands; the wall
    /// temperatures answered for it are the accelerated ones.
    pub convergence: Vec<(String, Convergence)>,
    /// Per interface the daemon's exchange answered in this step
    /// ([`super::exchange`]), each face's Robin coefficient α \[W/(m² K)\].
    pub exchange: Vec<(String, Vec<f64>)>,
    /// Sub-cycling: Σ q A Δt of the open window's steps, not yet applied
    /// to the solid \[J\] (0 without a window).
    pub window_heat: f64,
    /// Heat in during the step \[J\].
    pub heat_in: f64,
    /// Σ q A dt of the flux faces sent \[J\] (a net radiative flux included).
    pub interface_heat: f64,
    /// The net radiative heat into the solid through the interfaces \[J\]:
    /// Σ q_rad A dt of a net radiative flux sent, and the heat an
    /// irradiated wall absorbed less what it emitted ([`Domain::radiated_heat`]).
    pub radiative_heat: f64,
    /// Σ m c ΔT over the step \[J\].
    pub energy_change: f64,
    /// The step's relative balance error [-].
    pub step_error: f64,
    /// The balance since t = 0 [-].
    pub total_error: f64,
    /// Awaiting commit/rollback.
    pub tentative: bool,
    /// CG iterations.
    pub cg_iterations: u64,
    /// RKL2 stages taken (0 with the other integrators) [-].
    pub rkl2_stages: u64,
    /// Device→host bytes the step read back (0 on the CPU backend) \[bytes\].
    pub readback_bytes: u64,
    /// Wall time of setting the loads and advancing \[s\].
    pub compute_seconds: f64,
    /// Wall time of the whole step \[s\].
    pub server_seconds: f64,
    /// The answer remembered for this request id; nothing was applied now.
    pub replayed: bool,
    /// Time of the committed state after the step \[s\] (before it, for a tentative step).
    pub committed_time: f64,
    /// Integrator steps since t = 0 of that committed state [-].
    pub committed_steps: u64,
}

/// A plain step's answer, remembered by its request id.
struct Answered {
    id: String,
    fingerprint: u64,
    /// A collective step's per-part fingerprints (empty: a step of one part).
    parts: Vec<u64>,
    /// The whole answer (a collective step's over the whole interfaces).
    out: StepOutput,
}

/// FNV-1a over a step's dt and loads: a reused request id must carry the same step.
pub(crate) fn fingerprint(input: &StepInput) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            h = (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    eat(&input.dt.to_bits().to_le_bytes());
    if input.response {
        // Only then: the fingerprints of steps without it stay as they were.
        eat(b"response");
    }
    if let Some(s) = input.solid_dt {
        eat(b"solid_dt");
        eat(&s.to_bits().to_le_bytes());
    }
    for (name, vals) in &input.loads {
        eat(name.as_bytes());
        let (tag, arrays): (u8, Vec<&Vec<f64>>) = match vals {
            InterfaceValues::Flux(q) => (1, vec![q]),
            InterfaceValues::Robin(h, t) => (2, vec![h, t]),
            InterfaceValues::Mixed(q, h, t) => (3, vec![q, h, t]),
            InterfaceValues::Keep => (4, vec![]),
            InterfaceValues::RadiativeFlux(q, h, t, r) => (5, vec![q, h, t, r]),
            InterfaceValues::Irradiation(q, h, t, g) => (6, vec![q, h, t, g]),
        };
        eat(&[tag]);
        for a in arrays {
            eat(&(a.len() as u64).to_le_bytes());
            for v in a {
                eat(&v.to_bits().to_le_bytes());
            }
        }
    }
    h
}

/// A face's solid conductance for a step from its wall's response δT to a
/// uniform flux change δq into the solid over that step: h_s = δq / δT
/// \[W/(m² K)\], so that δT_w ≈ δq / h_s for flux changes smooth over the
/// interface (exactly so for a uniform one); ∞ when the wall does not
/// answer (a face the solid does not see).
pub(crate) fn conductance(dq: f64, dt_wall: f64) -> f64 {
    if dt_wall > 0.0 && dt_wall.is_finite() {
        dq / dt_wall
    } else {
        f64::INFINITY
    }
}

/// An element load with `dq` \[W/m²\] more heat flux into the solid.
fn raise(load: ElementLoad, dq: f64) -> ElementLoad {
    match load {
        // Coupled elements are never held; a held one keeps its temperature.
        ElementLoad::None => ElementLoad::Flux(dq),
        held @ ElementLoad::Held(_) => held,
        ElementLoad::Flux(q) => ElementLoad::Flux(q + dq),
        ElementLoad::Robin(h, t) => super::robin_load(dq, h, t),
    }
}

/// A domain in a coupling (see the module docs).
pub(crate) struct Session {
    domain: Domain,
    interfaces: BTreeMap<String, InterfaceMap>,
    /// The committed state while a tentative step is pending.
    committed: Option<Checkpoint>,
    /// The state before the latest step, for [`Session::undo_step`].
    before_last: Option<Checkpoint>,
    /// The latest plain steps' answers by request id, oldest first.
    answered: VecDeque<Answered>,
    /// Whether the latest step's answer is the newest of `answered`.
    last_remembered: bool,
    /// The parts of the pending tentative step (1 when not partitioned).
    pending_parts: usize,
    /// Whether the latest change of state was a commit: a Commit retried
    /// after an applied one answers as the first did.
    just_committed: bool,
    /// The accelerated interfaces' iteration states, by boundary name.
    accelerators: BTreeMap<String, Accelerator>,
    /// Whether the latest step iterated the accelerators (an undo takes that back).
    accelerated_last: bool,
    /// The exchange states of the interfaces whose answers the daemon
    /// relaxes by its Robin exchange ([`super::exchange`]), by boundary name.
    exchangers: BTreeMap<String, Exchanger>,
    /// The pending tentative step's answer by request id: a retry of it
    /// answers it again without iterating once more.
    last_tentative: Option<Answered>,
    /// The open sub-cycling window ([`super::subcycle`]).
    window: Option<Window>,
    /// The window as it was before the latest step, when that step added
    /// to one (an undo puts it back).
    window_before: Option<Option<Window>>,
}

fn invalid(field: impl Into<String>, reason: impl Into<String>) -> CalorError {
    CalorError::InvalidArgument { field: field.into(), reason: reason.into() }
}

/// A request id given again with another step.
fn reused_id(id: &str) -> CalorError {
    invalid("request_id", format!("`{id}` was a different step (ids must not be reused)"))
}

/// A coupling step's length: finite and > 0 \[s\], else INVALID_ARGUMENT naming `dt`.
pub(crate) fn check_dt(dt: f64) -> Result<()> {
    if dt.is_finite() && dt > 0.0 {
        Ok(())
    } else {
        Err(invalid("dt", format!("{dt} is not a finite step > 0 s")))
    }
}

/// The scene index of `coupled` boundary `name`.
pub(crate) fn coupled_index(d: &Domain, name: &str) -> Result<usize> {
    match d.scene().boundaries.iter().position(|b| b.name == name) {
        Some(k) if d.scene().boundaries[k].condition.is_coupled() => Ok(k),
        Some(_) => Err(invalid("boundary", format!("`{name}` is not a coupled boundary"))),
        None => Err(CalorError::NotFound { kind: "interface", name: name.to_string() }),
    }
}

/// The face walls of `map`'s interface at the domain's state (canonical order \[K\]).
fn solid_walls(domain: &mut Domain, map: &InterfaceMap) -> Result<Vec<f64>> {
    Ok(map.canonical_face_temperatures(&domain.wall_temperatures(&map.spec.boundary)?))
}

impl Session {
    /// A session over `domain`, with interfaces registered before (a restore).
    pub fn new(domain: Domain, interfaces: Vec<InterfaceSpec>) -> Result<Session> {
        let mut s = Session {
            domain,
            interfaces: BTreeMap::new(),
            committed: None,
            before_last: None,
            answered: VecDeque::new(),
            last_remembered: false,
            pending_parts: 1,
            just_committed: false,
            accelerators: BTreeMap::new(),
            accelerated_last: false,
            exchangers: BTreeMap::new(),
            last_tentative: None,
            window: None,
            window_before: None,
        };
        for spec in interfaces {
            s.register(spec)?;
        }
        Ok(s)
    }

    /// The cancellation token of the steps that follow (see [`Domain::set_cancel`]).
    pub(crate) fn set_cancel(&mut self, cancel: crate::backend::Cancel) {
        self.domain.set_cancel(cancel);
    }

    /// The domain.
    pub fn domain(&self) -> &Domain {
        &self.domain
    }

    /// The registered interfaces, by boundary name.
    pub fn interfaces(&self) -> impl Iterator<Item = &InterfaceMap> {
        self.interfaces.values()
    }

    /// Whether a tentative step awaits commit or rollback.
    pub fn pending(&self) -> bool {
        self.committed.is_some()
    }

    /// Time of the committed state \[s\].
    pub fn committed_time(&self) -> f64 {
        let window = self.window.as_ref().map_or(0.0, |w| w.elapsed);
        self.committed.as_ref().map_or(self.domain.time(), |c| c.time()) + window
    }

    /// The wall temperatures \[K\] at the faces of the interfaces `names`
    /// (empty: every registered one, by name), at the current state (a
    /// pending tentative step's), with nothing advanced. An unknown name is
    /// [`CalorError::NotFound`]; a name asked twice,
    /// [`CalorError::InvalidArgument`] naming `interfaces[i]`.
    /// The net radiative heat into the irradiated walls of the
    /// interfaces so far ([`Domain::radiated_heat`]) \[J\].
    fn radiated_heat(&self) -> Result<f64> {
        self.interfaces.values().map(|m| self.domain.radiated_heat(&m.spec.boundary)).sum()
    }

    pub(crate) fn wall_temperatures(&mut self, names: &[String]) -> Result<Vec<(String, Vec<f64>)>> {
        let names = self.interface_names(names)?;
        let mut out = Vec::with_capacity(names.len());
        for name in names {
            let et = self.domain.wall_temperatures(&name)?;
            let t = self.interfaces[&name].face_temperatures(&et);
            out.push((name, t));
        }
        Ok(out)
    }

    /// The interfaces `names` asked for (empty: every registered one, by
    /// name), checked: an unknown name is [`CalorError::NotFound`], a name
    /// asked twice [`CalorError::InvalidArgument`] naming `interfaces[i]`.
    fn interface_names(&self, names: &[String]) -> Result<Vec<String>> {
        if names.is_empty() {
            return Ok(self.interfaces.keys().cloned().collect());
        }
        for (i, name) in names.iter().enumerate() {
            if !self.interfaces.contains_key(name) {
                return Err(CalorError::NotFound { kind: "interface", name: name.to_string() });
            }
            if names[..i].contains(name) {
                return Err(invalid(format!("interfaces[{i}]"), format!("`{name}` is listed twice")));
            }
        }
        Ok(names.to_vec())
    }

    /// [`Session::wall_temperatures`] with the state's clock; while a
    /// sub-cycling window is open, the walls a step answers now
    /// (interpolated) at the flow's time.
    pub(crate) fn read_walls(&mut self, names: &[String]) -> Result<WallReading> {
        let mut temperatures = self.wall_temperatures(names)?;
        if let Some(w) = &self.window {
            // Sub-cycling: the walls a step answers now, interpolated.
            for (name, t) in &mut temperatures {
                *t = w.walls(name);
            }
        }
        Ok(WallReading {
            time: self.domain.time() + self.window.as_ref().map_or(0.0, |w| w.elapsed),
            committed_time: self.committed_time(),
            pending: self.pending(),
            temperatures,
            conductances: Vec::new(),
        })
    }

    /// The registered interfaces' maps, by boundary name.
    pub(crate) fn maps(&self) -> &BTreeMap<String, InterfaceMap> {
        &self.interfaces
    }

    /// Registers (or replaces) a partitioned interface from every part's
    /// registration (`specs[k]` is part k's; see [`super::parts`]).
    /// Nothing is registered when `cancel` is set by the time the map is built.
    pub(crate) fn register_parts(&mut self, specs: Vec<InterfaceSpec>, cancel: &Cancel) -> Result<MapQuality> {
        let map = self.build_map(super::parts::join_specs(specs)?)?;
        cancel.check()?;
        self.insert_map(map)
    }

    /// Registers (or replaces) the interface of a `coupled` boundary and builds its map.
    pub(crate) fn register(&mut self, spec: InterfaceSpec) -> Result<MapQuality> {
        let map = self.build_map(spec)?;
        self.insert_map(map)
    }

    fn build_map(&self, spec: InterfaceSpec) -> Result<InterfaceMap> {
        self.refuse_if_window("register interfaces")?;
        let k = coupled_index(&self.domain, &spec.boundary)?;
        let h = self.domain.scene().numerics.smoothing_length();
        InterfaceMap::build(self.domain.geometry(), k as u32, spec, h)
    }

    fn insert_map(&mut self, map: InterfaceMap) -> Result<MapQuality> {
        let q = map.quality.clone();
        let name = map.spec.boundary.clone();
        // A new map starts its iterations afresh, the flow code holding the walls as they are.
        let exchanger = match &map.spec.exchange {
            Some(e) => {
                let walls = solid_walls(&mut self.domain, &map)?;
                Some(Exchanger::new(e.clone(), map.to_canonical(&map.spec.areas), map.neighbourhoods(), walls))
            }
            None => None,
        };
        match exchanger {
            Some(e) => self.exchangers.insert(name.clone(), e),
            None => self.exchangers.remove(&name),
        };
        match &map.spec.acceleration {
            Some(a) => self.accelerators.insert(name.clone(), Accelerator::new(a.clone())),
            None => self.accelerators.remove(&name),
        };
        self.interfaces.insert(name, map);
        Ok(q)
    }

    /// Refuses `what` (to do "once it closes") while a sub-cycling window is open.
    fn refuse_if_window(&self, what: &str) -> Result<()> {
        match &self.window {
            Some(w) => Err(CalorError::Precondition {
                reason: format!(
                    "a sub-cycling window is open ({} s of {} s): {what} once it closes",
                    w.elapsed, w.solid_dt
                ),
            }),
            None => Ok(()),
        }
    }

    fn refuse_if_pending(&self, what: &str) -> Result<()> {
        if self.pending() {
            return Err(CalorError::Precondition {
                reason: format!("a tentative step is pending: commit or roll back before {what}"),
            });
        }
        Ok(())
    }

    /// Validates, maps and takes a step (see the module docs). Everything is
    /// validated before the state is touched; on a failure the domain is at
    /// its committed state and nothing is pending. A step that would take
    /// more than `max_substeps` integrator steps is refused before it runs.
    pub fn step(&mut self, input: &StepInput, max_substeps: u64) -> Result<StepOutput> {
        let verb = Instant::now();
        check_dt(input.dt)?;
        // Only steps with an id are remembered, so only they are hashed.
        let fp = (!input.request_id.is_empty()).then(|| fingerprint(input));
        if let Some(fp) = fp {
            // A plain step's id among the remembered ones (a tentative step
            // may not reuse it), or the pending tentative step's.
            let plain = self.answered.iter().find(|a| a.id == input.request_id).map(|a| (a, !input.tentative));
            let pending = || self.last_tentative.as_ref().filter(|a| input.tentative && a.id == input.request_id);
            if let Some((a, same_kind)) = plain.or_else(|| pending().map(|a| (a, true))) {
                if a.fingerprint != fp || !same_kind {
                    return Err(reused_id(&input.request_id));
                }
                let out = a.out.clone();
                return Ok(self.replayed(out, verb.elapsed().as_secs_f64()));
            }
        }
        if let Some(expected) = input.expected_time {
            let committed = self.committed_time();
            if expected.to_bits() != committed.to_bits() {
                return Err(CalorError::Stale { expected, committed });
            }
        }
        // This step is not a retry of the pending one, and whatever undo
        // comes next is of this step.
        self.last_tentative = None;
        self.accelerated_last = false;
        // Integrator steps this dt takes at the current loads' bound (new
        // Robin loads can only shorten the bound, so this is a lower estimate).
        self.check_substeps(input.solid_dt.unwrap_or(input.dt), max_substeps)?;
        if !input.tentative {
            self.refuse_if_pending("a plain step")?;
        }
        let at = |i: usize, name: &str, e: CalorError| match e {
            CalorError::InvalidArgument { field, reason } => {
                invalid(format!("loads[{i}].{field}"), format!("interface `{name}`: {reason}"))
            }
            e => e,
        };
        // Every load is checked before an exchange's state changes.
        for (i, (name, vals)) in input.loads.iter().enumerate() {
            let map = self
                .interfaces
                .get(name)
                .ok_or_else(|| CalorError::NotFound { kind: "interface", name: name.clone() })?;
            if input.loads[..i].iter().any(|(n, _)| n == name) {
                return Err(invalid(format!("loads[{i}].interface"), format!("`{name}` is listed twice")));
            }
            if let Some(fl) = vals.face_loads() {
                fl.check(map.faces()).map_err(|e| at(i, name, e))?;
                if matches!(fl, FaceLoads::Irradiation(..)) && !self.domain.radiates(&map.spec.boundary) {
                    return Err(invalid(
                        format!("loads[{i}].irradiation"),
                        format!("interface `{name}`: {}", no_emissivity(&map.spec.boundary)),
                    ));
                }
            }
        }
        let subcycled = input.solid_dt.is_some() || self.window.is_some();
        self.exchangers.values_mut().for_each(Exchanger::begin);
        let mut mapped = Vec::with_capacity(input.loads.len());
        let mut interface_power = 0.0;
        let mut radiative_power = 0.0;
        let mut exchange = Vec::new();
        for (i, (name, vals)) in input.loads.iter().enumerate() {
            let map = &self.interfaces[name];
            let Some(mut fl) = vals.face_loads() else { continue };
            // The daemon's exchange measures the flow from its fluxes (not
            // while sub-cycling: a window's walls are interpolated). A
            // plain step takes its Robin load; a tentative one the flux, and
            // its answer is relaxed below.
            let robin;
            if let (FaceLoads::Flux(q), Some(ex), false) = (fl, self.exchangers.get_mut(name), subcycled) {
                let acc = self.accelerators.get_mut(name);
                let hold = acc.as_ref().is_some_and(|a| a.models_the_map());
                if ex.record(&map.to_canonical(q), input.dt, input.tentative, hold) {
                    // The earlier steps' columns model another map.
                    acc.into_iter().for_each(Accelerator::forget_history);
                }
                exchange.push((name.clone(), map.in_registration_order(ex.alpha())));
                if !input.tentative {
                    let (h, t) = ex.robin();
                    robin = (map.in_registration_order(&h), map.in_registration_order(&t));
                    fl = FaceLoads::Mixed(q, &robin.0, &robin.1);
                }
            }
            let (loads, power) = map.element_loads(fl).map_err(|e| at(i, name, e))?;
            let irradiation = map.element_irradiation(fl).map_err(|e| at(i, name, e))?;
            interface_power += power;
            radiative_power += map.radiative_power(fl);
            mapped.push(Mapped { name: name.clone(), loads, irradiation });
        }
        if subcycled {
            let out = self.subcycle(input, interface_power, verb);
            let out = self.held(out)?;
            return Ok(self.remember(fp, input, out));
        }
        self.window_before = None;
        // Everything is valid: start from the committed state.
        let read0 = self.domain.readback_bytes();
        let before = match self.committed.take() {
            Some(c) => {
                self.domain.rollback(&c)?;
                c
            }
            None => self.domain.checkpoint(),
        };
        // The walls a first iteration starts from: the committed state's.
        let mut starts = BTreeMap::new();
        for (name, a) in &self.accelerators {
            if a.needs_start() {
                starts.insert(name.clone(), solid_walls(&mut self.domain, &self.interfaces[name])?);
            }
        }
        let started = Instant::now();
        // The response's extra steps first, each put back to `before`, so
        // that the step as sent is the last and its counts its own.
        // The exchange's solid conductance is computed once per dt.
        let probe: Vec<String> = mapped
            .iter()
            .map(|m| m.name.clone())
            .filter(|n| {
                input.response
                    || (input.tentative
                        && exchange.iter().any(|(e, _)| e == n)
                        && self.exchangers.get(n).is_some_and(|ex| ex.needs_conductance(input.dt)))
            })
            .collect();
        let perturbed = self.perturbed_walls(input, &mapped, &probe, &before);
        let (e0, q0, s0, c0, g0) = (
            before.energy(),
            self.domain.heat_in(),
            self.domain.steps(),
            self.domain.cg_iterations(),
            self.domain.stages(),
        );
        let sets: Vec<CoupledLoads> = mapped.iter().map(Mapped::set).collect();
        let radiated0 = self.radiated_heat()?;
        let r = perturbed.and_then(|p| {
            self.domain.set_coupled_many(&sets)?;
            let t1 = self.domain.time() + input.dt;
            let _advancing = tracing::info_span!("advance", dt = input.dt).entered();
            self.domain.advance_to(t1).map(|_| p)
        });
        let perturbed = match r {
            Ok(p) => p,
            Err(err) => {
                self.exchangers.values_mut().for_each(Exchanger::undo);
                self.domain.rollback(&before)?;
                self.before_last = None;
                self.window_before = None;
                self.last_remembered = false;
                return Err(err);
            }
        };
        let compute_seconds = started.elapsed().as_secs_f64();
        let (substeps, cg_iterations) = (self.domain.steps() - s0, self.domain.cg_iterations() - c0);
        let heat_in = self.domain.heat_in() - q0;
        let e1 = self.domain.thermal_energy();
        let mut temperatures = self.wall_temperatures(&[])?;
        // The solid's conductances, from its own walls.
        let mut conductances: Vec<(String, Vec<f64>)> = perturbed
            .into_iter()
            .map(|(name, dq, walls)| {
                let now = &temperatures.iter().find(|(n, _)| *n == name).expect("a loaded interface is read").1;
                let h = walls.iter().zip(now).map(|(p, t)| conductance(dq, p - t)).collect();
                (name, h)
            })
            .collect();
        for (name, h) in &conductances {
            if let Some(ex) = self.exchangers.get_mut(name).filter(|ex| ex.needs_conductance(input.dt)) {
                ex.set_conductance(input.dt, self.interfaces[name].to_canonical(h));
            }
        }
        if !input.response {
            conductances.clear();
        }
        let mut convergence = Vec::with_capacity(self.accelerators.len());
        for (name, walls) in temperatures.iter_mut() {
            let map = &self.interfaces[name.as_str()];
            let solid = map.to_canonical(walls);
            // The exchange's relaxed walls, where it measured this step.
            let relaxed = match self.exchangers.get(name) {
                Some(ex) if input.tentative && exchange.iter().any(|(e, _)| e == name) => Some(ex.relax(&solid)),
                _ => None,
            };
            if let Some(a) = self.accelerators.get_mut(name) {
                let start = starts.remove(name.as_str());
                let it = a.iterate(&solid, relaxed.as_deref(), start, input.dt, input.tentative);
                *walls = map.in_registration_order(&it.answer);
                convergence.push((name.clone(), it.convergence));
            } else if let Some(g) = relaxed {
                *walls = map.in_registration_order(&g);
            }
        }
        self.accelerated_last = !convergence.is_empty();
        let (committed_time, committed_steps) =
            if input.tentative { (before.time(), before.steps()) } else { (self.domain.time(), self.domain.steps()) };
        if input.tentative {
            self.committed = Some(before.clone());
            self.pending_parts = 1;
        }
        self.before_last = Some(before);
        self.just_committed = false;
        let out = StepOutput {
            time: self.domain.time(),
            substeps,
            temperatures,
            conductances,
            convergence,
            exchange,
            heat_in,
            window_heat: 0.0,
            interface_heat: interface_power * input.dt,
            radiative_heat: radiative_power * input.dt + self.radiated_heat()? - radiated0,
            energy_change: e1 - e0,
            step_error: relative_balance(e1 - e0, heat_in),
            total_error: relative_balance(e1, self.domain.heat_in()),
            tentative: input.tentative,
            cg_iterations,
            rkl2_stages: self.domain.stages() - g0,
            readback_bytes: self.domain.readback_bytes() - read0,
            compute_seconds,
            server_seconds: verb.elapsed().as_secs_f64(),
            replayed: false,
            committed_time,
            committed_steps,
        };
        let out = self.held(Ok(out))?;
        Ok(self.remember(fp, input, out))
    }

    /// A step's answer `out` is what the flow codes hold now on the
    /// exchanged interfaces; a failed step changed no exchange.
    fn held(&mut self, out: Result<StepOutput>) -> Result<StepOutput> {
        let o = match out {
            Ok(o) => o,
            Err(e) => {
                self.exchangers.values_mut().for_each(Exchanger::undo);
                return Err(e);
            }
        };
        for (name, answered) in &o.temperatures {
            if let Some(ex) = self.exchangers.get_mut(name) {
                ex.answered(self.interfaces[name].to_canonical(answered));
            }
        }
        Ok(o)
    }

    /// Remembers a step's answer by its request id (fingerprint `fp`): a
    /// plain step's among the last [`REPLAY_DEPTH`], a tentative one's until
    /// the next step.
    fn remember(&mut self, fp: Option<u64>, input: &StepInput, out: StepOutput) -> StepOutput {
        self.last_remembered = false;
        self.last_tentative = match (fp, input.tentative) {
            (Some(fingerprint), true) => {
                Some(Answered { id: input.request_id.clone(), fingerprint, parts: Vec::new(), out: out.clone() })
            }
            _ => None,
        };
        if let (Some(fingerprint), false) = (fp, input.tentative) {
            if self.answered.len() == REPLAY_DEPTH {
                self.answered.pop_front();
            }
            self.answered.push_back(Answered {
                id: input.request_id.clone(),
                fingerprint,
                parts: Vec::new(),
                out: out.clone(),
            });
            self.last_remembered = true;
        }
        out
    }

    /// A step of a sub-cycled coupling ([`super::subcycle`]): checks it,
    /// adds its fluxes to the window (opening one with its predicted end
    /// walls), and advances the solid when the window is full. The step's
    /// loads are valid (mapped by [`Session::step`]), `interface_power` their
    /// Σ q A \[W\].
    fn subcycle(&mut self, input: &StepInput, interface_power: f64, verb: Instant) -> Result<StepOutput> {
        let Some(solid_dt) = input.solid_dt else {
            return Err(CalorError::Precondition {
                reason: format!(
                    "a sub-cycling window is open ({} s of solid_dt {} s sent): send solid_dt until it closes",
                    self.window.as_ref().map_or(0.0, |w| w.elapsed),
                    self.window.as_ref().map_or(0.0, |w| w.solid_dt)
                ),
            });
        };
        if !(solid_dt.is_finite() && solid_dt >= input.dt) {
            return Err(invalid("solid_dt", format!("{solid_dt} s is not a finite step >= dt ({} s)", input.dt)));
        }
        if input.tentative || input.response {
            return Err(invalid("solid_dt", "sub-cycles plain steps: not with tentative or response"));
        }
        if let Some(w) = &self.window {
            if w.solid_dt.to_bits() != solid_dt.to_bits() {
                return Err(invalid(
                    "solid_dt",
                    format!("{solid_dt} s while the open window closes at {} s: keep it until then", w.solid_dt),
                ));
            }
        }
        // Every interface sends a flux each step: the window's heat is then
        // exactly what was sent.
        let mut fluxes: Vec<(String, &[f64])> = Vec::new();
        for name in self.interfaces.keys() {
            match input.loads.iter().find(|(n, _)| n == name) {
                Some((_, InterfaceValues::Flux(q))) => fluxes.push((name.clone(), q.as_slice())),
                _ => {
                    return Err(invalid(
                        "loads",
                        format!("with solid_dt every interface sends a flux each step; `{name}` sent none"),
                    ))
                }
            }
        }
        let read0 = self.domain.readback_bytes();
        let (s0, c0, q0, e0, g0) = (
            self.domain.steps(),
            self.domain.cg_iterations(),
            self.domain.heat_in(),
            self.domain.thermal_energy(),
            self.domain.stages(),
        );
        let started = Instant::now();
        let before = self.window.clone();
        let mut window = match self.window.take() {
            Some(w) => w,
            None => self.open_window(solid_dt, &fluxes)?,
        };
        window.add(input.dt, &fluxes);
        let mut checkpoint = None;
        let temperatures = if window.full() {
            // The solid's step over the whole window, with its mean fluxes.
            let c = self.domain.checkpoint();
            let r = self.close_window(&window);
            if let Err(e) = r {
                self.domain.rollback(&c)?;
                self.window = before;
                return Err(e);
            }
            checkpoint = Some(c);
            self.wall_temperatures(&[])?
        } else {
            let t = self.interfaces.keys().map(|n| (n.clone(), window.walls(n))).collect();
            self.window = Some(window);
            t
        };
        self.window_before = Some(before);
        self.before_last = checkpoint;
        self.just_committed = false;
        let heat_in = self.domain.heat_in() - q0;
        let e1 = self.domain.thermal_energy();
        let window_heat = self.window.as_ref().map_or(0.0, |w| w.pending_heat(|n| &self.interfaces[n].spec.areas));
        Ok(StepOutput {
            time: self.committed_time(),
            substeps: self.domain.steps() - s0,
            temperatures,
            conductances: Vec::new(),
            convergence: Vec::new(),
            exchange: Vec::new(),
            heat_in,
            window_heat,
            interface_heat: interface_power * input.dt,
            // A sub-cycled step sends fluxes only.
            radiative_heat: 0.0,
            energy_change: e1 - e0,
            step_error: relative_balance(e1 - e0, heat_in),
            total_error: relative_balance(e1, self.domain.heat_in()),
            tentative: false,
            cg_iterations: self.domain.cg_iterations() - c0,
            rkl2_stages: self.domain.stages() - g0,
            readback_bytes: self.domain.readback_bytes() - read0,
            compute_seconds: started.elapsed().as_secs_f64(),
            server_seconds: verb.elapsed().as_secs_f64(),
            replayed: false,
            committed_time: self.committed_time(),
            committed_steps: self.domain.steps(),
        })
    }

    /// A new window of `solid_dt`: the walls now, and those of a step of
    /// `solid_dt` with the first fluxes (taken and put back).
    fn open_window(&mut self, solid_dt: f64, fluxes: &[(String, &[f64])]) -> Result<Window> {
        let start_walls: BTreeMap<String, Vec<f64>> = self.wall_temperatures(&[])?.into_iter().collect();
        let c = self.domain.checkpoint();
        let predicted = self.advance_with(fluxes, solid_dt);
        let end_walls = predicted.and_then(|_| self.wall_temperatures(&[]));
        self.domain.rollback(&c)?;
        Ok(Window {
            solid_dt,
            elapsed: 0.0,
            heat: BTreeMap::new(),
            start_walls,
            end_walls: end_walls?.into_iter().collect(),
        })
    }

    /// Advances the solid by the window's length with its mean fluxes.
    fn close_window(&mut self, w: &Window) -> Result<()> {
        let means: Vec<(String, Vec<f64>)> = self.interfaces.keys().map(|n| (n.clone(), w.mean_flux(n))).collect();
        let means: Vec<(String, &[f64])> = means.iter().map(|(n, q)| (n.clone(), q.as_slice())).collect();
        self.advance_with(&means, w.elapsed)
    }

    /// Sets flux loads per interface (face values, registration order) and advances by `dt`.
    fn advance_with(&mut self, fluxes: &[(String, &[f64])], dt: f64) -> Result<()> {
        let mut mapped = Vec::with_capacity(fluxes.len());
        for (name, q) in fluxes {
            let loads = self.interfaces[name].element_loads(FaceLoads::Flux(q))?.0;
            mapped.push(Mapped { name: name.clone(), loads, irradiation: None });
        }
        let sets: Vec<CoupledLoads> = mapped.iter().map(Mapped::set).collect();
        self.domain.set_coupled_many(&sets)?;
        let t1 = self.domain.time() + dt;
        self.domain.advance_to(t1).map(|_| ())
    }

    /// The wall temperatures of this step taken once more per interface
    /// loaded in it, with that interface's flux raised by a uniform δq on
    /// every face, each from the committed state `before` (put back after
    /// each): per interface, its name, δq \[W/m²\] and its faces' walls
    /// \[K\]. The step is linear in its loads, so the difference from the
    /// unperturbed step's walls is exactly the response to δq of the step's
    /// operator, whatever the integrator (see [`conductance`]).
    fn perturbed_walls(
        &mut self,
        input: &StepInput,
        mapped: &[Mapped],
        probe: &[String],
        before: &Checkpoint,
    ) -> Result<Vec<(String, f64, Vec<f64>)>> {
        let dq = self.probe_flux();
        let mut out = Vec::new();
        for (k, Mapped { name, .. }) in mapped.iter().enumerate() {
            if !probe.contains(name) {
                continue;
            }
            let vals = &input.loads.iter().find(|(n, _)| n == name).expect("mapped from the input").1;
            let raised = |q: &[f64]| q.iter().map(|v| v + dq).collect::<Vec<f64>>();
            let raised_q: Vec<f64>;
            let fl = match vals {
                InterfaceValues::Flux(q) => {
                    raised_q = raised(q);
                    FaceLoads::Flux(&raised_q)
                }
                InterfaceValues::Robin(h, t) => {
                    raised_q = vec![dq; h.len()];
                    FaceLoads::Mixed(&raised_q, h, t)
                }
                InterfaceValues::Mixed(q, h, t) => {
                    raised_q = raised(q);
                    FaceLoads::Mixed(&raised_q, h, t)
                }
                InterfaceValues::RadiativeFlux(q, h, t, r) => {
                    raised_q = raised(q);
                    FaceLoads::RadiativeFlux(&raised_q, h, t, r)
                }
                InterfaceValues::Irradiation(q, h, t, g) => {
                    raised_q = raised(q);
                    FaceLoads::Irradiation(&raised_q, h, t, g)
                }
                InterfaceValues::Keep => continue,
            };
            let (loads, _) = self.interfaces[name].element_loads(fl)?;
            let mut sets: Vec<CoupledLoads> = mapped.iter().map(Mapped::set).collect();
            sets[k].loads = &loads;
            self.domain.set_coupled_many(&sets)?;
            let t1 = self.domain.time() + input.dt;
            self.domain.advance_to(t1)?;
            let walls = self.wall_temperatures(std::slice::from_ref(name))?.pop().expect("one interface read").1;
            self.domain.rollback(before)?;
            out.push((name.clone(), dq, walls));
        }
        Ok(out)
    }

    /// Refuses a step of `span` \[s\] that would take more than
    /// `max_substeps` integrator steps at the current loads' bound (new
    /// Robin loads can only shorten the bound: a lower estimate).
    fn check_substeps(&self, span: f64, max_substeps: u64) -> Result<()> {
        let st = &self.domain.stepper();
        let steps = (span / st.step()).ceil() * st.substeps(st.step().min(span)) as f64;
        if steps > max_substeps as f64 {
            return Err(CalorError::Limit {
                what: "integrator steps of one coupling step",
                value: steps.min(u64::MAX as f64) as u64,
                limit: max_substeps,
                flag: "--max-substeps (or use an implicit or rkl2 integrator, or a shorter dt)",
            });
        }
        Ok(())
    }

    /// The solid's conductance per face of the interfaces `names` (empty:
    /// every registered one) for a step of `dt` \[s\] from the committed
    /// state under the loads the interfaces hold now, applying nothing
    /// (the response "on request"; docs/coupling.md, "The solid's
    /// response"). As a step's response: the step once as it stands and
    /// once more per interface with δq added to every element's load, each
    /// put back; 1 + n steps of dt. Not while a tentative step is pending or
    /// a sub-cycling window is open.
    pub(crate) fn response(&mut self, names: &[String], dt: f64, max_substeps: u64) -> Result<Vec<(String, Vec<f64>)>> {
        check_dt(dt).map_err(|_| invalid("response_dt", format!("{dt} is not a finite step > 0 s")))?;
        self.refuse_if_pending("the solid's response")?;
        self.refuse_if_window("ask for the response")?;
        self.check_substeps(dt, max_substeps)?;
        let names = self.interface_names(names)?;
        let before = self.domain.checkpoint();
        let dq = self.probe_flux();
        let mut held = Vec::with_capacity(names.len());
        let r = (|| {
            for name in &names {
                held.push(self.domain.coupled_loads(name)?);
            }
            let t1 = self.domain.time() + dt;
            self.domain.advance_to(t1)?;
            let base = self.wall_temperatures(&names)?;
            self.domain.rollback(&before)?;
            let mut out = Vec::with_capacity(names.len());
            for ((name, sent), (_, now)) in names.iter().zip(&held).zip(&base) {
                let raised: Vec<ElementLoad> = sent.loads.iter().map(|&l| raise(l, dq)).collect();
                let set = CoupledLoads { loads: &raised, ..sent.on(name) };
                self.domain.set_coupled_many(&[set])?;
                self.domain.advance_to(t1)?;
                let walls = self.wall_temperatures(std::slice::from_ref(name))?.pop().expect("one interface read").1;
                self.domain.rollback(&before)?;
                self.domain.set_coupled_many(&[sent.on(name)])?;
                out.push((name.clone(), walls.iter().zip(now).map(|(p, t)| conductance(dq, p - t)).collect()));
            }
            Ok(out)
        })();
        if r.is_err() {
            // Back to the state and the loads as they were.
            self.domain.rollback(&before)?;
            let sets: Vec<CoupledLoads> = names.iter().zip(&held).map(|(n, sent)| sent.on(n)).collect();
            self.domain.set_coupled_many(&sets)?;
        }
        r
    }

    /// The flux change the response is probed with \[W/m²\]: 1 K over the
    /// most conductive material's k / dx, so that a wall changes by about
    /// 1 K × (k/dx) / h_s: from a few hundredths of a kelvin at the
    /// explicit bound to many kelvin for long steps, far above the
    /// round-off of a stored temperature in either precision.
    fn probe_flux(&self) -> f64 {
        let scene = self.domain.scene();
        let k = scene.materials.iter().map(|m| m.conductivity).fold(0.0, f64::max);
        (k / scene.numerics.spacing).max(f64::MIN_POSITIVE)
    }

    /// A collective step of a partitioned participant: `parts[k]` is part
    /// k's input, each checked by [`parts::check_part`] as it arrived. The
    /// inputs are joined into one step ([`parts::join_steps`]), taken as
    /// [`Session::step`] takes it, and answered per part with its own faces.
    pub(crate) fn step_parts(&mut self, inputs: &[StepInput], max_substeps: u64) -> Result<Vec<StepOutput>> {
        let count = inputs.len();
        let whole = parts::join_steps(&self.interfaces, inputs)?;
        let mut out = self.step(&whole, max_substeps)?;
        if whole.tentative {
            self.pending_parts = count;
        }
        if self.last_remembered {
            if let Some(a) = self.answered.back_mut() {
                a.parts = parts::fingerprints(inputs);
            }
        }
        Ok((0..count).map(|index| parts::part_output(&self.interfaces, &mut out, Part { index, count })).collect())
    }

    /// A part's retry of a collective plain step that was applied: its
    /// answer again, marked `replayed`, when `input.request_id` is among the
    /// remembered steps (a part's loads that differ from what it sent then are
    /// INVALID_ARGUMENT); `None` when the id is not remembered.
    pub(crate) fn replay_part(&mut self, input: &StepInput, part: Part) -> Option<Result<StepOutput>> {
        if input.request_id.is_empty() {
            return None;
        }
        let a = self.answered.iter_mut().find(|a| a.id == input.request_id)?;
        let same = a.parts.len() == part.count && a.parts[part.index] == fingerprint(input) && !input.tentative;
        if !same {
            return Some(Err(reused_id(&input.request_id)));
        }
        let out = parts::part_output(&self.interfaces, &mut a.out, part);
        Some(Ok(self.replayed(out, 0.0)))
    }

    /// A remembered answer given again, marked `replayed`. This call
    /// applied nothing, so there is nothing of it to undo: an undo now must
    /// not take back the step it replays.
    fn replayed(&mut self, mut out: StepOutput, server_seconds: f64) -> StepOutput {
        out.replayed = true;
        out.server_seconds = server_seconds;
        self.before_last = None;
        self.window_before = None;
        self.last_remembered = false;
        self.accelerated_last = false;
        out
    }

    /// Takes back the latest step, plain or tentative: the domain returns to
    /// the state before it and nothing is pending. Nothing to undo: nothing done.
    /// After a replayed answer there is nothing to undo (see `step`).
    pub(crate) fn undo_step(&mut self) -> Result<()> {
        if let Some(w) = self.window_before.take() {
            // A sub-cycled step: its fluxes leave the window (and a step
            // that closed it is taken back below).
            self.window = w;
            self.exchangers.values_mut().for_each(Exchanger::undo);
            if std::mem::take(&mut self.last_remembered) {
                self.answered.pop_back();
            }
            if self.before_last.is_none() {
                return Ok(());
            }
        }
        let Some(before) = self.before_last.take() else {
            return Ok(());
        };
        self.committed = None;
        self.just_committed = false;
        self.last_tentative = None;
        if std::mem::take(&mut self.accelerated_last) {
            self.accelerators.values_mut().for_each(Accelerator::undo);
        }
        self.exchangers.values_mut().for_each(Exchanger::undo);
        if std::mem::take(&mut self.last_remembered) {
            // Undone, so not answered: a retry of its id runs it again.
            self.answered.pop_back();
        }
        self.domain.rollback(&before)
    }

    /// Accepts the pending tentative step. Retry-safe: with nothing pending
    /// right after a commit (nothing stepped or written since), a Commit
    /// answers as the applied one did; with nothing pending otherwise it is
    /// [`CalorError::Precondition`].
    pub fn commit(&mut self) -> Result<()> {
        self.commit_parts(1)
    }

    /// [`Session::commit`] of a participant of `count` parts (collective):
    /// the pending step must have been taken by as many parts.
    pub(crate) fn commit_parts(&mut self, count: usize) -> Result<()> {
        if self.committed.is_none() {
            if self.just_committed {
                return Ok(());
            }
            return Err(CalorError::Precondition { reason: "no tentative step is pending to commit".into() });
        }
        self.check_pending_parts(count)?;
        self.committed = None;
        self.before_last = None;
        self.window_before = None;
        self.just_committed = true;
        self.last_tentative = None;
        self.accelerated_last = false;
        self.accelerators.values_mut().for_each(Accelerator::commit);
        self.exchangers.values_mut().for_each(Exchanger::commit);
        Ok(())
    }

    fn check_pending_parts(&self, count: usize) -> Result<()> {
        if self.pending() && self.pending_parts != count {
            return Err(invalid(
                "part.count",
                format!("the pending step was taken in {} part(s), not {count}", self.pending_parts),
            ));
        }
        Ok(())
    }

    /// [`Session::rollback`] of a participant of `count` parts (collective).
    pub(crate) fn rollback_parts(&mut self, count: usize) -> Result<()> {
        self.check_pending_parts(count)?;
        self.rollback()
    }

    /// Discards the pending tentative step (nothing pending: nothing to do).
    pub fn rollback(&mut self) -> Result<()> {
        self.before_last = None;
        self.window_before = None;
        self.last_tentative = None;
        if self.pending() {
            self.accelerated_last = false;
            self.accelerators.values_mut().for_each(Accelerator::rollback);
            self.exchangers.values_mut().for_each(Exchanger::rollback);
        }
        match self.committed.take() {
            Some(c) => self.domain.rollback(&c),
            None => Ok(()),
        }
    }

    /// Replaces the temperature field \[K\] (not while a tentative step is pending).
    pub(crate) fn write_temperature(&mut self, t: &[f64]) -> Result<()> {
        self.refuse_if_pending("writing the field")?;
        self.refuse_if_window("write the field")?;
        self.domain.set_temperature(t)?;
        for (name, ex) in self.exchangers.iter_mut() {
            ex.reset(solid_walls(&mut self.domain, &self.interfaces[name])?);
        }
        self.before_last = None;
        self.window_before = None;
        self.accelerated_last = false;
        self.just_committed = false;
        Ok(())
    }

    /// A snapshot of the committed state: the domain, the specs of its
    /// interfaces and the open sub-cycling window (not while a tentative
    /// step is pending).
    pub(crate) fn snapshot(&self) -> Result<Snapshot> {
        self.refuse_if_pending("a snapshot")?;
        let mut snap = Snapshot::of(&self.domain);
        snap.interfaces = self.interfaces.values().map(|m| m.spec.clone()).collect();
        snap.window = self.window.clone();
        Ok(snap)
    }

    /// At shutdown: rolls back a pending step, then [`Session::snapshot`].
    pub(crate) fn settle_for_snapshot(&mut self) -> Result<Snapshot> {
        self.rollback()?;
        self.snapshot()
    }

    /// A session restored from a snapshot's domain, interfaces and window.
    pub(crate) fn restore(domain: Domain, snap: Snapshot) -> Result<Session> {
        let mut s = Session::new(domain, snap.interfaces)?;
        s.window = snap.window;
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coupling::{Acceleration, Exchange, Method};
    use crate::scene::Scene;
    use glam::DVec3;

    /// A steel plate whose top (coupled) has 4 × 4 elements, one face per element.
    fn session(integrator: &str) -> (Session, usize) {
        let shape = "{ type = 'box', min = [0.0, 0.0, 0.0], max = [0.04, 0.04, 0.03] }";
        let (s, centres) = session_on(shape, "z+", integrator, "'auto'");
        (s, centres.len())
    }

    fn flux(q: f64, n: usize, dt: f64, tentative: bool) -> StepInput {
        StepInput {
            request_id: String::new(),
            expected_time: None,
            dt,
            tentative,
            loads: vec![("wall".into(), InterfaceValues::Flux(vec![q; n]))],
            response: false,
            solid_dt: None,
        }
    }

    #[test]
    fn a_retried_plain_step_is_answered_again_and_applied_once() {
        let (mut s, n) = session("explicit");
        let mut a = flux(1e4, n, 1.0, false);
        a.request_id = "step-1".into();
        let first = s.step(&a, u64::MAX).unwrap();
        let t = s.domain().temperature();
        let again = s.step(&a, u64::MAX).unwrap();
        assert!(again.replayed && !first.replayed);
        assert_eq!((again.time, &again.temperatures), (first.time, &first.temperatures));
        assert_eq!((s.domain().time(), s.domain().temperature()), (1.0, t.clone()));
        assert_eq!((first.committed_time, first.committed_steps), (1.0, s.domain().steps()));
        // The same id for another step is refused; a new id runs.
        let mut other = flux(2e4, n, 1.0, false);
        other.request_id = "step-1".into();
        assert!(
            matches!(s.step(&other, u64::MAX), Err(CalorError::InvalidArgument { ref field, .. }) if field == "request_id")
        );
        other.request_id = "step-2".into();
        assert_eq!(s.step(&other, u64::MAX).unwrap().time, 2.0);
        // Undo after a replay (the retry's caller gone) keeps the step replayed.
        let mut third = flux(3e4, n, 1.0, false);
        third.request_id = "step-3".into();
        s.step(&third, u64::MAX).unwrap();
        assert!(s.step(&third, u64::MAX).unwrap().replayed);
        s.undo_step().unwrap();
        assert_eq!(s.domain().time(), 3.0);
        s.step(&flux(-3e4, n, 1.0, false), u64::MAX).unwrap();
        s.undo_step().unwrap();
        assert_eq!(s.domain().time(), 3.0);
        other.request_id = "step-4".into();
        assert_eq!(s.step(&other, u64::MAX).unwrap().time, 4.0);
        // An undone step (its caller was gone) is forgotten: its retry runs.
        s.undo_step().unwrap();
        assert_eq!(s.domain().time(), 3.0);
        assert!(!s.step(&other, u64::MAX).unwrap().replayed);
        assert_eq!(s.domain().time(), 4.0);
        // Only the last REPLAY_DEPTH answers are kept.
        for k in 0..REPLAY_DEPTH {
            let mut x = flux(0.0, n, 0.5, false);
            x.request_id = format!("fill-{k}");
            s.step(&x, u64::MAX).unwrap();
        }
        let t = s.domain().time();
        assert!(!s.step(&a, u64::MAX).unwrap().replayed, "step-1 is older than the replay depth");
        assert_eq!(s.domain().time(), t + 1.0);
    }

    #[test]
    fn a_step_from_another_committed_state_than_expected_is_refused_untouched() {
        let (mut s, n) = session("explicit");
        let mut a = flux(1e4, n, 1.0, false);
        a.expected_time = Some(0.0);
        assert_eq!(s.step(&a, u64::MAX).unwrap().committed_time, 1.0);
        let t = s.domain().temperature();
        // The same step again (a retry that lost its answer, e.g. across a restart).
        assert!(
            matches!(s.step(&a, u64::MAX), Err(CalorError::Stale { expected, committed }) if expected == 0.0 && committed == 1.0)
        );
        assert_eq!((s.domain().time(), s.domain().temperature()), (1.0, t));
        // Tentative repeats start from the committed state, which is what they expect.
        let mut b = flux(1e4, n, 1.0, true);
        b.expected_time = Some(1.0);
        let x = s.step(&b, u64::MAX).unwrap();
        let y = s.step(&b, u64::MAX).unwrap();
        assert_eq!((x.committed_time, &x.temperatures), (1.0, &y.temperatures));
        s.commit().unwrap();
        assert_eq!(s.committed_time(), 2.0);
    }

    #[test]
    fn tentative_steps_repeat_from_the_committed_state_bit_for_bit() {
        let (mut s, n) = session("explicit");
        let a = s.step(&flux(5e4, n, 2.0, true), u64::MAX).unwrap();
        assert!(s.pending());
        // A repeat with another load starts again from t = 0 …
        let b = s.step(&flux(1e4, n, 2.0, true), u64::MAX).unwrap();
        assert_eq!(b.time, a.time);
        assert!(b.heat_in < a.heat_in);
        // … and the first load again gives the first answer exactly.
        let c = s.step(&flux(5e4, n, 2.0, true), u64::MAX).unwrap();
        assert_eq!(c.temperatures, a.temperatures);
        assert_eq!(c.energy_change, a.energy_change);
        // A plain step is refused while one is pending, and changes nothing.
        let t = s.domain().temperature();
        assert!(matches!(s.step(&flux(5e4, n, 2.0, false), u64::MAX), Err(CalorError::Precondition { .. })));
        assert_eq!(s.domain().temperature(), t);
        s.commit().unwrap();
        assert!(!s.pending() && s.committed_time() == 2.0);
        // A commit retried right after the applied one answers as it did.
        s.commit().unwrap();
        assert!(!s.pending() && s.committed_time() == 2.0);
        // Rollback of a later tentative step returns to the commit.
        s.step(&flux(5e4, n, 1.0, true), u64::MAX).unwrap();
        s.rollback().unwrap();
        assert_eq!((s.domain().time(), s.domain().temperature()), (2.0, t));
        // After a step, a commit with nothing pending is out of order.
        s.step(&flux(5e4, n, 1.0, false), u64::MAX).unwrap();
        assert!(matches!(s.commit(), Err(CalorError::Precondition { .. })));
    }

    #[test]
    fn the_energy_audit_balances_each_step() {
        for integrator in ["explicit", "implicit"] {
            let (mut s, n) = session(integrator);
            for k in 0..3 {
                let out = s.step(&flux(2e4 * (k + 1) as f64, n, 1.5, false), u64::MAX).unwrap();
                // The interface heat is what was sent, Σ q A dt, exactly
                // conserved by the map; the solid's energy change matches the
                // heat that entered to the scheme's conservation (rounding of
                // a few hundred f64 steps; 1e-9 for the CG tolerance).
                let area = 0.04 * 0.04;
                assert!((out.interface_heat - 2e4 * (k + 1) as f64 * area * 1.5).abs() < 1e-9 * out.interface_heat);
                assert!((out.heat_in - out.interface_heat).abs() < 1e-9 * out.interface_heat, "{integrator}");
                assert!(out.step_error < 1e-9, "{integrator}: step {k}: {}", out.step_error);
                assert_eq!(out.readback_bytes, 0, "the CPU reads nothing back");
            }
        }
    }

    #[test]
    fn bad_input_and_undo_leave_the_state_as_it_was() {
        let (mut s, n) = session("explicit");
        s.step(&flux(5e4, n, 1.0, false), u64::MAX).unwrap();
        let (t, time) = (s.domain().temperature(), s.domain().time());
        for (input, field) in [
            (flux(5e4, n, -1.0, false), "dt"),
            (flux(5e4, n + 1, 1.0, false), "loads[0]"),
            (StepInput { loads: vec![("none".into(), InterfaceValues::Flux(vec![]))], ..flux(0.0, 0, 1.0, false) }, ""),
        ] {
            match s.step(&input, u64::MAX) {
                Err(CalorError::InvalidArgument { field: f, .. }) => assert!(f.starts_with(field), "{f}"),
                Err(CalorError::NotFound { kind: "interface", .. }) => assert_eq!(field, ""),
                other => panic!("expected a refusal, got {:?}", other.map(|o| o.time)),
            }
            assert_eq!((s.domain().temperature(), s.domain().time()), (t.clone(), time));
        }
        // Too many integrator steps for the limit: refused before it runs.
        assert!(matches!(s.step(&flux(5e4, n, 1e6, false), 10), Err(CalorError::Limit { .. })));
        // Undo takes back a plain step and a tentative one.
        s.step(&flux(5e4, n, 1.0, false), u64::MAX).unwrap();
        s.undo_step().unwrap();
        assert_eq!((s.domain().temperature(), s.domain().time()), (t.clone(), time));
        s.step(&flux(5e4, n, 1.0, true), u64::MAX).unwrap();
        s.undo_step().unwrap();
        assert!(!s.pending());
        assert_eq!(s.domain().temperature(), t);
    }

    /// A session on `shape` (a scene shape table) of a steel with its
    /// `face` coupled, one face per boundary element, stepped by
    /// `integrator` with `time_step` ("auto" or seconds).
    fn session_on(shape: &str, face: &str, integrator: &str, time_step: &str) -> (Session, Vec<DVec3>) {
        let text = format!(
            "[numerics]\nspacing = 0.01\nbackend = 'cpu'\nprecision = 'f64'\nintegrator = '{integrator}'\n\
             time_step = {time_step}\n\
             [[material]]\nname='steel'\ndensity=7800.0\nspecific_heat=500.0\nconductivity=20.0\n\
             [[body]]\nname='p'\nmaterial='steel'\ninitial_temperature=300.0\nshape = {shape}\n\
             [[boundary]]\nname='wall'\nbody='p'\nfaces=['{face}']\ntype='coupled'\n"
        );
        let scene = Scene::parse(&text, std::path::Path::new(".")).unwrap();
        let d = Domain::new(scene, None, None).unwrap();
        let k = coupled_index(&d, "wall").unwrap() as u32;
        let els: Vec<_> = d.geometry().boundary_elements(k).map(|(_, e)| *e).collect();
        let spec = InterfaceSpec {
            boundary: "wall".into(),
            centres: els.iter().map(|e| e.point).collect(),
            areas: els.iter().map(|e| e.area).collect(),
            tolerance: None,
            allow_unmatched: false,
            parts: Vec::new(),
            acceleration: None,
            exchange: None,
        };
        let centres = spec.centres.clone();
        (Session::new(d, vec![spec]).unwrap(), centres)
    }

    /// The walls of a tentative flux step of `q` from the committed state,
    /// and its conductances when asked.
    fn walls(s: &mut Session, q: &[f64], dt: f64, response: bool) -> (Vec<f64>, Vec<f64>) {
        let input = StepInput {
            loads: vec![("wall".into(), InterfaceValues::Flux(q.to_vec()))],
            response,
            ..flux(0.0, 0, dt, true)
        };
        let out = s.step(&input, u64::MAX).unwrap();
        let h = out.conductances.into_iter().next().map(|(_, h)| h).unwrap_or_default();
        (out.temperatures.into_iter().next().unwrap().1, h)
    }

    /// The response on request, with nothing applied, is the response a step
    /// with the same loads answers (both perturb the same loads by the same
    /// δq; the faces tile the wall, so the face and element perturbations
    /// are one), for a flux and for a Robin load; it refuses a bad dt and a
    /// pending step, naming the field or the reason.
    #[test]
    fn the_response_on_request_is_the_steps_and_applies_nothing() {
        for (integrator, dt) in [("explicit", 0.5), ("implicit", 20.0)] {
            let (mut s, n) = session(integrator);
            let q: Vec<f64> = (0..n).map(|i| 1e3 * (1.0 + i as f64 / n as f64)).collect();
            let plain = StepInput { tentative: false, ..flux_values(q.clone(), dt) };
            s.step(&plain, u64::MAX).unwrap();
            for robin in [false, true] {
                if robin {
                    let h = InterfaceValues::Robin(vec![50.0; n], vec![400.0; n]);
                    let input = StepInput { loads: vec![("wall".into(), h)], tentative: false, ..plain.clone() };
                    s.step(&input, u64::MAX).unwrap();
                }
                let (t0, e0) = (s.domain().time(), s.domain().thermal_energy());
                let asked = s.response(&[], dt, u64::MAX).unwrap().remove(0).1;
                // Nothing applied: the same time and energy, bit for bit.
                assert_eq!((s.domain().time(), s.domain().thermal_energy()), (t0, e0));
                // A step that sends the same loads again, with its response.
                let again = if robin {
                    InterfaceValues::Robin(vec![50.0; n], vec![400.0; n])
                } else {
                    InterfaceValues::Flux(q.clone())
                };
                let step = StepInput { loads: vec![("wall".into(), again)], response: true, ..flux(0.0, 0, dt, true) };
                let h = s.step(&step, u64::MAX).unwrap().conductances.remove(0).1;
                s.rollback().unwrap();
                for (a, b) in asked.iter().zip(&h) {
                    // The two perturb the solid identically up to the flux
                    // map's rounding (1e-16 of q) over walls that move ~0.1 K.
                    assert!((a - b).abs() <= 1e-9 * b.abs(), "{integrator} robin {robin}: {a} against {b}");
                }
            }
            let e = s.response(&[], -1.0, u64::MAX).unwrap_err().to_string();
            assert!(e.contains("response_dt"), "{e}");
            s.step(&flux_values(q.clone(), dt), u64::MAX).unwrap();
            let e = s.response(&[], dt, u64::MAX).unwrap_err().to_string();
            assert!(e.contains("pending"), "{e}");
            s.rollback().unwrap();
        }
    }

    /// The shapes of the response's verification: a flat wall on the
    /// lattice, a cylinder's curved side, and a plate 3 particles thick.
    const SHAPES: [(&str, &str, &str); 3] = [
        ("flat", "{ type = 'box', min = [0.0, 0.0, 0.0], max = [0.08, 0.08, 0.06] }", "z+"),
        ("curved", "{ type = 'cylinder', base = [0.0, 0.0, 0.0], axis = [0.0, 0.0, 0.06], radius = 0.04 }", "side"),
        ("thin", "{ type = 'box', min = [0.0, 0.0, 0.0], max = [0.08, 0.08, 0.03] }", "z+"),
    ];

    /// h_s against the finite difference of two tentative steps, on flat,
    /// curved and thin walls, explicit and implicit, Δt from the explicit
    /// bound to 10⁴ of it: for a uniform δq it is the response itself (the
    /// step is linear in its loads); a smooth δq (a cosine of wavelength
    /// twice the wall or the wall, ±50 %) is predicted as δq/h_s to the
    /// figures printed, which `docs/coupling.md` ("The solid's response")
    /// tabulates.
    #[test]
    fn the_solid_conductance_is_the_response_of_two_tentative_steps() {
        println!("shape   integrator  dt/bound  h_s min..max [W/(m2 K)]  uniform err  λ = 2L    λ = L");
        for (name, shape, face) in SHAPES {
            for integrator in ["explicit", "implicit"] {
                let (probe, _) = session_on(shape, face, integrator, "'auto'");
                let bound = probe.domain().stepper().dt_bound;
                for ratio in [1.0, 10.0, 100.0, 1e4] {
                    if integrator == "explicit" && ratio > 100.0 {
                        // 10^4 substeps per step; the explicit response at
                        // long steps is the implicit one's limit anyway.
                        continue;
                    }
                    let dt = 0.9 * bound * ratio;
                    let step = if integrator == "implicit" { format!("{dt}") } else { "'auto'".into() };
                    let (mut s, centres) = session_on(shape, face, integrator, &step);
                    let n = centres.len();
                    let q0 = vec![5e4; n];
                    let (t0, h) = walls(&mut s, &q0, dt, true);
                    // The step asked for its response is the step without it.
                    assert_eq!(walls(&mut s, &q0, dt, false).0, t0, "{name} {integrator} {ratio}");
                    // Uniform: the finite difference with another δq.
                    let dq = 37.0;
                    let (t1, _) = walls(&mut s, &q0.iter().map(|q| q + dq).collect::<Vec<_>>(), dt, false);
                    let uniform = (0..n).map(|i| (dq / (t1[i] - t0[i]) / h[i] - 1.0).abs()).fold(0.0, f64::max);
                    // Tolerance: the response is exact in exact arithmetic;
                    // what differs is round-off of walls near 300 K against
                    // changes of 1e-3 K and more (measured below 1e-7).
                    assert!(uniform < 1e-6, "{name} {integrator} {ratio}: uniform δq off by {uniform:e}");
                    // Smooth: δq = 100 (1 + 0.5 cos(2π x / λ)) W/m², λ twice
                    // the wall and the wall (0.08 m), predicted as δq / h_s.
                    let mut errs = [0.0; 2];
                    for (e, lambda) in errs.iter_mut().zip([0.16, 0.08]) {
                        let dq: Vec<f64> = centres
                            .iter()
                            .map(|c| 100.0 * (1.0 + 0.5 * (std::f64::consts::TAU * c.x / lambda).cos()))
                            .collect();
                        let q: Vec<f64> = q0.iter().zip(&dq).map(|(q, d)| q + d).collect();
                        let (t2, _) = walls(&mut s, &q, dt, false);
                        let dmax = (0..n).map(|i| (t2[i] - t0[i]).abs()).fold(0.0, f64::max);
                        *e = (0..n).map(|i| ((t2[i] - t0[i]) - dq[i] / h[i]).abs()).fold(0.0, f64::max) / dmax;
                    }
                    if ratio == 1.0 {
                        // At the explicit bound the wall's response is local
                        // (heat spreads about one spacing in a step): a per-face
                        // conductance predicts a smooth change to the few
                        // percent lateral spreading leaves (measured 0.022 at
                        // most, the cylinder's side).
                        assert!(errs[0] < 0.03, "{name} {integrator}: λ = 2L predicted {} off", errs[0]);
                    }
                    let (lo, hi) = h.iter().fold((f64::MAX, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
                    println!(
                        "{name:7} {integrator:10} {ratio:8} {lo:10.4e}..{hi:10.4e}  {uniform:11.2e}  {:8.3}  {:8.3}",
                        errs[0], errs[1]
                    );
                }
            }
        }
    }

    /// An accelerated session over `session_on`'s flat plate, implicit at
    /// `dt`, and the same plate unaccelerated, whose walls a Robin load
    /// gives directly: the reference.
    fn accelerated(method: Method, relaxation: f64, dt: f64) -> (Session, Session, usize) {
        exchanged(method, relaxation, dt, None)
    }

    /// [`accelerated`], with the daemon's `exchange` on the interface.
    fn exchanged(method: Method, relaxation: f64, dt: f64, exchange: Option<Exchange>) -> (Session, Session, usize) {
        let shape = "{ type = 'box', min = [0.0, 0.0, 0.0], max = [0.08, 0.08, 0.06] }";
        // CG to 1e-13 of the right-hand side: the walls' noise (that times
        // a step's change of up to 3e3 K) far below the tolerance below.
        let numerics = format!("{dt}\nsolver_tolerance = 1e-13");
        let (reference, centres) = session_on(shape, "z+", "implicit", &numerics);
        let (mut s, _) = session_on(shape, "z+", "implicit", &numerics);
        let mut spec = s.maps()["wall"].spec.clone();
        let mut a = Acceleration::new(method);
        a.relaxation = relaxation;
        a.max_residual = 1e-8;
        spec.acceleration = Some(a);
        spec.exchange = exchange;
        s.register(spec).unwrap();
        (s, reference, centres.len())
    }

    /// A flow code whose flux into the wall is h_f (T_gas − T_w) at the
    /// walls it was answered, iterated within each coupling step of `dt`
    /// (Dirichlet–Neumann) until the daemon says it has converged: the
    /// iterations of each step, or `None` once the residual passes 1e5 K
    /// (diverging). After each step, the walls are checked against the
    /// exact fixed point of the same discrete step, solved directly from
    /// its response matrix on the unaccelerated `reference`, which follows
    /// with that fixed point's flux.
    fn iterate_steps(s: &mut Session, reference: &mut Session, n: usize, h_f: f64, dt: f64) -> Option<Vec<u32>> {
        let t_gas = 600.0;
        // The response matrix of the step: column j, the walls' answer to a
        // flux on face j alone (the step is affine in its loads).
        let zero = walls(reference, &vec![0.0; n], dt, false).0;
        let unit = 1e4;
        let response: Vec<Vec<f64>> = (0..n)
            .map(|j| {
                let mut q = vec![0.0; n];
                q[j] = unit;
                let t = walls(reference, &q, dt, false).0;
                t.iter().zip(&zero).map(|(a, b)| (a - b) / unit).collect()
            })
            .collect();
        reference.rollback().unwrap();
        let mut x = s.read_walls(&[]).unwrap().temperatures.remove(0).1;
        let mut counts = Vec::new();
        for _ in 0..3 {
            // (I + h_f R) T = T0 + h_f R T_gas, by Gaussian elimination.
            let t0 = walls(reference, &vec![0.0; n], dt, false).0;
            let mut a: Vec<Vec<f64>> = (0..n)
                .map(|i| {
                    let mut row: Vec<f64> =
                        (0..n).map(|j| h_f * response[j][i] + f64::from(u8::from(i == j))).collect();
                    row.push(t0[i] + h_f * t_gas * (0..n).map(|j| response[j][i]).sum::<f64>());
                    row
                })
                .collect();
            for k in 0..n {
                let p = (k..n).max_by(|&i, &j| a[i][k].abs().total_cmp(&a[j][k].abs())).unwrap();
                a.swap(k, p);
                let pivot = a[k].clone();
                for row in a.iter_mut().skip(k + 1) {
                    let f = row[k] / pivot[k];
                    row.iter_mut().zip(&pivot).skip(k).for_each(|(v, p)| *v -= f * p);
                }
            }
            let mut exact = vec![0.0; n];
            for i in (0..n).rev() {
                exact[i] = (a[i][n] - (i + 1..n).map(|j| a[i][j] * exact[j]).sum::<f64>()) / a[i][i];
            }
            let q_exact: Vec<f64> = exact.iter().map(|t| h_f * (t_gas - t)).collect();
            walls(reference, &q_exact, dt, false);
            reference.commit().unwrap();
            loop {
                let q: Vec<f64> = x.iter().map(|t| h_f * (t_gas - t)).collect();
                let mut out = s.step(&flux_values(q, dt), u64::MAX).unwrap();
                let (_, c) = out.convergence.remove(0);
                x = out.temperatures.remove(0).1;
                if c.residual > 1e5 || c.iteration > 200 {
                    return None;
                }
                if c.converged {
                    counts.push(c.iteration);
                    break;
                }
            }
            s.commit().unwrap();
            // The converged walls are the fixed point to the tolerance
            // (1e-8 K) times about (1 + h_s/h_f) < 1.1, and the direct solve
            // is exact to the CG noise (3e-10 K, see `accelerated`).
            let err = x.iter().zip(&exact).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            assert!(err < 2e-8, "walls {err} K off the exact fixed point");
        }
        Some(counts)
    }

    /// The daemon's exchange on the same problem, where the flux exchange
    /// diverges (factor −10): its coefficient is the flow's h_f once two
    /// iterations measured it, and the walls relaxed by ω = h_s/(h_s + h_f)
    /// converge to the flux exchange's exact fixed point (checked by
    /// `iterate_steps`). Per face the relaxation is exact only for the
    /// uniform mode (h_s is the response to a uniform δq), so the plate's
    /// edges take a few more iterations than the 2 a residual check needs:
    /// measured 5, 3, 4 unaccelerated and 3, 3, 2 with IQN-ILS on top.
    #[test]
    fn the_daemons_exchange_converges_where_the_flux_exchange_diverges() {
        let (dt, h_f) = (10.0, 3e4);
        let robin = Some(Exchange { fluid_h: None });
        let (mut s, mut reference, n) = exchanged(Method::Constant, 1.0, dt, robin.clone());
        let plain = iterate_steps(&mut s, &mut reference, n, h_f, dt).expect("the exchange converges");
        let (mut s, mut reference, n) = exchanged(Method::IqnIls, 0.1, dt, robin);
        let iqn = iterate_steps(&mut s, &mut reference, n, h_f, dt).expect("the exchange converges");
        println!("iterations per step with the daemon's exchange: plain {plain:?}, IQN-ILS {iqn:?}");
        assert!(plain.iter().all(|&k| k <= 5), "{plain:?}");
        assert!(iqn.iter().all(|&k| k <= 3), "{iqn:?}");
        // The coefficient the step answers is the flow's conductance, to
        // the round-off of secants of walls ~10³ K apart (the flow is
        // exactly linear, face by face).
        let out = s.step(&flux_values(vec![h_f * 300.0; n], dt), u64::MAX).unwrap();
        let (_, a) = &out.exchange[0];
        assert!(a.iter().all(|a| (a - h_f).abs() < 1e-6 * h_f), "{a:?}");
    }

    /// Plain steps (one exchange each) with the daemon's exchange and a
    /// registered fluid_h above the flow's conductance stay bounded where
    /// the flux exchange diverges (docs/coupling.md: stable for α > (h_f − h_s)/2).
    #[test]
    fn one_exchange_per_step_is_stable_with_the_registered_conductance() {
        let (dt, h_f, t_gas) = (10.0, 3e4, 600.0);
        let run = |exchange: Option<Exchange>| {
            let (mut s, _, n) = exchanged(Method::Constant, 1.0, dt, exchange);
            let mut x = s.read_walls(&[]).unwrap().temperatures.remove(0).1;
            for _ in 0..10 {
                let q: Vec<f64> = x.iter().map(|t| h_f * (t_gas - t)).collect();
                let input = StepInput { tentative: false, ..flux_values(q, dt) };
                x = s.step(&input, u64::MAX).unwrap().temperatures.remove(0).1;
            }
            assert_eq!(x.len(), n);
            x
        };
        let bounded = |x: &[f64]| x.iter().all(|t| (299.0..=601.0).contains(t));
        assert!(!bounded(&run(None)), "the flux exchange should diverge");
        let x = run(Some(Exchange { fluid_h: Some(2.0 * h_f) }));
        assert!(bounded(&x), "{x:?}");
    }

    fn flux_values(q: Vec<f64>, dt: f64) -> StepInput {
        StepInput { loads: vec![("wall".into(), InterfaceValues::Flux(q))], ..flux(0.0, 0, dt, true) }
    }

    /// Accelerated in the daemon, a flow code ten times stiffer than the
    /// wall (h_f = 3e4 W/(m² K) against h_s of about 3e3 at Δt = 10 s)
    /// converges to the monolithic answer, where the plain exchange
    /// diverges; IQN-ILS reuses the earlier steps.
    #[test]
    fn an_accelerated_interface_converges_to_the_monolithic_answer_where_the_plain_exchange_diverges() {
        let (dt, h_f) = (10.0, 3e4);
        let (mut plain, mut reference, n) = accelerated(Method::Constant, 1.0, dt);
        assert!(iterate_steps(&mut plain, &mut reference, n, h_f, dt).is_none(), "the plain exchange should diverge");
        let (mut s, mut reference, n) = accelerated(Method::IqnIls, 0.1, dt);
        let iqn = iterate_steps(&mut s, &mut reference, n, h_f, dt).expect("IQN-ILS converges");
        let (mut s, mut reference, n) = accelerated(Method::Aitken, 0.1, dt);
        let aitken = iterate_steps(&mut s, &mut reference, n, h_f, dt).expect("Aitken converges");
        println!("iterations per step: IQN-ILS {iqn:?}, Aitken {aitken:?}");
        // The faces all see the same h_f: the map is nearly one mode (3
        // iterations to 1e-8 K from a first residual of 3e3 K, measured),
        // and IQN-ILS needs 2 once it reuses the first step's columns.
        assert!(iqn[0] <= 4 && iqn[1..].iter().all(|&k| k <= 2), "{iqn:?}");
        assert!(aitken.iter().all(|&k| k <= 4), "{aitken:?}");
    }

    /// A retried tentative step (the same request id) is answered again
    /// without another iteration; after an undo or a rollback the
    /// iterations start where they were.
    #[test]
    fn a_retried_iteration_is_answered_again_and_an_undone_one_is_taken_back() {
        let dt = 10.0;
        let (mut s, _, n) = accelerated(Method::IqnIls, 0.1, dt);
        let step = |s: &mut Session, q: f64, id: &str| {
            let input = StepInput { request_id: id.into(), ..flux_values(vec![q; n], dt) };
            let out = s.step(&input, u64::MAX).unwrap();
            (out.temperatures[0].1.clone(), out.convergence[0].1, out.replayed)
        };
        let first = step(&mut s, 1e4, "a");
        let second = step(&mut s, 2e4, "b");
        s.undo_step().unwrap();
        let redo = step(&mut s, 2e4, "c");
        assert_eq!(
            (redo.0.clone(), redo.1),
            (second.0, second.1),
            "an undone iteration, taken again, answers the same"
        );
        let again = step(&mut s, 2e4, "c");
        assert!(again.2 && again.0 == redo.0 && again.1 == redo.1, "a retry answers the same");
        // Nothing to undo after a replay: the pending step stays pending.
        s.undo_step().unwrap();
        assert!(s.pending());
        s.rollback().unwrap();
        let restart = step(&mut s, 1e4, "d");
        assert_eq!((restart.0, restart.1), (first.0, first.1), "after a rollback the iterations start again");
    }

    /// A plate under a hot gas (q = h (T_gas − T_w) at the walls answered,
    /// h = 500 W/(m² K), 600 K) stepped at Δt_f = 10⁻⁴ s to 1 s, the solid
    /// together with it, and sub-cycled at Δt_s = 0.1 s: the heat the solid
    /// took is the heat sent to round-off, the walls are within 0.5 % of the
    /// rise of the run stepped together, and the bookkeeping survives a
    /// retry and an undo.
    #[test]
    fn sub_cycled_solid_steps_take_exactly_the_heat_sent_and_follow_the_run_stepped_together() {
        let shape = "{ type = 'box', min = [0.0, 0.0, 0.0], max = [0.08, 0.08, 0.06] }";
        let (h, t_gas, dt_f, dt_s, end) = (500.0, 600.0, 1e-4, 0.1, 10_000);
        let run = |solid_dt: Option<f64>| {
            let (mut s, centres) = session_on(shape, "z+", "explicit", "'auto'");
            let n = centres.len();
            let mut x = vec![300.0; n];
            let (mut sent, mut taken, mut last) = (0.0, 0.0, None);
            let started = Instant::now();
            for k in 0..end {
                let q: Vec<f64> = x.iter().map(|t| h * (t_gas - t)).collect();
                let input = StepInput { request_id: format!("f{k}"), solid_dt, ..flux_values(q, dt_f) };
                let input = StepInput { tentative: false, ..input };
                let mut out = s.step(&input, u64::MAX).unwrap();
                sent += out.interface_heat;
                taken += out.heat_in;
                x = out.temperatures.remove(0).1;
                last = Some(out);
            }
            let seconds = started.elapsed().as_secs_f64();
            (s, x, sent, taken, last.unwrap(), seconds)
        };
        let (_, together, sent_t, taken_t, _, wall_t) = run(None);
        let (mut s, sub, sent, taken, last, wall_s) = run(Some(dt_s));
        // 10⁴ steps of 10⁻⁴ s sum to 1 s within the window's closing
        // tolerance: the last window has closed and nothing is pending.
        assert_eq!(last.window_heat, 0.0);
        // The heat taken is the heat sent: the windows' sums of q A Δt_f,
        // applied as their mean over their length (round-off of 10⁴ terms).
        assert!((taken - sent).abs() <= 1e-12 * sent, "taken {taken} J, sent {sent} J");
        assert!((taken_t - sent_t).abs() <= 1e-12 * sent_t, "together: taken {taken_t} J, sent {sent_t} J");
        assert!(last.total_error < 1e-10, "{}", last.total_error);
        let rise = together.iter().sum::<f64>() / together.len() as f64 - 300.0;
        let off = sub.iter().zip(&together).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        println!(
            "sub-cycled at {dt_s} s: walls {:.3} % of the rise ({rise:.3} K) off the run stepped together; \
             heat {sent:.6} J against {sent_t:.6} J; wall time {wall_s:.2} s against {wall_t:.2} s",
            100.0 * off / rise
        );
        assert!(off < 0.005 * rise, "walls {off} K off, rise {rise} K");
        // A retry is answered again and adds nothing; an undo takes the
        // step's heat out of the window.
        let n = sub.len();
        let step = |s: &mut Session, id: &str| {
            let input = StepInput { request_id: id.into(), solid_dt: Some(dt_s), ..flux_values(vec![1e4; n], dt_f) };
            s.step(&StepInput { tentative: false, ..input }, u64::MAX).unwrap()
        };
        let a = step(&mut s, "a");
        let again = step(&mut s, "a");
        assert!(again.replayed && again.window_heat == a.window_heat, "{}", again.window_heat);
        let b = step(&mut s, "b");
        assert!(b.window_heat > a.window_heat);
        s.undo_step().unwrap();
        assert_eq!(s.committed_time().to_bits(), a.committed_time.to_bits());
        let b2 = step(&mut s, "b2");
        assert_eq!(b2.window_heat.to_bits(), b.window_heat.to_bits());
        // Reading the walls answers what a step answered; registering waits.
        let read = s.read_walls(&[]).unwrap();
        assert_eq!((read.temperatures[0].1.clone(), read.time), (b2.temperatures[0].1.clone(), b2.time));
        let spec = s.maps()["wall"].spec.clone();
        assert!(matches!(s.register(spec), Err(CalorError::Precondition { .. })));
        // What a window refuses, naming the field or the cause.
        let bad = |s: &mut Session, input: StepInput| match s.step(&input, u64::MAX) {
            Err(CalorError::InvalidArgument { field, .. }) => field,
            Err(CalorError::Precondition { reason }) => reason,
            other => panic!("{:?}", other.map(|o| o.time)),
        };
        let tentative = StepInput { solid_dt: Some(dt_s), ..flux_values(vec![1e4; n], dt_f) };
        assert_eq!(bad(&mut s, tentative), "solid_dt");
        let plain = StepInput { tentative: false, ..flux_values(vec![1e4; n], dt_f) };
        assert!(bad(&mut s, plain.clone()).contains("window is open"));
        let other = StepInput { solid_dt: Some(0.2), ..plain.clone() };
        assert_eq!(bad(&mut s, other), "solid_dt");
        let robin = StepInput {
            loads: vec![("wall".into(), InterfaceValues::Robin(vec![10.0; n], vec![400.0; n]))],
            solid_dt: Some(dt_s),
            ..plain
        };
        assert_eq!(bad(&mut s, robin), "loads");
    }
}
