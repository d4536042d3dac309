//! The Python client (clients/python) against the real daemon over a real
//! socket: its unit tests and both coupled examples, with a bearer token,
//! and the clients' shared retry-protocol test (`common::retry`).
//!
//! Needs the client installed (`pip install ./clients/python`; `.ci/run`
//! builds the sdist and the wheel and installs the wheel into a fresh venv,
//! whose interpreter it names in CALOR_PYTHON). Without the package the test
//! is skipped, unless CALOR_REQUIRE_PYTHON=1 (set in CI), where a missing
//! package is a failure.

mod common;

use std::process::Command;

use common::daemon::{dir, Daemon};
use common::python::{imports, output_text, python};
use common::retry::retry_protocol;

#[test]
fn python_client_tests_and_examples_pass_against_the_daemon() {
    if !imports("calor_client, grpc, numpy") {
        assert!(
            std::env::var("CALOR_REQUIRE_PYTHON").as_deref() != Ok("1"),
            "CALOR_REQUIRE_PYTHON=1 but `import calor_client` fails: run `pip install ./clients/python`"
        );
        eprintln!("skipped: the Python client is not installed (pip install ./clients/python)");
        return;
    }
    let d = dir();
    let token = d.path().join("token");
    std::fs::write(&token, "py-token").unwrap();
    // A small message limit, so that large boundaries take the streamed path.
    let daemon = Daemon::start(d.path(), &["--token-file", token.to_str().unwrap(), "--max-message", "262144"]);
    let out = Command::new(python())
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/clients/python/tests/test_client.py"))
        .env("CALOR_ADDRESS", &daemon.addr)
        .env("CALOR_TOKEN", "py-token")
        .current_dir(d.path())
        .output()
        .unwrap();
    let text = output_text(&out);
    assert!(out.status.success(), "the Python tests failed");
    assert!(text.contains("Ran 14 tests") && !text.contains("skipped 'the daemon runs without a token'"), "{text}");
    let mut driver = Command::new(python());
    driver.arg(concat!(env!("CARGO_MANIFEST_DIR"), "/clients/python/tests/retry_driver.py"));
    retry_protocol("Python", driver);
}
