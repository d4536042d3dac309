//! OpenFOAM coupled to the real daemon, both ways:
//! - calor-openfoam (clients/openfoam): its error paths (a stand-in for
//!   OpenFOAM's side of the handshake) and, with OpenFOAM, the
//!   flow-over-heated-plate tutorial's coarse case partitioned against the
//!   monolithic chtMultiRegionFoam run, a stop and restart, and a killed
//!   adapter (clients/openfoam/tests/test_adapter.py);
//! - the compiled plug-in (clients/openfoam/native), built as documented:
//!   the same coarse tutorial serial and on 2 ranks and its 3D duct on 2
//!   ranks (test_adapter.py), and a
//!   laplacianFoam bar against its exact steady state, serial and
//!   decomposed, with its error paths, and the bar as a gas in
//!   buoyantPimpleFoam and buoyantSimpleFoam.
//!
//! Needs the Python client and calor-openfoam installed in CALOR_PYTHON's
//! environment (its console scripts beside it) and OpenFOAM (Debian's
//! `openfoam`, whose environment the test sources). Without them the test is
//! skipped, unless CALOR_REQUIRE_OPENFOAM=1 (set in CI).

mod common;

use std::path::Path;
use std::process::Command;

use common::foam_bashrc;
use common::python::{imports, output_text, python};

/// The plug-in, built once for this binary's tests as documented: the C
/// client installed (`make install`), then `clients/openfoam/native/build`
/// against it; None where OpenFOAM, mpirun, g++ or curl is missing.
fn plug_in() -> Option<&'static Path> {
    use common::native::{have, install_c_client, run};
    static LIB: std::sync::OnceLock<Option<std::path::PathBuf>> = std::sync::OnceLock::new();
    LIB.get_or_init(|| {
        foam_bashrc().filter(|_| ["mpirun", "g++", "curl", "pkg-config"].iter().all(|t| have(t)))?;
        let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
        let dir = tempfile::tempdir().unwrap().keep();
        let prefix = dir.join("prefix");
        install_c_client(&prefix);
        let lib = dir.join("lib");
        let build = repo.join("clients/openfoam/native/build");
        let out = run(Command::new(&build).arg("--prefix").arg(&prefix).arg("--out").arg(&lib), "the plug-in's build");
        assert!(out.contains("libcalorOpenFOAM.so"), "{out}");
        Some(lib.join("libcalorOpenFOAM.so"))
    })
    .as_deref()
}

#[test]
fn calor_openfoam_error_paths_restart_and_the_coarse_tutorial_against_monolithic() {
    let required = std::env::var("CALOR_REQUIRE_OPENFOAM").as_deref() == Ok("1");
    let ready = imports("calor_client, calor_openfoam");
    let bashrc = foam_bashrc();
    if !ready || bashrc.is_none() {
        assert!(
            !required,
            "CALOR_REQUIRE_OPENFOAM=1 but calor-openfoam (pip install clients/python clients/openfoam) or \
             OpenFOAM (apt-get install openfoam) is missing"
        );
        eprintln!("skipped: calor-openfoam or OpenFOAM is not installed");
        return;
    }
    let calor = env!("CARGO_BIN_EXE_calor");
    let py = python();
    let bin_dirs = format!(
        "{}:{}",
        Path::new(&py).parent().map(|p| p.display().to_string()).unwrap_or_default(),
        Path::new(calor).parent().unwrap().display()
    );
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/clients/openfoam/tests/test_adapter.py");
    let lib = plug_in().expect("OpenFOAM is here: the plug-in builds");
    let out = Command::new("bash")
        .arg("-c")
        .arg(format!(
            "source '{}' >/dev/null 2>&1; export PATH=\"{bin_dirs}:$PATH\"; exec '{py}' '{script}'",
            bashrc.unwrap()
        ))
        .env("CALOR_BIN", calor)
        .env("CALOR_REQUIRE_OPENFOAM", "1")
        .env("CALOR_OPENFOAM_LIB", lib)
        .output()
        .unwrap();
    let text = output_text(&out);
    assert!(out.status.success(), "the calor-openfoam tests failed");
    assert!(text.contains("Ran 19 tests") && !text.contains("skipped"), "{text}");
}

