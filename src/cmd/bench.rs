//! `calor bench`: the command-line side of [`crate::bench`].

use std::path::PathBuf;

use anyhow::{Context, Result};

use crate::{overrides, tempfile_dir, BackendArg, PrecisionArg};
use calor::scene::{BackendKind, IntegratorKind};

/// `calor bench --snapshot`.
pub fn snapshot(sizes: Vec<f64>, backend: Vec<BackendArg>, json: PathBuf) -> Result<()> {
    let backend = backend.first().map(|&b| overrides(Some(b), None).0.expect("given")).unwrap_or(BackendKind::Cpu);
    let dir = tempfile_dir()?;
    println!(
        "{:>9} {:>10} {:>12} {:>12} {:>10} {:>10} {:>10}",
        "N", "file MB", "snapshot s", "plain wr s", "read s", "plain rd s", "restore s"
    );
    let mut rows = Vec::new();
    for &n in &sizes {
        let r = crate::bench::snapshot_timing(n as usize, backend, &dir)?;
        println!(
            "{:>9} {:>10.1} {:>12.3} {:>12.3} {:>10.3} {:>10.3} {:>10.3}",
            r.particles,
            r.file_bytes as f64 / 1e6,
            r.snapshot_seconds,
            r.plain_write_seconds,
            r.read_seconds,
            r.plain_read_seconds,
            r.restore_seconds
        );
        rows.push(r);
    }
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::write(&json, serde_json::to_string_pretty(&rows)?)
        .with_context(|| format!("writing {}", json.display()))?;
    println!("\nwritten {}", json.display());
    Ok(())
}

/// `calor bench --stl`.
pub fn stl(files: Vec<PathBuf>, sizes: Vec<f64>, json: PathBuf) -> Result<()> {
    println!(
        "{:<28} {:>9} {:>9} {:>9} {:>10} {:>9} {:>9} {:>9} {:>9}",
        "part", "triangles", "target", "N", "surface", "plan s", "fill s", "model s", "total s"
    );
    let sizes: Vec<usize> = sizes.iter().map(|&n| n as usize).collect();
    let rows = crate::bench::stl::stl_timing(&files, &sizes, |r| {
        println!(
            "{:<28} {:>9} {:>9} {:>9} {:>10} {:>9.3} {:>9.3} {:>9.3} {:>9.3}",
            r.part,
            r.triangles,
            r.target,
            r.particles,
            r.surface_cells,
            r.plan_seconds,
            r.fill_seconds,
            r.model_seconds,
            r.plan_seconds + r.fill_seconds + r.model_seconds
        );
    })?;
    std::fs::write(&json, serde_json::to_string_pretty(&rows)?)
        .with_context(|| format!("writing {}", json.display()))?;
    println!("\nwritten {}", json.display());
    Ok(())
}

/// An integrator named on the command line.
fn integrator_arg(name: &str) -> Result<IntegratorKind> {
    Ok(match name {
        "explicit" => IntegratorKind::Explicit,
        "implicit" => IntegratorKind::Implicit,
        "crank_nicolson" => IntegratorKind::CrankNicolson,
        "rkl2" => IntegratorKind::Rkl2,
        other => anyhow::bail!("--integrator: `{other}` is not explicit, implicit, crank_nicolson or rkl2"),
    })
}

