//! Batch runs, as long-running operations (AIP-151): a whole scene run to
//! its end on the daemon, exactly as `calor run` runs it (the same
//! [`crate::runner`]). A run belongs to the daemon, not to the call that
//! started it: it ends when it finishes, fails or is cancelled
//! ([`Batches::cancel`], or the daemon's shutdown), and its record stays
//! readable afterwards. A run whose result file is in the batch folder from
//! an earlier daemon is answered as succeeded.

use crate::backend::Cancel;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use tokio::sync::watch;

use super::registry::{safe_name, Registry};
use crate::domain::Domain;
use crate::error::{CalorError, Result};
use crate::scene::{BackendKind, Precision};

/// Least wall time between two progress updates \[s\].
pub(crate) const PROGRESS_INTERVAL: f64 = 0.2;

/// How far a run has come.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct Progress {
    /// Simulated time reached \[s\].
    pub time: f64,
    /// End time \[s\].
    pub end_time: f64,
    /// Steps taken.
    pub steps: u64,
    /// Relative energy balance error so far [-].
    pub energy_error: f64,
    /// Wall time since the start \[s\].
    pub wall_seconds: f64,
}

/// Where a run is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum RunState {
    /// Stepping.
    Running,
    /// Reached the end time.
    Succeeded,
    /// Stopped by an error.
    Failed,
    /// Stopped by a cancellation.
    Cancelled,
}

/// A run's record.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct RunRecord {
    /// Its name.
    pub name: String,
    /// Its state.
    pub state: RunState,
    /// Its progress.
    pub progress: Progress,
    /// The result file, once written.
    pub result: Option<PathBuf>,
    /// A failed or cancelled run's error: gRPC status code and message.
    pub error: Option<(u32, String)>,
}

impl RunRecord {
    /// Whether the run has ended.
    pub fn done(&self) -> bool {
        self.state != RunState::Running
    }
}

struct Run {
    cancel: Cancel,
    record: watch::Sender<RunRecord>,
}

/// The batch runs of a daemon.
pub(crate) struct Batches {
    dir: PathBuf,
    runs: Mutex<BTreeMap<String, Arc<Run>>>,
}

impl Batches {
    /// Runs write into `dir/<name>/`.
    pub fn new(dir: PathBuf) -> Self {
        Batches { dir, runs: Default::default() }
    }

