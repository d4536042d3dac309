//! `calor bench --time-to-accuracy`: the seed cube (`scenes/seed-cube.toml`)
//! run as whole processes at several spacings and integrators, each timed
//! from process start to exit and scored against the exact series (V1) at
//! its four output times; and, when OpenFOAM's `laplacianFoam` is on the
//! PATH, the same cube with OpenFOAM (`scenes/laplacianFoam-seed-cube`,
//! `blockMesh` then `laplacianFoam`, timed together), run alternately with
//! Calor's configurations in the same sweep.
//!
//! The score of a run is the largest error over the 41 axis probes and the
//! four output times, as a share of the heated face's exact rise at that
//! time, the seed paper's measure. Calor's are its 41 axis probes (its
//! reconstruction at those points, the heated face included); OpenFOAM's are
//! the values of its cells along the axis, scored at their centres, and its
//! heated face's value.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{anyhow, bail, Context, Result};
use calor::scene::{Condition, IntegratorKind, Precision, ProbePoints, Scene};
use serde::Serialize;

/// The seed cube scene, as shipped.
const SEED_CUBE: &str = include_str!("../../scenes/seed-cube.toml");

/// The OpenFOAM case of the same cube: (path in the case, text). CELLS,
/// DELTA_T, END_TIME, STEPS and PROBES are filled in per run.
const FOAM_CASE: [(&str, &str); 6] = [
    ("system/blockMeshDict", include_str!("../../scenes/laplacianFoam-seed-cube/system/blockMeshDict")),
    ("system/controlDict", include_str!("../../scenes/laplacianFoam-seed-cube/system/controlDict")),
    ("system/fvSchemes", include_str!("../../scenes/laplacianFoam-seed-cube/system/fvSchemes")),
    ("system/fvSolution", include_str!("../../scenes/laplacianFoam-seed-cube/system/fvSolution")),
    ("constant/transportProperties", include_str!("../../scenes/laplacianFoam-seed-cube/constant/transportProperties")),
    ("0/T", include_str!("../../scenes/laplacianFoam-seed-cube/0/T")),
];

/// One timed run.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct AccuracyRun {
    /// `calor` or `openfoam`.
    #[serde(deserialize_with = "code_name")]
    pub code: &'static str,
    /// What was run, e.g. `L/28 rkl2 f32` or `24³ cells, 200 CN steps`.
    pub label: String,
    /// Particles (Calor) or cells (OpenFOAM) [-].
    pub size: usize,
    /// Time steps [-].
    pub steps: u64,
    /// Operator applications (Calor: steps, or RKL2 stages) [-].
    pub applications: u64,
    /// Wall time of the whole process (processes) \[s\].
    pub seconds: f64,
    /// Error at each output time, share of the surface rise [-].
    pub errors: Vec<f64>,
    /// The largest of them [-].
    pub error: f64,
}

/// A recorded run's code, as one of the two names.
fn code_name<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<&'static str, D::Error> {
    let s = <String as serde::Deserialize>::deserialize(d)?;
    match s.as_str() {
        "calor" => Ok("calor"),
        "openfoam" => Ok("openfoam"),
        other => Err(serde::de::Error::custom(format!("code `{other}` is neither calor nor openfoam"))),
    }
}

impl AccuracyRun {
    /// A run of `code` with its `errors` at the output times (the score is their largest).
    fn new(
        code: &'static str,
        label: String,
        size: usize,
        steps: u64,
        applications: u64,
        seconds: f64,
        errors: Vec<f64>,
    ) -> Self {
        let error = errors.iter().copied().fold(0.0, f64::max);
        AccuracyRun { code, label, size, steps, applications, seconds, errors, error }
    }
}

/// The seed cube's exact solution and probe line, read from the scene.
pub struct SeedCase {
    scene: Scene,
    flux: f64,
    conductivity: f64,
    diffusivity: f64,
    length: f64,
    initial: f64,
    /// Probe points along x \[m\].
    pub x: Vec<f64>,
    /// Output times \[s\].
    pub times: Vec<f64>,
}

impl SeedCase {
    /// The shipped seed cube.
    pub fn new() -> Result<Self> {
        let scene = Scene::parse(SEED_CUBE, Path::new("."))?;
        let mat = *scene.setup().material_of(0);
        let flux = match &scene.boundaries[0].condition {
            Condition::HeatFlux { heat_flux } => heat_flux.at(0.0),
            _ => bail!("the seed cube's first boundary is not a heat flux"),
        };
        let x = match &scene.probes[0].points {
            ProbePoints::Line { from, to, count } => {
                (0..*count).map(|i| from[0] + (to[0] - from[0]) * i as f64 / (*count - 1) as f64).collect()
            }
            _ => bail!("the seed cube's probe is not a line"),
        };
        let times = scene.run.as_ref().ok_or_else(|| anyhow!("the seed cube has no [run]"))?.output_times.clone();
        Ok(SeedCase {
            flux,
            conductivity: mat.conductivity,
            diffusivity: mat.diffusivity(),
            length: 1.0,
            initial: scene.bodies[0].initial_temperature,
            x,
            times,
            scene,
        })
    }

