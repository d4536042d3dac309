//! The result file contract of docs/scene.md, the command line, coupled
//! boundaries through the library API, and overlapping bodies.

mod common;
use common::*;

use calor::model::ElementLoad;
use std::process::Command;

fn small_scene() -> String {
    format!(
        "title = \"small\"\n{}{}{}\
         [[boundary]]\nname = \"heated\"\nbody = \"slab\"\nfaces = [\"x-\"]\ntype = \"heat_flux\"\nheat_flux = 1.0e4\n\
         [run]\nend_time = 200.0\noutput_times = [0.0, 50.0, 200.0]\n\
         [[probe]]\nname = \"axis\"\npoints = {{ from = [0.0, 0.05, 0.05], to = [0.2, 0.05, 0.05], count = 5 }}\n\
         [[probe]]\nname = \"pts\"\npoints = [[0.1, 0.05, 0.05], [0.0, 0.0, 0.0]]\n",
        numerics(0.02, ""),
        material("steel", 7850.0, 460.0, 45.0),
        box_body("slab", "steel", 300.0, [0.0; 3], [0.2, 0.1, 0.1])
    )
}

#[test]
fn result_volumes_are_the_particles_own() {
    // A sphere of radius 0.05 m at 5 particles per radius: the particles'
    // volumes in the result file sum to the sphere's (measured 9.5e-4 of it;
    // whole lattice cells: 5.4e-2).
    let dir = tempfile::tempdir().unwrap();
    let text = format!(
        "{}{}[[body]]\nname = \"s\"\nmaterial = \"steel\"\ninitial_temperature = 300.0\n\
         shape = {{ type = \"sphere\", center = [0.0, 0.0, 0.0], radius = 0.05 }}\n[run]\nend_time = 1.0\n",
        numerics(0.01, ""),
        material("steel", 7850.0, 460.0, 45.0)
    );
    let mut d = calor::Domain::new(scene_in(&text, dir.path()), None, None).unwrap();
    calor::runner::run(&mut d, Some(dir.path()), |_, _| {}).unwrap();
    let f = hdf5::File::open(dir.path().join("result.h5")).unwrap();
    let v = f.dataset("particles/volume").unwrap().read_raw::<f64>().unwrap();
    let exact = 4.0 / 3.0 * std::f64::consts::PI * 0.05f64.powi(3);
    let (sum, cells) = (v.iter().sum::<f64>(), v.len() as f64 * 1e-6);
    println!(
        "sphere volume from the result file {:.3e} of it, whole cells {:.3e}",
        sum / exact - 1.0,
        cells / exact - 1.0
    );
    assert!((sum / exact - 1.0).abs() < 2e-3 && (cells / exact - 1.0).abs() > 1e-2, "{sum} {cells} {exact}");
}

