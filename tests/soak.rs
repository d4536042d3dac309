//! Soak: several clients step several domains through the real daemon for
//! minutes, with deadlines that cut steps, clients killed mid-step,
//! snapshots, concurrent readers, and one SIGKILL of the daemon followed by
//! a restart from its state folder. Every step is sent with a request id and
//! retried until it answers, so each is applied exactly once; after the run
//! every domain equals a serial replay of its steps bit for bit, and the
//! daemon's memory does not grow.
//!
//! The run lasts `CALOR_SOAK_SECONDS` (default 90) of wall time, split one
//! third before the kill and two thirds after, and at most `MAX_STEPS`
//! steps per domain; loopback only.

mod common;

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use calor::service::proto;
use common::daemon::{dir, field, slab, slab_scene, status_bytes, step, Client, Daemon};
use tonic::{Code, Request};

const DOMAINS: usize = 3;
const MAX_STEPS: usize = 20_000;

/// xorshift64*: a reproducible stream of choices without a dependency.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

/// A step as applied: its dt, flux and the committed time after it.
#[derive(Clone)]
struct Applied {
    dt: f64,
    q: f64,
    time_after: f64,
}

fn scene(k: usize) -> String {
    // Three sizes, so that the domains' steps differ in cost.
    slab_scene(0.05 + 0.01 * k as f64, 0.02, 0.02, 0.0025)
}

#[derive(Default)]
struct Counts {
    steps: AtomicU64,
    cut: AtomicU64,
    killed: AtomicU64,
    replayed: AtomicU64,
    snapshots: AtomicU64,
    reads: AtomicU64,
}

/// One owner's stepping until `stop`: plain steps with ids, some under
/// deadlines, some sent on a connection that is dropped mid-step; each
/// retried on the main connection until it answers. Snapshots now and then.
#[allow(clippy::too_many_arguments)]
async fn owner(
    url: String,
    id: String,
    n: usize,
    log: &mut Vec<Applied>,
    rng: &mut Rng,
    stop: Arc<AtomicBool>,
    counts: Arc<Counts>,
    acked: &mut f64,
    inflight: &mut Option<Applied>,
) -> Result<(), tonic::Status> {
    let mut c = Client::connect(url.clone()).await.map_err(|e| tonic::Status::unavailable(e.to_string()))?;
    while !stop.load(Ordering::Relaxed) && log.len() < MAX_STEPS {
        let k = log.len();
        let dt = [0.5, 1.0, 2.0][rng.below(3) as usize];
        let q = 1e4 * (1.0 + rng.below(100) as f64 / 100.0);
        let committed = log.last().map_or(0.0, |a| a.time_after);
        let mut req = step(&id, dt, false, vec![q; n]);
        req.request_id = format!("{id}-{k}-{}", rng.next());
        req.expected_time = Some(committed);
        // Until it is logged: a daemon killed now may have saved it already.
        *inflight = Some(Applied { dt, q, time_after: committed + dt });
        match rng.below(10) {
            // A client killed mid-step: its connection closes under the call.
            0 => {
                let (u, r) = (url.clone(), req.clone());
                let wait = Duration::from_millis(rng.below(15));
                let t = tokio::spawn(async move {
                    if let Ok(mut other) = Client::connect(u).await {
                        let _ = other.step(r).await;
                    }
                });
                tokio::time::sleep(wait).await;
                t.abort();
                counts.killed.fetch_add(1, Ordering::Relaxed);
            }
            // A deadline near the step's duration.
            1 | 2 => {
                let mut r = Request::new(req.clone());
                r.set_timeout(Duration::from_millis(1 + rng.below(12)));
                if let Ok(a) = c.step(r).await {
                    let a = a.into_inner();
                    log.push(Applied { dt, q, time_after: a.committed_time });
                    *inflight = None;
                    counts.steps.fetch_add(1, Ordering::Relaxed);
                    continue;
                }
                counts.cut.fetch_add(1, Ordering::Relaxed);
            }
            _ => {}
        }
        // The retry (or the first try): same id, same precondition.
        let a = loop {
            match c.step(req.clone()).await {
                Ok(a) => break a.into_inner(),
                Err(e) if gone(&e) || matches!(e.code(), Code::DeadlineExceeded | Code::Cancelled) => {
                    if stop.load(Ordering::Relaxed) {
                        return Err(e);
                    }
                    tokio::time::sleep(Duration::from_millis(20)).await;
                }
                Err(e) => return Err(e),
            }
        };
        if a.replayed {
            counts.replayed.fetch_add(1, Ordering::Relaxed);
        }
        assert_eq!(a.committed_time, committed + dt, "{id}: step {k} applied from another state");
        log.push(Applied { dt, q, time_after: a.committed_time });
        *inflight = None;
        counts.steps.fetch_add(1, Ordering::Relaxed);
        if rng.below(50) == 0 {
            c.snapshot_domain(proto::SnapshotDomainRequest { domain_id: id.clone(), name: String::new() }).await?;
            *acked = a.committed_time;
            counts.snapshots.fetch_add(1, Ordering::Relaxed);
        }
    }
    Ok(())
}

