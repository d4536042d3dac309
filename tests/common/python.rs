//! Running the Python clients' own test files from the Rust tests.

use std::process::{Command, Output};

/// The interpreter: CALOR_PYTHON (CI's venv with the clients installed), else `python3`.
pub fn python() -> String {
    std::env::var("CALOR_PYTHON").unwrap_or_else(|_| "python3".into())
}

/// Whether that interpreter imports `modules` (as written after `import`).
pub fn imports(modules: &str) -> bool {
    Command::new(python()).args(["-c", &format!("import {modules}")]).status().map(|s| s.success()).unwrap_or(false)
}

/// A finished run's stdout and stderr as one text, also printed for the test's log.
pub fn output_text(out: &Output) -> String {
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    eprintln!("{text}");
    text
}
