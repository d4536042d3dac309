//! The daemon's Prometheus metrics: what `calor serve --metrics ADDR`
//! serves at `/metrics` (OpenMetrics text exposition, which Prometheus
//! scrapes; `docs/operations.md` lists every series).
//!
//! Names follow Prometheus' conventions: base units in the name
//! (`_seconds`, `_bytes`), `_total` on counters, `calor_` first.
//!
//! Cardinality: the `domain` label takes a live domain's id, at most
//! `--max-domains` of them (default 64); a deleted domain's series are
//! removed with it. `interface` takes the coupled boundaries of a domain's
//! scene. `method` takes the services' methods (about 40; an unknown path is
//! `unknown`) and `code` the 17 gRPC codes; `job` a batch run held by the
//! daemon. Histograms have the 24 buckets of [`latency_buckets`].

use std::collections::HashSet;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use prometheus_client::encoding::EncodeLabelSet;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::Histogram;
use prometheus_client::registry::{Registry as Encoder, Unit};

use super::batch::{Batches, RunState};
use super::registry::DomainSummary;
use crate::coupling::session::StepOutput;

/// Bucket bounds of every duration histogram \[s\]: 10 µs doubling to 84 s
/// (24 buckets), from a small interface's round trip on loopback to a
/// large implicit step.
fn latency_buckets() -> Histogram {
    Histogram::new(prometheus_client::metrics::histogram::exponential_buckets(1e-5, 2.0, 24))
}

type Histograms<L> = Family<L, Histogram, fn() -> Histogram>;
type FloatGauge = Gauge<f64, std::sync::atomic::AtomicU64>;

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct DomainLabel {
    domain: String,
}

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct PhaseLabels {
    domain: String,
    /// `wait` (for the domain's lock and, collectively, for the other parts),
    /// `solve` (loads, integration, walls), `transport` (decoding, encoding
    /// and sending the messages, as the daemon sees them).
    phase: &'static str,
}

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct InterfaceLabels {
    domain: String,
    interface: String,
}

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct RpcLabels {
    method: String,
    code: &'static str,
}

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct MethodLabel {
    method: String,
}

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct OpLabel {
    /// `write` (SnapshotDomain, periodic and shutdown saves) or `read`
    /// (RestoreDomain, the state folder at start).
    op: &'static str,
}

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct StateLabel {
    state: &'static str,
}

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct JobLabel {
    job: String,
}

/// The gRPC status code names, by number (`google.rpc.Code`).
const CODES: [&str; 17] = [
    "OK",
    "CANCELLED",
    "UNKNOWN",
    "INVALID_ARGUMENT",
    "DEADLINE_EXCEEDED",
    "NOT_FOUND",
    "ALREADY_EXISTS",
    "PERMISSION_DENIED",
    "RESOURCE_EXHAUSTED",
    "FAILED_PRECONDITION",
    "ABORTED",
    "OUT_OF_RANGE",
    "UNIMPLEMENTED",
    "INTERNAL",
    "UNAVAILABLE",
    "DATA_LOSS",
    "UNAUTHENTICATED",
];

/// The metrics of one daemon.
pub(crate) struct Metrics {
    encoder: Encoder,
    /// Method paths that get their own label (`/package.Service/Method`).
    methods: HashSet<String>,
    step_seconds: Histograms<PhaseLabels>,
    steps: Family<DomainLabel, Counter>,
    iterations: Family<DomainLabel, Counter>,
    integrator_steps: Family<DomainLabel, Counter>,
    cg_iterations: Family<DomainLabel, Counter>,
    rkl2_stages: Family<DomainLabel, Counter>,
    residual: Family<InterfaceLabels, FloatGauge>,
    /// The interfaces each domain has a residual series of.
    interfaces: Mutex<std::collections::HashMap<String, HashSet<String>>>,
    in_flight: Family<DomainLabel, Gauge>,
    rpcs: Family<RpcLabels, Counter>,
    rpc_seconds: Histograms<MethodLabel>,
    snapshot_seconds: Histograms<OpLabel>,
    snapshot_bytes: Family<OpLabel, Counter>,
    domains: Gauge,
    particles: Family<DomainLabel, Gauge>,
    memory: Family<DomainLabel, Gauge>,
    energy_error: Family<DomainLabel, FloatGauge>,
    sim_time: Family<DomainLabel, FloatGauge>,
    pending: Family<DomainLabel, Gauge>,
    runs: Family<StateLabel, Gauge>,
    run_progress: Family<JobLabel, FloatGauge>,
    /// Serialises a scrape's refresh and encoding.
    scrape: Mutex<()>,
}

