//! The coupling round trip: the time of one coupling step through the real
//! service on loopback, split into transport and the daemon's own work, for
//! interfaces of a given number of faces.

use std::time::{Duration, Instant};

use prost::Message;
use serde::Serialize;

use calor::error::{CalorError, Result};
use calor::scene::{BackendKind, Precision};
use calor::service::proto::{self, calor_service_client::CalorServiceClient as CalorClient};
use calor::service::server::{serve, ServeConfig};

/// One interface size's figures (medians over the repeats) \[s\].
#[derive(Debug, Clone, Serialize)]
pub struct CouplingRow {
    /// Backend of the domain: `cpu` or `gpu`.
    pub backend: String,
    /// Precision of the domain: `f32` or `f64`.
    pub precision: String,
    /// Interface faces (one per surface element of the coupled face).
    pub faces: usize,
    /// Parts the interface is registered and stepped in, each on its own
    /// connection (1: a whole, unpartitioned interface) [-].
    pub parts: usize,
    /// Particles of the wall.
    pub particles: u64,
    /// Encoded step request \[bytes\].
    pub request_bytes: usize,
    /// Encoded step response \[bytes\].
    pub response_bytes: usize,
    /// Steps timed.
    pub repeats: usize,
    /// Client-side round trip \[s\].
    pub round_trip: f64,
    /// Fastest round trip \[s\].
    pub round_trip_min: f64,
    /// The daemon's time in the verb \[s\].
    pub server: f64,
    /// Of which the solver's advance \[s\].
    pub compute: f64,
    /// round trip − server: encoding, decoding, socket, scheduling \[s\].
    pub transport: f64,
    /// Device→host bytes per coupling step, counted by the backend (largest
    /// over the repeats; 0 on the CPU) \[bytes\].
    pub readback_bytes: u64,
    /// The other clients timed on the same domain after the Rust client.
    pub clients: Vec<ClientRow>,
    /// With `--otlp`: the round trip of the steps taken, alternately with
    /// the others, while the daemon's spans were exported (median) \[s\];
    /// `round_trip` is then the other steps'.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub round_trip_traced: Option<f64>,
}

/// Another client's figures on the same domain (medians over its repeats) \[s\].
#[derive(Debug, Clone, Serialize)]
pub struct ClientRow {
    /// The client's name (`--client NAME=...`).
    pub name: String,
    /// Its round trip \[s\].
    pub round_trip: f64,
    /// Its fastest round trip \[s\].
    pub round_trip_min: f64,
    /// The daemon's time in its steps \[s\].
    pub server: f64,
    /// Round trip − the daemon's time, per step: the client's encoding,
    /// decoding and transport \[s\].
    pub transport: f64,
}

/// A client program timed on the bench's domains (`--client NAME=COMMAND`).
#[derive(Debug, Clone)]
pub struct ExternalClient {
    /// Its name in the table.
    pub name: String,
    /// The program and its first arguments (split on whitespace).
    pub command: Vec<String>,
}

impl ExternalClient {
    /// `NAME=COMMAND`.
    pub fn parse(s: &str) -> Result<ExternalClient> {
        let bad =
            |reason: &str| CalorError::InvalidArgument { field: "--client".into(), reason: format!("`{s}`: {reason}") };
        let (name, cmd) = s.split_once('=').ok_or_else(|| bad("give NAME=COMMAND"))?;
        let command: Vec<String> = cmd.split_whitespace().map(str::to_string).collect();
        if name.is_empty() || command.is_empty() {
            return Err(bad("give NAME=COMMAND, both non-empty"));
        }
        Ok(ExternalClient { name: name.to_string(), command })
    }

