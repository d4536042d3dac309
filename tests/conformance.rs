//! Conformance: the same scenes on the CPU reference and the wgpu backend,
//! fields compared step by step. On a machine without an adapter the GPU
//! half is skipped with a message, unless CALOR_REQUIRE_GPU=1 (set by
//! `.ci/run`, which installs Mesa's llvmpipe), where it is a failure.
//!
//! Tolerances, as a share of the largest temperature change in the run:
//! f64 1e-11 (the two backends differ only in summation order and fused
//! multiply-adds: a few ulps per step, over at most a few hundred steps);
//! f32 2e-6 (the same differences at f32's 6e-8 ulp, with margin; the seed
//! cube measured 3e-7 after 2 403 steps). Implicit steps: the two CG loops
//! stop at different iterations (the device checks every 8), so the bound is
//! 100× the solver tolerance.

mod common;
use common::*;

use calor::backend::gpu::GpuContext;
use calor::scene::{BackendKind, Precision, TimeStep};
use calor::{Domain, Scene};

fn gpu_available() -> bool {
    match GpuContext::new() {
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

fn pair(text: &str, dir: &std::path::Path, precision: Precision) -> (Domain, Domain) {
    let s = Scene::parse(text, dir).unwrap_or_else(|e| panic!("{e}"));
    let cpu = Domain::new(s.clone(), Some(BackendKind::Cpu), Some(precision)).unwrap();
    let gpu = Domain::new(s, Some(BackendKind::Gpu), Some(precision)).unwrap();
    assert_eq!(gpu.backend_info().0, "gpu");
    (cpu, gpu)
}

/// Steps both domains to each of `times` and compares; returns the worst relative difference.
fn compare(cpu: &mut Domain, gpu: &mut Domain, times: &[f64], tol: f64, label: &str) -> f64 {
    let t0 = cpu.temperature();
    let mut worst: f64 = 0.0;
    for &t in times {
        cpu.advance_to(t).unwrap();
        gpu.advance_to(t).unwrap();
        assert_eq!(cpu.steps, gpu.steps, "{label}: step counts");
        let (a, b) = (cpu.temperature(), gpu.temperature());
        let change = max_abs_diff(&a, &t0).max(1e-300);
        let d = max_abs_diff(&a, &b) / change;
        worst = worst.max(d);
        assert!(d <= tol, "{label} t = {t}: difference {d:.3e} of the change {change:.3e} K > {tol:.1e}");
        let (ea, eb) = (cpu.heat_in, gpu.heat_in);
        assert!((ea - eb).abs() <= tol.max(1e-9) * ea.abs().max(1e-300) * 10.0, "{label}: heat in {ea} vs {eb}");
    }
    println!(
        "{label}: worst difference {worst:.2e}; energy balance CPU {:.2e}, GPU {:.2e}",
        cpu.energy_error(),
        gpu.energy_error()
    );
    worst
}

fn slab(bc: &str, extra: &str) -> String {
    format!(
        "{}{}{}{bc}",
        numerics(0.025, extra),
        material("steel", 7850.0, 460.0, 45.0),
        box_body("slab", "steel", 300.0, [0.0; 3], [0.5, 0.1, 0.1])
    )
}

const FLUX: &str =
    "[[boundary]]\nname = \"f\"\nbody = \"slab\"\nfaces = [\"x-\"]\ntype = \"heat_flux\"\nheat_flux = 1.0e4\n";
const CONV: &str = "[[boundary]]\nname = \"c\"\nbody = \"slab\"\nfaces = [\"x+\"]\ntype = \"convection\"\nheat_transfer_coefficient = 450.0\nambient_temperature = 400.0\n";
const TEMP: &str =
    "[[boundary]]\nname = \"w\"\nbody = \"slab\"\nfaces = [\"x-\"]\ntype = \"temperature\"\ntemperature = 500.0\n";
const SOURCE: &str = "[[source]]\nbody = \"slab\"\npower_density = 1.0e5\n";

fn tol(p: Precision) -> f64 {
    match p {
        Precision::F32 => 2e-6,
        Precision::F64 => 1e-11,
    }
}

#[test]
fn explicit_cases_v1_to_v7() {
    if !gpu_available() {
        return;
    }
    let dir = std::path::Path::new(".");
    for p in [Precision::F64, Precision::F32] {
        for (name, bc) in [
            ("V1 flux", FLUX.to_string()),
            ("V3 convection", CONV.to_string()),
            ("V4 temperature", TEMP.to_string()),
            ("V5 source", SOURCE.to_string()),
            ("V7 temperature + source", format!("{}{SOURCE}", TEMP.replace("[\"x-\"]", "[\"x-\", \"x+\"]"))),
        ] {
            let (mut c, mut g) = pair(&slab(&bc, ""), dir, p);
            compare(&mut c, &mut g, &[300.0, 1500.0], tol(p), &format!("{name} ({p})"));
        }
    }
}

#[test]
fn multi_material_energy_case_and_v6() {
    if !gpu_available() {
        return;
    }
    let text = |extra: &str| {
        format!(
            "{}{}{}{}{}\
             [[boundary]]\nname = \"in\"\nbody = \"a\"\nfaces = [\"x-\"]\ntype = \"heat_flux\"\nheat_flux = 5.0e4\n\
             [[boundary]]\nname = \"out\"\nbody = \"b\"\nfaces = [\"x+\"]\ntype = \"convection\"\nheat_transfer_coefficient = 250.0\nambient_temperature = 290.0\n\
             [[source]]\nbody = \"b\"\npower_density = 2.0e6\nregion = {{ min = [0.2, 0.0, 0.0], max = [0.3, 0.1, 0.1] }}\n",
            numerics(0.02, extra),
            material("steel", 7850.0, 460.0, 45.0),
            material("copper", 8960.0, 385.0, 400.0),
            box_body("a", "steel", 300.0, [0.0; 3], [0.2, 0.1, 0.1]),
            box_body("b", "copper", 350.0, [0.2, 0.0, 0.0], [0.4, 0.1, 0.1]),
        )
    };
    let dir = std::path::Path::new(".");
    for p in [Precision::F64, Precision::F32] {
        let (mut c, mut g) = pair(&text(""), dir, p);
        compare(&mut c, &mut g, &[50.0, 200.0], tol(p), &format!("multi-material explicit ({p})"));
        let bound = if p == Precision::F64 { 1e-10 } else { 1e-6 };
        assert!(g.energy_error() < bound, "GPU energy balance {}", g.energy_error());
    }
    // Implicit (V6-like, a conductivity ratio of 10⁴), backward Euler and Crank–Nicolson.
    let v6 = format!(
        "{}{}{}{}{}{FLUX}\
         [[boundary]]\nname = \"out\"\nbody = \"b\"\nfaces = [\"x+\"]\ntype = \"temperature\"\ntemperature = 300.0\n",
        numerics(0.025, "integrator = \"implicit\"\nsolver_tolerance = 1e-12\nsolver_max_iterations = 20000"),
        material("m1", 1000.0, 1000.0, 100.0),
        material("m2", 1000.0, 1000.0, 0.01),
        box_body("slab", "m1", 300.0, [0.0; 3], [0.25, 0.1, 0.1]),
        box_body("b", "m2", 300.0, [0.25, 0.0, 0.0], [0.5, 0.1, 0.1]),
    );
    for integ in ["implicit", "crank_nicolson"] {
        let (mut c, mut g) = pair(&v6.replace("\"implicit\"", &format!("\"{integ}\"")), dir, Precision::F64);
        c.stepper.requested = TimeStep::Fixed(200.0);
        g.stepper.requested = TimeStep::Fixed(200.0);
        compare(&mut c, &mut g, &[1000.0, 4000.0], 1e-10, &format!("V6 {integ} (f64)"));
        assert!(g.energy_error() < 1e-9, "{}", g.energy_error());
    }
}

#[test]
fn cylinder_and_stl_bodies() {
    if !gpu_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let stl = "solid t\n".to_string()
        + &[
            ([0.0, 0.0, 0.0], [0.2, 0.0, 0.0], [0.0, 0.2, 0.0]),
            ([0.0, 0.0, 0.0], [0.0, 0.0, 0.2], [0.2, 0.0, 0.0]),
            ([0.0, 0.0, 0.0], [0.0, 0.2, 0.0], [0.0, 0.0, 0.2]),
            ([0.2, 0.0, 0.0], [0.0, 0.0, 0.2], [0.0, 0.2, 0.0]),
        ]
        .iter()
        .map(|(a, b, c)| {
            format!(
                "facet normal 0 0 0\nouter loop\nvertex {} {} {}\nvertex {} {} {}\nvertex {} {} {}\nendloop\nendfacet\n",
                a[0], a[1], a[2], b[0], b[1], b[2], c[0], c[1], c[2]
            )
        })
        .collect::<String>()
        + "endsolid t\n";
    std::fs::write(dir.path().join("tet.stl"), stl).unwrap();
    let head = format!("{}{}", numerics(0.01, ""), material("steel", 7850.0, 460.0, 45.0));
    let cyl = format!(
        "{head}[[body]]\nname = \"c\"\nmaterial = \"steel\"\ninitial_temperature = 300.0\nshape = {{ type = \"cylinder\", base = [0.0, 0.0, 0.0], axis = [0.0, 0.03, 0.1], radius = 0.05 }}\n\
         [[boundary]]\nname = \"s\"\nbody = \"c\"\nfaces = [\"side\"]\ntype = \"heat_flux\"\nheat_flux = 2.0e4\n\
         [[boundary]]\nname = \"t\"\nbody = \"c\"\nfaces = [\"top\"]\ntype = \"convection\"\nheat_transfer_coefficient = 100.0\nambient_temperature = 350.0\n"
    );
    let tet = format!(
        "{head}[[body]]\nname = \"t\"\nmaterial = \"steel\"\ninitial_temperature = 300.0\nshape = {{ type = \"stl\", path = \"tet.stl\" }}\n\
         [[boundary]]\nname = \"s\"\nbody = \"t\"\nfaces = [\"surface\"]\ntype = \"heat_flux\"\nheat_flux = 2.0e4\n"
    );
    for p in [Precision::F64, Precision::F32] {
        for (name, text) in [("cylinder", &cyl), ("STL tetrahedron", &tet)] {
            let (mut c, mut g) = pair(text, dir.path(), p);
            compare(&mut c, &mut g, &[20.0, 100.0], tol(p), &format!("{name} ({p})"));
        }
    }
}

#[test]
fn auto_prefers_the_cpu_over_a_software_adapter() {
    let Ok(ctx) = GpuContext::new() else {
        if std::env::var("CALOR_REQUIRE_GPU").as_deref() == Ok("1") {
            panic!("CALOR_REQUIRE_GPU=1 but no adapter");
        }
        return;
    };
    let d = domain(&slab(FLUX, "").replace("backend = \"cpu\"", "backend = \"auto\""));
    let expect = if ctx.is_software() { "cpu" } else { "gpu" };
    assert_eq!(d.backend_info().0, expect, "adapter {} software {}", ctx.info.name, ctx.is_software());
}

#[test]
fn f32_drift_after_1e5_steps_on_both_backends() {
    // V5 with a source adding 1e-6 K per step, below f32's ulp at 300 K. The
    // GPU state is 64-bit fixed point (2⁻⁴⁸ K units): the increment rounds to
    // 3.6e-15 K, 3.6e-9 of itself, and the f32 increment itself to 2⁻²⁴; the
    // bound is 1e-6 of the rise against f64, as for the CPU backend.
    if !gpu_available() {
        return;
    }
    let text = format!(
        "{}{}{}[[source]]\nbody = \"a\"\npower_density = 1.0\n",
        numerics(0.01, ""),
        material("m", 1000.0, 1000.0, 1.0),
        box_body("a", "m", 300.0, [0.0; 3], [0.04; 3])
    );
    let s = Scene::parse(&text, std::path::Path::new(".")).unwrap();
    let run = |kind: BackendKind, p: Precision| {
        let mut d = Domain::new(s.clone(), Some(kind), Some(p)).unwrap();
        d.stepper.requested = TimeStep::Fixed(1.0);
        d.advance_to(1e5).unwrap();
        assert_eq!(d.steps, 100_000);
        d.temperature()
    };
    let reference = run(BackendKind::Cpu, Precision::F64);
    let gpu = run(BackendKind::Gpu, Precision::F32);
    let drift = max_abs_diff(&gpu, &reference);
    println!("GPU f32 against CPU f64 after 1e5 steps: drift {drift:.3e} K on a 0.1 K rise");
    assert!(drift < 1e-7, "{drift}");
}