impl Metrics {
    /// Registers every series (help texts are what `/metrics` shows).
    pub(crate) fn new() -> Metrics {
        let mut r = Encoder::default();
        let m = Metrics {
            encoder: Encoder::default(),
            methods: method_paths(),
            step_seconds: Histograms::new_with_constructor(latency_buckets),
            steps: Family::default(),
            iterations: Family::default(),
            integrator_steps: Family::default(),
            cg_iterations: Family::default(),
            rkl2_stages: Family::default(),
            residual: Family::default(),
            interfaces: Mutex::default(),
            in_flight: Family::default(),
            rpcs: Family::default(),
            rpc_seconds: Histograms::new_with_constructor(latency_buckets),
            snapshot_seconds: Histograms::new_with_constructor(latency_buckets),
            snapshot_bytes: Family::default(),
            domains: Gauge::default(),
            particles: Family::default(),
            memory: Family::default(),
            energy_error: Family::default(),
            sim_time: Family::default(),
            pending: Family::default(),
            runs: Family::default(),
            run_progress: Family::default(),
            scrape: Mutex::new(()),
        };
        r.register_with_unit(
            "calor_step_duration",
            "Coupling step (Step) latency by phase: wait (the domain's lock, the other parts), solve, transport",
            Unit::Seconds,
            m.step_seconds.clone(),
        );
        r.register("calor_steps", "Coupling steps answered (replays not counted)", m.steps.clone());
        r.register("calor_coupling_iterations", "Tentative steps (coupling iterations) answered", m.iterations.clone());
        r.register("calor_integrator_steps", "Integrator steps the coupling steps took", m.integrator_steps.clone());
        r.register(
            "calor_cg_iterations",
            "Conjugate-gradient iterations of the implicit steps",
            m.cg_iterations.clone(),
        );
        r.register("calor_rkl2_stages", "RKL2 stages of the super-time-steps", m.rkl2_stages.clone());
        r.register_with_unit(
            "calor_interface_residual",
            "An accelerated interface's last iteration residual, max |x~ - x| over its faces",
            Unit::Other("kelvin".into()),
            m.residual.clone(),
        );
        r.register(
            "calor_steps_in_flight",
            "Step calls on a domain not yet answered (waiting or solving)",
            m.in_flight.clone(),
        );
        r.register("calor_rpcs", "Calls answered, by method and gRPC status code", m.rpcs.clone());
        r.register_with_unit(
            "calor_rpc_duration",
            "Call latency, request received to response sent",
            Unit::Seconds,
            m.rpc_seconds.clone(),
        );
        r.register_with_unit(
            "calor_snapshot_duration",
            "Snapshot writes and reads",
            Unit::Seconds,
            m.snapshot_seconds.clone(),
        );
        r.register_with_unit(
            "calor_snapshot",
            "Snapshot bytes written and read",
            Unit::Bytes,
            m.snapshot_bytes.clone(),
        );
        r.register("calor_domains", "Domains held", m.domains.clone());
        r.register("calor_particles", "A domain's particles", m.particles.clone());
        r.register_with_unit(
            "calor_memory",
            "A domain's memory, backend and host (what --max-memory bounds)",
            Unit::Bytes,
            m.memory.clone(),
        );
        r.register_with_unit(
            "calor_energy_balance_error",
            "A domain's relative energy balance error since t = 0 as of its last step, |dE - Q| / max(|dE|, |Q|)",
            Unit::Other("ratio".into()),
            m.energy_error.clone(),
        );
        r.register_with_unit("calor_simulated_time", "A domain's time", Unit::Seconds, m.sim_time.clone());
        r.register(
            "calor_pending_steps",
            "1 while a domain's tentative step awaits commit or rollback",
            m.pending.clone(),
        );
        r.register("calor_batch_runs", "Batch runs held, by state", m.runs.clone());
        r.register_with_unit(
            "calor_batch_progress",
            "A batch run's simulated time over its end time",
            Unit::Other("ratio".into()),
            m.run_progress.clone(),
        );
        Metrics { encoder: r, ..m }
    }

