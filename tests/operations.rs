//! Operating the daemon: a real Prometheus scrapes `calor serve --metrics`
//! during a coupled run and answers queries through its HTTP API, and
//! `promtool` checks and unit-tests the shipped rules
//! (`deploy/prometheus/`). Skipped without Debian's `prometheus` package,
//! unless CALOR_REQUIRE_PROMETHEUS=1 (`.ci/run`).

mod common;

use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::daemon::*;

fn have_prometheus() -> bool {
    let found = ["prometheus", "promtool"].iter().all(|t| common::native::have(t));
    if !found {
        assert!(
            std::env::var("CALOR_REQUIRE_PROMETHEUS").as_deref() != Ok("1"),
            "CALOR_REQUIRE_PROMETHEUS=1 but prometheus or promtool is not on the PATH"
        );
        eprintln!("skipped: prometheus and promtool not found (apt-get install prometheus)");
    }
    found
}

/// A plain HTTP/1.0 GET on loopback: (status, body).
fn get(host: &str, path: &str) -> std::io::Result<(u16, String)> {
    let mut s = TcpStream::connect(host)?;
    s.set_read_timeout(Some(Duration::from_secs(10)))?;
    write!(s, "GET {path} HTTP/1.0\r\nHost: {host}\r\n\r\n")?;
    let mut text = String::new();
    s.read_to_string(&mut text)?;
    let status = text.split(' ').nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    let body = text.split_once("\r\n\r\n").map(|(_, b)| b.to_string()).unwrap_or_default();
    Ok((status, body))
}

fn encode(q: &str) -> String {
    q.bytes()
        .map(|b| match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'_' | b'.' | b'~' => (b as char).to_string(),
            _ => format!("%{b:02X}"),
        })
        .collect()
}

/// Prometheus' instant query: the vector's samples as (labels, value).
fn query(prom: &str, q: &str) -> Vec<(serde_json::Value, f64)> {
    let (status, body) = get(prom, &format!("/api/v1/query?query={}", encode(q))).unwrap();
    assert_eq!(status, 200, "{q}: {body}");
    let v: serde_json::Value = serde_json::from_str(&body).unwrap();
    assert_eq!(v["status"], "success", "{body}");
    v["data"]["result"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| (r["metric"].clone(), r["value"][1].as_str().unwrap().parse().unwrap()))
        .collect()
}

/// A free loopback port (Prometheus has no "any free port" of its own).
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

struct Killed(Child);
impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn prometheus(dir: &Path, target: &str) -> (Killed, String) {
    let rules = Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy/prometheus/calor-rules.yml");
    let config = format!(
        "global:\n  scrape_interval: 1s\n  evaluation_interval: 1s\nrule_files:\n  - {}\n\
         scrape_configs:\n  - job_name: calor\n    static_configs:\n      - targets: [\"{target}\"]\n",
        rules.display()
    );
    std::fs::write(dir.join("prometheus.yml"), config).unwrap();
    let addr = format!("127.0.0.1:{}", free_port());
    let log = std::fs::File::create(dir.join("prometheus.log")).unwrap();
    let child = Command::new("prometheus")
        .arg(format!("--config.file={}", dir.join("prometheus.yml").display()))
        .arg(format!("--storage.tsdb.path={}", dir.join("tsdb").display()))
        .arg(format!("--web.listen-address={addr}"))
        .stdout(Stdio::null())
        .stderr(log)
        .spawn()
        .expect("starting prometheus");
    let p = Killed(child);
    let t = Instant::now();
    while !matches!(get(&addr, "/-/ready"), Ok((200, _))) {
        assert!(t.elapsed() < Duration::from_secs(30), "prometheus not ready: {}", log_of(dir));
        std::thread::sleep(Duration::from_millis(100));
    }
    (p, addr)
}

fn log_of(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("prometheus.log")).unwrap_or_default()
}

/// Polls `q` (up to 40 s: a few 1 s scrapes and rule evaluations) until
/// `ok` holds for its samples.
fn until(prom: &str, q: &str, ok: impl Fn(&[(serde_json::Value, f64)]) -> bool) -> Vec<(serde_json::Value, f64)> {
    let t = Instant::now();
    loop {
        let r = query(prom, q);
        if ok(&r) {
            return r;
        }
        assert!(t.elapsed() < Duration::from_secs(40), "{q}: {r:?}");
        std::thread::sleep(Duration::from_millis(250));
    }
}

