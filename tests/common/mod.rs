//! Exact solutions of VERIFICATION.md and scene builders shared by the tests.
#![allow(dead_code)]

use std::f64::consts::PI;
use std::path::Path;

use calor::{Domain, Scene};

/// V1: slab 0 ≤ x ≤ L, flux q into x = 0, x = L insulated: T − T₀.
pub fn v1(x: f64, t: f64, q: f64, k: f64, alpha: f64, l: f64) -> f64 {
    let fo = alpha * t / (l * l);
    let xi = x / l;
    let mut s = 0.0;
    for n in 1..2000 {
        let nf = n as f64;
        let term = (-nf * nf * PI * PI * fo).exp() * (nf * PI * xi).cos() / (nf * nf);
        s += term;
        if term.abs() < 1e-17 && n > 10 {
            break;
        }
    }
    q * l / k * (fo + 1.0 / 3.0 - xi + xi * xi / 2.0 - 2.0 / (PI * PI) * s)
}

/// erfc, by the continued fraction for x > 2 and the Maclaurin series of erf below
/// (both to better than 1e-13 in the range used).
pub fn erfc(x: f64) -> f64 {
    if x < 0.0 {
        return 2.0 - erfc(-x);
    }
    if x < 2.0 {
        let mut sum: f64 = 0.0;
        let mut term = x;
        let mut n = 0;
        while term.abs() > 1e-17 * sum.abs().max(1e-300) || n < 3 {
            sum += term / (2 * n + 1) as f64;
            n += 1;
            term *= -x * x / n as f64;
            if n > 200 {
                break;
            }
        }
        1.0 - 2.0 / PI.sqrt() * sum
    } else {
        // Lentz-free backward evaluation of erfc(x) = exp(−x²)/√π · 1/(x + 1/2/(x + 1/(x + 3/2/(x + ...)))).
        let mut f = x;
        for n in (1..60).rev() {
            f = x + (n as f64 / 2.0) / f;
        }
        (-x * x).exp() / PI.sqrt() / f
    }
}

/// V2: semi-infinite solid, constant flux: T − T₀.
pub fn v2(x: f64, t: f64, q: f64, k: f64, alpha: f64) -> f64 {
    let s = (alpha * t).sqrt();
    2.0 * q / k * (s / PI.sqrt() * (-x * x / (4.0 * s * s)).exp() - x / 2.0 * erfc(x / (2.0 * s)))
}

/// V3: Robin slab, θ = (T − T∞)/(Tᵢ − T∞) at ξ = x/L, Biot number `bi`.
pub fn v3(xi: f64, fo: f64, bi: f64) -> f64 {
    let mut s = 0.0;
    for n in 0..200 {
        // ζ tan ζ = Bi has one root in (nπ, nπ + π/2).
        let (mut a, mut b) = (n as f64 * PI + 1e-12, n as f64 * PI + PI / 2.0 - 1e-12);
        for _ in 0..200 {
            let m = 0.5 * (a + b);
            if m * m.tan() - bi > 0.0 {
                b = m
            } else {
                a = m
            }
        }
        let z = 0.5 * (a + b);
        let c = 4.0 * z.sin() / (2.0 * z + (2.0 * z).sin());
        s += c * (-z * z * fo).exp() * (z * xi).cos();
    }
    s
}

/// V4: Dirichlet slab, (T − T_w)/(T₀ − T_w).
pub fn v4(xi: f64, fo: f64) -> f64 {
    (0..2000)
        .map(|n| {
            let m = (2 * n + 1) as f64;
            4.0 / (m * PI) * (m * PI * xi / 2.0).sin() * (-m * m * PI * PI * fo / 4.0).exp()
        })
        .sum()
}

/// Sphere of radius a, constant flux q into its whole surface (Carslaw & Jaeger
/// §9.3 (4)): T − T₀ at radius r.
pub fn sphere_flux(r: f64, t: f64, q: f64, k: f64, alpha: f64, a: f64) -> f64 {
    let fo = alpha * t / (a * a);
    let s = r / a;
    let mut sum = 0.0;
    for n in 1..300 {
        // tan α = α: one root in (nπ, nπ + π/2).
        let (mut lo, mut hi) = (n as f64 * PI + 1e-9, n as f64 * PI + PI / 2.0 - 1e-9);
        for _ in 0..200 {
            let m = 0.5 * (lo + hi);
            if m.tan() - m > 0.0 {
                hi = m
            } else {
                lo = m
            }
        }
        let al = 0.5 * (lo + hi);
        let shape = if s > 1e-12 { (al * s).sin() / s } else { al };
        sum += shape / (al * al * al.sin()) * (-al * al * fo).exp();
    }
    q * a / k * (3.0 * fo + s * s / 2.0 - 0.3 - 2.0 * sum)
}

/// A material line.
pub fn material(name: &str, rho: f64, c: f64, k: f64) -> String {
    format!("[[material]]\nname = \"{name}\"\ndensity = {rho:?}\nspecific_heat = {c:?}\nconductivity = {k:?}\n")
}

/// A box body line.
pub fn box_body(name: &str, mat: &str, t0: f64, lo: [f64; 3], hi: [f64; 3]) -> String {
    format!(
        "[[body]]\nname = \"{name}\"\nmaterial = \"{mat}\"\ninitial_temperature = {t0:?}\nshape = {{ type = \"box\", min = {lo:?}, max = {hi:?} }}\n"
    )
}

/// Numerics table.
pub fn numerics(dx: f64, extra: &str) -> String {
    format!("[numerics]\nspacing = {dx:?}\nbackend = \"cpu\"\n{extra}\n")
}

/// Parses scene text (relative paths against `dir`).
pub fn scene_in(text: &str, dir: &Path) -> Scene {
    Scene::parse(text, dir).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

/// Builds a domain from scene text.
pub fn domain(text: &str) -> Domain {
    Domain::new(scene_in(text, Path::new(".")), None, None).unwrap_or_else(|e| panic!("{e}"))
}

/// Largest |a − b|.
pub fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// Temperature at point p of a domain.
pub fn at(d: &Domain, p: [f64; 3]) -> f64 {
    d.temperature_at(glam::DVec3::from_array(p)).unwrap()
}

/// Whether a wgpu adapter is here. Without one: false with a message, or a
/// panic when CALOR_REQUIRE_GPU=1 (set by `.ci/run`).
pub fn gpu_available() -> bool {
    match calor::backend::gpu::GpuContext::shared() {
        Ok(ctx) => {
            println!("GPU adapter: {} ({:?}, f64 {})", ctx.info.name, ctx.info.device_type, ctx.f64);
            true
        }
        Err(e) => {
            if std::env::var("CALOR_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("CALOR_REQUIRE_GPU=1 but no adapter: {e}");
            }
            println!("skipped: no GPU adapter ({e})");
            false
        }
    }
}

pub mod daemon;
