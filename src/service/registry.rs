//! The domains a daemon holds and the verbs on them, free of any transport:
//! the gRPC layer ([`super::grpc`]) only converts messages and calls these.
//!
//! Concurrency: each domain sits behind its own mutex, taken on a blocking
//! thread for the length of a verb, so steps on one domain are serialised and
//! steps on different domains run concurrently. The registry's map is held
//! only to look up, insert or remove.
//!
//! Each domain is a coupling [`Session`] (tentative steps, commit, rollback
//! and the energy audit live there, transport-free); the registry adds the
//! slots, the locks, the limits and persistence. A step whose caller has
//! gone (client disconnect, deadline) by the time it finishes is undone.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

use glam::DVec3;
use tokio::sync::oneshot;

use super::gather::{Gatherer, Key};
use super::metrics::Metrics;
use super::Limits;
use crate::backend::Cancel;
use crate::coupling::parts::{self, Part};
use crate::coupling::session::{check_dt, coupled_index};
use crate::coupling::{InterfaceSpec, MapQuality, Session};
pub(crate) use crate::coupling::{InterfaceValues, StepInput, StepOutput, WallReading};
use crate::domain::{Budget, Domain};
use crate::error::{CalorError, Result};
use crate::scene::{BackendKind, Precision, Scene};
use crate::snapshot::Snapshot;

/// A domain's figures, as listed.
#[derive(Debug, Clone, Default)]
pub(crate) struct DomainSummary {
    /// Id.
    pub id: String,
    /// Particles.
    pub particles: u64,
    /// Forward Euler's bound \[s\].
    pub stable_dt: f64,
    /// The step the integrator takes \[s\].
    pub time_step: f64,
    /// Backend memory \[bytes\].
    pub memory_bytes: u64,
    /// Host memory of the geometry and the model \[bytes\].
    pub host_memory_bytes: u64,
    /// "cpu" / "gpu".
    pub backend: String,
    /// "f32" / "f64".
    pub precision: String,
    /// Current time \[s\].
    pub time: f64,
    /// Steps since t = 0.
    pub steps: u64,
    /// A tentative step awaits commit or rollback.
    pub pending: bool,
    /// Time of the committed state \[s\].
    pub committed_time: f64,
    /// Registered interfaces (boundary names).
    pub interfaces: Vec<String>,
    /// Relative energy balance error since t = 0, as of the last step [-].
    pub energy_error: f64,
}

impl DomainSummary {
    /// Memory of the backend and the host together \[bytes\]: what
    /// `--max-memory` bounds.
    pub(crate) fn total_bytes(&self) -> u64 {
        self.memory_bytes + self.host_memory_bytes
    }
}

/// A `coupled` boundary's surface elements.
#[derive(Debug, Clone)]
pub(crate) struct BoundarySurface {
    /// Boundary name.
    pub name: String,
    /// Element surface points \[m\].
    pub points: Vec<DVec3>,
    /// Outward unit normals.
    pub normals: Vec<DVec3>,
    /// Areas \[m²\].
    pub areas: Vec<f64>,
}

/// A field that can be read or written whole.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum FieldKind {
    /// Temperature \[K\], one per particle.
    Temperature,
    /// Positions \[m\], three per particle (read only).
    Position,
}

struct Slot {
    id: String,
    state: Mutex<Session>,
    summary: Mutex<DomainSummary>,
    /// When the domain was last saved to the state folder (or created).
    saved: Mutex<std::time::Instant>,
    /// The energy balance error as of the last step answered (f64 bits):
    /// kept here, since computing it reads the whole field.
    energy_error: AtomicU64,
    /// Collective registrations of partitioned interfaces.
    registrations: Gatherer<InterfaceSpec, PartRegistration>,
    /// Collective steps.
    steps: Gatherer<StepInput, StepOutput>,
    /// Collective commits and rollbacks.
    ends: Gatherer<(), ()>,
}

