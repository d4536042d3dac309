//! One connection to a daemon: the channel, its runtime, the token and the
//! deadline every call gets.

use std::future::Future;
use std::time::Duration;

use tonic::metadata::{Ascii, MetadataValue};
use tonic::transport::{Certificate, Channel, ClientTlsConfig, Endpoint};

use crate::failure::{code, Failure};
use crate::proto::calor_service_client::CalorServiceClient;

/// Largest message either way [bytes]: fields and boundaries are streamed
/// in chunks the daemon sizes, so this only bounds one chunk or one step.
const MAX_MESSAGE: usize = 1 << 30;

/// HTTP/2 receive window per stream [bytes]: a 10⁵-face step's answer.
const STREAM_WINDOW: u32 = 1 << 20;

/// Keeps SIGPIPE from killing the caller's process while a call writes to a
/// socket the daemon closed (hyper writes with writev, which has no
/// MSG_NOSIGNAL): blocks it on the calling thread for the call (all of a
/// call's I/O runs on that thread), takes a SIGPIPE raised meanwhile off the
/// thread's pending set, and restores the thread's mask. The process's
/// disposition of SIGPIPE is left alone (as libcurl does it).
struct SigpipeBlocked {
    old: libc::sigset_t,
    was_pending: bool,
}

impl SigpipeBlocked {
    fn new() -> SigpipeBlocked {
        // SAFETY: plain libc calls on sigset_t values owned here.
        unsafe {
            let mut pipe: libc::sigset_t = std::mem::zeroed();
            libc::sigemptyset(&mut pipe);
            libc::sigaddset(&mut pipe, libc::SIGPIPE);
            let mut pending: libc::sigset_t = std::mem::zeroed();
            libc::sigpending(&mut pending);
            let was_pending = libc::sigismember(&pending, libc::SIGPIPE) == 1;
            let mut old: libc::sigset_t = std::mem::zeroed();
            libc::pthread_sigmask(libc::SIG_BLOCK, &pipe, &mut old);
            SigpipeBlocked { old, was_pending }
        }
    }
}

impl Drop for SigpipeBlocked {
    fn drop(&mut self) {
        // SAFETY: as in new; sigtimedwait with a zero timeout never blocks.
        unsafe {
            if !self.was_pending {
                let mut pipe: libc::sigset_t = std::mem::zeroed();
                libc::sigemptyset(&mut pipe);
                libc::sigaddset(&mut pipe, libc::SIGPIPE);
                let zero = libc::timespec { tv_sec: 0, tv_nsec: 0 };
                while libc::sigtimedwait(&pipe, std::ptr::null_mut(), &zero) == libc::SIGPIPE {}
            }
            libc::pthread_sigmask(libc::SIG_SETMASK, &self.old, std::ptr::null_mut());
        }
    }
}

/// Settings of [`Conn::open`].
pub(crate) struct ConnectOptions<'a> {
    pub address: &'a str,
    pub token: Option<&'a str>,
    /// PEM file of the CA of a TLS daemon.
    pub ca_file: Option<&'a str>,
    /// Deadline of the connection and of every call; None: none.
    pub timeout: Option<Duration>,
}

pub(crate) struct Conn {
    /// A single-threaded runtime: a call runs on the caller's thread, with no
    /// hop to a worker (the round trip is the socket's).
    rt: tokio::runtime::Runtime,
    channel: Channel,
    auth: Option<MetadataValue<Ascii>>,
    /// The caller's W3C trace context (`traceparent`, `tracestate`), sent
    /// with every call ([`Conn::set_trace`]).
    trace: std::sync::Mutex<Option<TraceContext>>,
    pub timeout: Option<Duration>,
    pub address: String,
}

/// A W3C Trace Context (https://www.w3.org/TR/trace-context/) to send.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct TraceContext {
    traceparent: MetadataValue<Ascii>,
    tracestate: Option<MetadataValue<Ascii>>,
}

