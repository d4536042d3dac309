//! `calor bench`: throughput of the backends on lattice cubes, measured side
//! by side in one run.
//!
//! For each particle count N a cube of N particles is built (steel, 1 m) in
//! two variants: `plain` (one material, flux into one face: the conduction
//! kernel alone) and `full` (two materials in contact, flux, convection, a
//! fixed temperature and a source: every code path). Each configuration is
//! warmed up, then timed over enough steps to last about `seconds`.

pub mod accuracy;
pub mod coupling;
pub mod numerics;
pub mod stl;

use std::time::Instant;

use serde::Serialize;

use calor::domain::Domain;
use calor::error::Result;
use calor::scene::{BackendKind, IntegratorKind, Precision, Scene, TimeStep};

/// One measured configuration.
#[derive(Debug, Clone, Serialize)]
pub struct BenchRow {
    /// `plain` or `full`.
    pub case: &'static str,
    /// Backend name (`cpu`, `gpu`) and, for the GPU, the adapter.
    pub backend: String,
    /// `f32` or `f64`.
    pub precision: String,
    /// `explicit` or `implicit`.
    pub integrator: String,
    /// Particles.
    pub particles: usize,
    /// Conduction pairs (ordered).
    pub pairs: usize,
    /// Seconds to build the domain (geometry, model, upload).
    pub build_seconds: f64,
    /// Steps timed.
    pub steps: u64,
    /// Seconds per step.
    pub step_seconds: f64,
    /// Particle updates per second (N × steps / time).
    pub particle_updates_per_second: f64,
    /// Pair updates per second (pairs × steps / time; × CG iterations for
    /// implicit, × stages for RKL2).
    pub pair_updates_per_second: f64,
    /// CG iterations per step (implicit).
    pub cg_iterations_per_step: f64,
    /// Backend memory per particle \[bytes\].
    pub bytes_per_particle: f64,
}

/// A bench run's settings.
#[derive(Debug, Clone)]
pub struct BenchConfig {
    /// Particle counts (each rounded to a cube).
    pub sizes: Vec<usize>,
    /// Backends to measure.
    pub backends: Vec<BackendKind>,
    /// Precisions.
    pub precisions: Vec<Precision>,
    /// Integrators (implicit = backward Euler at 100× the explicit bound;
    /// RKL2 at the stable step of `max_stages` stages).
    pub integrators: Vec<IntegratorKind>,
    /// Cases: `plain`, `full`, `in-time`, `in-time-convection`, `radiation`.
    pub cases: Vec<&'static str>,
    /// Target time per configuration \[s\].
    pub seconds: f64,
}