#[test]
fn result_file_has_every_dataset_of_the_contract() {
    let dir = tempfile::tempdir().unwrap();
    let mut d = calor::Domain::new(scene_in(&small_scene(), dir.path()), None, None).unwrap();
    let s = calor::runner::run(&mut d, Some(dir.path()), |_, _| {}).unwrap();
    let f = hdf5::File::open(dir.path().join("result.h5")).unwrap();
    let n = d.geometry().len();
    assert_eq!(f.dataset("particles/position").unwrap().shape(), vec![n, 3]);
    assert_eq!(f.dataset("particles/volume").unwrap().shape(), vec![n]);
    assert_eq!(f.dataset("particles/body").unwrap().read_raw::<u32>().unwrap(), vec![0u32; n]);
    for (k, t) in [0.0, 50.0, 200.0].iter().enumerate() {
        let g = f.group(&format!("output/{k:06}")).unwrap();
        assert_eq!(g.attr("time").unwrap().read_scalar::<f64>().unwrap(), *t);
        let temp = g.dataset("temperature").unwrap().read_raw::<f64>().unwrap();
        assert_eq!(temp.len(), n);
    }
    let last = f.dataset("output/000002/temperature").unwrap().read_raw::<f64>().unwrap();
    assert_eq!(last, d.temperature());
    let p = f.group("probes/axis").unwrap();
    assert_eq!(p.dataset("position").unwrap().shape(), vec![5, 3]);
    assert_eq!(p.dataset("time").unwrap().read_raw::<f64>().unwrap(), vec![0.0, 50.0, 200.0]);
    let pt = p.dataset("temperature").unwrap();
    assert_eq!(pt.shape(), vec![3, 5]);
    let vals = pt.read_raw::<f64>().unwrap();
    assert!(vals[..5].iter().all(|&v| (v - 300.0).abs() < 1e-9), "t = 0 probes: {:?}", &vals[..5]);
    assert_eq!(vals[10..15], s.probes[2][0][..]);
    assert_eq!(f.group("probes/pts").unwrap().dataset("temperature").unwrap().shape(), vec![3, 2]);
    let dt = f.dataset("diagnostics/time").unwrap().read_raw::<f64>().unwrap();
    let e = f.dataset("diagnostics/thermal_energy").unwrap().read_raw::<f64>().unwrap();
    let q = f.dataset("diagnostics/heat_in").unwrap().read_raw::<f64>().unwrap();
    assert!(dt.len() >= 3 && dt.len() == e.len() && e.len() == q.len());
    assert!(dt.windows(2).all(|w| w[0] < w[1]));
    for t in [0.0, 50.0, 200.0] {
        assert!(dt.contains(&t), "diagnostics miss output time {t}");
    }
    // f32 scene: the load is stored in f32 (2⁻²⁴ relative).
    assert!((q.last().unwrap() / (1e4 * 0.01 * 200.0) - 1.0).abs() < 1e-7);
    for a in ["scene", "code_version", "backend", "precision"] {
        assert!(f.attr(a).is_ok(), "root attribute {a}");
    }
    let scene: hdf5::types::VarLenUnicode = f.attr("scene").unwrap().read_scalar().unwrap();
    assert!(scene.as_str().contains("title = \"small\""));
    assert_eq!(f.attr("particle_count").unwrap().read_scalar::<u64>().unwrap(), n as u64);
    let x = std::fs::read_to_string(dir.path().join("result.xdmf")).unwrap();
    assert!(x.contains("result.h5:/output/000002/temperature") && x.contains("Polyvertex"));
    assert_eq!(x.matches("<Time ").count(), 3);
}