    /// Runs `COMMAND ADDR DOMAIN_ID BOUNDARY REPEATS` and reads its figures.
    fn time(&self, addr: &str, domain: &str, boundary: &str, repeats: usize) -> Result<ClientRow> {
        let out = std::process::Command::new(&self.command[0])
            .args(&self.command[1..])
            .args([addr, domain, boundary, &repeats.to_string()])
            .output()
            .map_err(|e| err(format!("running {}: {e}", self.command[0])))?;
        let text = String::from_utf8_lossy(&out.stdout);
        if !out.status.success() {
            return Err(err(format!(
                "client {} failed ({}): {}{}",
                self.name,
                out.status,
                text,
                String::from_utf8_lossy(&out.stderr)
            )));
        }
        let field = |key: &str| -> Result<f64> {
            text.split_whitespace()
                .find_map(|w| w.strip_prefix(key)?.strip_prefix('=')?.parse::<f64>().ok())
                .map(|ms| 1e-3 * ms)
                .ok_or_else(|| err(format!("client {} printed no {key}=: {text}", self.name)))
        };
        Ok(ClientRow {
            name: self.name.clone(),
            round_trip: field("round_trip_ms")?,
            round_trip_min: field("min_ms")?,
            server: field("server_ms")?,
            transport: field("transport_ms")?,
        })
    }
}

/// A steel plate whose `z+` face (coupled) has about `faces` elements, 3 particles deep.
pub fn plate_scene(faces: usize, backend: BackendKind, precision: Precision) -> String {
    let n = (faces as f64).sqrt().round().max(1.0) as usize;
    let dx = 1e-3;
    let l = n as f64 * dx;
    format!(
        r#"
[numerics]
spacing = {dx}
backend = "{backend}"
precision = "{precision}"
[[material]]
name = "steel"
density = 7800.0
specific_heat = 500.0
conductivity = 20.0
[[body]]
name = "plate"
material = "steel"
shape = {{ type = "box", min = [0.0, 0.0, 0.0], max = [{l}, {l}, {t}] }}
initial_temperature = 300.0
[[boundary]]
name = "wall"
body = "plate"
faces = ["z+"]
type = "coupled"
"#,
        t = 3.0 * dx
    )
}

fn err(e: impl std::fmt::Display) -> CalorError {
    CalorError::Unavailable { reason: format!("coupling bench: {e}") }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Times `repeats` collective plain steps of the interface of `faces`
/// (points `centres`, `areas`) registered in `p` contiguous parts, each
/// part on its own connection: per step, from sending every part to the
/// last answer. Answers (round trips, the daemon's times, solve times) [s].
async fn time_parts(
    url: &str,
    id: &str,
    centres: &[f64],
    areas: &[f64],
    p: usize,
    dt: f64,
    repeats: usize,
) -> Result<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    let n = areas.len();
    let range = |k: usize| k * n / p..(k + 1) * n / p;
    let mut clients = Vec::new();
    for _ in 0..p {
        clients.push(CalorClient::connect(url.to_string()).await.map_err(err)?.max_decoding_message_size(1 << 30));
    }
    let part = |k: usize| Some(proto::Part { index: k as u32, count: p as u32 });
    let mut calls = Vec::new();
    for (k, c) in clients.iter().enumerate() {
        let mut c = c.clone();
        let r = range(k);
        let req = proto::RegisterInterfaceRequest {
            domain_id: id.into(),
            boundary: "wall".into(),
            centres: centres[3 * r.start..3 * r.end].to_vec(),
            areas: areas[r].to_vec(),
            part: part(k),
            ..Default::default()
        };
        calls.push(tokio::spawn(async move { c.register_interface(req).await }));
    }
    for c in calls {
        c.await.map_err(err)?.map_err(err)?;
    }
    let (mut rtt, mut server, mut compute) = (Vec::new(), Vec::new(), Vec::new());
    for s in 0..repeats + 1 {
        let t = Instant::now();
        let mut calls = Vec::new();
        for (k, c) in clients.iter().enumerate() {
            let mut c = c.clone();
            let req = proto::StepRequest {
                domain_id: id.into(),
                dt,
                loads: vec![proto::InterfaceLoad {
                    interface: "wall".into(),
                    values: Some(proto::interface_load::Values::Flux(proto::FluxValues {
                        q: range(k).map(|f| 1e4 + (f + s) as f64).collect(),
                    })),
                }],
                request_id: format!("bench-{p}-{s}"),
                part: part(k),
                ..Default::default()
            };
            calls.push(tokio::spawn(async move { c.step(req).await }));
        }
        let mut first = None;
        for c in calls {
            let out = c.await.map_err(err)?.map_err(err)?.into_inner();
            first.get_or_insert(out);
        }
        let dt = t.elapsed().as_secs_f64();
        let out = first.unwrap_or_default();
        if s > 0 {
            rtt.push(dt);
            server.push(out.server_seconds);
            compute.push(out.compute_seconds);
        }
    }
    Ok((rtt, server, compute))
}