/// The compiled plug-in (clients/openfoam/native): built as documented
/// against the installed OpenFOAM and C client, it couples laplacianFoam's
/// bar to a Calor slab serial and decomposed (the interface split over 2
/// and 4 ranks, and 2 ranks of which one holds none of it), Robin and flux
/// exchanges; restarts from a write time (serial and on 2 ranks) bit for
/// bit with the solid restored from the snapshot its field names; and stops
/// OpenFOAM with the cause when the daemon is gone, the walls disagree or a
/// field and a snapshot are not a pair.
#[test]
fn the_compiled_plug_in_couples_serial_and_decomposed_runs_alike() {
    use common::daemon::Daemon;
    use common::native::text;
    let required = std::env::var("CALOR_REQUIRE_OPENFOAM").as_deref() == Ok("1");
    let (Some(bashrc), Some(lib)) = (foam_bashrc(), plug_in()) else {
        assert!(!required, "CALOR_REQUIRE_OPENFOAM=1 but OpenFOAM, mpirun, g++, pkg-config or curl is missing");
        eprintln!("skipped: OpenFOAM, mpirun, g++, pkg-config or curl is not installed");
        return;
    };
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let tmp = tempfile::tempdir().unwrap();
    let state = tmp.path().join("state");
    std::fs::create_dir_all(&state).unwrap();
    let daemon = Daemon::start(tmp.path(), &["--state-dir", state.to_str().unwrap()]);
    let bar = |name: &str, args: &str, daemon: &str| {
        let out = tmp.path().join(name);
        let o = Command::new("bash")
            .arg("-c")
            .arg(format!(
                "source '{bashrc}' >/dev/null 2>&1; exec '{}' '{}' {args}",
                repo.join("clients/openfoam/native/tests/run_bar").display(),
                out.display()
            ))
            .env("CALOR_OPENFOAM_LIB", lib)
            .env("CALOR_DAEMON", daemon)
            .output()
            .unwrap();
        let log = std::fs::read_to_string(out.join("log.solver")).unwrap_or_default();
        (o.status.success(), format!("{}\n{log}", text(&o)), out)
    };
    let walls = |out: &Path| -> Vec<f64> {
        let t = std::fs::read_to_string(out.join("interface.txt")).unwrap();
        t.lines().map(|l| l.trim().parse().unwrap()).collect()
    };
    // Steady state: T_i = (k1/L1 T_hot + k2/L2 T_cold) / (k1/L1 + k2/L2)
    // with the bar's k1/L1 = 10/0.1 and the slab's k2/L2 = 50/0.05.
    let exact = (100.0 * 400.0 + 1000.0 * 300.0) / 1100.0;
    let mut serial = Vec::new();
    for (name, args) in [
        ("robin-1", "--exchange robin"),
        ("robin-2", "--np 2 --exchange robin"),
        ("robin-4", "--np 4 --exchange robin"),
        ("robin-2x", "--np 2 --along x --exchange robin"),
        ("flux-1", "--exchange flux"),
        ("flux-2", "--np 2 --exchange flux"),
        // The bar as a gas at rest (tests/gas: the bar's conductivity and
        // heat capacity, g = 0) in OpenFOAM's buoyant solvers:
        // buoyantPimpleFoam, 3 outer correctors a time step, each a
        // coupling iteration (Robin, and the daemon's exchange, whose first
        // evaluation of each step is deferred), and buoyantSimpleFoam with
        // an exchange every 20 SIMPLE iterations (measured: 2.2e-7, 8.2e-7
        // and 1.5e-7 K off).
        ("gas-pimple", "--solver buoyantPimpleFoam --exchange robin"),
        ("gas-pimple-daemon", "--solver buoyantPimpleFoam --exchange daemon"),
        ("gas-simple", "--solver buoyantSimpleFoam --exchange robin"),
    ] {
        let (ok, log, out) = bar(name, args, &daemon.addr);
        assert!(ok, "{name}: {log}");
        assert!(log.contains("calorCoupledTemperature: patch interface coupled"), "{name}: {log}");
        let t = walls(&out);
        assert_eq!(t.len(), 16, "{name}");
        for v in &t {
            // Both discretisations are exact on the steady linear profile;
            // what is left is the transient's tail at t = 40 s and the
            // exchange's own consistency (measured: 3.4e-6 K Robin, 1.0e-6 K
            // flux, of a 100 K drop).
            assert!((v - exact).abs() < 1e-5, "{name}: {v} vs {exact}");
        }
        if args.contains("--np") {
            // The same faces in parts give the same map; what differs is
            // OpenFOAM's own decomposed solve, to its 1e-14 tolerance.
            let s: &Vec<f64> = &serial;
            let diff = t.iter().zip(s).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            assert!(diff <= 1e-9, "{name}: {diff} K from the serial run");
        } else {
            serial = t;
        }
    }
    // Both ends coupled to one domain of two slabs (patch hot to boundary
    // inlet, patch interface to boundary interface): one step per coupling
    // iteration with both patches' loads. Steady state of three conductors
    // in series (slab 1000, bar 100, slab 1000 W/(m^2 K)) between 400 K and
    // 300 K: q = 100 / 0.012 W/m^2, the walls at 400 - q/1000 and
    // 300 + q/1000 (measured 1.5e-7 K off). On 2 ranks split along x each
    // rank holds the faces of one patch and none of the other's.
    let q = 100.0 / 0.012;
    let mut serial = (Vec::new(), Vec::new());
    for (name, args) in [("both-1", "--both-ends"), ("both-2x", "--both-ends --np 2 --along x")] {
        let (ok, log, out) = bar(name, args, &daemon.addr);
        assert!(ok, "{name}: {log}");
        assert!(log.contains("patch hot coupled to boundary inlet of domain"), "{name}: {log}");
        let hot: Vec<f64> =
            std::fs::read_to_string(out.join("hot.txt")).unwrap().lines().map(|l| l.trim().parse().unwrap()).collect();
        let cold = walls(&out);
        assert_eq!((hot.len(), cold.len()), (16, 16), "{name}");
        // Tolerance: as the single-end bar above (the transient's tail at
        // 40 s and the exchange's consistency).
        assert!(hot.iter().all(|v| (v - (400.0 - q / 1000.0)).abs() < 1e-5), "{name}: hot end {hot:?}");
        assert!(cold.iter().all(|v| (v - (300.0 + q / 1000.0)).abs() < 1e-5), "{name}: cold end {cold:?}");
        if serial.0.is_empty() {
            serial = (hot, cold);
        } else {
            let d = hot.iter().chain(&cold).zip(serial.0.iter().chain(&serial.1)).map(|(a, b)| (a - b).abs());
            let diff = d.fold(0.0, f64::max);
            assert!(diff <= 1e-9, "{name}: {diff} K from the serial run");
        }
    }
    // Every time step's only evaluation deferred (--owed: accelerated, with
    // PIMPLE outer correctors that laplacianFoam ignores): each step is sent
    // as the one its time step owes, at the next time step or write time,
    // with the loads the bar ended it with, and the solid's time stays
    // OpenFOAM's at every write (the split run restores the snapshot of
    // t = 20 s). The steady wall as above (tolerance as above); the
    // restarted run's first step starts from the walls the field was
    // written with, one answer older than the uninterrupted run's, so it
    // is compared with the exact wall only.
    for (name, args) in [("owed-1", "--exchange flux --owed"), ("owed-split", "--exchange flux --owed --split 20")] {
        let (ok, log, out) = bar(name, args, &daemon.addr);
        assert!(ok, "{name}: {log}");
        if args.contains("--split") {
            assert!(
                log.contains(&format!("restored from snapshot \"{name}-interface-20.h5\" at t = 20")),
                "{name}: {log}"
            );
        }
        let t = walls(&out);
        assert_eq!(t.len(), 16, "{name}");
        assert!(t.iter().all(|v| (v - exact).abs() < 1e-5), "{name}: {t:?} vs {exact}");
    }
    // Stopped at t = 20 s (a write time, 0.012 K short of the steady wall)
    // and restarted from it to 40 s, serial and on 2 ranks: the
    // uninterrupted run's wall bit for bit (the field is written with 17
    // digits, and the solid comes back from its snapshot).
    for (name, args, whole) in [("split-1", "--split 20", "robin-1"), ("split-2", "--np 2 --split 20", "robin-2")] {
        let (ok, log, out) = bar(name, args, &daemon.addr);
        assert!(ok, "{name}: {log}");
        assert!(log.contains(&format!("restored from snapshot \"{name}-interface-20.h5\" at t = 20")), "{name}: {log}");
        assert_eq!(walls(&out), walls(&tmp.path().join(whole)), "{name}: the restarted wall differs");
    }
    // A field whose snapshot is of another time: refused, naming both.
    let mismatched = tmp.path().join("split-1");
    let t20 = mismatched.join("20/T");
    let field = std::fs::read_to_string(&t20).unwrap().replace("split-1-interface-20.h5", "split-1-interface-40.h5");
    std::fs::write(&t20, field).unwrap();
    std::fs::remove_dir_all(mismatched.join("40")).unwrap();
    let o = Command::new("bash")
        .arg("-c")
        .arg(format!("source '{bashrc}' >/dev/null 2>&1; exec laplacianFoam -case '{}'", mismatched.display()))
        .env("CALOR_OPENFOAM_LIB", lib)
        .env("CALOR_DAEMON", &daemon.addr)
        .env("CALOR_EXCHANGE", "robin")
        .output()
        .unwrap();
    let log = text(&o);
    assert!(
        !o.status.success()
            && log.contains("restarts at t = 20 s but snapshot split-1-interface-40.h5 holds the solid at t = 40 s"),
        "{log}"
    );
    // No daemon at the address: a FatalError naming it, at once.
    let (ok, log, _) = bar("no-daemon", "", "127.0.0.1:1");
    assert!(!ok && log.contains("FOAM FATAL ERROR") && log.contains("no daemon at 127.0.0.1:1"), "{log}");
    // A Calor wall of another area than the patch's: refused, naming both.
    let scene = tmp.path().join("wide.toml");
    let wide = std::fs::read_to_string(repo.join("clients/openfoam/native/tests/bar/solid.toml"))
        .unwrap()
        .replace("max = [0.15, 0.04, 0.04]", "max = [0.15, 0.05, 0.04]");
    std::fs::write(&scene, wide).unwrap();
    let (ok, log, _) = bar("wide", &format!("--scene '{}'", scene.display()), &daemon.addr);
    assert!(!ok && log.contains("do not describe the same wall"), "{log}");
}
