//! Batch runs: a whole scene run to its end on the daemon, exactly as
//! `calor run` runs it (the same [`crate::runner`]), with progress streamed
//! back and cancellation when the caller goes away or the daemon stops.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use tokio::sync::mpsc;

use super::registry::{safe_name, Registry};
use crate::domain::Domain;
use crate::error::{CalorError, Result};
use crate::scene::{BackendKind, Precision};

/// Least wall time between two progress reports [s].
pub const PROGRESS_INTERVAL: f64 = 0.2;

/// One progress report of a batch run.
#[derive(Debug, Clone)]
pub struct Progress {
    /// Simulated time reached [s].
    pub time: f64,
    /// End time [s].
    pub end_time: f64,
    /// Steps taken.
    pub steps: u64,
    /// Relative energy balance error so far [-].
    pub energy_error: f64,
    /// Wall time since the start [s].
    pub wall_seconds: f64,
    /// The result file, on the last report only.
    pub result: Option<PathBuf>,
}

/// The batch jobs of a daemon.
pub struct Batches {
    dir: PathBuf,
    running: Arc<Mutex<HashMap<String, Arc<AtomicBool>>>>,
}

/// Removes a job from the running set when its thread ends, however it ends.
struct Running(Arc<Mutex<HashMap<String, Arc<AtomicBool>>>>, String);

impl Drop for Running {
    fn drop(&mut self) {
        self.0.lock().unwrap_or_else(|p| p.into_inner()).remove(&self.1);
    }
}

impl Batches {
    /// Jobs write into `dir/<job>/`.
    pub fn new(dir: PathBuf) -> Self {
        Batches { dir, running: Default::default() }
    }

    /// Starts a job; the scene is parsed and the job name checked before
    /// anything runs. A job name that already holds a result is refused
    /// (nothing stored is overwritten).
    pub fn start(
        &self,
        registry: &Registry,
        scene_toml: &str,
        job: &str,
        backend: Option<BackendKind>,
        precision: Option<Precision>,
    ) -> Result<mpsc::Receiver<Result<Progress>>> {
        registry.ensure_open()?;
        safe_name("job", job)?;
        let scene = registry.parse_scene(scene_toml)?;
        if scene.run.is_none() {
            return Err(CalorError::invalid("run", "(table)", "a batch run needs a [run] table with end_time"));
        }
        let out = self.dir.join(job);
        if out.join("result.h5").exists() {
            return Err(CalorError::Precondition {
                reason: format!("job `{job}` already has a result ({}); choose another name", out.display()),
            });
        }
        let cancel = Arc::new(AtomicBool::new(false));
        {
            let mut running = self.running.lock().unwrap_or_else(|p| p.into_inner());
            if running.contains_key(job) {
                return Err(CalorError::Precondition { reason: format!("job `{job}` is running") });
            }
            running.insert(job.to_string(), cancel.clone());
        }
        let guard = Running(self.running.clone(), job.to_string());
        let max = registry.limits().max_particles;
        let (tx, rx) = mpsc::channel(16);
        tokio::task::spawn_blocking(move || {
            let _guard = guard;
            let started = Instant::now();
            let r = (|| {
                let mut d = Domain::new_limited(scene, backend, precision, max)?;
                let every = d.scene.run.as_ref().and_then(|r| r.snapshot_every);
                let report = |d: &Domain, result| Progress {
                    time: d.time,
                    end_time: d.scene.run.as_ref().map_or(0.0, |r| r.end_time),
                    steps: d.steps,
                    energy_error: d.energy_error(),
                    wall_seconds: started.elapsed().as_secs_f64(),
                    result,
                };
                let mut last: Option<Instant> = None;
                crate::runner::run_cancellable(&mut d, Some(&out), every, &cancel, |d| {
                    if last.is_none_or(|l| l.elapsed().as_secs_f64() >= PROGRESS_INTERVAL) {
                        last = Some(Instant::now());
                        if tx.blocking_send(Ok(report(d, None))).is_err() {
                            cancel.store(true, Ordering::Relaxed);
                        }
                    }
                })?;
                Ok(report(&d, Some(out.join("result.h5"))))
            })();
            if let Err(e) = &r {
                tracing::info!(error = %e, "batch job ended");
            }
            let _ = tx.blocking_send(r);
        });
        Ok(rx)
    }

    /// Asks every running job to stop (at its next stop).
    pub fn cancel_all(&self) {
        for c in self.running.lock().unwrap_or_else(|p| p.into_inner()).values() {
            c.store(true, Ordering::Relaxed);
        }
    }

    /// Jobs running.
    pub fn running(&self) -> usize {
        self.running.lock().unwrap_or_else(|p| p.into_inner()).len()
    }
}
