//! `calor run`: a scene to its end time, with outputs, probes, energy
//! diagnostics and a progress callback.

use crate::backend::Cancel;
use std::path::Path;

use crate::domain::Domain;
use crate::error::{CalorError, Result};
use crate::output::{Diagnostics, ResultWriter};
use crate::snapshot::Snapshot;

/// Energy records per run besides the output times (see `run_cancellable`).
pub(crate) const DIAGNOSTIC_RECORDS: usize = 100;

/// The closing numbers of a run.
#[derive(Debug, Clone)]
pub struct RunSummary {
    /// Particles.
    pub particles: usize,
    /// The domain's clock and counters at the end (steps, CG iterations,
    /// RKL2 stages, heat in since t = 0).
    pub clock: crate::domain::Clock,
    /// Wall-clock seconds of the time loop.
    pub wall_seconds: f64,
    /// Final thermal energy \[J\].
    pub thermal_energy: f64,
    /// |E − Q| / max(|E|, |Q|).
    pub energy_error: f64,
    /// Probe values at each output time.
    pub probes: Vec<Vec<Vec<f64>>>,
    /// Output times.
    pub output_times: Vec<f64>,
}

/// Runs `domain` to the scene's `[run] end_time`, writing into `out` when
/// given (and restart snapshots every `[run] snapshot_every`); `progress(t,
/// end)` is called after each chunk.
pub fn run(domain: &mut Domain, out: Option<&Path>, progress: impl FnMut(f64, f64)) -> Result<RunSummary> {
    let every = domain.scene().run.as_ref().and_then(|r| r.snapshot_every);
    run_with(domain, out, every, progress)
}

/// [`run`] with an explicit snapshot interval \[s\] (None: no snapshots). A
/// domain restored from a snapshot continues from its time: output times
/// already passed are not written again, and the snapshot schedule is the
/// same as the original run's, so the continuation is bit-exact.
pub fn run_with(
    domain: &mut Domain,
    out: Option<&Path>,
    snapshot_every: Option<f64>,
    mut progress: impl FnMut(f64, f64),
) -> Result<RunSummary> {
    run_cancellable(domain, out, snapshot_every, &Cancel::default(), |d: &Domain| {
        progress(d.time(), d.scene().run.as_ref().map_or(d.time(), |r| r.end_time))
    })
}