    fn method(&self, path: &str) -> String {
        if self.methods.contains(path) {
            path.trim_start_matches('/').to_string()
        } else {
            "unknown".into()
        }
    }

    /// A call answered: its method path, gRPC status code and duration.
    pub(crate) fn rpc(&self, path: &str, code: u32, took: Duration) {
        let method = self.method(path);
        let code = CODES.get(code as usize).copied().unwrap_or("UNKNOWN");
        self.rpcs.get_or_create(&RpcLabels { method: method.clone(), code }).inc();
        self.rpc_seconds.get_or_create(&MethodLabel { method }).observe(took.as_secs_f64());
    }

    /// A step call answered: `called` is the registry's whole call, the
    /// domain's lock and the other parts awaited (`wait`) and the session's
    /// own work, `solve` \[s\] (the step's `server_seconds`).
    pub(crate) fn phases(&self, domain: &str, solve: f64, called: Duration) {
        let phase = |phase| PhaseLabels { domain: domain.to_string(), phase };
        let solve = solve.clamp(0.0, called.as_secs_f64());
        self.step_seconds.get_or_create(&phase("solve")).observe(solve);
        self.step_seconds.get_or_create(&phase("wait")).observe(called.as_secs_f64() - solve);
    }

    /// A step call begins on `domain`: counted in flight until the guard drops.
    pub(crate) fn begin(self: &Arc<Self>, domain: &str) -> InFlight {
        let d = DomainLabel { domain: domain.to_string() };
        self.in_flight.get_or_create(&d).inc();
        InFlight { metrics: self.clone(), domain: d }
    }

    /// A step taken (once, however many parts asked for it): its counts.
    pub(crate) fn stepped(&self, domain: &str, out: &StepOutput) {
        let d = DomainLabel { domain: domain.to_string() };
        if out.replayed {
            return;
        }
        self.steps.get_or_create(&d).inc();
        if out.tentative {
            self.iterations.get_or_create(&d).inc();
        }
        self.integrator_steps.get_or_create(&d).inc_by(out.substeps);
        self.cg_iterations.get_or_create(&d).inc_by(out.cg_iterations);
        self.rkl2_stages.get_or_create(&d).inc_by(out.rkl2_stages);
        if !out.convergence.is_empty() {
            let mut held = self.interfaces.lock().unwrap_or_else(|p| p.into_inner());
            held.entry(domain.to_string()).or_default().extend(out.convergence.iter().map(|(n, _)| n.clone()));
        }
        for (name, c) in &out.convergence {
            self.residual
                .get_or_create(&InterfaceLabels { domain: domain.into(), interface: name.clone() })
                .set(c.residual);
        }
    }

    /// A step call's share outside the core: decoding, converting,
    /// encoding and sending (the call as the layer saw it, less the
    /// registry's call).
    pub(crate) fn transport(&self, domain: &str, took: Duration) {
        let phase = PhaseLabels { domain: domain.to_string(), phase: "transport" };
        self.step_seconds.get_or_create(&phase).observe(took.as_secs_f64());
    }

    /// A snapshot written or read: its duration and the file's size.
    pub(crate) fn snapshot(&self, write: bool, took: Duration, bytes: u64) {
        let op = OpLabel { op: if write { "write" } else { "read" } };
        self.snapshot_seconds.get_or_create(&op).observe(took.as_secs_f64());
        self.snapshot_bytes.get_or_create(&op).inc_by(bytes);
    }

    /// A domain deleted: its series go with it.
    pub(crate) fn forget(&self, domain: &str) {
        let d = DomainLabel { domain: domain.to_string() };
        for f in [&self.steps, &self.iterations, &self.integrator_steps, &self.cg_iterations, &self.rkl2_stages] {
            f.remove(&d);
        }
        self.in_flight.remove(&d);
        for phase in ["wait", "solve", "transport"] {
            self.step_seconds.remove(&PhaseLabels { domain: domain.to_string(), phase });
        }
        let interfaces = self.interfaces.lock().unwrap_or_else(|p| p.into_inner()).remove(domain).unwrap_or_default();
        for interface in interfaces {
            self.residual.remove(&InterfaceLabels { domain: domain.to_string(), interface });
        }
    }

