//! `calor status`: a terminal view of a running daemon, its domains and its
//! batch runs, from the service's own List calls (no metrics port needed).
//! Rates (integrator steps and simulated seconds per wall second) come from
//! two readings `--interval` apart; `--watch` keeps refreshing.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use calor::service::proto::calor_service_client::CalorServiceClient;
use calor::service::proto::{self, BatchRunState};
use tonic::metadata::{Ascii, MetadataValue};
use tonic::transport::Channel;

/// Flags of `calor status`.
#[derive(clap::Args)]
pub struct StatusArgs {
    /// The daemon: `host:port`, or a URL (`https://host:port` with --tls-ca).
    #[arg(default_value = "127.0.0.1:50051")]
    pub address: String,
    /// File holding the daemon's bearer token (its --token-file).
    #[arg(long)]
    pub token_file: Option<PathBuf>,
    /// PEM certificate (or authority) the daemon's TLS certificate is checked against.
    #[arg(long)]
    pub tls_ca: Option<PathBuf>,
    /// Seconds between the two readings the rates come from, and between
    /// refreshes with --watch [s] (0.1 to 3600).
    #[arg(long, default_value_t = 1.0)]
    pub interval: f64,
    /// Refreshes until interrupted (the screen is redrawn on a terminal).
    #[arg(long)]
    pub watch: bool,
}

/// One reading of the daemon.
struct Reading {
    at: Instant,
    domains: Vec<proto::Domain>,
    runs: Vec<proto::BatchRun>,
}

/// `msg` as a request carrying the token, if any.
fn authed<T>(msg: T, token: Option<&MetadataValue<Ascii>>) -> tonic::Request<T> {
    let mut r = tonic::Request::new(msg);
    if let Some(t) = token {
        r.metadata_mut().insert("authorization", t.clone());
    }
    r
}

async fn read(c: &mut CalorServiceClient<Channel>, token: Option<&MetadataValue<Ascii>>) -> Result<Reading> {
    let (mut domains, mut runs, mut page) = (Vec::new(), Vec::new(), String::new());
    loop {
        let ask = proto::ListDomainsRequest { page_size: 1000, page_token: page };
        let r = c.list_domains(authed(ask, token)).await.context("ListDomains")?.into_inner();
        domains.extend(r.domains);
        if r.next_page_token.is_empty() {
            break;
        }
        page = r.next_page_token;
    }
    let mut page = String::new();
    loop {
        let ask = proto::ListBatchRunsRequest { page_size: 1000, page_token: page };
        let r = c.list_batch_runs(authed(ask, token)).await.context("ListBatchRuns")?.into_inner();
        runs.extend(r.runs);
        if r.next_page_token.is_empty() {
            break;
        }
        page = r.next_page_token;
    }
    Ok(Reading { at: Instant::now(), domains, runs })
}

fn bytes(b: u64) -> String {
    match b {
        b if b >= 1 << 30 => format!("{:.1} GiB", b as f64 / (1u64 << 30) as f64),
        b if b >= 1 << 20 => format!("{:.1} MiB", b as f64 / (1u64 << 20) as f64),
        b => format!("{:.1} KiB", b as f64 / 1024.0),
    }
}

/// The view of `now`, with rates against `before`.
fn render(url: &str, before: &Reading, now: &Reading) -> String {
    let wall = (now.at - before.at).as_secs_f64().max(1e-9);
    let mut out = format!("calor daemon {url}: {} domains, {} batch runs\n\n", now.domains.len(), now.runs.len());
    out += &format!(
        "{:<15} {:>12} {:>12} {:>10} {:>10} {:>11} {:>11} {:>11} {:>8} {:>7}  interfaces\n",
        "domain", "time [s]", "steps", "steps/s", "sim s/s", "energy err", "particles", "memory", "backend", "pending"
    );
    for d in &now.domains {
        let prev = before.domains.iter().find(|p| p.domain_id == d.domain_id);
        let (rate, sim) = match prev {
            Some(p) => (
                format!("{:.1}", d.steps.saturating_sub(p.steps) as f64 / wall),
                format!("{:.3}", (d.time - p.time) / wall),
            ),
            None => ("-".into(), "-".into()),
        };
        let backend = format!(
            "{}/{}",
            if d.backend == proto::Backend::Gpu as i32 { "gpu" } else { "cpu" },
            if d.precision == proto::Precision::F64 as i32 { "f64" } else { "f32" }
        );
        out += &format!(
            "{:<15} {:>12.6} {:>12} {:>10} {:>10} {:>11.2e} {:>11} {:>11} {:>8} {:>7}  {}\n",
            d.domain_id,
            d.time,
            d.steps,
            rate,
            sim,
            d.energy_error,
            d.particles,
            bytes(d.memory_bytes + d.host_memory_bytes),
            backend,
            if d.pending { "yes" } else { "no" },
            d.interfaces.join(", ")
        );
    }
    if !now.runs.is_empty() {
        out += &format!(
            "\n{:<24} {:>10} {:>9} {:>12} {:>12} {:>11} {:>10}\n",
            "batch run", "state", "progress", "time [s]", "steps", "energy err", "wall [s]"
        );
        for r in &now.runs {
            let p = r.progress.unwrap_or_default();
            let state = BatchRunState::try_from(r.state).map(|s| s.as_str_name()).unwrap_or("UNKNOWN");
            let done = if p.end_time > 0.0 { 100.0 * (p.time / p.end_time).clamp(0.0, 1.0) } else { 0.0 };
            out += &format!(
                "{:<24} {:>10} {:>8.1}% {:>12.6} {:>12} {:>11.2e} {:>10.1}\n",
                r.name,
                state.trim_start_matches("BATCH_RUN_STATE_"),
                done,
                p.time,
                p.steps,
                p.energy_error,
                p.wall_seconds
            );
        }
    }
    out
}