/// An error of a daemon that went away: UNAVAILABLE, or the connection reset under the call.
fn gone(e: &tonic::Status) -> bool {
    // A kill in the middle of an answer reaches hyper as an h2 error
    // reading the body (the socket's broken pipe), not as a transport error;
    // one while the request is still going out cancels it, its source the
    // transport's "connection closed".
    e.code() == Code::Unavailable
        || (e.code() == Code::Unknown
            && (e.message().contains("transport error") || e.message().contains("error reading a body")))
        || (e.code() == Code::Cancelled && format!("{e:?}").contains("connection closed"))
}

/// Reads fields and probes of every domain until `stop` (load beside the steps).
async fn reader(url: String, ids: Vec<String>, stop: Arc<AtomicBool>, counts: Arc<Counts>) {
    let Ok(mut c) = Client::connect(url).await else { return };
    let mut k = 0;
    while !stop.load(Ordering::Relaxed) {
        let id = ids[k % ids.len()].clone();
        k += 1;
        let ok = c.read_probes(proto::ReadProbesRequest { domain_id: id }).await.is_ok();
        if ok {
            counts.reads.fetch_add(1, Ordering::Relaxed);
        }
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
}

/// Runs the owners and a reader for `span`; answers whether each owner
/// ended cleanly (a daemon killed under them ends them with UNAVAILABLE).
#[allow(clippy::too_many_arguments)]
async fn phase(
    url: &str,
    ids: &[(String, usize)],
    logs: &mut [Vec<Applied>],
    rngs: &mut [Rng],
    acked: &mut [f64],
    inflight: &mut [Option<Applied>],
    span: Duration,
    counts: &Arc<Counts>,
    kill: Option<&mut Daemon>,
) {
    let stop = Arc::new(AtomicBool::new(false));
    let mut tasks = Vec::new();
    for (k, (id, n)) in ids.iter().enumerate() {
        let (url, id, n, stop, counts) = (url.to_string(), id.clone(), *n, stop.clone(), counts.clone());
        let (mut log, mut rng, mut ack) = (std::mem::take(&mut logs[k]), Rng(rngs[k].next()), acked[k]);
        tasks.push(tokio::spawn(async move {
            let mut pending = None;
            let r = owner(url, id, n, &mut log, &mut rng, stop, counts, &mut ack, &mut pending).await;
            (log, ack, pending, r)
        }));
    }
    let rd =
        tokio::spawn(reader(url.to_string(), ids.iter().map(|x| x.0.clone()).collect(), stop.clone(), counts.clone()));
    tokio::time::sleep(span).await;
    let killed = kill.is_some();
    if let Some(d) = kill {
        // SIGKILL: no shutdown save; what survives is the periodic and the
        // acknowledged saves.
        d.child.kill().unwrap();
        d.child.wait().unwrap();
    }
    stop.store(true, Ordering::Relaxed);
    for (k, t) in tasks.into_iter().enumerate() {
        let (log, ack, pending, r) = t.await.unwrap();
        logs[k] = log;
        acked[k] = ack;
        inflight[k] = pending;
        if let Err(e) = r {
            assert!(killed && gone(&e), "domain {k}: {e:?}");
        }
    }
    rd.await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn soak_with_kills_deadlines_snapshots_and_a_daemon_restart_ends_bit_for_bit() {
    let seconds: f64 = std::env::var("CALOR_SOAK_SECONDS").ok().and_then(|s| s.parse().ok()).unwrap_or(90.0);
    let d = dir();
    let state = d.path().join("state");
    let args = ["--state-dir", state.to_str().unwrap(), "--save-every", "1"];
    let mut daemon = Daemon::start(d.path(), &args);
    let mut c = daemon.client().await;
    let mut ids = Vec::new();
    for k in 0..DOMAINS {
        ids.push(slab(&mut c, &scene(k)).await);
    }
    let counts = Arc::new(Counts::default());
    let mut logs: Vec<Vec<Applied>> = vec![Vec::new(); DOMAINS];
    let mut rngs: Vec<Rng> = (0..DOMAINS).map(|k| Rng(0x9E37_79B9_7F4A_7C15 ^ (k as u64 + 1))).collect();
    let mut acked = vec![0.0; DOMAINS];
    let mut inflight: Vec<Option<Applied>> = vec![None; DOMAINS];
    let started = Instant::now();
    let first = Duration::from_secs_f64(seconds / 3.0);
    phase(&daemon.url(), &ids, &mut logs, &mut rngs, &mut acked, &mut inflight, first, &counts, Some(&mut daemon))
        .await;
    let before_kill: Vec<f64> = logs.iter().map(|l| l.last().map_or(0.0, |a| a.time_after)).collect();

    // Restart from the state folder: every domain comes back under its id,
    // at its last save; the owners go on from there.
    let mut daemon = Daemon::start(d.path(), &args);
    let mut c = daemon.client().await;
    let mut lost = 0;
    for (k, (id, _)) in ids.iter().enumerate() {
        let info = c.get_domain(proto::GetDomainRequest { domain_id: id.clone() }).await.unwrap().into_inner();
        let t = info.domain.unwrap().committed_time;
        // The step in flight at the kill was answered and saved, its answer lost.
        if let Some(a) = inflight[k].take().filter(|a| a.time_after == t) {
            logs[k].push(a);
        }
        // An acknowledged snapshot is never lost.
        assert!(t >= acked[k], "domain {k}: restored at t = {t}, its snapshot was acknowledged at {}", acked[k]);
        let keep = logs[k].iter().position(|a| a.time_after == t).map_or(0, |i| i + 1);
        assert!(t == 0.0 || keep > 0, "domain {k}: restored at t = {t}, a time none of its steps ended at");
        lost += logs[k].len() - keep;
        logs[k].truncate(keep);
    }
    let rest = Duration::from_secs_f64(seconds * 2.0 / 3.0);
    // RSS over the second daemon's life: after a tenth of it and at the end.
    let pid = daemon.child.id();
    let sampler = tokio::spawn(async move {
        tokio::time::sleep(rest / 10).await;
        let first = status_bytes(pid, "VmRSS");
        tokio::time::sleep(rest.mul_f64(0.85)).await;
        (first, status_bytes(pid, "VmRSS"))
    });
    phase(&daemon.url(), &ids, &mut logs, &mut rngs, &mut acked, &mut inflight, rest, &counts, None).await;
    let (rss_first, rss_last) = sampler.await.unwrap();
    let mut finals = Vec::new();
    for (id, _) in &ids {
        finals.push(field(&mut c, id, proto::Field::Temperature, 0).await.0);
    }
    drop(c);
    daemon.term();
    daemon.wait(Duration::from_secs(60));

    // The serial replay: a fresh daemon, the same steps one after another.
    let d2 = dir();
    let fresh = Daemon::start(d2.path(), &[]);
    let mut c = fresh.client().await;
    for k in 0..DOMAINS {
        let (id, n) = slab(&mut c, &scene(k)).await;
        for a in &logs[k] {
            c.step(step(&id, a.dt, false, vec![a.q; n])).await.unwrap();
        }
        let serial = field(&mut c, &id, proto::Field::Temperature, 0).await.0;
        assert_eq!(serial.len(), finals[k].len());
        let same = serial.iter().zip(&finals[k]).all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(same, "domain {k}: the soaked state differs from the serial replay of its {} steps", logs[k].len());
    }
    let steps: usize = logs.iter().map(Vec::len).sum();
    println!(
        "soak: {DOMAINS} domains, {:.0} s; steps kept {steps} (sent {}; lost to the SIGKILL {lost}); \
         deadline-cut {}, killed clients {}, replayed answers {}, snapshots {}, probe reads {}; \
         times before the kill {before_kill:?}; RSS {:.1} MiB -> {:.1} MiB",
        started.elapsed().as_secs_f64(),
        counts.steps.load(Ordering::Relaxed),
        counts.cut.load(Ordering::Relaxed),
        counts.killed.load(Ordering::Relaxed),
        counts.replayed.load(Ordering::Relaxed),
        counts.snapshots.load(Ordering::Relaxed),
        counts.reads.load(Ordering::Relaxed),
        rss_first as f64 / 1048576.0,
        rss_last as f64 / 1048576.0
    );
    // Memory: the allocator's noise is a few MiB; a leak of one step's
    // arrays (tens of KiB) per step would add tens of MiB over the run.
    assert!(rss_last <= rss_first + rss_first / 10 + (8 << 20), "RSS grew from {rss_first} to {rss_last} bytes");
}
