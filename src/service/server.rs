//! The daemon: the Calor service with `grpc.health.v1` health checking,
//! server reflection (`grpc.reflection.v1` and `v1alpha`), optional bearer
//! token and TLS, message limits, and an orderly shutdown.
//!
//! Shutdown (SIGTERM or Ctrl-C): health turns NOT_SERVING and new work is
//! refused with UNAVAILABLE for the drain period, batch jobs are cancelled,
//! running steps finish (a step whose caller is gone is rolled back), then
//! the server stops; with a state folder every domain is snapshot (pending
//! tentative steps rolled back first) so that the next start restores them
//! under their ids.

use std::future::Future;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use tokio::net::TcpListener;
use tonic::service::interceptor::InterceptedService;
use tonic::transport::{Identity, Server, ServerTlsConfig};
use tonic::{Request, Status};

use super::batch::Batches;
use super::grpc::CalorService;
use super::layer::CallLayer;
use super::proto::calor_service_server::CalorServiceServer as CalorServer;
use super::registry::Registry;
use super::Limits;
use crate::error::{CalorError, Result};

/// How a daemon is set up.
#[derive(Debug)]
pub struct ServeConfig {
    /// Bearer token every Calor call must carry (`authorization: Bearer <token>`);
    /// health and reflection stay open.
    pub token: Option<String>,
    /// PEM certificate chain and private key for TLS.
    pub tls: Option<(Vec<u8>, Vec<u8>)>,
    /// Limits.
    pub limits: Limits,
    /// Snapshot folder: restore at start, save at shutdown, SnapshotDomain/RestoreDomain.
    pub state_dir: Option<PathBuf>,
    /// Batch results go to `batch_dir/<job>/`.
    pub batch_dir: PathBuf,
    /// Scene file references resolve against this folder.
    pub base_dir: PathBuf,
    /// Time health reports NOT_SERVING before the server stops \[s\]. Default 1; range ≥ 0.
    pub drain: Duration,
    /// With `state_dir`: a domain is saved to `<id>.h5` after the first plain
    /// step or commit that ends this long after its last save \[s\]. Default
    /// none (saved at shutdown only); range > 0.
    pub save_every: Option<Duration>,
    /// Where `/metrics` is served (Prometheus' text exposition,
    /// `docs/operations.md`); none: not served.
    pub metrics: Option<std::net::TcpListener>,
}

impl Default for ServeConfig {
    fn default() -> Self {
        ServeConfig {
            token: None,
            tls: None,
            limits: Limits::default(),
            state_dir: None,
            batch_dir: PathBuf::from("calor-batch"),
            base_dir: PathBuf::from("."),
            drain: Duration::from_secs(1),
            save_every: None,
            metrics: None,
        }
    }
}

