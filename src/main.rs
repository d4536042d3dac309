//! The `calor` command line: `calor run` and `calor check`.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};

use calor::scene::{BackendKind, Precision};
use calor::{Domain, Scene};

#[derive(Parser)]
#[command(name = "calor", version, about = "SPH heat conduction in solid walls, for conjugate heat transfer")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum BackendArg {
    Cpu,
    Gpu,
    Auto,
}

#[derive(Clone, Copy, ValueEnum)]
enum PrecisionArg {
    F32,
    F64,
}

#[derive(Subcommand)]
enum Command {
    /// Runs a scene to its end time and writes DIR/result.h5 and DIR/result.xdmf.
    Run {
        /// The scene file (not with --restart, whose snapshot holds the scene).
        #[arg(required_unless_present = "restart", conflicts_with = "restart")]
        scene: Option<PathBuf>,
        /// Continues from a snapshot written by --snapshot-every (bit-exact on
        /// the backend and precision it was taken on).
        #[arg(long)]
        restart: Option<PathBuf>,
        /// Writes OUT/snapshot.h5 every this many simulated seconds (overrides
        /// `[run] snapshot_every`) [s].
        #[arg(long)]
        snapshot_every: Option<f64>,
        /// Output folder (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Overrides the scene's backend.
        #[arg(long, value_enum)]
        backend: Option<BackendArg>,
        /// Overrides the scene's precision.
        #[arg(long, value_enum)]
        precision: Option<PrecisionArg>,
        /// Hides the progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Measures particle- and pair-updates per second on lattice cubes, per
    /// backend, precision, integrator and case, side by side in one run.
    Bench {
        /// Particle counts, comma-separated (each rounded to a cube).
        #[arg(long, value_delimiter = ',', default_value = "10000,100000,1000000")]
        sizes: Vec<f64>,
        /// Backends (default: cpu, and gpu when an adapter is found).
        #[arg(long, value_enum, value_delimiter = ',')]
        backend: Vec<BackendArg>,
        /// Precisions.
        #[arg(long, value_enum, value_delimiter = ',', default_value = "f32,f64")]
        precision: Vec<PrecisionArg>,
        /// Integrators: explicit, implicit (backward Euler at 100× the explicit bound).
        #[arg(long, value_delimiter = ',', default_value = "explicit,implicit")]
        integrator: Vec<String>,
        /// Cases: plain (one material, one flux face), full (every boundary type, two materials, a source).
        #[arg(long, value_delimiter = ',', default_value = "plain,full")]
        case: Vec<String>,
        /// Target seconds of timing per configuration.
        #[arg(long, default_value_t = 2.0)]
        seconds: f64,
        /// Where to write the JSON results.
        #[arg(long, default_value = "bench.json")]
        json: PathBuf,
        /// Times snapshot write, read and restore against plain HDF5 calls instead.
        #[arg(long)]
        snapshot: bool,
    },
    /// Sweeps spacing × h/dx × kernel × integrator × precision × backend on V1
    /// and V3 against their exact solutions; writes study.csv, the error
    /// against time plots with the Pareto front, and the seed paper's Figure 1 remade.
    Study {
        /// Output folder.
        #[arg(long, default_value = "docs/study")]
        out: PathBuf,
        /// Backends (default: cpu, and gpu when an adapter is found).
        #[arg(long, value_enum, value_delimiter = ',')]
        backend: Vec<BackendArg>,
        /// The seed cube scene for Figure 1.
        #[arg(long, default_value = "../shared/scenes/seed-cube.toml")]
        seed: PathBuf,
    },
    /// Validates a scene and prints its size, stable step and cost, without running it.
    Check {
        /// The scene file.
        scene: PathBuf,
        /// Overrides the scene's backend.
        #[arg(long, value_enum)]
        backend: Option<BackendArg>,
        /// Overrides the scene's precision.
        #[arg(long, value_enum)]
        precision: Option<PrecisionArg>,
    },
}

fn overrides(b: Option<BackendArg>, p: Option<PrecisionArg>) -> (Option<BackendKind>, Option<Precision>) {
    (
        b.map(|b| match b {
            BackendArg::Cpu => BackendKind::Cpu,
            BackendArg::Gpu => BackendKind::Gpu,
            BackendArg::Auto => BackendKind::Auto,
        }),
        p.map(|p| match p {
            PrecisionArg::F32 => Precision::F32,
            PrecisionArg::F64 => Precision::F64,
        }),
    )
}

fn load(path: &std::path::Path, b: Option<BackendArg>, p: Option<PrecisionArg>) -> Result<Domain> {
    let scene = Scene::from_file(path).with_context(|| format!("reading scene {}", path.display()))?;
    let (b, p) = overrides(b, p);
    let t = Instant::now();
    let d = Domain::new(scene, b, p)?;
    tracing::info!(
        particles = d.geometry.len(),
        closure_entries = d.model.op.closure_nnz(),
        ghost_pairs = d.model.ghost_pairs,
        seconds = t.elapsed().as_secs_f64(),
        "domain built"
    );
    Ok(d)
}

/// A fresh folder under the system's temporary directory.
fn tempfile_dir() -> Result<PathBuf> {
    let dir = std::env::temp_dir().join(format!("calor-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    Ok(dir)
}

fn main() -> std::process::ExitCode {
    match real_main() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn real_main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "calor=info".into()))
        .with_writer(std::io::stderr)
        .init();
    match Cli::parse().command {
        Command::Run { scene, restart, snapshot_every, out, backend, precision, quiet } => {
            let (mut d, label) = match (&scene, &restart) {
                (Some(scene), _) => (load(scene, backend, precision)?, scene.display().to_string()),
                (None, Some(file)) => {
                    let snap = calor::snapshot::Snapshot::read(file)?;
                    let (b, p) = overrides(backend, precision);
                    let d = snap.restore(b, p)?;
                    tracing::info!(time = d.time, steps = d.steps, "restored from {}", file.display());
                    (d, format!("{} (restart at t = {} s)", file.display(), snap.time))
                }
                (None, None) => unreachable!("clap requires one"),
            };
            let every = snapshot_every.or(d.scene.run.as_ref().and_then(|r| r.snapshot_every));
            let (bname, prec) = d.backend_info();
            let bar = if quiet { ProgressBar::hidden() } else { ProgressBar::new(1000) };
            bar.set_style(
                ProgressStyle::with_template("{bar:40} {percent:>3}% t = {msg} [{elapsed_precise} < {eta_precise}]")
                    .expect("valid template"),
            );
            let summary = calor::runner::run_with(&mut d, Some(&out), every, |t, end| {
                bar.set_position((1000.0 * t / end) as u64);
                bar.set_message(format!("{t:.6e} s"));
            })?;
            bar.finish_and_clear();
            println!("calor run: {label}");
            println!("  backend            {bname} ({prec})");
            println!("  particles          {}", summary.particles);
            println!("  steps              {}", summary.steps);
            if summary.cg_iterations > 0 {
                println!("  CG iterations      {}", summary.cg_iterations);
            }
            println!("  wall time          {:.2} s", summary.wall_seconds);
            println!("  thermal energy     {:.9e} J", summary.thermal_energy);
            println!("  heat in            {:.9e} J", summary.heat_in);
            println!("  energy balance     {:.3e} (relative)", summary.energy_error);
            println!("  result             {}", out.join("result.h5").display());
        }
        Command::Bench { sizes, backend, snapshot: true, json, .. } => {
            let backend =
                backend.first().map(|&b| overrides(Some(b), None).0.expect("given")).unwrap_or(BackendKind::Cpu);
            let dir = tempfile_dir()?;
            println!(
                "{:>9} {:>10} {:>12} {:>12} {:>10} {:>10} {:>10}",
                "N", "file MB", "snapshot s", "plain wr s", "read s", "plain rd s", "restore s"
            );
            let mut rows = Vec::new();
            for &n in &sizes {
                let r = calor::bench::snapshot_timing(n as usize, backend, &dir)?;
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
        }
        Command::Bench { sizes, backend, precision, integrator, case, seconds, json, snapshot: false } => {
            let backends: Vec<BackendKind> = if backend.is_empty() {
                let mut v = vec![BackendKind::Cpu];
                match calor::backend::gpu::GpuContext::new() {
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
            let integrators = integrator
                .iter()
                .map(|i| match i.as_str() {
                    "explicit" => Ok(calor::scene::IntegratorKind::Explicit),
                    "implicit" => Ok(calor::scene::IntegratorKind::Implicit),
                    other => Err(anyhow::anyhow!("--integrator: `{other}` is not explicit or implicit")),
                })
                .collect::<Result<Vec<_>>>()?;
            let cases = case
                .iter()
                .map(|c| match c.as_str() {
                    "plain" => Ok("plain"),
                    "full" => Ok("full"),
                    other => Err(anyhow::anyhow!("--case: `{other}` is not plain or full")),
                })
                .collect::<Result<Vec<_>>>()?;
            if let Some(bad) = sizes.iter().find(|&&n| !(64.0..=1e9).contains(&n)) {
                anyhow::bail!("--sizes: {bad} is outside [64, 1e9]");
            }
            let cfg = calor::bench::BenchConfig {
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
            let rows = calor::bench::run(&cfg, |r| {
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
            let slopes = calor::bench::slopes(&rows);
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
        }
        Command::Study { out, backend, seed } => {
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            let backends: Vec<BackendKind> = if backend.is_empty() {
                let mut v = vec![BackendKind::Cpu];
                if calor::backend::gpu::GpuContext::new().is_ok() {
                    v.push(BackendKind::Gpu);
                }
                v
            } else {
                backend.iter().map(|&b| overrides(Some(b), None).0.expect("given")).collect()
            };
            let cfg = calor::study::StudyConfig { backends, ..Default::default() };
            let total = 2
                * cfg.resolutions.len()
                * cfg.h_ratios.len()
                * cfg.kernels.len()
                * cfg.integrators.len()
                * cfg.precisions.len()
                * cfg.backends.len();
            let bar = ProgressBar::new(total as u64);
            let rows = calor::study::sweep(&cfg, |_| bar.inc(1))?;
            bar.finish_and_clear();
            std::fs::write(out.join("study.csv"), calor::study::csv(&rows))?;
            for case in ["V1", "V3"] {
                calor::study::plot::error_vs_time(
                    &rows,
                    case,
                    &out.join(format!("error_{}.png", case.to_lowercase())),
                )?;
                println!("Pareto front {case} (seconds, error, configuration):");
                for i in calor::study::pareto(&rows, case) {
                    let r = &rows[i];
                    println!(
                        "  {:.3e} s  {:.3e}  L/{} h/dx {} {} {} {} {}",
                        r.seconds, r.error, r.resolution, r.h_ratio, r.kernel, r.integrator, r.precision, r.backend
                    );
                }
            }
            println!("\nknob effects (medians over runs that differ in that knob only):");
            for k in calor::study::knob_effects(&rows) {
                println!(
                    "  {} {:<10} {:>14} → {:<14} error ×{:<8.3} time ×{:<8.3} ({} pairs)",
                    k.case, k.knob, k.from, k.to, k.error_ratio, k.time_ratio, k.pairs
                );
            }
            // Figure 1 of the seed paper, remade from the seed cube as written (CPU).
            let scene = Scene::from_file(&seed).with_context(|| format!("reading {}", seed.display()))?;
            let mut d = Domain::new(scene, Some(BackendKind::Cpu), None)?;
            let s = calor::runner::run(&mut d, None, |_, _| {})?;
            let x: Vec<f64> = d.probes[0].points.iter().map(|p| p.x).collect();
            let mat = d.scene.material_of(0).clone();
            let q = d.scene.boundaries[0].heat_flux.unwrap_or(0.0);
            let alpha = mat.diffusivity();
            let t0 = d.scene.bodies[0].initial_temperature;
            let exact = |xx: f64, t: f64| t0 + calor::study::v1(xx, t, q, mat.conductivity, alpha, 1.0);
            let probes: Vec<Vec<f64>> = s.probes.iter().map(|p| p[0].clone()).collect();
            calor::study::plot::figure1(&x, &s.output_times, &probes, exact, &out.join("figure1.png"))?;
            println!("\nwritten {}/study.csv, error_v1.png, error_v3.png, figure1.png", out.display());
        }
        Command::Check { scene, backend, precision } => {
            let mut d = load(&scene, backend, precision)?;
            let n = d.geometry.len();
            let (dt_bound, dt, substeps) = (d.stepper.dt_bound, d.stepper.step(), d.stepper.substeps(d.stepper.step()));
            println!("calor check: {} is valid", scene.display());
            println!("  particles          {n}");
            let pairs = d.model.op.conduction_pairs();
            println!("  conduction pairs   {pairs} ({:.1} per particle, from the lattice)", pairs as f64 / n as f64);
            println!("  closure entries    {} (ghost closures near free surfaces)", d.model.op.closure_nnz());
            println!("  surface elements   {}", d.geometry.elements.len());
            let prof: Vec<String> = d.model.flux_profile.iter().map(|f| format!("{f:.4}")).collect();
            println!(
                "  wall flux per row  {} (mirrored-ghost profile; the ghosts' own total is {:.4} of q A)",
                prof.join(" / "),
                d.model.flux_profile_sum
            );
            println!("  renormalisation γ  {:.5}", d.model.gamma);
            println!("  stable step        {dt_bound:.6e} s (explicit bound)");
            println!(
                "  time step          {dt:.6e} s{}",
                if substeps > 1 { format!(" ({substeps} substeps)") } else { String::new() }
            );
            if let Some(end) = d.scene.run.as_ref().map(|r| r.end_time) {
                let steps = (end / dt).ceil() as u64;
                println!("  steps to end_time  {}", steps * substeps as u64);
                // The cost of a step on this machine, from a few steps of the
                // built domain (nothing is written; the run itself starts anew).
                let k = 5u32;
                let t = Instant::now();
                d.advance_to(f64::from(k) * dt)?;
                let per = t.elapsed().as_secs_f64() / f64::from(k);
                println!(
                    "  estimated run time {:.1} s ({per:.3e} s per step, timed over {k} steps)",
                    per * steps as f64
                );
            }
            println!("  estimated memory   {:.1} MiB on the backend", d.memory_bytes() as f64 / 1048576.0);
        }
    }
    Ok(())
}
