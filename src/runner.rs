//! `calor run`: a scene to its end time, with outputs, probes, energy
//! diagnostics and a progress callback.

use std::path::Path;

use crate::domain::Domain;
use crate::error::{CalorError, Result};
use crate::output::{Diagnostics, ResultWriter};

/// Energy records per run besides the output times.
pub const DIAGNOSTIC_RECORDS: usize = 100;

/// The closing numbers of a run.
#[derive(Debug, Clone)]
pub struct RunSummary {
    /// Particles.
    pub particles: usize,
    /// Steps taken.
    pub steps: u64,
    /// CG iterations (implicit integrators).
    pub cg_iterations: u64,
    /// Wall-clock seconds of the time loop.
    pub wall_seconds: f64,
    /// Final thermal energy [J].
    pub thermal_energy: f64,
    /// Heat in [J].
    pub heat_in: f64,
    /// |E − Q| / max(|E|, |Q|).
    pub energy_error: f64,
    /// Probe values at each output time.
    pub probes: Vec<Vec<Vec<f64>>>,
    /// Output times.
    pub output_times: Vec<f64>,
}

/// Runs `domain` to the scene's `[run] end_time`, writing into `out` when
/// given; `progress(t, end)` is called after each chunk.
pub fn run(domain: &mut Domain, out: Option<&Path>, mut progress: impl FnMut(f64, f64)) -> Result<RunSummary> {
    let run = domain
        .scene
        .run
        .clone()
        .ok_or_else(|| CalorError::invalid("run", "(table)", "`calor run` needs a [run] table with end_time"))?;
    let mut writer = out.map(|d| ResultWriter::create(d, domain)).transpose()?;
    // Stop at every output time and at DIAGNOSTIC_RECORDS even times for the energy record.
    let mut stops: Vec<(f64, bool)> = run.output_times.iter().map(|&t| (t, true)).collect();
    for k in 0..=DIAGNOSTIC_RECORDS {
        let t = run.end_time * k as f64 / DIAGNOSTIC_RECORDS as f64;
        if !run.output_times.iter().any(|&o| (o - t).abs() <= 1e-12 * run.end_time) {
            stops.push((t, false));
        }
    }
    stops.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut diag = Diagnostics::default();
    let mut probes = Vec::new();
    let start = std::time::Instant::now();
    for (t, is_output) in stops {
        domain.advance_to(t)?;
        diag.time.push(domain.time);
        diag.thermal_energy.push(domain.thermal_energy());
        diag.heat_in.push(domain.heat_in);
        if is_output {
            let temp = domain.temperature();
            domain.check_finite(&temp)?;
            probes.push(domain.probe_values(&temp));
            if let Some(w) = writer.as_mut() {
                w.write_output(t, &temp)?;
            }
        }
        progress(t, run.end_time);
    }
    let wall_seconds = start.elapsed().as_secs_f64();
    let temp = domain.temperature();
    domain.check_finite(&temp)?;
    if let Some(w) = writer {
        w.finish(domain, &run.output_times, &probes, &diag)?;
    }
    Ok(RunSummary {
        particles: domain.geometry.len(),
        steps: domain.steps,
        cg_iterations: domain.cg_iterations,
        wall_seconds,
        thermal_energy: domain.thermal_energy(),
        heat_in: domain.heat_in,
        energy_error: domain.energy_error(),
        probes,
        output_times: run.output_times.clone(),
    })
}