#[test]
fn command_line_run_and_check() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("s.toml");
    std::fs::write(&scene, small_scene()).unwrap();
    let out = dir.path().join("out");
    let bin = env!("CARGO_BIN_EXE_calor");
    let r = Command::new(bin)
        .args(["run"])
        .arg(&scene)
        .arg("--out")
        .arg(&out)
        .args(["--precision", "f64", "--quiet"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert!(r.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&r.stderr));
    for w in ["particles", "steps", "wall time", "energy balance", "cpu (f64)"] {
        assert!(stdout.contains(w), "summary lacks `{w}`:\n{stdout}");
    }
    assert!(out.join("result.h5").is_file() && out.join("result.xdmf").is_file());
    let c = Command::new(bin).arg("check").arg(&scene).output().unwrap();
    let stdout = String::from_utf8_lossy(&c.stdout);
    assert!(c.status.success());
    for w in [
        "particles          250 (exact)",
        "memory estimate",
        "is valid: builds 250 particles",
        "stable step",
        "steps to end_time",
        "estimated run time",
        "MiB on the host",
    ] {
        assert!(stdout.contains(w), "check lacks `{w}`:\n{stdout}");
    }
    // A scene beyond the daemon's default particle limit is refused from
    // its cost, before the build (which would take seconds and gigabytes).
    let huge = format!(
        "{}{}{}",
        numerics(1.0 / 292.0, ""),
        material("steel", 7850.0, 460.0, 45.0),
        box_body("b", "steel", 300.0, [0.0; 3], [1.0; 3])
    );
    std::fs::write(dir.path().join("huge.toml"), huge).unwrap();
    let t = std::time::Instant::now();
    let c = Command::new(bin).arg("check").arg(dir.path().join("huge.toml")).output().unwrap();
    let stderr = String::from_utf8_lossy(&c.stderr);
    assert!(!c.status.success() && stderr.contains("--max-particles"), "{stderr}");
    assert!(String::from_utf8_lossy(&c.stdout).contains("particles          24897088 (exact)"));
    // Process start and the row count: well under a second; 10 s bounds a
    // loaded machine and still fails the old build-then-count order here.
    assert!(t.elapsed() < std::time::Duration::from_secs(10), "{:?}", t.elapsed());
    // A bad scene: non-zero exit, the key named, nothing written.
    std::fs::write(&scene, small_scene().replace("density = 7850.0", "density = -1.0")).unwrap();
    let bad_out = dir.path().join("bad");
    let b = Command::new(bin).arg("run").arg(&scene).arg("--out").arg(&bad_out).output().unwrap();
    assert!(!b.status.success());
    assert!(String::from_utf8_lossy(&b.stderr).contains("`density`"));
    assert!(!bad_out.exists());
    // `--backend gpu` runs on an adapter when there is one, and is refused
    // clearly (not run silently on the CPU) when there is none.
    std::fs::write(&scene, small_scene()).unwrap();
    let gout = dir.path().join("gpu");
    let g = Command::new(bin)
        .arg("run")
        .arg(&scene)
        .arg("--out")
        .arg(&gout)
        .args(["--backend", "gpu", "--quiet"])
        .output()
        .unwrap();
    if calor::backend::gpu::GpuContext::new().is_ok() {
        assert!(g.status.success(), "{}", String::from_utf8_lossy(&g.stderr));
        assert!(String::from_utf8_lossy(&g.stdout).contains("gpu (f32)"));
    } else {
        assert!(!g.status.success());
        assert!(String::from_utf8_lossy(&g.stderr).contains("backend `gpu`"));
    }
}

#[test]
fn coupled_boundary_takes_values_through_the_api() {
    // A coupled face given q per element must match the heat_flux boundary
    // with the same q, bit for bit, and a Robin pair per element must match
    // a convection boundary.
    let base = |bc: &str| {
        format!(
            "{}{}{}[[boundary]]\nname = \"wall\"\nbody = \"slab\"\nfaces = [\"x-\"]\n{bc}\n",
            numerics(0.02, "precision = \"f64\""),
            material("steel", 7850.0, 460.0, 45.0),
            box_body("slab", "steel", 300.0, [0.0; 3], [0.2, 0.1, 0.1])
        )
    };
    let mut flux = domain(&base("type = \"heat_flux\"\nheat_flux = 2.5e3"));
    let mut conv =
        domain(&base("type = \"convection\"\nheat_transfer_coefficient = 80.0\nambient_temperature = 900.0"));
    let mut coupled = domain(&base("type = \"coupled\""));
    let n = coupled.geometry().elements.iter().filter(|e| e.boundary == Some(0)).count();
    assert_eq!(n, 5 * 5);
    coupled.set_coupled("wall", &vec![ElementLoad::Flux(2.5e3); n]).unwrap();
    flux.advance_to(100.0).unwrap();
    coupled.advance_to(100.0).unwrap();
    assert_eq!(flux.temperature(), coupled.temperature());
    coupled.set_coupled("wall", &vec![ElementLoad::Robin(80.0, 900.0); n]).unwrap();
    conv.advance_to(100.0).unwrap();
    let mut c2 = domain(&base("type = \"coupled\""));
    c2.set_coupled("wall", &vec![ElementLoad::Robin(80.0, 900.0); n]).unwrap();
    c2.advance_to(100.0).unwrap();
    assert_eq!(conv.temperature(), c2.temperature());
    // Bad values are refused with the field named, and nothing changes.
    let before = c2.temperature();
    let e = c2.set_coupled("wall", &vec![ElementLoad::Flux(f64::NAN); n]).unwrap_err().to_string();
    assert!(e.contains("values[0]"), "{e}");
    let e = c2.set_coupled("wall", &vec![ElementLoad::Flux(1.0); n - 1]).unwrap_err().to_string();
    assert!(e.contains("values"), "{e}");
    let e = c2.set_coupled("nope", &[]).unwrap_err().to_string();
    assert!(e.contains("boundary"), "{e}");
    c2.advance_to(200.0).unwrap();
    let mut c3 = domain(&base("type = \"coupled\""));
    c3.set_coupled("wall", &vec![ElementLoad::Robin(80.0, 900.0); n]).unwrap();
    c3.advance_to(100.0).unwrap();
    assert_eq!(c3.temperature(), before);
    c3.advance_to(200.0).unwrap();
    assert_eq!(c3.temperature(), c2.temperature());
}

