//! The C client installed as a user installs it, and the external programs
//! the native-client tests run (tests/c_client.rs, tests/code_saturne.rs).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Whether `tool` is on PATH.
pub fn have(tool: &str) -> bool {
    Command::new("sh").arg("-c").arg(format!("command -v {tool}")).output().is_ok_and(|o| o.status.success())
}

/// stdout and stderr together.
pub fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// Runs a command to its end; panics with its output when it fails.
pub fn run(cmd: &mut Command, what: &str) -> String {
    let o = cmd.output().unwrap_or_else(|e| panic!("{what}: {e}"));
    let t = text(&o);
    assert!(o.status.success(), "{what} failed ({}):\n{t}", o.status);
    t
}

/// Cargo's target folder (holding release/), from this test's path.
pub fn target_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    exe.parent().and_then(Path::parent).and_then(Path::parent).unwrap().to_path_buf()
}

/// `make -C clients/c install PREFIX=prefix`, as documented (cargo's build
/// of the library, in this build's target folder, with the workspace's
/// dependency features so that it reuses this build's dependencies).
pub fn install_c_client(prefix: &Path) {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut make = Command::new("make");
    // Without the variables cargo sets for this test (OUT_DIR,
    // CARGO_MANIFEST_DIR, CARGO_PKG_NAME, ...): build scripts such as ring's
    // rerun when they change, so the nested build would rebuild their crates
    // and everything above them, and the next outer build again.
    for (key, _) in std::env::vars_os() {
        if key.to_str().is_some_and(|k| (k.starts_with("CARGO_") && k != "CARGO_HOME") || k == "OUT_DIR") {
            make.env_remove(key);
        }
    }
    run(
        make.args(["-s", "-C"])
            .arg(repo.join("clients/c"))
            .arg("install")
            .arg(format!("PREFIX={}", prefix.display()))
            .arg(format!("CARGO={cargo}"))
            .arg("CARGO_PACKAGES=--workspace")
            .arg(format!("CARGO_TARGET_DIR={}", target_dir().display())),
        "make install",
    );
    for f in ["lib/libcalor_client.so.0", "lib/libcalor_client.a", "include/calor.h", "include/calor.hpp"] {
        assert!(prefix.join(f).exists(), "{f} not installed");
    }
}

/// Configures the CMake project `source` in the clean folder `build`
/// against the package installed under `prefix`, and builds it.
pub fn cmake_build(source: &Path, build: &Path, prefix: &Path) {
    run(
        Command::new("cmake")
            .arg("-S")
            .arg(source)
            .arg("-B")
            .arg(build)
            .arg(format!("-DCMAKE_PREFIX_PATH={}", prefix.display())),
        &format!("cmake configure {}", source.display()),
    );
    run(Command::new("cmake").arg("--build").arg(build), &format!("cmake --build {}", build.display()));
}