/// The scene text of a bench cube of about `n` particles.
pub fn cube_scene(n: usize, case: &str) -> String {
    let side = (n as f64).cbrt().round().max(4.0);
    let dx = 1.0 / side;
    let steel = "[[material]]\nname = \"steel\"\ndensity = 7850.0\nspecific_heat = 460.0\nconductivity = 45.0\n";
    let head = format!("[numerics]\nspacing = {dx:?}\n{steel}");
    let flux =
        "[[boundary]]\nname = \"heated\"\nbody = \"a\"\nfaces = [\"x-\"]\ntype = \"heat_flux\"\nheat_flux = 1.0e4\n";
    match case {
        "plain" => format!(
            "{head}[[body]]\nname = \"a\"\nmaterial = \"steel\"\ninitial_temperature = 300.0\nshape = {{ type = \"box\", min = [0.0, 0.0, 0.0], max = [1.0, 1.0, 1.0] }}\n{flux}"
        ),
        // The full case with its convective face radiating too
        // (`convection_radiation`, ε = 0.8 to surroundings at 1200 K): every
        // step linearises that face about the state (`model::radiation`).
        "radiation" => cube_scene(n, "full").replace(
            "type = \"convection\"\nheat_transfer_coefficient = 500.0\nambient_temperature = 900.0\n",
            "type = \"convection_radiation\"\nheat_transfer_coefficient = 500.0\nambient_temperature = 900.0\n\
             emissivity = 0.8\nsurroundings_temperature = 1200.0\n",
        ),
        "in-time" | "in-time-convection" => {
            // The full case with its values linear tables in time, so that
            // each step applies new loads (`model::schedule`): the flux, the
            // wall temperature and the source (each step sends its power
            // only), and with `-convection` h and T∞ too (each step folds
            // and sends the whole load). Over the bench's span the tables
            // stay on their first piece.
            let table = |a: f64, b: f64| format!("{{ time = [0.0, 1.0e9], value = [{a:?}, {b:?}] }}");
            let t = cube_scene(n, "full")
                .replace("heat_flux = 1.0e4", &format!("heat_flux = {}", table(1.0e4, 2.0e4)))
                .replace("temperature = 290.0", &format!("temperature = {}", table(290.0, 390.0)))
                .replace("power_density = 1.0e4", &format!("power_density = {}", table(1.0e4, 2.0e4)));
            if case == "in-time" {
                return t;
            }
            t.replace("heat_transfer_coefficient = 500.0", &format!("heat_transfer_coefficient = {}", table(500.0, 600.0)))
                .replace("ambient_temperature = 900.0", &format!("ambient_temperature = {}", table(900.0, 1000.0)))
        }
        _ => format!(
            "{head}[[material]]\nname = \"copper\"\ndensity = 8960.0\nspecific_heat = 385.0\nconductivity = 400.0\n\
             [[body]]\nname = \"a\"\nmaterial = \"steel\"\ninitial_temperature = 300.0\nshape = {{ type = \"box\", min = [0.0, 0.0, 0.0], max = [0.5, 1.0, 1.0] }}\n\
             [[body]]\nname = \"b\"\nmaterial = \"copper\"\ninitial_temperature = 320.0\nshape = {{ type = \"box\", min = [0.5, 0.0, 0.0], max = [1.0, 1.0, 1.0] }}\n{flux}\
             [[boundary]]\nname = \"conv\"\nbody = \"b\"\nfaces = [\"x+\"]\ntype = \"convection\"\nheat_transfer_coefficient = 500.0\nambient_temperature = 900.0\n\
             [[boundary]]\nname = \"cold\"\nbody = \"a\"\nfaces = [\"y-\"]\ntype = \"temperature\"\ntemperature = 290.0\n\
             [[source]]\nbody = \"b\"\npower_density = 1.0e4\n"
        ),
    }
}