    /// The page `/metrics` serves: the state-derived gauges read from the
    /// live domains and runs, then every series encoded.
    pub(crate) fn render(&self, domains: &[DomainSummary], batches: &Batches) -> String {
        let _g = self.scrape.lock().unwrap_or_else(|p| p.into_inner());
        self.domains.set(domains.len() as i64);
        for f in [&self.particles, &self.memory, &self.pending] {
            f.clear();
        }
        self.sim_time.clear();
        self.energy_error.clear();
        for s in domains {
            let d = DomainLabel { domain: s.id.clone() };
            self.particles.get_or_create(&d).set(s.particles as i64);
            self.memory.get_or_create(&d).set(s.total_bytes() as i64);
            self.pending.get_or_create(&d).set(s.pending as i64);
            self.sim_time.get_or_create(&d).set(s.time);
            self.energy_error.get_or_create(&d).set(s.energy_error);
        }
        self.runs.clear();
        self.run_progress.clear();
        for state in ["running", "succeeded", "failed", "cancelled"] {
            self.runs.get_or_create(&StateLabel { state }).set(0);
        }
        let (records, _) = batches.list("", usize::MAX);
        for r in records {
            let state = match r.state {
                RunState::Running => "running",
                RunState::Succeeded => "succeeded",
                RunState::Failed => "failed",
                RunState::Cancelled => "cancelled",
            };
            self.runs.get_or_create(&StateLabel { state }).inc();
            let p = &r.progress;
            let ratio = if p.end_time > 0.0 { (p.time / p.end_time).clamp(0.0, 1.0) } else { 0.0 };
            self.run_progress.get_or_create(&JobLabel { job: r.name }).set(ratio);
        }
        let mut text = String::new();
        prometheus_client::encoding::text::encode(&mut text, &self.encoder).expect("writing to a String");
        text
    }
}

/// A step call in flight ([`Metrics::begin`]).
pub(crate) struct InFlight {
    metrics: Arc<Metrics>,
    domain: DomainLabel,
}

impl Drop for InFlight {
    fn drop(&mut self) {
        // Not re-created when the domain was deleted meanwhile.
        if let Some(g) = self.metrics.in_flight.get(&self.domain) {
            g.dec();
        }
    }
}

/// The method paths of the services the daemon serves, from their descriptors.
fn method_paths() -> HashSet<String> {
    use prost::Message;
    let mut paths = HashSet::new();
    for set in [super::proto::FILE_DESCRIPTOR_SET, tonic_health::pb::FILE_DESCRIPTOR_SET] {
        let Ok(set) = prost_types::FileDescriptorSet::decode(set) else { continue };
        for file in set.file {
            for service in &file.service {
                for m in &service.method {
                    paths.insert(format!("/{}.{}/{}", file.package(), service.name(), m.name()));
                }
            }
        }
    }
    for v in ["v1", "v1alpha"] {
        paths.insert(format!("/grpc.reflection.{v}.ServerReflection/ServerReflectionInfo"));
    }
    paths
}