/// Serves a daemon on a loopback port inside this process and times
/// `repeats` plain coupling steps (one explicit step each: the protocol's
/// overhead, not the solver's, is what this measures) per interface size,
/// backend, precision and part count (`parts`: 1 is the whole interface
/// from one client; P > 1 the collective step of P parts, each on its own
/// connection, timed from sending every part to the last answer).
pub fn round_trip(
    sizes: &[usize],
    parts: &[usize],
    configs: &[(BackendKind, Precision)],
    repeats: usize,
    clients: &[ExternalClient],
    exporting: Option<&std::sync::atomic::AtomicBool>,
    mut log: impl FnMut(&CouplingRow),
) -> Result<Vec<CouplingRow>> {
    on_loopback(|addr| async move {
        let mut c = CalorClient::connect(format!("http://{addr}"))
            .await
            .map_err(err)?
            .max_decoding_message_size(1 << 30)
            .max_encoding_message_size(1 << 30);
        let mut rows = Vec::new();
        for (&n, &(backend, precision)) in sizes.iter().flat_map(|n| configs.iter().map(move |c| (n, c))) {
            let created = c
                .create_domain(proto::CreateDomainRequest {
                    scene_toml: plate_scene(n, backend, precision),
                    ..Default::default()
                })
                .await
                .map_err(err)?
                .into_inner();
            let info = created.domain.unwrap_or_default();
            let b = &created.boundaries[0];
            let faces = b.areas.len();
            c.register_interface(proto::RegisterInterfaceRequest {
                domain_id: info.domain_id.clone(),
                boundary: "wall".into(),
                centres: b.points.clone(),
                areas: b.areas.clone(),
                ..Default::default()
            })
            .await
            .map_err(err)?;
            let req = |k: usize| proto::StepRequest {
                domain_id: info.domain_id.clone(),
                dt: info.time_step,
                tentative: false,
                loads: vec![proto::InterfaceLoad {
                    interface: "wall".into(),
                    values: Some(proto::interface_load::Values::Flux(proto::FluxValues {
                        q: (0..faces).map(|f| 1e4 + (f + k) as f64).collect(),
                    })),
                }],
                ..Default::default()
            };
            let (mut rtt, mut server, mut compute) = (Vec::new(), Vec::new(), Vec::new());
            let (mut request_bytes, mut response_bytes, mut readback_bytes) = (0, 0, 0);
            let mut traced = Vec::new();
            // With the exporter, every other step exports its spans.
            let steps = if exporting.is_some() { 2 * repeats } else { repeats };
            for k in 0..steps + 1 {
                let on = exporting.is_some() && k % 2 == 0 && k > 0;
                if let Some(flag) = exporting {
                    flag.store(on, std::sync::atomic::Ordering::Relaxed);
                }
                let r = req(k);
                request_bytes = r.encoded_len();
                let t = Instant::now();
                let out = c.step(r).await.map_err(err)?.into_inner();
                let dt = t.elapsed().as_secs_f64();
                response_bytes = out.encoded_len();
                if on {
                    traced.push(dt);
                } else if k > 0 {
                    // The first step is a warm-up (wall stencils are built on first use).
                    rtt.push(dt);
                    server.push(out.server_seconds);
                    compute.push(out.compute_seconds);
                    readback_bytes = readback_bytes.max(out.readback_bytes);
                }
            }
            if let Some(flag) = exporting {
                flag.store(false, std::sync::atomic::Ordering::Relaxed);
            }
            let mut extra = Vec::new();
            for &p in parts.iter().filter(|&&p| p > 1) {
                let url = format!("http://{addr}");
                let (rtt, server, compute) =
                    time_parts(&url, &info.domain_id, &b.points, &b.areas, p, info.time_step, repeats).await?;
                extra.push((p, rtt, server, compute));
            }
            let mut others = Vec::new();
            for x in clients {
                let (x, a, id) = (x.clone(), addr.to_string(), info.domain_id.clone());
                // A blocking wait for the child process, off the runtime the daemon serves on.
                let row =
                    tokio::task::spawn_blocking(move || x.time(&a, &id, "wall", repeats)).await.map_err(err)??;
                others.push(row);
            }
            c.delete_domain(proto::DeleteDomainRequest { domain_id: info.domain_id }).await.map_err(err)?;
            let transport: Vec<f64> = rtt.iter().zip(&server).map(|(r, s)| r - s).collect();
            let row = CouplingRow {
                backend: if info.backend == proto::Backend::Gpu as i32 { "gpu" } else { "cpu" }.into(),
                precision: precision.to_string(),
                faces,
                parts: 1,
                particles: info.particles,
                request_bytes,
                response_bytes,
                repeats,
                round_trip_min: rtt.iter().copied().fold(f64::INFINITY, f64::min),
                round_trip: median(rtt),
                server: median(server),
                compute: median(compute),
                transport: median(transport),
                readback_bytes,
                clients: others,
                round_trip_traced: (!traced.is_empty()).then(|| median(traced)),
            };
            if parts.contains(&1) {
                log(&row);
                rows.push(row.clone());
            }
            for (p, rtt, server, compute) in extra {
                let transport: Vec<f64> = rtt.iter().zip(&server).map(|(r, s)| r - s).collect();
                let r = CouplingRow {
                    parts: p,
                    request_bytes: row.request_bytes / p,
                    response_bytes: row.response_bytes / p,
                    round_trip_min: rtt.iter().copied().fold(f64::INFINITY, f64::min),
                    round_trip: median(rtt),
                    server: median(server),
                    compute: median(compute),
                    transport: median(transport),
                    clients: Vec::new(),
                    round_trip_traced: None,
                    ..row.clone()
                };
                log(&r);
                rows.push(r);
            }
        }
        Ok(rows)
    })
}

