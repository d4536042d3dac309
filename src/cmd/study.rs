//! `calor study`: the command-line side of [`crate::study`].

use std::path::PathBuf;

use anyhow::{Context, Result};
use indicatif::ProgressBar;

use crate::{overrides, BackendArg};
use calor::scene::BackendKind;
use calor::{Domain, Scene};

/// `calor study`.
pub fn study(out: PathBuf, backend: Vec<BackendArg>, seed: PathBuf, replot: bool) -> Result<()> {
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    if replot {
        let csv = out.join("study.csv");
        let text = std::fs::read_to_string(&csv).with_context(|| format!("reading {}", csv.display()))?;
        let rows = crate::study::from_csv(&text).map_err(anyhow::Error::msg)?;
        return plots(&rows, &out, &seed);
    }
    let backends: Vec<BackendKind> = if backend.is_empty() {
        let mut v = vec![BackendKind::Cpu];
        if calor::backend::gpu::GpuContext::shared().is_ok() {
            v.push(BackendKind::Gpu);
        }
        v
    } else {
        backend.iter().map(|&b| overrides(Some(b), None).0.expect("given")).collect()
    };
    let cfg = crate::study::StudyConfig { backends, ..Default::default() };
    let total = 2
        * cfg.resolutions.len()
        * cfg.h_ratios.len()
        * cfg.kernels.len()
        * cfg.integrators.len()
        * cfg.precisions.len()
        * cfg.backends.len();
    let bar = ProgressBar::new(total as u64);
    let rows = crate::study::sweep(&cfg, |_| bar.inc(1))?;
    bar.finish_and_clear();
    std::fs::write(out.join("study.csv"), crate::study::csv(&rows))?;
    plots(&rows, &out, &seed)
}

/// The error plots, the Pareto fronts and knob effects printed, and Figure 1.
fn plots(rows: &[crate::study::StudyRow], out: &std::path::Path, seed: &std::path::Path) -> Result<()> {
    let rows = rows.to_vec();
    for case in ["V1", "V3"] {
        crate::study::plot::error_vs_time(&rows, case, &out.join(format!("error_{}.png", case.to_lowercase())))?;
        println!("Pareto front {case} (seconds, error, configuration):");
        for i in crate::study::pareto(&rows, case) {
            let r = &rows[i];
            println!(
                "  {:.3e} s  {:.3e}  L/{} h/dx {} {} {} {} {}",
                r.seconds, r.error, r.resolution, r.h_ratio, r.kernel, r.integrator, r.precision, r.backend
            );
        }
    }
    println!("\nknob effects (medians over runs that differ in that knob only):");
    for k in crate::study::knob_effects(&rows) {
        println!(
            "  {} {:<10} {:>14} → {:<14} error ×{:<8.3} time ×{:<8.3} ({} pairs)",
            k.case, k.knob, k.from, k.to, k.error_ratio, k.time_ratio, k.pairs
        );
    }
    // Figure 1 of the seed paper, remade from the seed cube as written (CPU).
    let scene = Scene::from_file(seed).with_context(|| format!("reading {}", seed.display()))?;
    let mut d = Domain::new(scene, Some(BackendKind::Cpu), None)?;
    let s = calor::runner::run(&mut d, None, |_, _| {})?;
    let x: Vec<f64> = d.probes()[0].points.iter().map(|p| p.x).collect();
    let mat = *d.setup().material_of(0);
    let q = match &d.scene().boundaries[0].condition {
        calor::scene::Condition::HeatFlux { heat_flux } => heat_flux.at(0.0),
        _ => 0.0,
    };
    let alpha = mat.diffusivity();
    let t0 = d.scene().bodies[0].initial_temperature;
    let exact = |xx: f64, t: f64| t0 + calor::exact::v1(xx, t, q, mat.conductivity, alpha, 1.0);
    let probes: Vec<Vec<f64>> = s.probes.iter().map(|p| p[0].clone()).collect();
    crate::study::plot::figure1(&x, &s.output_times, &probes, exact, &out.join("figure1.png"))?;
    println!("\nwritten {}/study.csv, error_v1.png, error_v3.png, figure1.png", out.display());
    Ok(())
}