    /// The largest error over the probe line at output time `k`, as a share
    /// of the exact surface rise then; `values` are the temperatures at [`SeedCase::x`].
    pub fn error(&self, k: usize, values: &[f64]) -> f64 {
        self.error_at(self.times[k], &self.x, values)
    }

    /// The same for `values` at the points `x` \[m\] along the axis at time `t` \[s\].
    pub fn error_at(&self, t: f64, x: &[f64], values: &[f64]) -> f64 {
        let exact = |x: f64| calor::exact::v1(x, t, self.flux, self.conductivity, self.diffusivity, self.length);
        let rise = exact(0.0);
        x.iter().zip(values).map(|(&x, &v)| (v - self.initial - exact(x)).abs() / rise).fold(0.0, f64::max)
    }

    /// The seed cube's scene text at spacing L/`n` with `integrator` in
    /// `precision`, and the `[numerics]` settings of `extra` (`key=value`,
    /// the value in TOML).
    pub fn scene_text(
        &self,
        n: usize,
        integrator: IntegratorKind,
        precision: Precision,
        extra: &[String],
    ) -> Result<String> {
        let mut doc: toml::Table = SEED_CUBE.parse()?;
        let num = doc.get_mut("numerics").and_then(|v| v.as_table_mut()).ok_or_else(|| anyhow!("no [numerics]"))?;
        num.insert("spacing".into(), toml::Value::Float(self.length / n as f64));
        let name = match integrator {
            IntegratorKind::Explicit => "explicit",
            IntegratorKind::Implicit => "implicit",
            IntegratorKind::CrankNicolson => "crank_nicolson",
            IntegratorKind::Rkl2 => "rkl2",
        };
        num.insert("integrator".into(), toml::Value::String(name.into()));
        num.insert("precision".into(), toml::Value::String(precision.to_string()));
        num.insert("backend".into(), toml::Value::String("cpu".into()));
        for kv in extra {
            let (k, v) = kv.split_once('=').ok_or_else(|| anyhow!("--set {kv}: expected key=value"))?;
            let v: toml::Table = format!("v = {v}").parse().with_context(|| format!("--set {kv}: not a TOML value"))?;
            num.insert(k.trim().to_string(), v["v"].clone());
        }
        Ok(toml::to_string(&doc)?)
    }

    /// `calor run` of the seed cube at L/`n` as a child process of `exe`, in `dir`.
    pub fn run_calor(
        &self,
        exe: &Path,
        dir: &Path,
        n: usize,
        integrator: IntegratorKind,
        precision: Precision,
        extra: &[String],
    ) -> Result<AccuracyRun> {
        let scene = dir.join(format!("seed-{n}.toml"));
        std::fs::write(&scene, self.scene_text(n, integrator, precision, extra)?)?;
        let out = dir.join(format!("out-{n}"));
        let _ = std::fs::remove_dir_all(&out);
        let t = Instant::now();
        let o = Command::new(exe)
            .arg("run")
            .arg(&scene)
            .arg("--out")
            .arg(&out)
            .arg("--quiet")
            .env("RUST_LOG", "calor=warn")
            .output()
            .with_context(|| format!("running {}", exe.display()))?;
        let seconds = t.elapsed().as_secs_f64();
        if !o.status.success() {
            bail!("calor run of L/{n} failed: {}", String::from_utf8_lossy(&o.stderr));
        }
        let stdout = String::from_utf8_lossy(&o.stdout);
        let field = |name: &str| -> u64 {
            stdout.lines().find_map(|l| l.trim().strip_prefix(name).map(|v| v.trim().parse().unwrap_or(0))).unwrap_or(0)
        };
        let steps = field("steps");
        let stages = field("RKL2 stages");
        let f = hdf5::File::open(out.join("result.h5"))?;
        let name = &self.scene.probes[0].name;
        // (n_t, P), row-major.
        let temp: Vec<f64> = f.dataset(&format!("probes/{name}/temperature"))?.read_raw()?;
        let p = self.x.len();
        if temp.len() != p * self.times.len() {
            bail!("result of L/{n}: {} probe values, expected {} × {p}", temp.len(), self.times.len());
        }
        let errors: Vec<f64> = (0..self.times.len()).map(|k| self.error(k, &temp[k * p..(k + 1) * p])).collect();
        let _ = std::fs::remove_dir_all(&out);
        let integ = format!("{integrator:?}").to_lowercase();
        Ok(AccuracyRun::new(
            "calor",
            format!("L/{n} {integ} {precision}{}", extra.iter().map(|e| format!(" {e}")).collect::<String>()),
            n * n * n,
            steps,
            if stages > 0 { stages } else { steps },
            seconds,
            errors,
        ))
    }