/// The flags of `calor bench --time-to-accuracy`.
#[derive(Debug, clap::Args)]
pub struct AccuracyArgs {
    /// Particles across the seed cube for --time-to-accuracy, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "16,20,24,28,32")]
    pub resolutions: Vec<usize>,
    /// OpenFOAM cells across the cube for --time-to-accuracy.
    #[arg(long, value_delimiter = ',', default_value = "12,16,18,20,22,24,32")]
    pub foam_cells: Vec<usize>,
    /// OpenFOAM Crank–Nicolson steps to the end time for
    /// --time-to-accuracy (multiples of 50, so that the seed cube's output
    /// times are step ends).
    #[arg(long, value_delimiter = ',', default_value = "50,100,150,200,300,400,800")]
    pub foam_steps: Vec<usize>,
    /// Error targets for --time-to-accuracy, share of the surface rise.
    #[arg(long, value_delimiter = ',', default_value = "0.01,0.001")]
    pub targets: Vec<f64>,
    /// `[numerics]` settings of the --time-to-accuracy Calor runs,
    /// `key=value` (TOML value), repeatable: e.g. `--set max_stages=40`.
    #[arg(long = "set")]
    pub numerics: Vec<String>,
    /// Runs of each --time-to-accuracy configuration (the fastest counts).
    #[arg(long, default_value_t = 2)]
    pub runs: usize,
    /// Where --time-to-accuracy draws error against wall time (PNG).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Draws --plot and prints the targets from the runs an earlier
    /// --time-to-accuracy wrote to this JSON file, without running anything.
    #[arg(long, value_name = "JSON")]
    pub replot: Option<PathBuf>,
}

/// `calor bench --time-to-accuracy`.
pub fn time_to_accuracy(
    args: AccuracyArgs,
    integrator: Vec<String>,
    precision: Vec<PrecisionArg>,
    json: PathBuf,
) -> Result<()> {
    let AccuracyArgs { resolutions, foam_cells, foam_steps, targets, numerics, runs, plot, replot } = args;
    use crate::bench::accuracy::{cheapest, foam_available, scratch, sweep, AccuracyConfig};
    let integrators = if integrator.is_empty() {
        vec![IntegratorKind::Explicit, IntegratorKind::Rkl2]
    } else {
        integrator.iter().map(|i| integrator_arg(i)).collect::<Result<Vec<_>>>()?
    };
    let rows = match &replot {
        Some(recorded) => {
            let text = std::fs::read_to_string(recorded)
                .with_context(|| format!("reading --replot {}", recorded.display()))?;
            // The runs name their code by a `&'static str`: a one-shot read.
            let text: &'static str = Box::leak(text.into_boxed_str());
            serde_json::from_str::<Vec<crate::bench::accuracy::AccuracyRun>>(text)
                .with_context(|| format!("--replot {}: not the runs --time-to-accuracy writes", recorded.display()))?
        }
        None => {
            let precision = precision.first().map(|&p| overrides(None, Some(p)).1.expect("given")).unwrap_or_default();
            let foam = foam_available();
            if !foam {
                println!("laplacianFoam or blockMesh not found: Calor only");
            }
            let cfg =
                AccuracyConfig { resolutions, integrators, precision, numerics, foam_cells, foam_steps, repeats: runs };
            let exe = std::env::current_exe()?;
            let dir = scratch()?;
            println!(
                "{:<9} {:<28} {:>9} {:>6} {:>7} {:>9}   error at each output time",
                "code", "run", "size", "steps", "applies", "seconds"
            );
            let rows = sweep(&cfg, &exe, &dir, foam, |r| {
                let e: Vec<String> = r.errors.iter().map(|e| format!("{:.3}%", 100.0 * e)).collect();
                println!(
                    "{:<9} {:<40} {:>9} {:>6} {:>7} {:>9.3}   {}",
                    r.code,
                    r.label,
                    r.size,
                    r.steps,
                    r.applications,
                    r.seconds,
                    e.join(" ")
                );
            })?;
            let _ = std::fs::remove_dir_all(&dir);
            rows
        }
    };
    for &t in &targets {
        let c = cheapest(&rows, "calor", t);
        let f = cheapest(&rows, "openfoam", t);
        let show = |r: Option<&crate::bench::accuracy::AccuracyRun>| {
            r.map_or("none reached it".to_string(), |r| {
                format!("{:.3} s ({}, {:.3} %)", r.seconds, r.label, 100.0 * r.error)
            })
        };
        println!("\nwithin {:.2} %: calor {}; openfoam {}", 100.0 * t, show(c), show(f));
        if let (Some(c), Some(f)) = (c, f) {
            println!("  calor / openfoam = {:.3}", c.seconds / f.seconds);
        }
    }
    if let Some(p) = &plot {
        use crate::study::plot::Series;
        // Colour by code and integrator, marker by precision, each point
        // labelled by its spacing; each code's cheapest runs as a front.
        let groups = [
            ("calor explicit", "calor", " explicit "),
            ("calor rkl2", "calor", " rkl2 "),
            ("calor crank_nicolson", "calor", " cranknicolson "),
            ("openfoam laplacianFoam", "openfoam", ""),
        ];
        let point = |r: &crate::bench::accuracy::AccuracyRun| {
            // `L/24 rkl2 f32` → L/24; `24³ cells, 200 CN steps` → 24³ × 200.
            let mut words = r.label.split_whitespace();
            let first = words.next().unwrap_or("").to_string();
            let spacing =
                if r.code == "openfoam" { format!("{first} × {}", words.nth(1).unwrap_or("")) } else { first };
            (r.seconds, r.error, usize::from(r.label.contains("f64")), spacing)
        };
        let series: Vec<Series> = groups
            .iter()
            .map(|&(name, code, integ)| Series {
                name: name.into(),
                points: rows
                    .iter()
                    .filter(|r| r.code == code && format!(" {} ", r.label).contains(integ))
                    .map(point)
                    .collect(),
            })
            .filter(|s| !s.points.is_empty())
            .collect();
        let front = |code: &str| {
            let mut pts: Vec<(f64, f64)> =
                rows.iter().filter(|r| r.code == code).map(|r| (r.seconds, r.error)).collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut best = f64::INFINITY;
            pts.retain(|p| {
                let keep = p.1 < best;
                best = best.min(p.1);
                keep
            });
            pts
        };
        let fronts: Vec<(&str, Vec<(f64, f64)>)> =
            [("calor front", front("calor")), ("openfoam front", front("openfoam"))]
                .into_iter()
                .filter(|f| !f.1.is_empty())
                .collect();
        crate::study::plot::log_log_scatter(
            "Seed cube: largest error at four output times against wall time",
            "wall time of the whole process [s]",
            "max error / heated-face rise [-]",
            &series,
            &["f32", "f64"],
            &fronts,
            p,
        )?;
        println!("written {}", p.display());
    }
    if replot.is_none() {
        std::fs::write(&json, serde_json::to_string_pretty(&rows)?)
            .with_context(|| format!("writing {}", json.display()))?;
        println!("written {}", json.display());
    }
    Ok(())
}