/// Runs `body` on a runtime of its own with the address of a daemon served
/// in this process on a loopback port; the daemon stops once `body` is done.
pub fn on_loopback<T, F>(body: impl FnOnce(std::net::SocketAddr) -> F) -> Result<T>
where
    F: std::future::Future<Output = Result<T>>,
{
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().map_err(err)?;
    rt.block_on(async {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.map_err(err)?;
        let addr = listener.local_addr().map_err(err)?;
        let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
        let cfg = ServeConfig { drain: Duration::ZERO, ..Default::default() };
        let server = tokio::spawn(serve(cfg, listener, async {
            let _ = stop_rx.await;
        }));
        let out = body(addr).await;
        let _ = stop_tx.send(());
        let stopped = server.await.map_err(err)?;
        let out = out?;
        stopped?;
        Ok(out)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_client_is_name_equals_command() {
        let c = ExternalClient::parse("python=python3 round_trip.py").unwrap();
        assert_eq!((c.name.as_str(), c.command.len()), ("python", 2));
        for bad in ["python", "=cmd", "name=", "name=  "] {
            let e = ExternalClient::parse(bad).unwrap_err();
            assert!(e.to_string().contains("--client"), "{bad}: {e}");
        }
    }

    #[test]
    fn a_client_s_figures_are_read_from_its_output_and_its_failure_reported() {
        // `echo` prints the figures it is given, then the four arguments the bench appends.
        let c = ExternalClient::parse("c=echo round_trip_ms=2 min_ms=1.5 server_ms=1 transport_ms=0.5").unwrap();
        let r = c.time("127.0.0.1:1", "d1", "wall", 5).unwrap();
        assert_eq!((r.round_trip, r.round_trip_min, r.server, r.transport), (2e-3, 1.5e-3, 1e-3, 0.5e-3));
        let silent = ExternalClient::parse("c=echo nothing").unwrap();
        assert!(silent.time("a", "d", "wall", 1).unwrap_err().to_string().contains("round_trip_ms"));
        let failing = ExternalClient::parse("c=false").unwrap();
        assert!(failing.time("a", "d", "wall", 1).unwrap_err().to_string().contains("failed"));
    }
}