impl TraceContext {
    /// Checks `traceparent` (`version-traceid-parentid-flags`, lowercase
    /// hex; version `ff` and all-zero ids are invalid) and `tracestate`
    /// (printable ASCII, at most 512 characters; empty: none).
    pub fn parse(traceparent: &str, tracestate: &str) -> Result<TraceContext, Failure> {
        let bad = |why: &str| Failure::argument("traceparent", format!("`{traceparent}` {why}"));
        let parts: Vec<&str> = traceparent.split('-').collect();
        let hex =
            |p: &str, n: usize| p.len() == n && p.bytes().all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b));
        if parts.len() < 4 || !hex(parts[0], 2) || !hex(parts[1], 32) || !hex(parts[2], 16) || !hex(parts[3], 2) {
            return Err(bad("is not version-traceid-parentid-flags in lowercase hex (00-<32>-<16>-<2>)"));
        }
        if parts[0] == "ff" || (parts[0] == "00" && parts.len() != 4) {
            return Err(bad("has an invalid version"));
        }
        if parts[1].bytes().all(|b| b == b'0') || parts[2].bytes().all(|b| b == b'0') {
            return Err(bad("has an all-zero trace or parent id"));
        }
        let tracestate = match tracestate {
            "" => None,
            t if t.len() <= 512 && t.bytes().all(|b| (0x20..0x7f).contains(&b)) => {
                Some(t.parse().map_err(|_| Failure::argument("tracestate", "holds characters a header cannot carry"))?)
            }
            _ => return Err(Failure::argument("tracestate", "is not printable ASCII of at most 512 characters")),
        };
        let traceparent = traceparent.parse().map_err(|_| bad("holds characters a header cannot carry"))?;
        Ok(TraceContext { traceparent, tracestate })
    }

    fn apply(&self, m: &mut tonic::metadata::MetadataMap) {
        m.insert("traceparent", self.traceparent.clone());
        if let Some(s) = &self.tracestate {
            m.insert("tracestate", s.clone());
        }
    }
}

/// The URL of an address given as host:port, http:// or https://.
fn url(address: &str, tls: bool) -> Result<String, Failure> {
    if address.is_empty() {
        return Err(Failure::argument("address", "is empty; give host:port"));
    }
    let url = match address.split_once("://") {
        Some(("http", _)) if tls => return Err(Failure::argument("address", "is http:// but a ca_file asks for TLS")),
        Some(("http" | "https", _)) => address.to_string(),
        Some((scheme, _)) => {
            return Err(Failure::argument("address", format!("scheme `{scheme}` is not http or https")));
        }
        None => format!("{}://{address}", if tls { "https" } else { "http" }),
    };
    Ok(url)
}

