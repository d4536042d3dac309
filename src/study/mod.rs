//! `calor study`: the accuracy/cost trade of every numerical knob, measured
//! on V1 (flux slab) and V3 (convection slab, Bi = 1) against their exact
//! solutions, written as CSV with PNG plots (`plot`).
//!
//! Each run is a 1D slab (L = 1 m, steel, 4 × 4 particles across: the
//! mirrored ghosts of the insulated sides make it the 1D problem exactly) at
//! one combination of spacing × h/dx × kernel × integrator × precision ×
//! backend. Error: V1, the largest probe error along the axis at Fo = 0.01,
//! 0.05 and 0.1 as a share of the heated-face rise; V3, the largest error in
//! θ along the axis at Fo = 0.2. Time: wall seconds of the time loop.

pub mod plot;

use std::time::Instant;

use glam::DVec3;
use serde::Serialize;

use calor::domain::Domain;
use calor::error::Result;
use calor::scene::{BackendKind, IntegratorKind, KernelKind, Precision, Scene, TimeStep};

/// Steel, as the seed case.
const RHO: f64 = 7850.0;
const C: f64 = 460.0;
const K: f64 = 45.0;
/// Flux of V1 [W/m²].
const Q: f64 = 1e4;

/// One run of the sweep.
#[derive(Debug, Clone, Serialize)]
pub struct StudyRow {
    /// `V1` or `V3`.
    pub case: &'static str,
    /// Particles across the slab (L/dx).
    pub resolution: usize,
    /// h/dx.
    pub h_ratio: f64,
    /// Kernel.
    pub kernel: String,
    /// Integrator (implicit ones at 10× the explicit bound).
    pub integrator: String,
    /// Precision.
    pub precision: String,
    /// Backend.
    pub backend: String,
    /// Particles.
    pub particles: usize,
    /// Steps.
    pub steps: u64,
    /// Wall seconds of the time loop.
    pub seconds: f64,
    /// Error (see the module docs).
    pub error: f64,
}

/// The sweep's axes.
#[derive(Debug, Clone)]
pub struct StudyConfig {
    /// Particles across the slab.
    pub resolutions: Vec<usize>,
    /// h/dx values.
    pub h_ratios: Vec<f64>,
    /// Kernels.
    pub kernels: Vec<KernelKind>,
    /// Integrators.
    pub integrators: Vec<IntegratorKind>,
    /// Precisions.
    pub precisions: Vec<Precision>,
    /// Backends.
    pub backends: Vec<BackendKind>,
    /// Step of the implicit integrators, in explicit bounds [-].
    pub implicit_factor: f64,
}

impl Default for StudyConfig {
    fn default() -> Self {
        StudyConfig {
            resolutions: vec![20, 40, 80],
            h_ratios: vec![1.3, 1.5, 2.0],
            kernels: vec![KernelKind::WendlandC2, KernelKind::CubicSpline],
            integrators: vec![
                IntegratorKind::Explicit,
                IntegratorKind::Implicit,
                IntegratorKind::CrankNicolson,
                IntegratorKind::Rkl2,
            ],
            precisions: vec![Precision::F32, Precision::F64],
            backends: vec![BackendKind::Cpu],
            implicit_factor: 10.0,
        }
    }
}

/// V1 for the study's steel slab (L = 1 m, 10 kW/m²).
pub fn v1_exact(x: f64, t: f64) -> f64 {
    calor::exact::v1(x, t, Q, K, K / (RHO * C), 1.0)
}

/// V3 exact θ at ξ, Fo, Bi ([`calor::exact::v3`]).
pub fn v3_exact(xi: f64, fo: f64, bi: f64) -> f64 {
    calor::exact::v3(xi, fo, bi)
}

