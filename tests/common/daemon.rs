//! Starts the real `calor serve` on a loopback port for end-to-end tests.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use calor::service::proto::calor_service_client::CalorServiceClient as CalorClient;
use calor::service::proto::{self, interface_load::Values, FluxValues};
use tonic::transport::Channel;

/// The generated client on a plain channel.
pub type Client = CalorClient<Channel>;

/// A running daemon; killed when dropped.
pub struct Daemon {
    /// The process.
    pub child: Child,
    /// host:port it listens on.
    pub addr: String,
    /// With `--metrics`: the metrics page's URL (`http://host:port/metrics`).
    pub metrics: Option<String>,
}

impl Daemon {
    /// `calor serve --listen 127.0.0.1:0 --batch-dir DIR/batch --drain 0.3 ARGS...` in `dir`.
    pub fn start(dir: &Path, args: &[&str]) -> Daemon {
        Daemon::start_on(dir, "127.0.0.1:0", args)
    }

    /// [`Daemon::start`] listening on `listen` (a daemon started again on
    /// the address of one that stopped).
    pub fn start_on(dir: &Path, listen: &str, args: &[&str]) -> Daemon {
        let mut child = Command::new(env!("CARGO_BIN_EXE_calor"))
            .args(["serve", "--listen", listen, "--batch-dir"])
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
        let mut out = BufReader::new(child.stdout.take().unwrap());
        out.read_line(&mut line).unwrap();
        let addr = line
            .trim()
            .strip_prefix("calor serve: listening on ")
            .unwrap_or_else(|| panic!("unexpected first line {line:?}"))
            .to_string();
        let metrics = args.contains(&"--metrics").then(|| {
            line.clear();
            out.read_line(&mut line).unwrap();
            line.trim()
                .strip_prefix("calor serve: metrics on ")
                .unwrap_or_else(|| panic!("unexpected second line {line:?}"))
                .to_string()
        });
        Daemon { child, addr, metrics }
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

    /// [`Daemon::term`], then waits (up to 10 s) until the daemon has begun
    /// to stop: its health answers NOT_SERVING, or it no longer answers at
    /// all. A call sent after this is refused or never served, not taken
    /// by a daemon that had not yet read the signal.
    pub fn term_and_wait_stopping(&self) {
        use tonic_health::pb::health_check_response::ServingStatus;
        use tonic_health::pb::{health_client::HealthClient, HealthCheckRequest};
        self.term();
        let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
        let url = self.url();
        rt.block_on(async move {
            let t = Instant::now();
            loop {
                let status = async {
                    let ch = Channel::from_shared(url.clone()).ok()?.connect().await.ok()?;
                    let r = HealthClient::new(ch).check(HealthCheckRequest { service: String::new() }).await.ok()?;
                    Some(r.into_inner().status)
                };
                match tokio::time::timeout(Duration::from_secs(1), status).await {
                    Ok(Some(s)) if s == ServingStatus::Serving as i32 => {}
                    _ => return,
                }
                assert!(t.elapsed() < Duration::from_secs(10), "the daemon still serves 10 s after SIGTERM");
                tokio::time::sleep(Duration::from_millis(10)).await;
            }
        });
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

/// A process's memory figure `key` from /proc/PID/status (`VmRSS`, the
/// resident set; `VmHWM`, its peak) \[bytes\].
pub fn status_bytes(pid: u32, key: &str) -> u64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    let line = s.lines().find_map(|l| l.strip_prefix(key)?.strip_prefix(':')).unwrap_or_else(|| panic!("no {key}"));
    let kb: u64 = line.trim().trim_end_matches("kB").trim().parse().unwrap();
    kb * 1024
}

/// A temporary folder for a daemon.
pub fn dir() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

/// A path inside a folder as a string.
pub fn s(p: PathBuf) -> String {
    p.display().to_string()
}

/// Creates the slab and registers its coupled face with the faces Calor
/// reports (one face per element); answers (id, faces).
pub async fn slab(c: &mut Client, scene: &str) -> (String, usize) {
    let r = c
        .create_domain(proto::CreateDomainRequest { scene_toml: scene.into(), ..Default::default() })
        .await
        .unwrap()
        .into_inner();
    let id = r.domain.unwrap().domain_id;
    let b = &r.boundaries[0];
    assert_eq!(b.name, "wet");
    let q = c
        .register_interface(proto::RegisterInterfaceRequest {
            domain_id: id.clone(),
            boundary: "wet".into(),
            centres: b.points.clone(),
            areas: b.areas.clone(),
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner()
        .quality
        .unwrap();
    assert_eq!(q.unmatched, 0);
    assert!(q.area_mismatch.abs() < 1e-12, "{q:?}");
    (id, b.areas.len())
}

/// Flux loads on the `wet` interface.
pub fn flux(q: Vec<f64>) -> Vec<proto::InterfaceLoad> {
    vec![proto::InterfaceLoad { interface: "wet".into(), values: Some(Values::Flux(FluxValues { q })) }]
}

/// A plain or tentative step of `dt` with flux `q` on `wet`.
pub fn step(id: &str, dt: f64, tentative: bool, q: Vec<f64>) -> proto::StepRequest {
    proto::StepRequest { domain_id: id.into(), dt, tentative, loads: flux(q), ..Default::default() }
}

/// A whole field, read in chunks of `chunk` values (0: the daemon's), and the chunk count.
pub async fn field(c: &mut Client, id: &str, f: proto::Field, chunk: u64) -> (Vec<f64>, usize) {
    let mut s = c
        .read_field(proto::ReadFieldRequest { domain_id: id.into(), field: f as i32, chunk_values: chunk })
        .await
        .unwrap()
        .into_inner();
    let (mut v, mut n) = (Vec::new(), 0);
    while let Some(ch) = s.message().await.unwrap() {
        assert_eq!(ch.offset as usize, v.len());
        v.extend(ch.values);
        n += 1;
    }
    (v, n)
}