    /// The OpenFOAM case at `cells`³ cells and `steps` Crank–Nicolson steps to
    /// the end time, written into `dir`; blockMesh and laplacianFoam timed
    /// together.
    pub fn run_foam(&self, dir: &Path, cells: usize, steps: usize) -> Result<AccuracyRun> {
        let end = *self.times.last().ok_or_else(|| anyhow!("no output times"))?;
        let case = dir.join(format!("foam-{cells}-{steps}"));
        let _ = std::fs::remove_dir_all(&case);
        // One probe at each cell centre along the axis (the line of cells
        // through the middle), read as that cell's value.
        let h = self.length / cells as f64;
        let mid = ((cells / 2) as f64 + 0.5) * h;
        let centres: Vec<f64> = (0..cells).map(|c| (c as f64 + 0.5) * h).collect();
        let probes: String = centres.iter().map(|x| format!("            ({x} {mid} {mid})\n")).collect();
        for (path, text) in FOAM_CASE {
            let p = case.join(path);
            std::fs::create_dir_all(p.parent().expect("in a folder"))?;
            let text = text
                .replace("CELLS", &cells.to_string())
                .replace("END_TIME", &format!("{end}"))
                .replace("DELTA_T", &format!("{}", end / steps as f64))
                .replace("STEPS", &steps.to_string())
                .replace("PROBES", &probes);
            std::fs::write(&p, text)?;
        }
        let t = Instant::now();
        for tool in ["blockMesh", "laplacianFoam"] {
            let o = Command::new(tool).arg("-case").arg(&case).output().with_context(|| format!("running {tool}"))?;
            if !o.status.success() {
                let tail = |b: &[u8]| String::from_utf8_lossy(b).lines().rev().take(12).collect::<Vec<_>>().join("\n");
                bail!("{tool} failed in {}:\n{}\n{}", case.display(), tail(&o.stdout), tail(&o.stderr));
            }
        }
        let seconds = t.elapsed().as_secs_f64();
        let text = std::fs::read_to_string(case.join("postProcessing/axis/0/T"))?;
        let rows: Vec<Vec<f64>> = text
            .lines()
            .filter(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty())
            .map(|l| l.split_whitespace().filter_map(|v| v.parse().ok()).collect())
            .collect();
        let dt = end / steps as f64;
        let errors = self
            .times
            .iter()
            .map(|&t| {
                // The output times are the scene's, rounded to 0.01 s: a step
                // ends within 1e-3 of a step of each when `steps` is a
                // multiple of 50 (the seed cube's times are end/50, /10, /5, /1).
                let row = rows.iter().find(|r| (r[0] - t).abs() <= 1e-3 * dt).ok_or_else(|| {
                    anyhow!("output time {t} s is not the end of one of {steps} steps (use a multiple of 50)")
                })?;
                // OpenFOAM's values are the cells' (scored at their centres)
                // and the heated face's, that of the fixed-gradient patch:
                // T_cell + (q/k) h/2 from the first cell.
                let cellv = &row[1..];
                if cellv.len() != cells {
                    bail!("{} probe values for {cells} cells in {}", cellv.len(), case.display());
                }
                let mut xs = centres.clone();
                let mut vs = cellv.to_vec();
                xs.push(0.0);
                vs.push(cellv[0] + self.flux / self.conductivity * 0.5 * h);
                Ok(self.error_at(row[0], &xs, &vs))
            })
            .collect::<Result<Vec<f64>>>()?;
        let _ = std::fs::remove_dir_all(&case);
        Ok(AccuracyRun::new(
            "openfoam",
            format!("{cells}³ cells, {steps} CN steps"),
            cells * cells * cells,
            steps as u64,
            steps as u64,
            seconds,
            errors,
        ))
    }
}

/// Whether OpenFOAM's `laplacianFoam` and `blockMesh` can be run.
pub fn foam_available() -> bool {
    ["blockMesh", "laplacianFoam"]
        .iter()
        .all(|t| Command::new(t).arg("-help").output().is_ok_and(|o| o.status.success()))
}

/// The fastest run of `code` within `target` [-].
pub fn cheapest<'a>(runs: &'a [AccuracyRun], code: &str, target: f64) -> Option<&'a AccuracyRun> {
    runs.iter().filter(|r| r.code == code && r.error <= target).min_by(|a, b| a.seconds.total_cmp(&b.seconds))
}