/// `calor bench`.
#[allow(clippy::too_many_arguments)]
pub fn throughput(
    sizes: Vec<f64>,
    backend: Vec<BackendArg>,
    precision: Vec<PrecisionArg>,
    integrator: Vec<String>,
    case: Vec<String>,
    seconds: f64,
    json: PathBuf,
) -> Result<()> {
    let backends: Vec<BackendKind> = if backend.is_empty() {
        let mut v = vec![BackendKind::Cpu];
        match calor::backend::gpu::GpuContext::shared() {
            Ok(ctx) => {
                println!("GPU adapter: {} ({:?})", ctx.info.name, ctx.info.device_type);
                v.push(BackendKind::Gpu);
            }
            Err(e) => println!("no GPU adapter ({e}): CPU only"),
        }
        v
    } else {
        backend.iter().map(|&b| overrides(Some(b), None).0.expect("given")).collect()
    };
    let integrators = if integrator.is_empty() {
        vec![IntegratorKind::Explicit, IntegratorKind::Implicit]
    } else {
        integrator.iter().map(|i| integrator_arg(i)).collect::<Result<Vec<_>>>()?
    };
    let cases = case
        .iter()
        .map(|c| match c.as_str() {
            "plain" => Ok("plain"),
            "full" => Ok("full"),
            "in-time" => Ok("in-time"),
            "in-time-convection" => Ok("in-time-convection"),
            "radiation" => Ok("radiation"),
            other => {
                Err(anyhow::anyhow!("--case: `{other}` is not plain, full, in-time, in-time-convection or radiation"))
            }
        })
        .collect::<Result<Vec<_>>>()?;
    if let Some(bad) = sizes.iter().find(|&&n| !(64.0..=1e9).contains(&n)) {
        anyhow::bail!("--sizes: {bad} is outside [64, 1e9]");
    }
    let cfg = crate::bench::BenchConfig {
        sizes: sizes.iter().map(|&n| n as usize).collect(),
        backends,
        precisions: precision.iter().map(|&p| overrides(None, Some(p)).1.expect("given")).collect(),
        integrators,
        cases,
        seconds,
    };
    println!(
        "{:<6} {:<4} {:<4} {:<9} {:>9} {:>8} {:>10} {:>11} {:>11} {:>6} {:>8}",
        "case", "bknd", "prec", "integ", "N", "build s", "step s", "upd/s", "pair upd/s", "CG/st", "B/part"
    );
    let rows = crate::bench::run(&cfg, |r| {
        println!(
            "{:<6} {:<4} {:<4} {:<9} {:>9} {:>8.2} {:>10.3e} {:>11.3e} {:>11.3e} {:>6.1} {:>8.1}",
            r.case,
            r.backend,
            r.precision,
            r.integrator,
            r.particles,
            r.build_seconds,
            r.step_seconds,
            r.particle_updates_per_second,
            r.pair_updates_per_second,
            r.cg_iterations_per_step,
            r.bytes_per_particle
        );
    })?;
    println!("\nGPU/CPU throughput ratio (same run):");
    for g in rows.iter().filter(|r| r.backend == "gpu") {
        if let Some(c) = rows.iter().find(|c| {
            c.backend == "cpu"
                && c.case == g.case
                && c.precision == g.precision
                && c.integrator == g.integrator
                && c.particles == g.particles
        }) {
            println!(
                "  {} {} {} N = {}: {:.2}",
                g.case,
                g.precision,
                g.integrator,
                g.particles,
                g.particle_updates_per_second / c.particle_updates_per_second
            );
        }
    }
    println!("\nlog-log slope of step time against N:");
    let slopes = crate::bench::slopes(&rows);
    for (k, s) in &slopes {
        println!("  {k}: {s:.3}");
    }
    let out = serde_json::json!({
        "machine": { "cores": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1) },
        "rows": rows,
        "slopes": slopes.iter().map(|(k, s)| serde_json::json!({"config": k, "slope": s})).collect::<Vec<_>>(),
    });
    std::fs::write(&json, serde_json::to_string_pretty(&out)?)
        .with_context(|| format!("writing {}", json.display()))?;
    println!("\nwritten {}", json.display());
    Ok(())
}