/// What one part of a partitioned registration is answered.
#[derive(Debug, Clone)]
pub(crate) struct PartRegistration {
    /// The whole interface's quality (face indices over all parts).
    pub quality: MapQuality,
    /// Parts the interface is registered in [-].
    pub parts: usize,
    /// This part's faces [-].
    pub part_faces: usize,
    /// This part's faces beyond the tolerance, in its own numbering.
    pub part_unmatched: Vec<usize>,
}

impl PartRegistration {
    /// Part `index`'s answer of the joined interface `spec`'s `quality`.
    fn of(quality: &MapQuality, spec: &InterfaceSpec, index: usize) -> PartRegistration {
        let counts = spec.part_faces();
        PartRegistration {
            quality: quality.clone(),
            parts: counts.len(),
            part_faces: counts[index],
            part_unmatched: quality
                .unmatched
                .iter()
                .map(|&f| spec.part_of(f))
                .filter(|&(k, _)| k == index)
                .map(|(_, i)| i)
                .collect(),
        }
    }
}

/// Periodic saves: the state folder and the period.
struct Saver {
    dir: Option<PathBuf>,
    every: Option<std::time::Duration>,
    metrics: Arc<Metrics>,
}

/// Writes a snapshot to `path`, timed and sized for the metrics.
fn write_snapshot(metrics: &Metrics, snap: Result<Snapshot>, path: &Path) -> Result<()> {
    let t = std::time::Instant::now();
    snap?.write(path)?;
    metrics.snapshot(true, t.elapsed(), std::fs::metadata(path).map_or(0, |m| m.len()));
    Ok(())
}

impl Saver {
    /// After a plain step or a commit, under the domain's lock: saves the
    /// (committed) state to `<id>.h5` when the period has passed since the
    /// last save. A failed save is logged; the step stands.
    fn after(&self, slot: &Slot, e: &Session) {
        let (Some(dir), Some(every)) = (&self.dir, self.every) else { return };
        let Ok(mut saved) = slot.saved.lock() else { return };
        if e.pending() || saved.elapsed() < every {
            return;
        }
        match write_snapshot(&self.metrics, e.snapshot(), &dir.join(format!("{}.h5", slot.id))) {
            Ok(()) => {
                *saved = std::time::Instant::now();
                tracing::debug!(domain = %slot.id, time = e.domain().time(), "saved");
            }
            Err(err) => tracing::error!(domain = %slot.id, %err, "periodic save failed"),
        }
    }
}

impl Slot {
    fn lock(&self) -> Result<MutexGuard<'_, Session>> {
        self.state.lock().map_err(|_| CalorError::Precondition {
            reason: format!("domain `{}` was damaged by an earlier internal failure; delete it", self.id),
        })
    }

    fn refresh(&self, e: &Session) {
        let d = e.domain();
        let (b, p) = d.backend_info();
        let s = DomainSummary {
            id: self.id.clone(),
            particles: d.geometry().len() as u64,
            stable_dt: d.stepper().dt_bound,
            time_step: d.stepper().step(),
            memory_bytes: d.memory_bytes() as u64,
            host_memory_bytes: d.host_bytes() as u64,
            backend: b.to_string(),
            precision: p.to_string(),
            time: d.time(),
            steps: d.steps(),
            pending: e.pending(),
            committed_time: e.committed_time(),
            interfaces: e.interfaces().map(|m| m.spec.boundary.clone()).collect(),
            energy_error: f64::from_bits(self.energy_error.load(Ordering::Relaxed)),
        };
        *self.summary.lock().unwrap_or_else(|p| p.into_inner()) = s;
    }

    /// A step taken (once, however many parts asked for it): its counts
    /// and the domain's energy balance as of it.
    fn stepped(&self, metrics: &Metrics, out: &StepOutput) {
        metrics.stepped(&self.id, out);
        self.energy_error.store(out.total_error.to_bits(), Ordering::Relaxed);
    }

    fn summary(&self) -> DomainSummary {
        self.summary.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }
}