/// Serves `/metrics` on `listener` until `stop` resolves: HTTP/1.1, GET only.
pub(crate) async fn serve_http(
    listener: tokio::net::TcpListener,
    page: Arc<dyn Fn() -> String + Send + Sync>,
    stop: impl std::future::Future<Output = ()>,
) {
    use http_body_util::Full;
    use hyper::body::Bytes;
    tokio::pin!(stop);
    loop {
        let (stream, _) = tokio::select! {
            _ = &mut stop => return,
            a = listener.accept() => match a {
                Ok(a) => a,
                Err(err) => {
                    tracing::warn!(%err, "metrics: accept failed");
                    continue;
                }
            },
        };
        let page = page.clone();
        tokio::spawn(async move {
            let svc = hyper::service::service_fn(move |req: hyper::Request<hyper::body::Incoming>| {
                let page = page.clone();
                async move {
                    let (status, kind, body) = match (req.method(), req.uri().path()) {
                        (&hyper::Method::GET, "/metrics") => {
                            let text = tokio::task::spawn_blocking(move || page()).await.unwrap_or_default();
                            (200, "application/openmetrics-text; version=1.0.0; charset=utf-8", text)
                        }
                        (_, "/metrics") => (405, "text/plain", "GET only\n".to_string()),
                        _ => (404, "text/plain", "not found: the metrics are at /metrics\n".to_string()),
                    };
                    hyper::Response::builder()
                        .status(status)
                        .header(hyper::header::CONTENT_TYPE, kind)
                        .body(Full::new(Bytes::from(body)))
                }
            });
            let io = hyper_util::rt::TokioIo::new(stream);
            if let Err(err) = hyper::server::conn::http1::Builder::new().serve_connection(io, svc).await {
                tracing::debug!(%err, "metrics: connection ended");
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn output() -> StepOutput {
        StepOutput {
            time: 1.0,
            substeps: 3,
            temperatures: Vec::new(),
            conductances: Vec::new(),
            convergence: vec![(
                "wall".into(),
                crate::coupling::acceleration::Convergence {
                    residual: 0.25,
                    relative_residual: 1e-3,
                    converged: false,
                    iteration: 2,
                },
            )],
            exchange: Vec::new(),
            window_heat: 0.0,
            heat_in: 0.0,
            interface_heat: 0.0,
            radiative_heat: 0.0,
            energy_change: 0.0,
            step_error: 0.0,
            total_error: 0.0,
            tentative: true,
            cg_iterations: 7,
            rkl2_stages: 0,
            readback_bytes: 0,
            compute_seconds: 0.001,
            server_seconds: 0.002,
            replayed: false,
            committed_time: 0.0,
            committed_steps: 0,
        }
    }

    #[test]
    fn a_step_is_counted_split_by_phase_and_forgotten_with_its_domain() {
        let m = Metrics::new();
        m.phases("d1", output().server_seconds, Duration::from_millis(5));
        m.stepped("d1", &output());
        m.transport("d1", Duration::from_millis(1));
        m.rpc("/calor.v1.CalorService/Step", 0, Duration::from_millis(6));
        m.rpc("/no.Such/Path", 12, Duration::from_millis(1));
        let text = m.render(&[], &Batches::new(std::env::temp_dir()));
        for line in [
            "calor_steps_total{domain=\"d1\"} 1",
            "calor_coupling_iterations_total{domain=\"d1\"} 1",
            "calor_integrator_steps_total{domain=\"d1\"} 3",
            "calor_cg_iterations_total{domain=\"d1\"} 7",
            "calor_interface_residual_kelvin{domain=\"d1\",interface=\"wall\"} 0.25",
            "calor_step_duration_seconds_count{domain=\"d1\",phase=\"transport\"} 1",
            "calor_rpcs_total{method=\"calor.v1.CalorService/Step\",code=\"OK\"} 1",
            "calor_rpcs_total{method=\"unknown\",code=\"UNIMPLEMENTED\"} 1",
        ] {
            assert!(text.contains(line), "no `{line}` in\n{text}");
        }
        // wait = called − solve = 3 ms, transport = rpc − called = 1 ms.
        let sum = |phase: &str| -> f64 {
            let key = format!("calor_step_duration_seconds_sum{{domain=\"d1\",phase=\"{phase}\"}} ");
            let line = text.lines().find(|l| l.starts_with(&key)).unwrap_or_else(|| panic!("no {key}"));
            line[key.len()..].parse().unwrap()
        };
        assert!((sum("wait") - 0.003).abs() < 1e-12 && (sum("solve") - 0.002).abs() < 1e-12);
        assert!((sum("transport") - 0.001).abs() < 1e-12);
        m.forget("d1");
        let text = m.render(&[], &Batches::new(std::env::temp_dir()));
        assert!(!text.contains("domain=\"d1\""), "{text}");
        assert!(text.ends_with("# EOF\n"));
    }

    #[test]
    fn the_served_methods_are_known_and_nothing_else() {
        let m = method_paths();
        assert!(m.contains("/calor.v1.CalorService/Step") && m.contains("/grpc.health.v1.Health/Check"));
        assert!(!m.contains("/calor.v1.CalorService/Nope"));
    }
}
