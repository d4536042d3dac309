//! Starts the real `calor serve` on a loopback port for end-to-end tests.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use calor::service::proto::calor_service_client::CalorServiceClient as CalorClient;
use tonic::transport::Channel;

/// A running daemon; killed when dropped.
pub struct Daemon {
    /// The process.
    pub child: Child,
    /// host:port it listens on.
    pub addr: String,
}

impl Daemon {
    /// `calor serve --listen 127.0.0.1:0 --batch-dir DIR/batch --drain 0.3 ARGS...` in `dir`.
    pub fn start(dir: &Path, args: &[&str]) -> Daemon {
        let mut child = Command::new(env!("CARGO_BIN_EXE_calor"))
            .args(["serve", "--listen", "127.0.0.1:0", "--batch-dir"])
            .arg(dir.join("batch"))
            .args(if args.contains(&"--drain") { &[][..] } else { &["--drain", "0.3"][..] })
            .args(args)
            .current_dir(dir)
            .env("RUST_LOG", "calor=info")
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("starting calor serve");
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
        let addr = line
            .trim()
            .strip_prefix("calor serve: listening on ")
            .unwrap_or_else(|| panic!("unexpected first line {line:?}"))
            .to_string();
        Daemon { child, addr }
    }

    /// `http://host:port`.
    pub fn url(&self) -> String {
        format!("http://{}", self.addr)
    }

    /// A client on a fresh connection.
    pub async fn client(&self) -> CalorClient<Channel> {
        CalorClient::connect(self.url()).await.expect("connecting").max_decoding_message_size(1 << 30)
    }

    /// Sends SIGTERM.
    pub fn term(&self) {
        let ok = Command::new("kill").args(["-TERM", &self.child.id().to_string()]).status().unwrap().success();
        assert!(ok, "kill -TERM failed");
    }

    /// Waits up to `limit` for the process to exit.
    pub fn wait(&mut self, limit: Duration) -> ExitStatus {
        let t = Instant::now();
        loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                return s;
            }
            assert!(t.elapsed() < limit, "the daemon did not exit within {limit:?}");
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A steel slab `lx × ly × lz` [m] at spacing `dx`, 300 K, with `x+` coupled
/// and everything else insulated; explicit, f64 on the CPU.
pub fn slab_scene(lx: f64, ly: f64, lz: f64, dx: f64) -> String {
    let (px, py, pz) = (lx / 2.0, ly / 2.0, lz / 2.0);
    format!(
        r#"{}{}{}
[[boundary]]
name = "wet"
body = "wall"
faces = ["x+"]
type = "coupled"

[[probe]]
name = "axis"
points = [[{px}, {py}, {pz}]]

[run]
end_time = 1.0
output_times = [0.5, 1.0]
"#,
        super::numerics(dx, "precision = \"f64\""),
        super::material("steel", 7800.0, 500.0, 20.0),
        super::box_body("wall", "steel", 300.0, [0.0; 3], [lx, ly, lz])
    )
}

/// A temporary folder for a daemon.
pub fn dir() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

/// A path inside a folder as a string.
pub fn s(p: PathBuf) -> String {
    p.display().to_string()
}