#[test]
fn prometheus_scrapes_a_coupled_run_and_the_rules_hold() {
    if !have_prometheus() {
        return;
    }
    let rules = Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy/prometheus");
    for args in [&["check", "rules", "calor-rules.yml"][..], &["test", "rules", "calor-rules.test.yml"]] {
        let o = Command::new("promtool").args(args).current_dir(&rules).output().unwrap();
        assert!(o.status.success(), "promtool {args:?}: {}", common::native::text(&o));
    }

    let dir = dir();
    let daemon = Daemon::start(dir.path(), &["--metrics", "127.0.0.1:0"]);
    let page = daemon.metrics.clone().unwrap();
    let host = page.trim_start_matches("http://").trim_end_matches("/metrics").to_string();
    let (mut prom_child, prom) = prometheus(dir.path(), &host);

    // Prometheus applies its targets a few seconds after it is ready: the
    // run starts once it has scraped the daemon.
    until(&prom, "up{job=\"calor\"}", |r| r.len() == 1 && r[0].1 == 1.0);
    // A coupled run: tentative iterations and commits, for as long as
    // Prometheus needs a few scrapes of the histograms while they grow.
    let rt = tokio::runtime::Runtime::new().unwrap();
    let (id, total_error, n) = rt.block_on(async {
        let mut c = daemon.client().await;
        let (id, faces) = slab(&mut c, &slab_scene(0.1, 0.05, 0.05, 0.01)).await;
        let mut last = 0.0;
        let mut n = 0u32;
        let t = Instant::now();
        while t.elapsed() < Duration::from_secs(4) {
            for _ in 0..2 {
                let r = c.step(step(&id, 0.5, true, vec![5e3; faces])).await.unwrap().into_inner();
                last = r.energy.unwrap().total_error;
                n += 1;
            }
            c.commit(calor::service::proto::CommitRequest { domain_id: id.clone(), ..Default::default() })
                .await
                .unwrap();
        }
        (id, last, n)
    });

    let sel = format!("domain=\"{id}\"");
    // The latest scrape may have been taken mid-run, with a step counted by
    // the core and its call not yet by the layer: every figure below is read
    // once a scrape after the run's last step has landed.
    let steps = until(&prom, &format!("calor_steps_total{{{sel}}}"), |r| r.len() == 1 && r[0].1 == f64::from(n));
    // The step latency's 90th percentile, solve phase, from the histogram's rate.
    let q = format!(
        "histogram_quantile(0.9, sum by (le) (rate(calor_step_duration_seconds_bucket{{{sel},phase=\"solve\"}}[30s])))"
    );
    let p90 = until(&prom, &q, |r| r.len() == 1 && r[0].1.is_finite() && r[0].1 > 0.0);
    // A 500-particle slab's step on two cores: well under the 84 s top bucket.
    assert!(p90[0].1 < 1.0, "p90 {}", p90[0].1);
    // The energy-balance gauge is the daemon's own last figure.
    let e = until(&prom, &format!("calor_energy_balance_error_ratio{{{sel}}}"), |r| r.len() == 1);
    assert!((e[0].1 - total_error).abs() <= 1e-15 + 1e-9 * total_error.abs(), "{} vs {total_error}", e[0].1);
    // Steps and coupling iterations counted: two iterations per committed step.
    let iterations = query(&prom, &format!("calor_coupling_iterations_total{{{sel}}}"));
    assert_eq!(steps[0].1, iterations[0].1, "every step was tentative");
    // The recorded rules evaluated on the live series.
    until(&prom, &format!("calor:step_duration_seconds:p99_5m{{{sel},phase=\"wait\"}}"), |r| r.len() == 1);
    // Calls counted by method and status code.
    let ok = query(&prom, "calor_rpcs_total{method=\"calor.v1.CalorService/Step\",code=\"OK\"}");
    assert!(ok.len() == 1 && ok[0].1 >= steps[0].1, "{ok:?}");
    // No alert fires on a healthy run.
    assert!(query(&prom, "ALERTS{alertstate=\"firing\"}").is_empty());
    drop(daemon);
    let _ = prom_child.0.kill();
}

#[test]
fn a_trace_started_in_the_python_client_holds_the_daemons_spans() {
    use common::python::{imports, output_text, python};
    use std::io::{BufRead, BufReader};
    if !imports("calor_client, opentelemetry.sdk.trace, opentelemetry.proto.collector.trace.v1") {
        assert!(
            std::env::var("CALOR_REQUIRE_PYTHON").as_deref() != Ok("1"),
            "CALOR_REQUIRE_PYTHON=1 but the client or the OpenTelemetry packages are missing \
             (pip install ./clients/python opentelemetry-sdk opentelemetry-proto)"
        );
        eprintln!("skipped: calor_client, opentelemetry-sdk or opentelemetry-proto not installed");
        return;
    }
    let dir = dir();
    let mut script = Command::new(python())
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/clients/python/tests/trace_join.py"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(script.stdout.take().unwrap());
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    let otlp = line.trim().strip_prefix("otlp ").unwrap_or_else(|| panic!("unexpected line {line:?}")).to_string();
    let daemon = Daemon::start(dir.path(), &["--otlp", &format!("http://{otlp}")]);
    writeln!(script.stdin.take().unwrap(), "{}", daemon.addr).unwrap();
    let mut rest = String::new();
    out.read_to_string(&mut rest).unwrap();
    let o = script.wait_with_output().unwrap();
    let text = format!("{rest}{}", output_text(&o));
    assert!(o.status.success() && text.contains("joined: trace"), "{text}");
}

/// `calor status ADDR` against the real daemon: a stepped domain's row.
#[test]
fn calor_status_shows_a_daemons_domains() {
    let dir = dir();
    let daemon = Daemon::start(dir.path(), &[]);
    let rt = tokio::runtime::Runtime::new().unwrap();
    let (id, steps) = rt.block_on(async {
        let mut c = daemon.client().await;
        let (id, faces) = slab(&mut c, &slab_scene(0.1, 0.05, 0.05, 0.01)).await;
        let r = c.step(step(&id, 2.0, false, vec![5e3; faces])).await.unwrap().into_inner();
        (id, r.committed_steps)
    });
    let o =
        Command::new(env!("CARGO_BIN_EXE_calor")).args(["status", &daemon.addr, "--interval", "0.2"]).output().unwrap();
    let text = common::native::text(&o);
    assert!(o.status.success(), "{text}");
    assert!(text.contains("1 domains, 0 batch runs"), "{text}");
    let row = text.lines().find(|l| l.starts_with(&id)).unwrap_or_else(|| panic!("no row of {id}:\n{text}"));
    let cols: Vec<&str> = row.split_whitespace().collect();
    // time, integrator steps, and no steps in the 0.2 s between the readings.
    assert_eq!(&cols[1..5], ["2.000000", &steps.to_string(), "0.0", "0.000"], "{row}");
    assert!(row.contains("cpu/f64") && row.ends_with("wet"), "{row}");
}
