//! Exact solutions of docs/verification.md and scene builders shared by the tests.
#![allow(dead_code)]

use std::path::Path;

#[allow(unused_imports)]
pub use calor::exact::*;
use calor::scene::BackendKind;
use calor::{Domain, Scene};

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

/// ASCII STL of the tetrahedron with corners at the origin and at `size` on
/// each axis (volume size³/6).
pub fn tetrahedron_stl(size: f64) -> String {
    let (o, x, y, z) = ([0.0; 3], [size, 0.0, 0.0], [0.0, size, 0.0], [0.0, 0.0, size]);
    "solid t\n".to_string()
        + &[(o, x, y), (o, z, x), (o, y, z), (x, z, y)]
            .iter()
            .map(|(a, b, c)| {
                format!(
                    "facet normal 0 0 0\nouter loop\nvertex {} {} {}\nvertex {} {} {}\nvertex {} {} {}\nendloop\nendfacet\n",
                    a[0], a[1], a[2], b[0], b[1], b[2], c[0], c[1], c[2]
                )
            })
            .collect::<String>()
        + "endsolid t\n"
}

/// An ASCII STL of an axis-aligned box, two triangles per face, outward.
pub fn box_stl(lo: [f64; 3], hi: [f64; 3]) -> String {
    let c = |i: usize| {
        [
            if i & 1 == 1 { hi[0] } else { lo[0] },
            if i & 2 == 2 { hi[1] } else { lo[1] },
            if i & 4 == 4 { hi[2] } else { lo[2] },
        ]
    };
    let quads = [[0, 2, 6, 4], [1, 5, 7, 3], [0, 4, 5, 1], [2, 3, 7, 6], [0, 1, 3, 2], [4, 6, 7, 5]];
    let mut s = String::from("solid box\n");
    for q in quads {
        for t in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
            s += "facet normal 0 0 0\nouter loop\n";
            for v in t {
                let p = c(v);
                s += &format!("vertex {} {} {}\n", p[0], p[1], p[2]);
            }
            s += "endloop\nendfacet\n";
        }
    }
    s + "endsolid box\n"
}

thread_local! {
    /// The backend this test's scenes are built for ([`on_backend`]).
    static BACKEND: std::cell::Cell<BackendKind> = const { std::cell::Cell::new(BackendKind::Cpu) };
}

/// The backend the scene builders of this test write into `[numerics]`:
/// the CPU reference, unless the case runs in a suite instantiated for
/// another backend ([`on_backend`]).
pub fn backend() -> BackendKind {
    BACKEND.with(|b| b.get())
}

/// Runs `case` with its scenes built for `kind` (libtest runs every test on
/// its own thread, so the choice holds for this test alone).
pub fn on_backend(kind: BackendKind, case: fn()) {
    BACKEND.with(|b| b.set(kind));
    case();
}

/// Numerics table.
pub fn numerics(dx: f64, extra: &str) -> String {
    format!("[numerics]\nspacing = {dx:?}\nbackend = \"{}\"\n{extra}\n", backend())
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
pub mod native;
pub mod python;
pub mod retry;

/// The bashrc of Debian's OpenFOAM package, if installed.
pub fn foam_bashrc() -> Option<String> {
    let out = std::process::Command::new("dpkg").args(["-L", "openfoam"]).output().ok()?;
    String::from_utf8_lossy(&out.stdout).lines().find(|l| l.ends_with("/etc/bashrc")).map(str::to_string)
}

/// An ASCII STL of a torus about z through `c` (radii `r0` > `r1`), of
/// 2·n·m outward triangles.
pub fn torus_stl(c: [f64; 3], r0: f64, r1: f64, n: usize, m: usize) -> String {
    let tau = std::f64::consts::TAU;
    let p = |i: usize, j: usize| {
        let (u, v) = (tau * (i % n) as f64 / n as f64, tau * (j % m) as f64 / m as f64);
        let r = r0 + r1 * v.cos();
        [c[0] + r * u.cos(), c[1] + r * u.sin(), c[2] + r1 * v.sin()]
    };
    let mut s = String::from("solid torus\n");
    for i in 0..n {
        for j in 0..m {
            for t in [[p(i, j), p(i + 1, j), p(i + 1, j + 1)], [p(i, j), p(i + 1, j + 1), p(i, j + 1)]] {
                s += "facet normal 0 0 0\nouter loop\n";
                for v in t {
                    s += &format!("vertex {:?} {:?} {:?}\n", v[0], v[1], v[2]);
                }
                s += "endloop\nendfacet\n";
            }
        }
    }
    s + "endsolid torus\n"
}