impl Conn {
    /// Connects and waits until the daemon accepts the connection.
    pub fn open(o: &ConnectOptions) -> Result<Conn, Failure> {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|e| Failure::new(code::INTERNAL, format!("cannot start the client's runtime: {e}")))?;
        let auth = match o.token {
            None => None,
            Some(t) => Some(
                format!("Bearer {t}")
                    .parse::<MetadataValue<Ascii>>()
                    .map_err(|_| Failure::argument("token", "holds characters a header cannot carry"))?,
            ),
        };
        let tls = o.ca_file.is_some() || o.address.starts_with("https://");
        let url = url(o.address, tls)?;
        let mut ep = Endpoint::from_shared(url.clone()).map_err(|e| Failure::argument("address", e))?;
        // Windows large enough that a step's request or answer (8 bytes a
        // face) crosses in one flight, with no WINDOW_UPDATE round trip in it
        // (HTTP/2's default stream window is 64 KiB: 8 000 faces).
        ep = ep
            .tcp_nodelay(true)
            .initial_stream_window_size(STREAM_WINDOW)
            .initial_connection_window_size(4 * STREAM_WINDOW);
        if let Some(t) = o.timeout {
            ep = ep.connect_timeout(t);
        }
        if tls {
            let mut cfg = ClientTlsConfig::new();
            if let Some(f) = o.ca_file {
                let pem =
                    std::fs::read(f).map_err(|e| Failure::argument("ca_file", format!("cannot read {f}: {e}")))?;
                cfg = cfg.ca_certificate(Certificate::from_pem(pem));
            }
            ep = ep.tls_config(cfg).map_err(|e| Failure::argument("ca_file", e))?;
        }
        let channel = {
            let _quiet = SigpipeBlocked::new();
            rt.block_on(ep.connect()).map_err(|e| Failure::transport(o.address, &e))?
        };
        Ok(Conn {
            rt,
            channel,
            auth,
            trace: std::sync::Mutex::new(None),
            timeout: o.timeout,
            address: o.address.to_string(),
        })
    }

    /// The trace context every later call carries (None: none).
    pub fn set_trace(&self, t: Option<TraceContext>) {
        *self.trace.lock().unwrap_or_else(|p| p.into_inner()) = t;
    }

    /// The generated client on this connection.
    pub fn client(&self) -> CalorServiceClient<Channel> {
        CalorServiceClient::new(self.channel.clone())
            .max_decoding_message_size(MAX_MESSAGE)
            .max_encoding_message_size(MAX_MESSAGE)
    }

    /// A request with the token and the deadline (`timeout` or the client's).
    pub fn request<T>(&self, msg: T, timeout: Option<Duration>) -> tonic::Request<T> {
        let mut r = tonic::Request::new(msg);
        if let Some(a) = &self.auth {
            r.metadata_mut().insert("authorization", a.clone());
        }
        if let Some(t) = &*self.trace.lock().unwrap_or_else(|p| p.into_inner()) {
            t.apply(r.metadata_mut());
        }
        if let Some(t) = timeout.or(self.timeout) {
            r.set_timeout(t);
        }
        r
    }

    /// Runs a call to its end on the caller's thread, bounded by the
    /// deadline here too (a daemon that stopped answering cannot hold the
    /// caller past it).
    pub fn run<T, F>(&self, timeout: Option<Duration>, f: F) -> Result<T, Failure>
    where
        F: Future<Output = Result<T, tonic::Status>>,
    {
        let limit = timeout.or(self.timeout);
        let late = |t: Duration, what: &str| {
            Failure::new(
                code::DEADLINE_EXCEEDED,
                format!("no answer from {} within the deadline of {} s{what}", self.address, t.as_secs_f64()),
            )
        };
        let _quiet = SigpipeBlocked::new();
        let Some(t) = limit else { return self.rt.block_on(f).map_err(|s| Failure::from_status(&s)) };
        let start = std::time::Instant::now();
        match self.rt.block_on(async { tokio::time::timeout(t, f).await }) {
            Err(_) => Err(late(t, "")),
            Ok(Ok(v)) => Ok(v),
            // The daemon enforces the deadline the request carries and
            // answers CANCELLED when it passes: that is this deadline.
            Ok(Err(s)) if s.code() == tonic::Code::Cancelled && start.elapsed() >= t => {
                Err(late(t, &format!(" (the daemon: {})", s.message())))
            }
            Ok(Err(s)) => Err(Failure::from_status(&s)),
        }
    }

    /// Sleeps on this runtime (between retries).
    pub fn sleep(&self, d: Duration) {
        let _quiet = SigpipeBlocked::new();
        // The timer is made inside the runtime (a `sleep` made outside it
        // panics: no reactor).
        self.rt.block_on(async { tokio::time::sleep(d).await });
    }
}

/// One unary call of the generated client with the connection's token and
/// deadline, answered as its message: `unary!(conn, get_domain, request)`.
macro_rules! unary {
    ($conn:expr, $method:ident, $req:expr) => {{
        let conn: &crate::conn::Conn = $conn;
        let req = conn.request($req, None);
        conn.run(None, async { conn.client().$method(req).await }).map(tonic::Response::into_inner)
    }};
}
pub(crate) use unary;