/// Prints the daemon's view once, or refreshes it with --watch.
pub fn run(a: StatusArgs) -> Result<()> {
    if !(a.interval.is_finite() && (0.1..=3600.0).contains(&a.interval)) {
        bail!("--interval {} is outside 0.1 to 3600 s", a.interval);
    }
    let token = match &a.token_file {
        Some(p) => {
            let t = std::fs::read_to_string(p).with_context(|| format!("reading --token-file {}", p.display()))?;
            Some(
                format!("Bearer {}", t.trim())
                    .parse::<MetadataValue<_>>()
                    .context("the token file holds characters a header cannot carry")?,
            )
        }
        None => None,
    };
    let url = super::health::url(&a.address, a.tls_ca.as_ref());
    let interval = Duration::from_secs_f64(a.interval);
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    rt.block_on(async {
        let channel = super::health::channel(&url, a.tls_ca.as_ref(), Duration::from_secs(10)).await?;
        let mut c = CalorServiceClient::new(channel).max_decoding_message_size(64 << 20);
        let mut before = read(&mut c, token.as_ref()).await?;
        let terminal = std::io::stdout().is_terminal();
        loop {
            tokio::time::sleep(interval).await;
            let now = read(&mut c, token.as_ref()).await?;
            let view = render(&url, &before, &now);
            let mut out = std::io::stdout().lock();
            if a.watch && terminal {
                // Home and clear: the view redrawn in place.
                write!(out, "\x1b[H\x1b[2J")?;
            }
            write!(out, "{view}")?;
            if a.watch && !terminal {
                writeln!(out)?;
            }
            out.flush()?;
            if !a.watch {
                return Ok(());
            }
            before = now;
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_come_from_two_readings_and_runs_show_their_progress() {
        let t0 = Instant::now();
        let d = |steps, time| proto::Domain {
            domain_id: "d1".into(),
            steps,
            time,
            particles: 500,
            memory_bytes: 3 << 20,
            energy_error: 1.5e-9,
            pending: true,
            interfaces: vec!["wet".into()],
            ..Default::default()
        };
        let run = proto::BatchRun {
            name: "seed".into(),
            state: BatchRunState::Running as i32,
            progress: Some(proto::BatchProgress { time: 25.0, end_time: 100.0, steps: 7, ..Default::default() }),
            ..Default::default()
        };
        let before = Reading { at: t0, domains: vec![d(100, 1.0)], runs: vec![] };
        let now = Reading { at: t0 + Duration::from_secs(2), domains: vec![d(300, 3.0)], runs: vec![run] };
        let v = render("http://x", &before, &now);
        assert!(v.contains("1 domains, 1 batch runs"), "{v}");
        let row = v.lines().find(|l| l.starts_with("d1")).unwrap();
        let cols: Vec<&str> = row.split_whitespace().collect();
        assert_eq!(&cols[..6], ["d1", "3.000000", "300", "100.0", "1.000", "1.50e-9"], "{row}");
        assert!(row.contains("3.0 MiB") && row.contains("yes") && row.ends_with("wet"), "{row}");
        let r = v.lines().find(|l| l.starts_with("seed")).unwrap();
        assert!(r.contains("RUNNING") && r.contains("25.0%"), "{r}");
    }
}