#[test]
fn later_bodies_win_overlaps_and_contacts_conduct() {
    // Box b overlaps the right half of box a: a keeps 4×5×5 particles; heat
    // put into a's x- face reaches b through the contact.
    let text = format!(
        "{}{}{}{}{}\
         [[boundary]]\nname = \"in\"\nbody = \"a\"\nfaces = [\"x-\"]\ntype = \"heat_flux\"\nheat_flux = 1.0e5\n",
        numerics(0.02, "precision = \"f64\""),
        material("steel", 7850.0, 460.0, 45.0),
        material("cu", 8960.0, 385.0, 400.0),
        box_body("a", "steel", 300.0, [0.0; 3], [0.16, 0.1, 0.1]),
        box_body("b", "cu", 300.0, [0.08, 0.0, 0.0], [0.2, 0.1, 0.1])
    );
    let mut d = domain(&text);
    let na = d.geometry().body.iter().filter(|&&b| b == 0).count();
    assert_eq!(na, 4 * 5 * 5);
    assert_eq!(d.geometry().len(), 10 * 5 * 5);
    // No free-surface elements on the contact plane x = 0.08 of a's x+ side.
    assert!(!d.geometry().elements.iter().any(|e| e.body == 0 && e.face == 1));
    d.advance_to(200.0).unwrap();
    let t = d.temperature();
    let b_rise: f64 = t.iter().zip(&d.geometry().body).filter(|(_, &b)| b == 1).map(|(x, _)| x - 300.0).sum();
    assert!(b_rise > 0.0);
    assert!(d.energy_error() < 1e-10);
}

/// A first run as a newcomer makes it, on a machine with no desktop session:
/// no error line for a fallback that works, one line that says which backend
/// runs and why, log lines as JSON objects when asked, and an error that
/// names its cause once.
#[test]
fn first_run_prints_no_error_lines_and_errors_say_their_cause_once() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("s.toml");
    std::fs::write(&scene, small_scene()).unwrap();
    let bin = env!("CARGO_BIN_EXE_calor");
    let run = |extra: &[&str], out: &std::path::Path| {
        Command::new(bin)
            .arg("run")
            .arg(&scene)
            .arg("--out")
            .arg(out)
            .args(["--backend", "auto", "--quiet"])
            .args(extra)
            .env_remove("XDG_RUNTIME_DIR")
            .env_remove("NODEVICE_SELECT")
            .env_remove("MESA_VK_DEVICE_SELECT")
            .env("RUST_LOG", "calor=info")
            .output()
            .unwrap()
    };
    let r = run(&[], &dir.path().join("text"));
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{stderr}");
    let errors: Vec<&str> = stderr.lines().filter(|l| l.to_lowercase().contains("error")).collect();
    assert!(errors.is_empty(), "error lines on a working run:\n{stderr}");
    let backend: Vec<&str> = stderr.lines().filter(|l| l.contains(" INFO ") && l.contains("backend")).collect();
    assert_eq!(backend.len(), 1, "one INFO line names the backend:\n{stderr}");

    let j = run(&["--log-format", "json"], &dir.path().join("json"));
    let stderr = String::from_utf8_lossy(&j.stderr);
    assert!(j.status.success(), "{stderr}");
    let events: Vec<serde_json::Value> =
        stderr.lines().map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}"))).collect();
    assert!(events.iter().any(|e| e["fields"]["message"] == "domain built" && e["level"] == "INFO"), "{stderr}");

    // An output folder below a file: the OS's reason, once.
    let b = run(&[], &scene.join("out"));
    let stderr = String::from_utf8_lossy(&b.stderr);
    assert!(!b.status.success());
    let cause = std::io::Error::from_raw_os_error(20).to_string(); // ENOTDIR
    let last = stderr.lines().last().unwrap_or_default();
    assert!(last.starts_with("error: ") && last.contains(&cause), "{stderr}");
    assert_eq!(last.matches(&cause).count(), 1, "the cause said more than once: {last}");
}