/// A deadline in seconds from C: 0 is None, negative or non-finite refused.
pub(crate) fn seconds(s: f64, field: &str) -> Result<Option<Duration>, Failure> {
    if !s.is_finite() || s < 0.0 {
        return Err(Failure::argument(field, format!("is {s}; give seconds >= 0 (0: none)")));
    }
    Ok((s > 0.0).then(|| Duration::from_secs_f64(s)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_become_urls() {
        assert_eq!(url("127.0.0.1:7000", false).unwrap(), "http://127.0.0.1:7000");
        assert_eq!(url("localhost:7000", true).unwrap(), "https://localhost:7000");
        assert_eq!(url("https://h:1", true).unwrap(), "https://h:1");
        assert_eq!(url("ftp://h:1", false).unwrap_err().field, "address");
        assert!(url("http://h:1", true).unwrap_err().message.contains("TLS"));
        assert!(url("", false).is_err());
    }

    #[test]
    fn deadlines_are_checked() {
        assert_eq!(seconds(0.0, "timeout_s").unwrap(), None);
        assert_eq!(seconds(1.5, "timeout_s").unwrap(), Some(Duration::from_millis(1500)));
        assert_eq!(seconds(-1.0, "timeout_s").unwrap_err().field, "timeout_s");
        assert!(seconds(f64::NAN, "timeout_s").is_err());
    }

    #[test]
    fn a_sigpipe_during_a_call_is_taken_off_and_the_mask_restored() {
        // SAFETY: libc calls on this test thread's own signal mask.
        unsafe {
            let mask = || {
                let mut m: libc::sigset_t = std::mem::zeroed();
                libc::pthread_sigmask(libc::SIG_SETMASK, std::ptr::null(), &mut m);
                libc::sigismember(&m, libc::SIGPIPE)
            };
            let before = mask();
            {
                let _quiet = SigpipeBlocked::new();
                assert_eq!(mask(), 1, "blocked during the call");
                // A SIGPIPE raised at this thread meanwhile (as a write to a closed socket does).
                libc::pthread_kill(libc::pthread_self(), libc::SIGPIPE);
            }
            assert_eq!(mask(), before, "the thread's mask is restored");
            let mut pending: libc::sigset_t = std::mem::zeroed();
            libc::sigpending(&mut pending);
            assert_eq!(libc::sigismember(&pending, libc::SIGPIPE), 0, "nothing left pending");
        }
    }

    #[test]
    fn a_dead_address_is_unavailable() {
        // Port 1 on loopback: nothing listens there.
        let o = ConnectOptions {
            address: "127.0.0.1:1",
            token: None,
            ca_file: None,
            timeout: Some(Duration::from_secs(5)),
        };
        let e = Conn::open(&o).err().expect("no daemon on port 1");
        assert_eq!(e.code, code::UNAVAILABLE);
        assert!(e.message.contains("127.0.0.1:1"), "{}", e.message);
    }
}

#[cfg(test)]
mod trace_tests {
    use super::TraceContext;

    #[test]
    fn a_w3c_traceparent_is_taken_and_anything_else_is_refused_naming_the_field() {
        let good = "00-4bf92f3577b34da6a3ce929d0e0e4736-00f067aa0ba902b7-01";
        let t = TraceContext::parse(good, "congo=t61rcWkgMzE").unwrap();
        let mut m = tonic::metadata::MetadataMap::new();
        t.apply(&mut m);
        assert_eq!(m.get("traceparent").unwrap(), good);
        assert_eq!(m.get("tracestate").unwrap(), "congo=t61rcWkgMzE");
        for bad in [
            "",
            "00-4BF92F3577B34DA6A3CE929D0E0E4736-00f067aa0ba902b7-01",
            "00-00000000000000000000000000000000-00f067aa0ba902b7-01",
            "00-4bf92f3577b34da6a3ce929d0e0e4736-0000000000000000-01",
            "ff-4bf92f3577b34da6a3ce929d0e0e4736-00f067aa0ba902b7-01",
            "00-4bf92f3577b34da6a3ce929d0e0e4736-00f067aa0ba902b7",
            "00-4bf92f3577b34da6a3ce929d0e0e4736-00f067aa0ba902b7-01-extra",
        ] {
            let e = TraceContext::parse(bad, "").unwrap_err();
            assert!(e.message.contains("traceparent"), "{bad}: {}", e.message);
        }
        let e = TraceContext::parse(good, "bad\u{7f}state").unwrap_err();
        assert!(e.message.contains("tracestate"), "{}", e.message);
    }
}