/// [`run_with`] that stops with [`CalorError::Cancelled`] at the next
/// integrator step or CG check after `cancel` is set. The result file then
/// holds the outputs written so far and is closed properly; the domain's
/// state is partly advanced past its clock and is not to be used further.
/// `progress` sees the domain after each stop.
pub(crate) fn run_cancellable(
    domain: &mut Domain,
    out: Option<&Path>,
    snapshot_every: Option<f64>,
    cancel: &Cancel,
    mut progress: impl FnMut(&Domain),
) -> Result<RunSummary> {
    let run = domain
        .scene()
        .run
        .clone()
        .ok_or_else(|| CalorError::invalid("run", "(table)", "`calor run` needs a [run] table with end_time"))?;
    if let Some(every) = snapshot_every {
        if !(every > 0.0 && every.is_finite()) {
            return Err(CalorError::invalid("run", "snapshot_every", format!("must be positive, got {every}")));
        }
        if out.is_none() {
            return Err(CalorError::invalid("run", "snapshot_every", "snapshots need an output folder"));
        }
    }
    let start_time = domain.time();
    let fresh = domain.steps() == 0;
    let mut writer = out.map(|d| ResultWriter::create(d, domain)).transpose()?;
    // Stops: every output time, the snapshot times, the end and (for a
    // fresh run) the start; (time, output, snapshot). The energy records add
    // DIAGNOSTIC_RECORDS evenly spaced stops when the run takes many more
    // steps than that (each costs at most one shorter step, under 10 %), so
    // that a snapshot at one of them continues bit for bit like the run
    // without it; a run of fewer, longer steps (RKL2, implicit) records at
    // the ends of the steps it takes anyway instead.
    let near = |a: f64, b: f64| (a - b).abs() <= 1e-12 * run.end_time;
    let mut hard: Vec<(f64, bool, bool)> = run.output_times.iter().map(|&t| (t, true, false)).collect();
    hard.push((run.end_time, false, false));
    if fresh {
        hard.push((start_time, false, false));
    }
    let many = domain.stepper().work(0.0, run.end_time).0 >= 10 * DIAGNOSTIC_RECORDS as u64;
    if many {
        for k in 1..DIAGNOSTIC_RECORDS {
            hard.push((run.end_time * k as f64 / DIAGNOSTIC_RECORDS as f64, false, false));
        }
    }
    if let Some(every) = snapshot_every {
        let n = (run.end_time / every).floor() as usize;
        for k in 1..=n.min(1_000_000) {
            hard.push((k as f64 * every, false, true));
        }
    }
    hard.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Merge coincident stops.
    let mut merged: Vec<(f64, bool, bool)> = Vec::new();
    for s in hard {
        match merged.last_mut() {
            Some(m) if near(m.0, s.0) => {
                m.1 |= s.1;
                m.2 |= s.2;
                if s.1 {
                    m.0 = s.0;
                }
            }
            _ => merged.push(s),
        }
    }
    // A restored domain continues after its time (an output exactly at it was written before).
    let hard: Vec<(f64, bool, bool)> =
        merged.into_iter().filter(|s| if fresh { s.0 >= start_time } else { s.0 > start_time }).collect();
    let mut stops = Vec::new();
    let mut from = start_time;
    for h in hard {
        if h.0 > from && !many {
            let share = (DIAGNOSTIC_RECORDS as f64 * (h.0 - from) / run.end_time).ceil() as usize;
            for e in domain.stepper().step_ends(from, h.0, share) {
                if !near(e, h.0) && e > from {
                    stops.push((e, false, false));
                }
            }
        }
        from = h.0;
        stops.push(h);
    }
    let output_times: Vec<f64> = stops.iter().filter(|s| s.1).map(|s| s.0).collect();
    let mut diag = Diagnostics::default();
    let mut probes = Vec::new();
    let start = std::time::Instant::now();
    let mut written = Vec::new();
    domain.set_cancel(cancel.clone());
    for (t, is_output, is_snapshot) in stops {
        match domain.advance_to(t) {
            Err(CalorError::Cancelled { .. }) => {
                domain.set_cancel(Cancel::default());
                if let Some(w) = writer {
                    w.finish(domain, &written, &probes, &diag)?;
                }
                return Err(CalorError::Cancelled { time: domain.time() });
            }
            r => r?,
        };
        if is_snapshot {
            let dir = out.expect("checked above");
            Snapshot::of(domain).write(&dir.join("snapshot.h5"))?;
            tracing::debug!(time = t, "snapshot written");
        }
        diag.time.push(domain.time());
        diag.thermal_energy.push(domain.thermal_energy());
        diag.heat_in.push(domain.heat_in());
        if is_output {
            let temp = domain.temperature();
            domain.check_finite(&temp)?;
            probes.push(domain.probe_values(&temp));
            if let Some(w) = writer.as_mut() {
                w.write_output(t, &temp)?;
            }
            written.push(t);
        }
        progress(domain);
    }
    domain.set_cancel(Cancel::default());
    let wall_seconds = start.elapsed().as_secs_f64();
    let temp = domain.temperature();
    domain.check_finite(&temp)?;
    if let Some(w) = writer {
        w.finish(domain, &output_times, &probes, &diag)?;
    }
    Ok(RunSummary {
        particles: domain.geometry().len(),
        clock: domain.clock(),
        wall_seconds,
        thermal_energy: domain.thermal_energy(),
        energy_error: domain.energy_error(),
        probes,
        output_times,
    })
}