    fn runs(&self) -> std::sync::MutexGuard<'_, BTreeMap<String, Arc<Run>>> {
        self.runs.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Starts a run; the scene is parsed and the name checked before
    /// anything runs. A name that already holds a result, or is running, is
    /// refused (nothing stored is overwritten). Answers the run's record.
    pub fn start(
        &self,
        registry: &Registry,
        scene_toml: &str,
        name: &str,
        backend: Option<BackendKind>,
        precision: Option<Precision>,
    ) -> Result<RunRecord> {
        registry.ensure_open()?;
        safe_name("name", name)?;
        let scene = registry.parse_scene(scene_toml)?;
        let end_time = match &scene.run {
            Some(r) => r.end_time,
            None => return Err(CalorError::invalid("run", "(table)", "a batch run needs a [run] table with end_time")),
        };
        // Refused here, before the run is accepted, when it would not fit
        // (BuildCost reads bounds only; the build checks again).
        let budget = registry.budget();
        let cost = crate::geometry::BuildCost::of(&scene.setup())?;
        budget.check(cost.particles, cost.bytes(precision.unwrap_or(scene.numerics.precision)))?;
        let out = self.dir.join(name);
        let cancel = Cancel::default();
        let first = RunRecord {
            name: name.to_string(),
            state: RunState::Running,
            progress: Progress { end_time, ..Default::default() },
            result: None,
            error: None,
        };
        let (tx, _) = watch::channel(first.clone());
        let run = Arc::new(Run { cancel: cancel.clone(), record: tx });
        {
            let mut runs = self.runs();
            if runs.get(name).is_some_and(|r| !r.record.borrow().done()) {
                return Err(CalorError::Precondition { reason: format!("batch run `{name}` is running") });
            }
            if out.join("result.h5").exists() {
                return Err(CalorError::Precondition {
                    reason: format!("batch run `{name}` already has a result ({}); choose another name", out.display()),
                });
            }
            runs.insert(name.to_string(), run.clone());
        }
        tokio::task::spawn_blocking(move || {
            let started = Instant::now();
            let progress = |d: &Domain| Progress {
                time: d.time(),
                end_time,
                steps: d.steps(),
                energy_error: d.energy_error(),
                wall_seconds: started.elapsed().as_secs_f64(),
            };
            let mut last_progress = Progress { end_time, ..Default::default() };
            let r = (|| {
                let mut d = Domain::new_within(scene, backend, precision, budget, &cancel)?;
                let every = d.scene().run.as_ref().and_then(|r| r.snapshot_every);
                let mut last: Option<Instant> = None;
                let r = crate::runner::run_cancellable(&mut d, Some(&out), every, &cancel, |d| {
                    if last.is_none_or(|l| l.elapsed().as_secs_f64() >= PROGRESS_INTERVAL) {
                        last = Some(Instant::now());
                        run.record.send_modify(|rec| rec.progress = progress(d));
                    }
                });
                last_progress = progress(&d);
                r
            })();
            let result = out.join("result.h5");
            run.record.send_modify(|rec| {
                rec.progress = last_progress;
                rec.result = result.is_file().then_some(result);
                match r {
                    Ok(_) => rec.state = RunState::Succeeded,
                    Err(e) => {
                        tracing::info!(run = %rec.name, error = %e, "batch run ended");
                        rec.state = if matches!(e, CalorError::Cancelled { .. }) {
                            RunState::Cancelled
                        } else {
                            RunState::Failed
                        };
                        rec.error = Some((super::status::code(&e) as u32, super::status::client_message(&e)));
                    }
                }
            });
        });
        Ok(first)
    }

    /// A run's record; a name unknown to this daemon whose result file is in
    /// the batch folder is answered as succeeded.
    pub fn get(&self, name: &str) -> Result<RunRecord> {
        if let Some(r) = self.runs().get(name) {
            return Ok(r.record.borrow().clone());
        }
        safe_name("name", name)?;
        let result = self.dir.join(name).join("result.h5");
        if result.is_file() {
            return Ok(RunRecord {
                name: name.to_string(),
                state: RunState::Succeeded,
                progress: Progress::default(),
                result: Some(result),
                error: None,
            });
        }
        Err(CalorError::NotFound { kind: "batch run", name: name.to_string() })
    }

    /// Up to `size` records after `after` (by name), and whether more follow.
    pub fn list(&self, after: &str, size: usize) -> (Vec<RunRecord>, bool) {
        let runs = self.runs();
        let mut it = runs.range::<str, _>((std::ops::Bound::Excluded(after), std::ops::Bound::Unbounded));
        let page: Vec<RunRecord> = it.by_ref().take(size).map(|(_, r)| r.record.borrow().clone()).collect();
        (page, it.next().is_some())
    }

    /// A receiver of the run's record, updated as it progresses.
    pub(crate) fn watch(&self, name: &str) -> Result<watch::Receiver<RunRecord>> {
        match self.runs().get(name) {
            Some(r) => Ok(r.record.subscribe()),
            None => {
                // A run of an earlier daemon: its final record, once.
                let (tx, rx) = watch::channel(self.get(name)?);
                drop(tx);
                Ok(rx)
            }
        }
    }

    /// Asks a run to stop at its next step; answers its record now.
    pub(crate) fn cancel(&self, name: &str) -> Result<RunRecord> {
        match self.runs().get(name) {
            Some(r) => {
                r.cancel.cancel();
                Ok(r.record.borrow().clone())
            }
            None => self.get(name),
        }
    }

    /// Asks every running run to stop (at its next step).
    pub(crate) fn cancel_all(&self) {
        for r in self.runs().values() {
            r.cancel.cancel();
        }
    }

    /// Runs still running.
    pub fn running(&self) -> usize {
        self.runs().values().filter(|r| !r.record.borrow().done()).count()
    }
}
