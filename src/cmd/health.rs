//! `calor health`: asks a daemon's `grpc.health.v1` service whether it
//! serves, for container health checks, service managers and job scripts
//! that must wait for a daemon before they couple to it. Exit status 0 means
//! SERVING; anything else (not serving, unknown service, no answer in time)
//! is an error naming what was asked and what came back.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use tonic::transport::{Certificate, Channel, ClientTlsConfig, Endpoint};
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::health_client::HealthClient;
use tonic_health::pb::HealthCheckRequest;

/// Flags of `calor health`.
#[derive(clap::Args)]
pub struct HealthArgs {
    /// The daemon: `host:port` (plain text), or a URL, `https://host:port`
    /// with --tls-ca for TLS.
    #[arg(long, default_value = "127.0.0.1:50051")]
    pub address: String,
    /// The service asked about; "" asks about the whole server.
    #[arg(long, default_value = "calor.v1.CalorService")]
    pub service: String,
    /// PEM certificate (or authority) that the daemon's TLS certificate is checked against.
    #[arg(long)]
    pub tls_ca: Option<PathBuf>,
    /// Time allowed for one answer [s] (> 0).
    #[arg(long, default_value_t = 3.0)]
    pub timeout: f64,
    /// Asks again every 0.2 s until SERVING or this many seconds have passed [s] (≥ 0; 0 asks once).
    #[arg(long, default_value_t = 0.0)]
    pub wait: f64,
}

/// The URL of `address` (`host:port`, or a URL): https with a CA file.
pub(crate) fn url(address: &str, tls_ca: Option<&PathBuf>) -> String {
    if address.contains("://") {
        address.to_string()
    } else if tls_ca.is_some() {
        format!("https://{address}")
    } else {
        format!("http://{address}")
    }
}

/// A channel to the daemon at `url`, each call bounded by `timeout`.
pub(crate) async fn channel(url: &str, tls_ca: Option<&PathBuf>, timeout: Duration) -> Result<Channel> {
    let mut ep = Endpoint::from_shared(url.to_string())
        .with_context(|| format!("--address {url} is not an address"))?
        .connect_timeout(timeout)
        .timeout(timeout);
    if let Some(ca) = tls_ca {
        let pem = std::fs::read(ca).with_context(|| format!("reading --tls-ca {}", ca.display()))?;
        ep = ep.tls_config(ClientTlsConfig::new().ca_certificate(Certificate::from_pem(pem)))?;
    }
    ep.connect().await.with_context(|| format!("connecting to {url}"))
}

async fn ask(a: &HealthArgs, url: &str, timeout: Duration) -> Result<ServingStatus> {
    let channel = channel(url, a.tls_ca.as_ref(), timeout).await?;
    let reply = HealthClient::new(channel)
        .check(HealthCheckRequest { service: a.service.clone() })
        .await
        .with_context(|| format!("asking {url} about `{}`", a.service))?;
    Ok(ServingStatus::try_from(reply.into_inner().status).unwrap_or(ServingStatus::Unknown))
}

/// Exits with success when the daemon reports SERVING.
pub fn run(a: HealthArgs) -> Result<()> {
    if !(a.timeout.is_finite() && a.timeout > 0.0) {
        bail!("--timeout {} is not a duration > 0 s", a.timeout);
    }
    if !(a.wait.is_finite() && a.wait >= 0.0) {
        bail!("--wait {} is not a duration >= 0 s", a.wait);
    }
    let url = url(&a.address, a.tls_ca.as_ref());
    let timeout = Duration::from_secs_f64(a.timeout);
    let until = Instant::now() + Duration::from_secs_f64(a.wait);
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    rt.block_on(async {
        loop {
            let answer = ask(&a, &url, timeout).await;
            match answer {
                Ok(ServingStatus::Serving) => {
                    println!("{url}: `{}` SERVING", a.service);
                    return Ok(());
                }
                _ if Instant::now() < until => tokio::time::sleep(Duration::from_millis(200)).await,
                Ok(status) => bail!("{url}: `{}` is {}", a.service, status.as_str_name()),
                Err(e) => return Err(e),
            }
        }
    })
}
