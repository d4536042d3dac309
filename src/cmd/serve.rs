//! `calor serve`: the coupling daemon.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use calor::service::server::{serve, ServeConfig};
use calor::service::Limits;

/// Flags of `calor serve`.
#[derive(clap::Args)]
pub struct ServeArgs {
    /// Address to listen on (port 0: any free port; the address is printed).
    #[arg(long, default_value = "127.0.0.1:50051")]
    pub listen: String,
    /// File holding the bearer token clients must send (`authorization: Bearer <token>`).
    #[arg(long)]
    pub token_file: Option<PathBuf>,
    /// PEM certificate chain for TLS (with --tls-key).
    #[arg(long, requires = "tls_key")]
    pub tls_cert: Option<PathBuf>,
    /// PEM private key for TLS (with --tls-cert).
    #[arg(long, requires = "tls_cert")]
    pub tls_key: Option<PathBuf>,
    /// Most particles per domain [-] (≥ 1).
    #[arg(long, default_value_t = Limits::default().max_particles)]
    pub max_particles: usize,
    /// Most memory of all domains together [bytes] (≥ 1).
    #[arg(long, default_value_t = Limits::default().max_memory)]
    pub max_memory: u64,
    /// Largest gRPC message [bytes] (64 KiB to 2 GiB).
    #[arg(long, default_value_t = Limits::default().max_message)]
    pub max_message: usize,
    /// Most domains held at once [-] (≥ 1).
    #[arg(long, default_value_t = Limits::default().max_domains)]
    pub max_domains: usize,
    /// Most integrator steps one coupling step may take [-] (≥ 1).
    #[arg(long, default_value_t = Limits::default().max_substeps)]
    pub max_substeps: u64,
    /// Seconds the parts of a collective call (partitioned interfaces) wait
    /// for the last part before the call fails for all [s] (0.001 to 86400).
    #[arg(long, default_value_t = Limits::default().part_wait)]
    pub part_wait: f64,
    /// Snapshot folder: domains saved here on SIGTERM and restored (with their ids) on start.
    #[arg(long)]
    pub state_dir: Option<PathBuf>,
    /// With --state-dir: save a domain to `<id>.h5` after the first plain
    /// step or commit that ends S seconds after its last save, so that a
    /// killed daemon loses at most the steps since [s] (> 0; default: save at
    /// shutdown only).
    #[arg(long)]
    pub save_every: Option<f64>,
    /// Folder of batch results (`<dir>/<job>/result.h5`).
    #[arg(long, default_value = "calor-batch")]
    pub batch_dir: PathBuf,
    /// Serves Prometheus metrics at http://ADDR/metrics (port 0: any free
    /// port; the address is printed on the second line). The series are in
    /// docs/operations.md.
    #[arg(long, value_name = "ADDR")]
    pub metrics: Option<String>,
    /// Exports traces over OTLP/gRPC to this collector (`http://host:4317`):
    /// a span per call, joined to the caller's trace through its W3C
    /// `traceparent` metadata, and per step phase (docs/operations.md).
    #[arg(long, value_name = "ENDPOINT")]
    pub otlp: Option<String>,
    /// Seconds health reports NOT_SERVING before the server stops on SIGTERM [s] (≥ 0).
    #[arg(long, default_value_t = 1.0)]
    pub drain: f64,
}

fn read(path: &PathBuf, what: &str) -> Result<Vec<u8>> {
    std::fs::read(path).with_context(|| format!("reading the {what} {}", path.display()))
}

/// Runs the daemon until SIGTERM or Ctrl-C.
pub fn run(a: ServeArgs) -> Result<()> {
    let limits = Limits {
        max_particles: a.max_particles,
        max_memory: a.max_memory,
        max_message: a.max_message,
        max_domains: a.max_domains,
        max_substeps: a.max_substeps,
        part_wait: a.part_wait,
    };
    if !(1e-3..=86_400.0).contains(&limits.part_wait) {
        bail!("--part-wait {} is outside 0.001 to 86400 s", limits.part_wait);
    }
    if limits.max_particles == 0 || limits.max_memory == 0 || limits.max_domains == 0 || limits.max_substeps == 0 {
        bail!("--max-particles, --max-memory, --max-domains and --max-substeps must be at least 1");
    }
    if !(64 << 10..=2 << 30).contains(&limits.max_message) {
        bail!("--max-message {} is outside 65536 to 2147483648 bytes", limits.max_message);
    }
    if let Some(s) = a.save_every {
        if !(s.is_finite() && s > 0.0) {
            bail!("--save-every {s} is not a duration > 0 s");
        }
        if a.state_dir.is_none() {
            bail!("--save-every needs --state-dir (the folder the domains are saved to)");
        }
    }
    if !(a.drain.is_finite() && a.drain >= 0.0) {
        bail!("--drain {} is not a duration >= 0 s", a.drain);
    }
    let token = match &a.token_file {
        Some(p) => {
            let t = String::from_utf8(read(p, "token file")?).context("the token file is not UTF-8")?;
            let t = t.trim().to_string();
            if t.is_empty() {
                bail!("the token file {} is empty", p.display());
            }
            Some(t)
        }
        None => None,
    };
    let tls = match (&a.tls_cert, &a.tls_key) {
        (Some(c), Some(k)) => Some((read(c, "TLS certificate")?, read(k, "TLS key")?)),
        _ => None,
    };
    let metrics = match &a.metrics {
        Some(addr) => {
            Some(std::net::TcpListener::bind(addr).with_context(|| format!("--metrics: listening on {addr}"))?)
        }
        None => None,
    };
    let metrics_addr = metrics.as_ref().map(|l| l.local_addr()).transpose()?;
    let cfg = ServeConfig {
        token,
        tls,
        limits,
        state_dir: a.state_dir.map(|d| std::path::absolute(&d)).transpose()?,
        batch_dir: std::path::absolute(&a.batch_dir)?,
        base_dir: std::env::current_dir()?,
        drain: Duration::from_secs_f64(a.drain),
        save_every: a.save_every.map(Duration::from_secs_f64),
        metrics,
    };
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    rt.block_on(async move {
        if let Some(endpoint) = &a.otlp {
            tracing::info!(%endpoint, "exporting traces over OTLP");
        }
        let listener =
            tokio::net::TcpListener::bind(&a.listen).await.with_context(|| format!("listening on {}", a.listen))?;
        let addr = listener.local_addr()?;
        // The first line on stdout is the address (tests and scripts read it).
        println!("calor serve: listening on {addr}");
        if let Some(m) = metrics_addr {
            println!("calor serve: metrics on http://{m}/metrics");
            tracing::info!(addr = %m, "serving /metrics");
        }
        tracing::info!(%addr, tls = cfg.tls.is_some(), token = cfg.token.is_some(), "serving calor.v1");
        let shutdown = async {
            let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
                .expect("installing the SIGTERM handler");
            tokio::select! {
                _ = term.recv() => tracing::info!("SIGTERM"),
                _ = tokio::signal::ctrl_c() => tracing::info!("interrupt"),
            }
        };
        let saved = serve(cfg, listener, shutdown).await?;
        tracing::info!(saved, "stopped");
        Ok(())
    })
}
