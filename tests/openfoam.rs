//! calor-openfoam (clients/openfoam) against the real daemon: its error
//! paths (a stand-in for OpenFOAM's side of the handshake) and, with
//! OpenFOAM, the flow-over-heated-plate tutorial's coarse case partitioned
//! against the monolithic chtMultiRegionFoam run, a stop and restart, and a
//! killed adapter (clients/openfoam/tests/test_adapter.py).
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
    let out = Command::new("bash")
        .arg("-c")
        .arg(format!(
            "source '{}' >/dev/null 2>&1; export PATH=\"{bin_dirs}:$PATH\"; exec '{py}' '{script}'",
            bashrc.unwrap()
        ))
        .env("CALOR_BIN", calor)
        .env("CALOR_REQUIRE_OPENFOAM", "1")
        .output()
        .unwrap();
    let text = output_text(&out);
    assert!(out.status.success(), "the calor-openfoam tests failed");
    assert!(text.contains("Ran 16 tests") && !text.contains("skipped"), "{text}");
}