/// `calor bench --coupling-numerics`: iterations per coupling step of each
/// acceleration and of the daemon's exchange, over k_s/k_f = 10⁻², 1, 10², 10⁴ and Bi = 10⁻³, 1, 10³.
pub fn coupling_numerics(json: PathBuf) -> Result<()> {
    use crate::bench::numerics::{study, METHODS};
    println!("iterations per coupling step to a 1e-8 K interface residual (mean of 5 steps; - : not within 100)");
    print!("{:>8} {:>8} {:>11}", "ks/kf", "Bi", "dt [s]");
    for m in METHODS {
        print!(" {m:>12}");
    }
    println!(" {:>10} {:>10}", "explicit", "explicit+x");
    let rows = study(&[1e-2, 1.0, 1e2, 1e4], &[1e-3, 1.0, 1e3], |r| {
        print!("{:>8.0e} {:>8.0e} {:>11.3e}", r.ratio, r.biot, r.dt);
        for (_, k) in &r.iterations {
            match k {
                Some(k) => print!(" {k:>12.1}"),
                None => print!(" {:>12}", "-"),
            }
        }
        let word = |s: bool| if s { "stable" } else { "unstable" };
        println!(" {:>10} {:>10}", word(r.explicit_stable), word(r.explicit_exchange));
    })?;
    std::fs::write(&json, serde_json::to_string_pretty(&rows)?)?;
    println!("\nwritten {}", json.display());
    Ok(())
}