/// Compares in time independent of where the first difference is.
fn same(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// The token check (a pass-through without a token).
#[derive(Clone)]
struct Auth(Option<Arc<str>>);

impl tonic::service::Interceptor for Auth {
    fn call(&mut self, r: Request<()>) -> std::result::Result<Request<()>, Status> {
        let Some(token) = &self.0 else { return Ok(r) };
        let given = r.metadata().get("authorization").and_then(|v| v.to_str().ok()).unwrap_or("");
        match given.strip_prefix("Bearer ") {
            Some(t) if same(t.as_bytes(), token.as_bytes()) => Ok(r),
            Some(_) => Err(Status::unauthenticated("wrong bearer token")),
            None => Err(Status::unauthenticated("missing `authorization: Bearer <token>` metadata")),
        }
    }
}

fn startup(reason: String) -> CalorError {
    CalorError::Unavailable { reason }
}

/// Serves on `listener` until `shutdown` resolves, then shuts down as the
/// module docs say. Answers the number of domains saved to the state folder.
pub async fn serve(cfg: ServeConfig, listener: TcpListener, shutdown: impl Future<Output = ()>) -> Result<usize> {
    let mut registry = Registry::new(cfg.limits.clone(), cfg.state_dir.clone(), cfg.base_dir.clone());
    registry.save_every = cfg.save_every.filter(|_| cfg.state_dir.is_some());
    let registry = Arc::new(registry);
    if let Some(dir) = &cfg.state_dir {
        std::fs::create_dir_all(dir).map_err(|source| CalorError::Io { path: dir.clone(), source })?;
        let r = registry.clone();
        let ids = tokio::task::spawn_blocking(move || r.load_all()).await.map_err(|e| startup(e.to_string()))??;
        if !ids.is_empty() {
            tracing::info!(count = ids.len(), ?ids, "domains restored from the state folder");
        }
    }
    let batches = Arc::new(Batches::new(cfg.batch_dir.clone()));
    let (metrics_stop, metrics_stopped) = tokio::sync::oneshot::channel::<()>();
    if let Some(l) = cfg.metrics {
        let l = l
            .set_nonblocking(true)
            .and_then(|()| TcpListener::from_std(l))
            .map_err(|e| startup(format!("metrics listener: {e}")))?;
        let (r, b) = (registry.clone(), batches.clone());
        let page = Arc::new(move || r.metrics.render(&r.list(), &b));
        tokio::spawn(super::metrics::serve_http(l, page, async {
            let _ = metrics_stopped.await;
        }));
    }
    let svc = CalorService { registry: registry.clone(), batches: batches.clone() };
    let calor = CalorServer::new(svc)
        .max_decoding_message_size(cfg.limits.max_message)
        .max_encoding_message_size(cfg.limits.max_message);
    let calor = InterceptedService::new(calor, Auth(cfg.token.as_deref().map(Arc::from)));

    let (health, health_svc) = tonic_health::server::health_reporter();
    health.set_serving::<CalorServer<CalorService>>().await;
    let reflection = |b: tonic_reflection::server::Builder<'static>| {
        b.register_encoded_file_descriptor_set(super::proto::FILE_DESCRIPTOR_SET)
            .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
    };
    let refl_v1 = reflection(tonic_reflection::server::Builder::configure())
        .build_v1()
        .map_err(|e| startup(format!("reflection: {e}")))?;
    let refl_v1alpha = reflection(tonic_reflection::server::Builder::configure())
        .build_v1alpha()
        .map_err(|e| startup(format!("reflection: {e}")))?;

    let mut builder = Server::builder().layer(CallLayer { metrics: registry.metrics.clone() });
    if let Some((cert, key)) = &cfg.tls {
        builder = builder
            .tls_config(ServerTlsConfig::new().identity(Identity::from_pem(cert, key)))
            .map_err(|e| startup(format!("TLS: {e}")))?;
    }
    let drain = cfg.drain;
    let (reg2, bat2, health2) = (registry.clone(), batches.clone(), health.clone());
    let stop = async move {
        shutdown.await;
        tracing::info!("shutting down: health NOT_SERVING, new work refused");
        health2.set_not_serving::<CalorServer<CalorService>>().await;
        health2.set_service_status("", tonic_health::ServingStatus::NotServing).await;
        reg2.close();
        bat2.cancel_all();
        tokio::time::sleep(drain).await;
    };
    // TCP_NODELAY: without it a small response waits for the peer's delayed ACK (≈ 40 ms).
    let incoming = tonic::transport::server::TcpIncoming::from(listener).with_nodelay(Some(true));
    builder
        .add_service(health_svc)
        .add_service(refl_v1)
        .add_service(refl_v1alpha)
        .add_service(calor)
        .serve_with_incoming_shutdown(incoming, stop)
        .await
        .map_err(|e| startup(format!("server: {e}")))?;
    // Batch threads stop at their next stop; give them a moment to close their files.
    for _ in 0..100 {
        if batches.running() == 0 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let _ = metrics_stop.send(());
    if cfg.state_dir.is_some() {
        let r = registry.clone();
        let n = tokio::task::spawn_blocking(move || r.save_all()).await.map_err(|e| startup(e.to_string()))??;
        tracing::info!(count = n, "domains saved to the state folder");
        return Ok(n);
    }
    Ok(0)
}