fn slab_scene(case: &str, n: usize, h: f64, kernel: KernelKind) -> String {
    let dx = 1.0 / n as f64;
    let w = 4.0 * dx;
    let kernel = match kernel {
        KernelKind::WendlandC2 => "wendland_c2",
        KernelKind::CubicSpline => "cubic_spline",
    };
    let bc = match case {
        "V1" => format!("[[boundary]]\nname = \"q\"\nbody = \"s\"\nfaces = [\"x-\"]\ntype = \"heat_flux\"\nheat_flux = {Q:?}\n"),
        _ => format!(
            "[[boundary]]\nname = \"h\"\nbody = \"s\"\nfaces = [\"x+\"]\ntype = \"convection\"\nheat_transfer_coefficient = {K:?}\nambient_temperature = 400.0\n"
        ),
    };
    format!(
        "[numerics]\nspacing = {dx:?}\nsmoothing_length_ratio = {h:?}\nkernel = \"{kernel}\"\n\
         [[material]]\nname = \"steel\"\ndensity = {RHO:?}\nspecific_heat = {C:?}\nconductivity = {K:?}\n\
         [[body]]\nname = \"s\"\nmaterial = \"steel\"\ninitial_temperature = 300.0\nshape = {{ type = \"box\", min = [0.0, 0.0, 0.0], max = [1.0, {w:?}, {w:?}] }}\n{bc}"
    )
}

/// Runs one configuration; `None` when its backend is not available.
#[allow(clippy::too_many_arguments)]
pub fn run_one(
    case: &'static str,
    n: usize,
    h: f64,
    kernel: KernelKind,
    integ: IntegratorKind,
    precision: Precision,
    backend: BackendKind,
    implicit_factor: f64,
) -> Result<Option<StudyRow>> {
    let mut scene = Scene::parse(&slab_scene(case, n, h, kernel), std::path::Path::new("."))?;
    scene.numerics.integrator = integ;
    scene.numerics.solver_tolerance = Some(if precision == Precision::F32 { 1e-6 } else { 1e-10 });
    scene.numerics.solver_max_iterations = 100_000;
    let mut d = match Domain::new(scene, Some(backend), Some(precision)) {
        Ok(d) => d,
        Err(calor::CalorError::BackendUnavailable { .. }) => return Ok(None),
        Err(e) => return Err(e),
    };
    // RKL2 keeps `auto`: equal steps of up to max_stages stages between the output times.
    if matches!(integ, IntegratorKind::Implicit | IntegratorKind::CrankNicolson) {
        d.set_time_step(TimeStep::Fixed(implicit_factor * d.stepper().dt_bound))?;
    }
    let alpha = K / (RHO * C);
    let w = 2.0 / n as f64;
    let xs: Vec<f64> = (0..=40).map(|i| i as f64 / 40.0).collect();
    let stencils: Vec<_> = xs
        .iter()
        .map(|&x| d.model().point_stencil(d.setup(), d.geometry(), DVec3::new(x, w, w), "study"))
        .collect::<Result<_>>()?;
    let eval = |d: &Domain| {
        let t = d.temperature();
        stencils.iter().map(|s| s.eval(&t, &d.model().loads)).collect::<Vec<f64>>()
    };
    let mut error: f64 = 0.0;
    let mut busy = 0.0;
    let fos: &[f64] = if case == "V1" { &[0.01, 0.05, 0.1] } else { &[0.2] };
    for &fo in fos {
        let t0 = Instant::now();
        d.advance_to(fo / alpha)?;
        busy += t0.elapsed().as_secs_f64();
        let got = eval(&d);
        let e = if case == "V1" {
            let rise = v1_exact(0.0, d.time());
            xs.iter().zip(&got).map(|(&x, &g)| (g - 300.0 - v1_exact(x, d.time())).abs() / rise).fold(0.0, f64::max)
        } else {
            xs.iter()
                .zip(&got)
                .map(|(&x, &g)| ((g - 400.0) / (300.0 - 400.0) - v3_exact(x, fo, 1.0)).abs())
                .fold(0.0, f64::max)
        };
        error = error.max(e);
    }
    let (b, p) = d.backend_info();
    Ok(Some(StudyRow {
        case,
        resolution: n,
        h_ratio: h,
        kernel: format!("{kernel:?}").to_lowercase(),
        integrator: format!("{integ:?}").to_lowercase(),
        precision: p.to_string(),
        backend: b.to_string(),
        particles: d.geometry().len(),
        steps: d.steps(),
        seconds: busy,
        error,
    }))
}