/// `calor bench --coupling`: the coupling step's round trip on loopback, per
/// backend (default: the CPU) and precision.
#[allow(clippy::too_many_arguments)]
pub fn coupling(
    faces: Vec<usize>,
    parts: Vec<usize>,
    backend: Vec<BackendArg>,
    precision: Vec<PrecisionArg>,
    repeats: usize,
    clients: Vec<String>,
    exporting: Option<&std::sync::atomic::AtomicBool>,
    json: PathBuf,
) -> Result<()> {
    anyhow::ensure!(repeats >= 1, "--repeats must be at least 1");
    anyhow::ensure!(parts.iter().all(|&p| (1..=4096).contains(&p)), "--parts: each count in 1..=4096");
    let clients =
        clients.iter().map(|c| crate::bench::coupling::ExternalClient::parse(c)).collect::<calor::Result<Vec<_>>>()?;
    let backends: Vec<BackendKind> = if backend.is_empty() {
        vec![BackendKind::Cpu]
    } else {
        backend.iter().map(|&b| overrides(Some(b), None).0.expect("given")).collect()
    };
    let precisions: Vec<calor::scene::Precision> =
        precision.iter().map(|&p| overrides(None, Some(p)).1.expect("given")).collect();
    let configs: Vec<_> = backends.iter().flat_map(|&b| precisions.iter().map(move |&p| (b, p))).collect();
    println!("coupling round trip on loopback (tonic client and daemon in one process, one explicit step)");
    println!(
        "{:>4} {:>4} {:>8} {:>5} {:>9} {:>10} {:>10} {:>11} {:>11} {:>11} {:>11} {:>11} {:>12} {:>7}",
        "be",
        "prec",
        "faces",
        "parts",
        "particles",
        "req [B]",
        "resp [B]",
        "round [ms]",
        "min [ms]",
        "server [ms]",
        "solve [ms]",
        "transp [ms]",
        "readback [B]",
        "vs 1"
    );
    let mut whole = std::collections::HashMap::new();
    let rows = crate::bench::coupling::round_trip(&faces, &parts, &configs, repeats, &clients, exporting, |r| {
        let key = (r.backend.clone(), r.precision.clone(), r.faces);
        if r.parts == 1 {
            whole.insert(key.clone(), r.round_trip);
        }
        let ratio = whole.get(&key).map_or(String::new(), |w| format!("{:.2}×", r.round_trip / w));
        println!(
            "{:>4} {:>4} {:>8} {:>5} {:>9} {:>10} {:>10} {:>11.3} {:>11.3} {:>11.3} {:>11.3} {:>11.3} {:>12} {:>7}",
            r.backend,
            r.precision,
            r.faces,
            r.parts,
            r.particles,
            r.request_bytes,
            r.response_bytes,
            1e3 * r.round_trip,
            1e3 * r.round_trip_min,
            1e3 * r.server,
            1e3 * r.compute,
            1e3 * r.transport,
            r.readback_bytes,
            ratio
        );
        if let Some(t) = r.round_trip_traced {
            println!(
                "{:>4} {:>4} {:>8} {:>5}  spans exported over OTLP: round trip {:.3} ms, {:+.2} % of the {:.3} ms without",
                "",
                "",
                r.faces,
                r.parts,
                1e3 * t,
                100.0 * (t / r.round_trip - 1.0),
                1e3 * r.round_trip
            );
        }
        for c in &r.clients {
            println!(
                "{:>4} {:>4} {:>8} {:>9} {:>10} {:>10} {:>11.3} {:>11.3} {:>11.3} {:>11} {:>11.3}  {}: round trip {:.3}×, transport {:.3}× the Rust client's",
                "", "", r.faces, "", "", "", 1e3 * c.round_trip, 1e3 * c.round_trip_min, 1e3 * c.server, "",
                1e3 * c.transport, c.name, c.round_trip / r.round_trip, c.transport / r.transport
            );
        }
    })?;
    std::fs::write(&json, serde_json::to_string_pretty(&rows)?)
        .with_context(|| format!("writing {}", json.display()))?;
    println!("\nwritten {}", json.display());
    Ok(())
}