/// The domains of one daemon.
pub(crate) struct Registry {
    limits: Limits,
    slots: Mutex<HashMap<String, Arc<Slot>>>,
    closing: AtomicBool,
    counter: AtomicU64,
    /// Folder of snapshots (SnapshotDomain/RestoreDomain, `--state-dir`).
    state_dir: Option<PathBuf>,
    /// Folder scene file references are resolved against.
    base_dir: PathBuf,
    /// Periodic saves to the state folder (see [`super::server::ServeConfig::save_every`]).
    pub(crate) save_every: Option<std::time::Duration>,
    /// What `/metrics` serves.
    pub(crate) metrics: Arc<Metrics>,
}

fn not_found(kind: &'static str, name: &str) -> CalorError {
    CalorError::NotFound { kind, name: name.to_string() }
}

fn invalid(field: impl Into<String>, reason: impl Into<String>) -> CalorError {
    CalorError::InvalidArgument { field: field.into(), reason: reason.into() }
}

/// Runs `f` on a blocking thread (the solver's work must not stall the reactor).
async fn blocking<T: Send + 'static>(f: impl FnOnce() -> Result<T> + Send + 'static) -> Result<T> {
    tokio::task::spawn_blocking(f)
        .await
        .unwrap_or_else(|e| Err(CalorError::Internal { reason: format!("the request's worker failed: {e}") }))
}

/// [`blocking`] for work that takes a [`Cancel`]: dropped (the caller
/// gone, its deadline passed), this future sets it.
async fn cancellable<T: Send + 'static>(f: impl FnOnce(&Cancel) -> Result<T> + Send + 'static) -> Result<T> {
    let cancel = Cancel::default();
    let guard = cancel.on_drop();
    let r = blocking(move || f(&cancel)).await;
    guard.disarm();
    r
}

/// A file name inside a folder of the daemon: letters, digits, '-', '_', '.'; no leading dot.
pub(crate) fn safe_name(field: &str, name: &str) -> Result<()> {
    let ok = !name.is_empty()
        && name.len() <= 200
        && !name.starts_with('.')
        && name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
    if ok {
        Ok(())
    } else {
        Err(invalid(field, format!("`{name}` is not a name of letters, digits, '-', '_' and '.' (no leading dot)")))
    }
}

impl Registry {
    /// An empty registry.
    pub fn new(limits: Limits, state_dir: Option<PathBuf>, base_dir: PathBuf) -> Self {
        Registry {
            limits,
            slots: Mutex::new(HashMap::new()),
            closing: AtomicBool::new(false),
            counter: AtomicU64::new(0),
            state_dir,
            base_dir,
            save_every: None,
            metrics: Arc::new(Metrics::new()),
        }
    }

    /// What a worker needs to save a domain after its step (see [`Saver::after`]).
    fn saver(&self) -> Saver {
        Saver { dir: self.state_dir.clone(), every: self.save_every, metrics: self.metrics.clone() }
    }

    /// The limits in force.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// Stops taking new work (verbs answer [`CalorError::Unavailable`]).
    pub fn close(&self) {
        self.closing.store(true, Ordering::SeqCst);
    }

    /// Fails with [`CalorError::Unavailable`] once [`Registry::close`] was called.
    pub(crate) fn ensure_open(&self) -> Result<()> {
        if self.closing.load(Ordering::SeqCst) {
            Err(CalorError::Unavailable { reason: "the daemon is shutting down".into() })
        } else {
            Ok(())
        }
    }

    fn map(&self) -> MutexGuard<'_, HashMap<String, Arc<Slot>>> {
        self.slots.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn slot(&self, id: &str) -> Result<Arc<Slot>> {
        self.map().get(id).cloned().ok_or_else(|| not_found("domain", id))
    }

    fn new_id(&self) -> String {
        let n = self.counter.fetch_add(1, Ordering::SeqCst);
        let t = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
        let mut h = crate::snapshot::Fnv::default();
        h.update(&t.to_le_bytes());
        h.update(&n.to_le_bytes());
        h.update(&std::process::id().to_le_bytes());
        format!("d{:012x}", h.finish() & 0xffff_ffff_ffff)
    }