/// A sweep's settings.
#[derive(Debug, Clone)]
pub struct AccuracyConfig {
    /// Calor spacings L/n (n particles across the cube) [-].
    pub resolutions: Vec<usize>,
    /// Calor integrators.
    pub integrators: Vec<IntegratorKind>,
    /// Calor precision.
    pub precision: Precision,
    /// Calor `[numerics]` settings, `key=value` each.
    pub numerics: Vec<String>,
    /// OpenFOAM cells across the cube [-].
    pub foam_cells: Vec<usize>,
    /// OpenFOAM time steps to the end time [-].
    pub foam_steps: Vec<usize>,
    /// Times each configuration is run; the fastest counts [-].
    pub repeats: usize,
}

/// Runs the sweep, Calor's and OpenFOAM's configurations alternately
/// (OpenFOAM's only when `foam`); `log` sees each run.
pub fn sweep(
    cfg: &AccuracyConfig,
    exe: &Path,
    dir: &Path,
    foam: bool,
    mut log: impl FnMut(&AccuracyRun),
) -> Result<Vec<AccuracyRun>> {
    /// One configuration of either code.
    enum Job {
        Calor(usize, IntegratorKind),
        Foam(usize, usize),
    }
    let case = SeedCase::new()?;
    let calor: Vec<Job> =
        cfg.resolutions.iter().flat_map(|&n| cfg.integrators.iter().map(move |&i| Job::Calor(n, i))).collect();
    let other: Vec<Job> = if foam {
        cfg.foam_cells.iter().flat_map(|&c| cfg.foam_steps.iter().map(move |&s| Job::Foam(c, s))).collect()
    } else {
        Vec::new()
    };
    // Alternately, one of each code's configurations in turn.
    let (mut a, mut b) = (calor.into_iter(), other.into_iter());
    let order = std::iter::from_fn(|| match (a.next(), b.next()) {
        (None, None) => None,
        (x, y) => Some([x, y].into_iter().flatten()),
    })
    .flatten();
    let mut runs = Vec::new();
    for job in order {
        let mut best: Option<AccuracyRun> = None;
        for _ in 0..cfg.repeats.max(1) {
            let r = match job {
                Job::Calor(n, i) => case.run_calor(exe, dir, n, i, cfg.precision, &cfg.numerics)?,
                Job::Foam(c, s) => case.run_foam(dir, c, s)?,
            };
            if best.as_ref().is_none_or(|b| r.seconds < b.seconds) {
                best = Some(r);
            }
        }
        let r = best.expect("at least one run");
        log(&r);
        runs.push(r);
    }
    Ok(runs)
}

/// The folder for a sweep's scratch files.
pub fn scratch() -> Result<PathBuf> {
    let dir = std::env::temp_dir().join(format!("calor-accuracy-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    Ok(dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scene_is_the_seed_cube_at_the_asked_spacing() {
        let c = SeedCase::new().unwrap();
        assert_eq!((c.x.len(), c.times.len()), (41, 4));
        let s = Scene::parse(
            &c.scene_text(28, IntegratorKind::Rkl2, Precision::F64, &["max_stages = 30".into()]).unwrap(),
            Path::new("."),
        )
        .unwrap();
        assert_eq!(s.numerics.spacing, 1.0 / 28.0);
        assert_eq!((s.numerics.integrator, s.numerics.precision), (IntegratorKind::Rkl2, Precision::F64));
        assert_eq!(s.numerics.max_stages, 30);
        assert_eq!(s.run.unwrap().output_times, c.times);
    }

    #[test]
    fn the_error_is_zero_on_the_exact_solution_and_scaled_by_the_rise() {
        let c = SeedCase::new().unwrap();
        for k in 0..4 {
            let t = c.times[k];
            let exact: Vec<f64> =
                c.x.iter()
                    .map(|&x| c.initial + calor::exact::v1(x, t, c.flux, c.conductivity, c.diffusivity, 1.0))
                    .collect();
            assert!(c.error(k, &exact) < 1e-12);
            let rise = exact[0] - c.initial;
            let mut off = exact.clone();
            off[3] += 0.01 * rise;
            assert!((c.error(k, &off) - 0.01).abs() < 1e-9);
        }
    }

    #[test]
    fn the_openfoam_case_has_every_placeholder() {
        let all: String = FOAM_CASE.iter().map(|(_, t)| *t).collect();
        for p in ["CELLS", "DELTA_T", "END_TIME", "STEPS", "PROBES"] {
            assert!(all.contains(p), "{p}");
        }
    }
}