/// The blade part in `scenes/` is what its script writes, byte for byte, and
/// builds: its particle count is the cost check's exact count, its memory
/// within the estimate, and the particles' volumes sum to the mesh's
/// enclosed volume (measured 4.5e-4 of it at 1 mm; each of the 6 000 cut cells is counted on 64 points to
/// 1/64 of a cell, so the sum is within 6 000 / 64 cells of 10⁴, 1 %, even
/// were every error of one sign).
#[test]
fn the_blade_part_is_its_scripts_output_and_fills_its_volume() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let dir = tempfile::tempdir().unwrap();
    let written = dir.path().join("blade.stl");
    match Command::new(common::python::python())
        .arg(root.join("blade/make_blade.py"))
        .arg("--out")
        .arg(&written)
        .output()
    {
        Ok(o) if o.status.success() => {
            let (a, b) = (std::fs::read(&written).unwrap(), std::fs::read(root.join("blade/blade.stl")).unwrap());
            assert!(
                a == b,
                "scenes/blade/blade.stl differs from make_blade.py's output ({} and {} bytes)",
                b.len(),
                a.len()
            );
        }
        other => {
            assert!(
                std::env::var("CALOR_REQUIRE_PYTHON").as_deref() != Ok("1"),
                "make_blade.py did not run: {other:?}"
            );
            eprintln!("skipped the byte comparison: no Python");
        }
    }
    let text = std::fs::read_to_string(root.join("blade.toml")).unwrap();
    let coarse =
        text.replace("spacing = 0.0005 ", "spacing = 0.001 ").replace("backend = \"auto\"", "backend = \"cpu\"");
    assert_ne!(coarse, text, "scenes/blade.toml: spacing or backend line changed");
    let scene = calor::Scene::parse(&coarse, &root).unwrap();
    let cost = calor::geometry::BuildCost::of(&scene.setup()).unwrap();
    let estimate = cost.bytes(scene.numerics.precision) as f64;
    let d = calor::Domain::new(scene, None, None).unwrap();
    assert_eq!(d.geometry().len() as u64, cost.particles);
    // The memory check's estimate bounds what the part's build holds (as
    // `scene_errors.rs` asks of simpler bodies).
    let held = (d.host_bytes() + d.memory_bytes()) as f64;
    assert!((1.0..=1.6).contains(&(estimate / held)), "memory estimate {estimate} bytes, held {held}");
    let calor::geometry::Shape::Mesh(mesh) = &d.geometry().shapes[0] else { panic!("an STL body") };
    let held: f64 = d.model().volume_weight.iter().map(|&w| w as f64 / 64.0).sum::<f64>() * 1e-9;
    let err = held / mesh.volume() - 1.0;
    println!(
        "blade: {} particles, {} triangles, particle volumes {err:.2e} of the mesh's",
        cost.particles,
        mesh.triangles()
    );
    assert!(err.abs() < 1e-2, "particle volumes {held} m³ against the mesh's {} m³", mesh.volume());
}