/// The whole sweep over both cases; `log` receives each row.
pub fn sweep(cfg: &StudyConfig, mut log: impl FnMut(&StudyRow)) -> Result<Vec<StudyRow>> {
    let mut rows = Vec::new();
    for case in ["V1", "V3"] {
        for &n in &cfg.resolutions {
            for &h in &cfg.h_ratios {
                for &k in &cfg.kernels {
                    for &i in &cfg.integrators {
                        for &p in &cfg.precisions {
                            for &b in &cfg.backends {
                                if let Some(r) = run_one(case, n, h, k, i, p, b, cfg.implicit_factor)? {
                                    log(&r);
                                    rows.push(r);
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    Ok(rows)
}

/// Indices of the rows of `case` on the Pareto front of (seconds, error):
/// no other row is both faster and more accurate.
pub fn pareto(rows: &[StudyRow], case: &str) -> Vec<usize> {
    let idx: Vec<usize> = (0..rows.len()).filter(|&i| rows[i].case == case).collect();
    let mut front: Vec<usize> = idx
        .iter()
        .copied()
        .filter(|&i| {
            !idx.iter().any(|&j| {
                j != i
                    && rows[j].seconds <= rows[i].seconds
                    && rows[j].error <= rows[i].error
                    && (rows[j].seconds < rows[i].seconds || rows[j].error < rows[i].error)
            })
        })
        .collect();
    front.sort_by(|&a, &b| rows[a].seconds.total_cmp(&rows[b].seconds));
    front
}

/// CSV text of the rows.
/// Rows read back from [`csv`]'s text (for replotting a recorded study).
pub fn from_csv(text: &str) -> std::result::Result<Vec<StudyRow>, String> {
    let mut rows = Vec::new();
    for (n, line) in text.lines().enumerate().skip(1).filter(|(_, l)| !l.trim().is_empty()) {
        let f: Vec<&str> = line.split(',').collect();
        let bad = |what: &str| format!("study.csv line {}: {what}", n + 1);
        if f.len() != 11 {
            return Err(bad(&format!("{} fields, not 11", f.len())));
        }
        let num = |i: usize| f[i].parse::<f64>().map_err(|_| bad(&format!("`{}` is not a number", f[i])));
        rows.push(StudyRow {
            case: match f[0] {
                "V1" => "V1",
                "V3" => "V3",
                c => return Err(bad(&format!("case `{c}` is neither V1 nor V3"))),
            },
            resolution: num(1)? as usize,
            h_ratio: num(2)?,
            kernel: f[3].into(),
            integrator: f[4].into(),
            precision: f[5].into(),
            backend: f[6].into(),
            particles: num(7)? as usize,
            steps: num(8)? as u64,
            seconds: num(9)?,
            error: num(10)?,
        });
    }
    Ok(rows)
}

pub fn csv(rows: &[StudyRow]) -> String {
    let mut s =
        String::from("case,resolution,h_ratio,kernel,integrator,precision,backend,particles,steps,seconds,error\n");
    for r in rows {
        s += &format!(
            "{},{},{},{},{},{},{},{},{},{:.6e},{:.6e}\n",
            r.case,
            r.resolution,
            r.h_ratio,
            r.kernel,
            r.integrator,
            r.precision,
            r.backend,
            r.particles,
            r.steps,
            r.seconds,
            r.error
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_solutions_match_the_tables() {
        // docs/verification.md: θ(ξ = 0) at Fo = 0.1 is 0.356826; V3 Bi = 1 centre 0.950642.
        let alpha = K / (RHO * C);
        assert!((v1_exact(0.0, 0.1 / alpha) * K / Q - 0.356826).abs() < 2e-6);
        assert!((v3_exact(0.0, 0.2, 1.0) - 0.950642).abs() < 2e-6);
    }

    #[test]
    fn a_small_sweep_has_rows_and_a_front() {
        let cfg = StudyConfig {
            resolutions: vec![20],
            h_ratios: vec![1.5],
            kernels: vec![KernelKind::WendlandC2],
            integrators: vec![IntegratorKind::Explicit, IntegratorKind::Implicit],
            precisions: vec![Precision::F64],
            ..Default::default()
        };
        let rows = sweep(&cfg, |_| {}).unwrap();
        assert_eq!(rows.len(), 4);
        // V1 at L/20, explicit: about 2 % at Fo = 0.01 (the resolution's error).
        assert!(rows[0].error > 1e-3 && rows[0].error < 0.05, "{}", rows[0].error);
        let f = pareto(&rows, "V1");
        assert!(!f.is_empty() && f.len() <= 2);
        assert!(csv(&rows).lines().count() == 5);
    }
}

/// One knob's effect: changing `knob` from `from` to `to` with every other
/// knob fixed; medians over the matched pairs of runs.
#[derive(Debug, Clone, Serialize)]
pub struct KnobEffect {
    /// Case.
    pub case: &'static str,
    /// Knob name.
    pub knob: &'static str,
    /// Value changed from.
    pub from: String,
    /// Value changed to.
    pub to: String,
    /// Median of error(to) / error(from).
    pub error_ratio: f64,
    /// Median of time(to) / time(from).
    pub time_ratio: f64,
    /// Matched pairs.
    pub pairs: usize,
}

fn knob_value(r: &StudyRow, knob: &str) -> String {
    match knob {
        "resolution" => r.resolution.to_string(),
        "h_ratio" => r.h_ratio.to_string(),
        "kernel" => r.kernel.clone(),
        "integrator" => r.integrator.clone(),
        "precision" => r.precision.clone(),
        _ => r.backend.clone(),
    }
}

fn rest_key(r: &StudyRow, knob: &str) -> String {
    ["resolution", "h_ratio", "kernel", "integrator", "precision", "backend"]
        .iter()
        .filter(|k| **k != knob)
        .map(|k| knob_value(r, k))
        .collect::<Vec<_>>()
        .join("|")
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        f64::NAN
    } else {
        v[v.len() / 2]
    }
}

/// The effect of every knob between consecutive values, per case.
pub fn knob_effects(rows: &[StudyRow]) -> Vec<KnobEffect> {
    let mut out = Vec::new();
    for case in ["V1", "V3"] {
        let rs: Vec<&StudyRow> = rows.iter().filter(|r| r.case == case).collect();
        for knob in ["resolution", "h_ratio", "kernel", "integrator", "precision", "backend"] {
            let mut values: Vec<String> = Vec::new();
            for r in &rs {
                let v = knob_value(r, knob);
                if !values.contains(&v) {
                    values.push(v);
                }
            }
            for w in values.windows(2) {
                let (a, b) = (&w[0], &w[1]);
                let mut er = Vec::new();
                let mut tr = Vec::new();
                for ra in rs.iter().filter(|r| &knob_value(r, knob) == a) {
                    let key = rest_key(ra, knob);
                    if let Some(rb) = rs.iter().find(|r| &knob_value(r, knob) == b && rest_key(r, knob) == key) {
                        if ra.error > 0.0 && ra.seconds > 0.0 {
                            er.push(rb.error / ra.error);
                            tr.push(rb.seconds / ra.seconds);
                        }
                    }
                }
                if !er.is_empty() {
                    out.push(KnobEffect {
                        case,
                        knob,
                        from: a.clone(),
                        to: b.clone(),
                        pairs: er.len(),
                        error_ratio: median(er),
                        time_ratio: median(tr),
                    });
                }
            }
        }
    }
    out
}