    /// Parses a scene's text. File references (STL meshes) resolve against
    /// the daemon's folder and must stay inside it: a relative path without
    /// `..`, so that a remote scene cannot read files elsewhere on the host.
    pub(crate) fn parse_scene(&self, text: &str) -> Result<Scene> {
        Scene::parse_confined(text, &self.base_dir)
    }

    /// Builds a domain from a scene's text and holds it.
    pub async fn create(
        &self,
        scene_toml: String,
        backend: Option<BackendKind>,
        precision: Option<Precision>,
    ) -> Result<(DomainSummary, Vec<BoundarySurface>)> {
        self.ensure_open()?;
        let scene = self.parse_scene(&scene_toml)?;
        let budget = self.budget();
        let session = cancellable(move |cancel| {
            Session::new(Domain::new_within(scene, backend, precision, budget, cancel)?, Vec::new())
        })
        .await?;
        self.insert(self.new_id(), session)
    }

    /// What one more domain may cost now: the particle limit, and the
    /// memory left by the domains held (checked again when it is inserted).
    pub(crate) fn budget(&self) -> Budget {
        self.budget_beside(&self.map())
    }

    /// [`Registry::budget`] beside the domains of `map`.
    fn budget_beside(&self, map: &HashMap<String, Arc<Slot>>) -> Budget {
        Budget {
            max_particles: self.limits.max_particles as u64,
            max_memory: self.limits.max_memory,
            used_memory: map.values().map(|s| s.summary().total_bytes()).sum(),
        }
    }

    fn insert(&self, id: String, session: Session) -> Result<(DomainSummary, Vec<BoundarySurface>)> {
        let surfaces = coupled_surfaces(session.domain());
        let energy_error = session.domain().energy_error();
        let slot = Arc::new(Slot {
            id: id.clone(),
            state: Mutex::new(session),
            summary: Mutex::new(DomainSummary::default()),
            saved: Mutex::new(std::time::Instant::now()),
            energy_error: AtomicU64::new(energy_error.to_bits()),
            registrations: Gatherer::default(),
            steps: Gatherer::default(),
            ends: Gatherer::default(),
        });
        slot.refresh(&*slot.lock()?);
        let mut map = self.map();
        self.ensure_open()?;
        if map.len() >= self.limits.max_domains {
            return Err(CalorError::Limit {
                what: "domains held",
                value: map.len() as u64 + 1,
                limit: self.limits.max_domains as u64,
                flag: "--max-domains",
            });
        }
        let summary = slot.summary();
        self.budget_beside(&map).check(summary.particles, summary.total_bytes())?;
        if map.contains_key(&id) {
            return Err(CalorError::Precondition { reason: format!("a domain `{id}` is already held") });
        }
        map.insert(id, slot);
        Ok((summary, surfaces))
    }

    /// Every domain's summary, by id.
    pub fn list(&self) -> Vec<DomainSummary> {
        let mut v: Vec<DomainSummary> = self.map().values().map(|s| s.summary()).collect();
        v.sort_by(|a, b| a.id.cmp(&b.id));
        v
    }

    /// Up to `size` summaries of the domains after id `after`, by id, and
    /// whether more follow.
    pub(crate) fn list_page(&self, after: &str, size: usize) -> (Vec<DomainSummary>, bool) {
        let all: Vec<DomainSummary> = self.list().into_iter().filter(|d| d.id.as_str() > after).collect();
        let more = all.len() > size;
        (all.into_iter().take(size).collect(), more)
    }

    /// One domain's summary.
    pub fn info(&self, id: &str) -> Result<DomainSummary> {
        Ok(self.slot(id)?.summary())
    }

