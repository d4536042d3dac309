//! The layer every call passes through: it opens the call's span (a child
//! of the caller's trace when the request carries W3C `traceparent`
//! metadata), counts the call by method and gRPC status code when its
//! response has been sent, times it, and gives a step's handler a
//! [`CallNote`] through which the step's transport share is measured
//! ([`super::metrics`]).

use std::future::Future;
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};
use std::time::{Duration, Instant};

use super::metrics::Metrics;

/// What a handler tells the layer about its call: the domain it stepped and
/// how long the core took, so that the rest of the call is its transport.
#[derive(Clone, Default)]
pub(crate) struct CallNote(Arc<Mutex<Option<(String, Duration)>>>);

impl CallNote {
    /// The call stepped `domain`; the core's share took `core`.
    pub(crate) fn step(&self, domain: &str, core: Duration) {
        *self.0.lock().unwrap_or_else(|p| p.into_inner()) = Some((domain.to_string(), core));
    }

    fn take(&self) -> Option<(String, Duration)> {
        self.0.lock().unwrap_or_else(|p| p.into_inner()).take()
    }
}

/// The layer ([`tower_layer::Layer`]) of [`Observed`] calls.
#[derive(Clone)]
pub(crate) struct CallLayer {
    pub(crate) metrics: Arc<Metrics>,
}

impl<S> tower_layer::Layer<S> for CallLayer {
    type Service = CallService<S>;
    fn layer(&self, inner: S) -> CallService<S> {
        CallService { inner, metrics: self.metrics.clone() }
    }
}

/// A service wrapped by [`CallLayer`].
#[derive(Clone)]
pub(crate) struct CallService<S> {
    inner: S,
    metrics: Arc<Metrics>,
}

/// The gRPC status code in a header map (`grpc-status`).
fn status_of(h: &http::HeaderMap) -> Option<u32> {
    h.get("grpc-status")?.to_str().ok()?.parse().ok()
}

/// A call's record, written once when its response has ended (or was dropped).
struct Done {
    metrics: Arc<Metrics>,
    path: String,
    start: Instant,
    note: CallNote,
    code: Option<u32>,
}

impl Done {
    fn finish(self, ended: bool) {
        let took = self.start.elapsed();
        // A response dropped before its end (the client left): CANCELLED;
        // one that ended without a status: UNKNOWN (gRPC's own reading).
        let code = self.code.unwrap_or(if ended { 2 } else { 1 });
        self.metrics.rpc(&self.path, code, took);
        if let Some((domain, core)) = self.note.take() {
            self.metrics.transport(&domain, took.saturating_sub(core));
        }
    }
}

impl<S, B, R> tower_service::Service<http::Request<B>> for CallService<S>
where
    S: tower_service::Service<http::Request<B>, Response = http::Response<R>>,
    S::Future: Send + 'static,
{
    type Response = http::Response<Observed<R>>;
    type Error = S::Error;
    type Future = Pin<Box<dyn Future<Output = Result<Self::Response, S::Error>> + Send>>;

    fn poll_ready(&mut self, cx: &mut Context<'_>) -> Poll<Result<(), S::Error>> {
        self.inner.poll_ready(cx)
    }

    fn call(&mut self, mut req: http::Request<B>) -> Self::Future {
        let start = Instant::now();
        let path = req.uri().path().to_string();
        let note = CallNote::default();
        req.extensions_mut().insert(note.clone());
        let metrics = self.metrics.clone();
        let span = call_span(&path, req.headers());
        let fut = {
            let _entered = span.enter();
            self.inner.call(req)
        };
        Box::pin(tracing::Instrument::instrument(
            async move {
                let resp = fut.await?;
                let code = status_of(resp.headers());
                let done = Done { metrics, path, start, note, code };
                Ok(resp.map(|body| Observed { body, done: Some(done) }))
            },
            span,
        ))
    }
}

/// Reads W3C trace context from request headers.
struct Headers<'a>(&'a http::HeaderMap);

impl opentelemetry::propagation::Extractor for Headers<'_> {
    fn get(&self, key: &str) -> Option<&str> {
        self.0.get(key).and_then(|v| v.to_str().ok())
    }
    fn keys(&self) -> Vec<&str> {
        self.0.keys().map(|k| k.as_str()).collect()
    }
}

/// The call's span, `calor.v1.CalorService/Step` say, as a child of the
/// caller's span when its `traceparent` (W3C Trace Context) is valid.
fn call_span(path: &str, headers: &http::HeaderMap) -> tracing::Span {
    use opentelemetry::propagation::TextMapPropagator as _;
    use tracing_opentelemetry::OpenTelemetrySpanExt as _;
    let method = path.trim_start_matches('/');
    let span = tracing::info_span!("rpc", otel.name = method, otel.kind = "server", rpc.system = "grpc");
    if headers.contains_key("traceparent") {
        let cx = opentelemetry_sdk::propagation::TraceContextPropagator::new().extract(&Headers(headers));
        // Fails only where no OpenTelemetry layer is installed: nothing to join.
        let _ = span.set_parent(cx);
    }
    span
}

/// A response body that records its call when it ends: the status from
/// the trailers (or from the headers of a trailers-only answer).
pub(crate) struct Observed<B> {
    body: B,
    done: Option<Done>,
}

impl<B> Drop for Observed<B> {
    fn drop(&mut self) {
        if let Some(d) = self.done.take() {
            d.finish(false);
        }
    }
}

impl<B: http_body::Body + Unpin> http_body::Body for Observed<B> {
    type Data = B::Data;
    type Error = B::Error;

    fn poll_frame(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<http_body::Frame<B::Data>, B::Error>>> {
        let this = &mut *self;
        let r = Pin::new(&mut this.body).poll_frame(cx);
        if let (Poll::Ready(Some(Ok(frame))), Some(d)) = (&r, this.done.as_mut()) {
            if let Some(t) = frame.trailers_ref() {
                d.code = status_of(t).or(d.code);
            }
        }
        let ended = matches!(r, Poll::Ready(None) | Poll::Ready(Some(Err(_)))) || this.body.is_end_stream();
        if ended {
            if let Some(d) = this.done.take() {
                d.finish(true);
            }
        }
        r
    }

    fn is_end_stream(&self) -> bool {
        self.body.is_end_stream()
    }

    fn size_hint(&self) -> http_body::SizeHint {
        self.body.size_hint()
    }
}