/// Measures every configuration; `log` receives each row as it is done.
pub fn run(cfg: &BenchConfig, mut log: impl FnMut(&BenchRow)) -> Result<Vec<BenchRow>> {
    let mut rows = Vec::new();
    for &n in &cfg.sizes {
        for &case in &cfg.cases {
            let scene = Scene::parse(&cube_scene(n, case), std::path::Path::new("."))?;
            for &backend in &cfg.backends {
                for &precision in &cfg.precisions {
                    for &integ in &cfg.integrators {
                        let mut s = scene.clone();
                        s.numerics.integrator = integ;
                        s.numerics.solver_tolerance = Some(if precision == Precision::F32 { 1e-5 } else { 1e-8 });
                        let t = Instant::now();
                        let mut d = match Domain::new(s, Some(backend), Some(precision)) {
                            Ok(d) => d,
                            Err(e) => {
                                tracing::warn!("skipped {backend:?} {precision}: {e}");
                                continue;
                            }
                        };
                        let build_seconds = t.elapsed().as_secs_f64();
                        // Explicit and RKL2 at their auto steps (RKL2's: max_stages stages).
                        let dt = match integ {
                            IntegratorKind::Explicit | IntegratorKind::Rkl2 => d.stepper().step(),
                            _ => 100.0 * d.stepper().dt_bound,
                        };
                        d.set_time_step(TimeStep::Fixed(dt))?;
                        // Warm-up (pipelines, caches), then a calibration step count.
                        d.advance_to(2.0 * dt)?;
                        let probe = Instant::now();
                        d.advance_to(d.time() + 3.0 * dt)?;
                        let per = probe.elapsed().as_secs_f64() / 3.0;
                        let steps = ((cfg.seconds / per.max(1e-9)).ceil() as u64).clamp(3, 100_000);
                        let t = Instant::now();
                        let (s1, c1, g1) = (d.steps(), d.cg_iterations(), d.stages());
                        d.advance_to(d.time() + steps as f64 * dt)?;
                        let secs = t.elapsed().as_secs_f64();
                        let taken = d.steps() - s1;
                        let cg = (d.cg_iterations() - c1) as f64 / taken as f64;
                        let pairs = d.model().op.conduction_pairs();
                        let np = d.geometry().len();
                        let (bname, prec) = d.backend_info();
                        // Operator applications per step.
                        let work = match integ {
                            IntegratorKind::Explicit => 1.0,
                            IntegratorKind::Rkl2 => (d.stages() - g1) as f64 / taken as f64,
                            _ => cg.max(1.0),
                        };
                        let row = BenchRow {
                            case,
                            backend: bname.to_string(),
                            precision: prec.to_string(),
                            integrator: format!("{integ:?}").to_lowercase(),
                            particles: np,
                            pairs,
                            build_seconds,
                            steps: taken,
                            step_seconds: secs / taken as f64,
                            particle_updates_per_second: np as f64 * taken as f64 / secs,
                            pair_updates_per_second: pairs as f64 * taken as f64 * work / secs,
                            cg_iterations_per_step: cg,
                            bytes_per_particle: d.memory_bytes() as f64 / np as f64,
                        };
                        log(&row);
                        rows.push(row);
                    }
                }
            }
        }
    }
    Ok(rows)
}