    /// Forgets a domain (a step running on it finishes first), and its
    /// shutdown snapshot in the state folder so that it does not come back
    /// at the next start; answers the bytes freed.
    pub(crate) fn delete(&self, id: &str) -> Result<u64> {
        let slot = self.map().remove(id).ok_or_else(|| not_found("domain", id))?;
        self.metrics.forget(id);
        if let Some(dir) = &self.state_dir {
            for ext in ["h5", "xdmf"] {
                let _ = std::fs::remove_file(dir.join(format!("{id}.{ext}")));
            }
        }
        Ok(slot.summary().total_bytes())
    }

    /// Runs `f` on the domain's entry on a blocking thread and refreshes its summary.
    async fn with<T: Send + 'static>(
        &self,
        id: &str,
        f: impl FnOnce(&mut Session) -> Result<T> + Send + 'static,
    ) -> Result<T> {
        let slot = self.slot(id)?;
        blocking(move || {
            let mut e = slot.lock()?;
            let r = f(&mut e);
            slot.refresh(&e);
            r
        })
        .await
    }

    /// The surface elements of coupled boundary `name`.
    pub async fn boundary(&self, id: &str, name: String) -> Result<BoundarySurface> {
        self.with(id, move |e| {
            coupled_index(e.domain(), &name)?;
            Ok(coupled_surfaces(e.domain()).into_iter().find(|b| b.name == name).expect("a coupled boundary"))
        })
        .await
    }

    /// Registers (or replaces) the interface of `boundary` and builds its map.
    pub async fn register(&self, id: &str, spec: InterfaceSpec) -> Result<MapQuality> {
        self.ensure_open()?;
        self.with(id, move |e| e.register(spec)).await
    }

    /// Registers part `part` of a partitioned interface (`spec` holds this
    /// part's faces); the map is built once every part has registered
    /// (`wait`: see [`super::gather`]), and each part is answered the whole
    /// interface's quality with its own unmatched faces.
    pub async fn register_part(
        &self,
        id: &str,
        spec: InterfaceSpec,
        part: Part,
        wait: std::time::Duration,
    ) -> Result<PartRegistration> {
        self.ensure_open()?;
        if part.is_whole() {
            let spec = InterfaceSpec { parts: Vec::new(), ..spec };
            let q = self.register(id, spec.clone()).await?;
            return Ok(PartRegistration::of(&q, &spec, 0));
        }
        let slot = self.slot(id)?;
        let s = slot.clone();
        let name = spec.boundary.clone();
        slot.registrations
            .join(Key::Register(name.clone()), part, spec, wait, move |specs, cancel| {
                let mut e = s.lock()?;
                let r = e.register_parts(specs, cancel);
                s.refresh(&e);
                let q = r?;
                let spec = &e.maps()[&name].spec;
                Ok((0..part.count).map(|k| PartRegistration::of(&q, spec, k)).collect())
            })
            .await
    }

    /// One coupling step (see the module docs). Everything is validated
    /// before the state is touched; a solver failure leaves the domain at its
    /// last committed state; so does a caller that is gone when the step ends.
    pub async fn step(&self, id: &str, input: StepInput) -> Result<StepOutput> {
        self.ensure_open()?;
        let slot = self.slot(id)?;
        let max_substeps = self.limits.max_substeps;
        let (tx, rx) = oneshot::channel::<Result<StepOutput>>();
        // Dropped with this future (the caller gone, its deadline passed),
        // the guard stops the step at its next integrator step or CG check.
        let cancel = Cancel::default();
        let guard = cancel.on_drop();
        let saver = self.saver();
        let call = tracing::Span::current();
        tokio::task::spawn_blocking(move || {
            let waiting = tracing::info_span!(parent: &call, "wait").entered();
            let mut e = match slot.lock() {
                Ok(e) => e,
                Err(err) => {
                    let _ = tx.send(Err(err));
                    return;
                }
            };
            drop(waiting);
            let _solving = tracing::info_span!(parent: &call, "solve").entered();
            if cancel.is_cancelled() {
                // Gone while the step waited for the domain: it never starts.
                let _ = tx.send(Err(CalorError::Cancelled { time: e.domain().time() }));
                return;
            }
            e.set_cancel(cancel);
            let r = e.step(&input, max_substeps);
            e.set_cancel(Cancel::default());
            let ok = r.is_ok();
            if let Ok(out) = &r {
                slot.stepped(&saver.metrics, out);
            }
            // The summary shows the step before its caller reads the answer.
            slot.refresh(&e);
            if tx.send(r).is_err() && ok {
                tracing::info!(domain = %slot.id, "caller gone before the step ended: rolled back");
                if let Err(err) = e.undo_step() {
                    tracing::error!(domain = %slot.id, %err, "rollback after a lost caller failed");
                }
                slot.refresh(&e);
            } else if ok {
                saver.after(&slot, &e);
            }
        });
        let r = rx.await.unwrap_or_else(|_| {
            Err(CalorError::Internal { reason: "the step's worker ended without an answer".into() })
        });
        guard.disarm();
        r
    }

    /// Part `part` of a collective step (`input` holds this part's faces'
    /// loads): checked against this part's faces as it arrives, replayed
    /// when its request id was applied already, and otherwise run once
    /// every part has arrived (`wait`: see [`super::gather`]). A part that
    /// leaves while the step runs stops it, and the step is undone.
    pub async fn step_part(
        &self,
        id: &str,
        input: StepInput,
        part: Part,
        wait: std::time::Duration,
    ) -> Result<StepOutput> {
        let t = std::time::Instant::now();
        // Only a domain that exists gets series (ids sent are not labels).
        let _flight = self.slot(id).is_ok().then(|| self.metrics.begin(id));
        let r = self.step_any(id, input, part, wait).await;
        if let Ok(out) = &r {
            self.metrics.phases(id, out.server_seconds, t.elapsed());
        }
        r
    }

    async fn step_any(&self, id: &str, input: StepInput, part: Part, wait: std::time::Duration) -> Result<StepOutput> {
        if part.is_whole() {
            return self.step(id, input).await;
        }
        self.ensure_open()?;
        check_dt(input.dt)?;
        let slot = self.slot(id)?;
        let (s, checked) = (slot.clone(), input.clone());
        let replay = blocking(move || {
            let mut e = s.lock()?;
            if let Some(r) = e.replay_part(&checked, part) {
                return r.map(Some);
            }
            parts::check_part(e.maps(), &checked, part)?;
            Ok(None)
        })
        .await?;
        if let Some(out) = replay {
            return Ok(out);
        }
        let (s, max_substeps, saver) = (slot.clone(), self.limits.max_substeps, self.saver());
        let key = Key::Step(input.request_id.clone());
        let call = tracing::Span::current();
        slot.steps
            .join(key, part, input, wait, move |inputs, cancel| {
                let waiting = tracing::info_span!(parent: &call, "wait").entered();
                let mut e = s.lock()?;
                drop(waiting);
                let _solving = tracing::info_span!(parent: &call, "solve", parts = part.count).entered();
                cancel.check()?;
                e.set_cancel(cancel.clone());
                let r = e.step_parts(&inputs, max_substeps);
                e.set_cancel(Cancel::default());
                if r.is_ok() && cancel.is_cancelled() {
                    tracing::info!(domain = %s.id, "a part left before the collective step ended: rolled back");
                    e.undo_step()?;
                } else if let Ok(outs) = &r {
                    if let Some(out) = outs.first() {
                        s.stepped(&saver.metrics, out);
                    }
                    saver.after(&s, &e);
                }
                s.refresh(&e);
                r
            })
            .await
    }

    /// Part `part` of a collective commit (`rollback` false) or rollback:
    /// applied once every part has sent it.
    pub async fn end_part(
        &self,
        id: &str,
        rollback: bool,
        part: Part,
        wait: std::time::Duration,
    ) -> Result<DomainSummary> {
        if part.is_whole() {
            return if rollback { self.rollback(id).await } else { self.commit(id).await };
        }
        let slot = self.slot(id)?;
        let (s, saver) = (slot.clone(), self.saver());
        let key = if rollback { Key::Rollback } else { Key::Commit };
        slot.ends
            .join(key, part, (), wait, move |_, _| {
                let mut e = s.lock()?;
                let r = if rollback { e.rollback_parts(part.count) } else { e.commit_parts(part.count) };
                if r.is_ok() && !rollback {
                    saver.after(&s, &e);
                }
                s.refresh(&e);
                r.map(|()| vec![(); part.count])
            })
            .await?;
        Ok(slot.summary())
    }

    /// Accepts the pending tentative step.
    pub async fn commit(&self, id: &str) -> Result<DomainSummary> {
        let slot = self.slot(id)?;
        let (saver, s) = (self.saver(), slot.clone());
        self.with(id, move |e| {
            e.commit()?;
            saver.after(&s, e);
            Ok(())
        })
        .await?;
        Ok(slot.summary())
    }

    /// Discards the pending tentative step (nothing pending: nothing to do).
    pub async fn rollback(&self, id: &str) -> Result<DomainSummary> {
        let slot = self.slot(id)?;
        self.with(id, |e| e.rollback()).await?;
        Ok(slot.summary())
    }

    /// A whole field.
    pub async fn read_field(&self, id: &str, field: FieldKind) -> Result<Vec<f64>> {
        self.with(id, move |e| {
            let d = e.domain();
            Ok(match field {
                FieldKind::Temperature => d.temperature(),
                FieldKind::Position => d.geometry().position.iter().flat_map(|p| p.to_array()).collect(),
            })
        })
        .await
    }

    /// Replaces the temperature field (not while a tentative step is pending).
    pub async fn write_temperature(&self, id: &str, t: Vec<f64>) -> Result<u64> {
        self.ensure_open()?;
        self.with(id, move |e| {
            e.write_temperature(&t)?;
            Ok(t.len() as u64)
        })
        .await
    }

    /// The interfaces' wall temperatures at the current state, with nothing
    /// advanced (`names` empty: every registered interface).
    /// Of a partitioned participant's `part`: its faces of the interfaces
    /// registered in `part.count` parts.
    /// With `response_dt`, also each face's solid conductance for a step of
    /// it ([`Session::response`]).
    pub async fn wall_temperatures(
        &self,
        id: &str,
        names: Vec<String>,
        part: Part,
        response_dt: Option<f64>,
    ) -> Result<WallReading> {
        let max_substeps = self.limits.max_substeps;
        self.with(id, move |e| {
            let mut w = e.read_walls(&names)?;
            if let Some(dt) = response_dt {
                w.conductances = e.response(&names, dt, max_substeps)?;
            }
            if !part.is_whole() {
                w.temperatures = parts::part_temperatures(e.maps(), &w.temperatures, part);
                w.conductances = parts::part_temperatures(e.maps(), &w.conductances, part);
            }
            Ok(w)
        })
        .await
    }

    /// Probe names, points and values at the current state.
    pub async fn probes(&self, id: &str) -> Result<(f64, Vec<(String, Vec<DVec3>, Vec<f64>)>)> {
        self.with(id, |e| {
            let d = e.domain();
            let v = d.probe_values_gathered()?;
            let out = d.probes().iter().zip(v).map(|(p, v)| (p.name.clone(), p.points.clone(), v)).collect();
            Ok((d.time(), out))
        })
        .await
    }

    /// The snapshot folder, or an error naming the flag that sets it.
    pub fn state_dir(&self) -> Result<&Path> {
        self.state_dir.as_deref().ok_or_else(|| CalorError::Precondition {
            reason: "the daemon has no state folder: start it with --state-dir DIR".into(),
        })
    }

    /// Writes a snapshot of a domain (not while a tentative step is pending)
    /// to `name` (default `<id>.h5`) in the state folder; answers the path and time.
    pub async fn snapshot(&self, id: &str, name: Option<String>) -> Result<(PathBuf, f64)> {
        let name = name.unwrap_or_else(|| format!("{id}.h5"));
        safe_name("name", &name)?;
        let path = self.state_dir()?.join(&name);
        let metrics = self.metrics.clone();
        self.with(id, move |e| {
            write_snapshot(&metrics, e.snapshot(), &path)?;
            Ok((path, e.domain().time()))
        })
        .await
    }

    /// A new domain from a snapshot file in the state folder, with its interfaces.
    pub async fn restore(
        &self,
        name: &str,
        backend: Option<BackendKind>,
        precision: Option<Precision>,
    ) -> Result<(DomainSummary, Vec<BoundarySurface>)> {
        self.ensure_open()?;
        safe_name("name", name)?;
        let path = self.state_dir()?.join(name);
        if !path.is_file() {
            return Err(not_found("snapshot", name));
        }
        let (budget, metrics) = (self.budget(), self.metrics.clone());
        let session =
            cancellable(move |cancel| restore_file(&metrics, &path, backend, precision, budget, cancel)).await?;
        self.insert(self.new_id(), session)
    }

    /// At shutdown: rolls back pending steps and snapshots every domain to
    /// `<id>.h5` in the state folder; answers how many were written. A domain
    /// that cannot be saved is logged and the others are still saved.
    pub(crate) fn save_all(&self) -> Result<usize> {
        let dir = self.state_dir()?.to_path_buf();
        let slots: Vec<Arc<Slot>> = self.map().values().cloned().collect();
        let mut saved = 0;
        for slot in &slots {
            let path = dir.join(format!("{}.h5", slot.id));
            let r = slot.lock().and_then(|mut e| write_snapshot(&self.metrics, e.settle_for_snapshot(), &path));
            match r {
                Ok(()) => saved += 1,
                Err(err) => tracing::error!(domain = %slot.id, %err, "domain not saved at shutdown"),
            }
        }
        Ok(saved)
    }

    /// At start: restores every `<id>.h5` of the state folder under its id.
    /// A file that cannot be restored is left in place and reported (it is
    /// never deleted); answers the ids restored.
    pub(crate) fn load_all(&self) -> Result<Vec<String>> {
        let dir = self.state_dir()?.to_path_buf();
        let rd = std::fs::read_dir(&dir).map_err(|source| CalorError::Io { path: dir.clone(), source })?;
        let mut names: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
        names.sort();
        let mut ids = Vec::new();
        for p in names {
            let Some(id) = p.file_name().and_then(|n| n.to_str()).and_then(|n| n.strip_suffix(".h5")) else {
                continue;
            };
            if !id.starts_with('d') || safe_name("id", id).is_err() {
                continue;
            }
            match restore_file(&self.metrics, &p, None, None, self.budget(), &Cancel::default())
                .and_then(|session| self.insert(id.to_string(), session))
            {
                Ok(_) => ids.push(id.to_string()),
                Err(err) => tracing::error!(file = %p.display(), %err, "state snapshot not restored (left in place)"),
            }
        }
        Ok(ids)
    }
}

fn restore_file(
    metrics: &Metrics,
    path: &Path,
    backend: Option<BackendKind>,
    precision: Option<Precision>,
    budget: Budget,
    cancel: &Cancel,
) -> Result<Session> {
    let t = std::time::Instant::now();
    let snap = Snapshot::read_within(path, budget)?;
    metrics.snapshot(false, t.elapsed(), std::fs::metadata(path).map_or(0, |m| m.len()));
    cancel.check()?;
    let d = snap.restore_within(backend, precision, budget, cancel)?;
    Session::restore(d, snap)
}

fn coupled_surfaces(d: &Domain) -> Vec<BoundarySurface> {
    d.scene()
        .boundaries
        .iter()
        .enumerate()
        .filter(|(_, b)| b.condition.is_coupled())
        .map(|(k, b)| {
            let els: Vec<_> = d.geometry().boundary_elements(k as u32).map(|(_, e)| e).collect();
            BoundarySurface {
                name: b.name.clone(),
                points: els.iter().map(|e| e.point).collect(),
                normals: els.iter().map(|e| e.normal).collect(),
                areas: els.iter().map(|e| e.area).collect(),
            }
        })
        .collect()
}