/// Least-squares slope of log(step time) against log(N) per configuration
/// (1 is linear cost growth): (case, backend, precision, integrator, slope).
pub fn slopes(rows: &[BenchRow]) -> Vec<(String, f64)> {
    let mut keys: Vec<String> = Vec::new();
    for r in rows {
        let k = format!("{} {} {} {}", r.case, r.backend, r.precision, r.integrator);
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    keys.into_iter()
        .filter_map(|k| {
            let pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| format!("{} {} {} {}", r.case, r.backend, r.precision, r.integrator) == k)
                .map(|r| ((r.particles as f64).ln(), r.step_seconds.ln()))
                .collect();
            (pts.len() >= 2).then(|| {
                let m = pts.len() as f64;
                let (sx, sy) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
                let (mx, my) = (sx / m, sy / m);
                let num: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
                let den: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
                (k, num / den)
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bench_measures_both_cases_and_fits_slopes() {
        let cfg = BenchConfig {
            sizes: vec![1000, 8000],
            backends: vec![BackendKind::Cpu],
            precisions: vec![Precision::F32],
            integrators: vec![IntegratorKind::Explicit, IntegratorKind::Implicit],
            cases: vec!["plain", "full"],
            seconds: 0.05,
        };
        let rows = run(&cfg, |_| {}).unwrap();
        assert_eq!(rows.len(), 8);
        assert!(rows.iter().all(|r| r.particle_updates_per_second > 0.0 && r.steps >= 3));
        assert!(rows.iter().filter(|r| r.integrator == "implicit").all(|r| r.cg_iterations_per_step >= 1.0));
        assert_eq!(rows[0].particles, 1000);
        assert_eq!(slopes(&rows).len(), 4);
    }

    #[test]
    fn snapshot_timing_round_trips() {
        let dir = tempfile::tempdir().unwrap();
        let r = snapshot_timing(1000, BackendKind::Cpu, dir.path()).unwrap();
        assert_eq!(r.particles, 1000);
        assert!(r.file_bytes > 16_000 && r.snapshot_seconds > 0.0 && r.restore_seconds > 0.0);
        assert!(std::fs::read_dir(dir.path()).unwrap().next().is_none(), "left files behind");
    }
}

/// Snapshot and restore times against the floor of writing and reading the
/// same arrays with plain HDF5 calls.
#[derive(Debug, Clone, Serialize)]
pub struct SnapshotRow {
    /// Particles.
    pub particles: usize,
    /// Bytes of the snapshot file.
    pub file_bytes: u64,
    /// Capture (device read-back) and crash-safe write \[s\].
    pub snapshot_seconds: f64,
    /// Plain HDF5 write of the same arrays, one file, no sync or rename \[s\].
    pub plain_write_seconds: f64,
    /// Read and checksum \[s\].
    pub read_seconds: f64,
    /// Plain HDF5 read of the same arrays \[s\].
    pub plain_read_seconds: f64,
    /// Rebuilding the domain from the scene and putting the state back \[s\].
    pub restore_seconds: f64,
}

/// Times a snapshot round trip of the `plain` cube of about `n` particles
/// on `backend`, writing into `dir`.
pub fn snapshot_timing(n: usize, backend: BackendKind, dir: &std::path::Path) -> Result<SnapshotRow> {
    use calor::snapshot::Snapshot;
    let scene = Scene::parse(&cube_scene(n, "plain"), dir)?;
    let mut d = Domain::new(scene, Some(backend), Some(Precision::F32))?;
    d.advance_to(2.0 * d.stepper().step())?;
    let path = dir.join("bench-snapshot.h5");
    let t = Instant::now();
    let snap = Snapshot::of(&d);
    snap.write(&path)?;
    let snapshot_seconds = t.elapsed().as_secs_f64();
    let file_bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    // The floor: the same arrays, plain HDF5 calls.
    let plain = dir.join("bench-plain.h5");
    let h = |source| calor::CalorError::Hdf5 { path: plain.clone(), source };
    let t = Instant::now();
    {
        let f = hdf5::File::create(&plain).map_err(h)?;
        f.new_dataset::<f64>()
            .shape(snap.temperature.len())
            .create("t")
            .map_err(h)?
            .write_raw(&snap.temperature)
            .map_err(h)?;
        f.new_dataset::<u8>().shape(snap.raw.len()).create("raw").map_err(h)?.write_raw(&snap.raw).map_err(h)?;
        let a: Vec<f64> = snap.loads.iter().map(|l| l.1).collect();
        f.new_dataset::<f64>().shape(a.len()).create("a").map_err(h)?.write_raw(&a).map_err(h)?;
    }
    let plain_write_seconds = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let back = Snapshot::read(&path)?;
    let read_seconds = t.elapsed().as_secs_f64();
    let t = Instant::now();
    {
        let f = hdf5::File::open(&plain).map_err(h)?;
        let _: Vec<f64> = f.dataset("t").map_err(h)?.read_raw().map_err(h)?;
        let _: Vec<u8> = f.dataset("raw").map_err(h)?.read_raw().map_err(h)?;
        let _: Vec<f64> = f.dataset("a").map_err(h)?.read_raw().map_err(h)?;
    }
    let plain_read_seconds = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let restored = back.restore(Some(backend), Some(Precision::F32))?;
    let restore_seconds = t.elapsed().as_secs_f64();
    debug_assert_eq!(restored.temperature(), d.temperature());
    let _ = std::fs::remove_file(&path);
    let _ = std::fs::remove_file(&plain);
    let _ = std::fs::remove_file(path.with_extension("xdmf"));
    Ok(SnapshotRow {
        particles: d.geometry().len(),
        file_bytes,
        snapshot_seconds,
        plain_write_seconds,
        read_seconds,
        plain_read_seconds,
        restore_seconds,
    })
}
