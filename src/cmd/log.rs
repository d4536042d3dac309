//! How the `calor` binary reports: its log lines (text for people, JSON for
//! machines), its traces (OTLP, `calor serve --otlp`), its error messages,
//! and the Vulkan loader's environment on machines without a desktop session.

use std::io::IsTerminal;

use anyhow::Context as _;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use tracing_subscriber::layer::SubscriberExt as _;
use tracing_subscriber::util::SubscriberInitExt as _;
use tracing_subscriber::{filter, fmt, EnvFilter, Layer};

/// The format of the log lines on stderr.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum LogFormat {
    /// One human-readable line per event (time, level, target, message, fields).
    #[default]
    Text,
    /// One JSON object per event (`timestamp`, `level`, `target`, `fields`,
    /// and the spans it happened in), for log collectors.
    Json,
}

/// The installed subscriber: log lines on stderr and, with an OTLP
/// endpoint, spans exported to it.
pub struct Telemetry {
    /// Spans go to the exporter while this holds (`calor bench --coupling
    /// --otlp` times the round trip with it on and off).
    pub exporting: Arc<AtomicBool>,
    provider: Option<opentelemetry_sdk::trace::SdkTracerProvider>,
    /// The runtime the exporter's gRPC channel runs on.
    runtime: Option<tokio::runtime::Runtime>,
}

/// Installs the global subscriber: `RUST_LOG` filters the log lines
/// (default `calor=info`); with `otlp` (`http://host:4317`), Calor's spans
/// (one per call, and per step phase: `docs/operations.md`) are also
/// exported over OTLP/gRPC in batches, with the resource
/// `service.name = calor`.
pub fn init(format: LogFormat, otlp: Option<&str>) -> anyhow::Result<Telemetry> {
    use opentelemetry::trace::TracerProvider as _;
    use opentelemetry_otlp::WithExportConfig as _;
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("calor=info"));
    let exporting = Arc::new(AtomicBool::new(otlp.is_some()));
    let (mut provider, mut runtime, mut layer) = (None, None, None);
    if let Some(endpoint) = otlp {
        let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build()?;
        let exporter = {
            let _in = rt.enter();
            opentelemetry_otlp::SpanExporter::builder()
                .with_tonic()
                .with_endpoint(endpoint)
                .build()
                .with_context(|| format!("--otlp {endpoint}"))?
        };
        let p = opentelemetry_sdk::trace::SdkTracerProvider::builder()
            .with_batch_exporter(exporter)
            .with_resource(opentelemetry_sdk::Resource::builder().with_service_name("calor").build())
            .build();
        let on = exporting.clone();
        // Calor's own spans only, and only while exporting is on.
        let only = filter::filter_fn(move |m| on.load(Ordering::Relaxed) && m.target().starts_with("calor"));
        layer = Some(tracing_opentelemetry::layer().with_tracer(p.tracer("calor")).with_filter(only));
        provider = Some(p);
        runtime = Some(rt);
    }
    let registry = tracing_subscriber::registry().with(layer);
    let logs = match format {
        LogFormat::Text => fmt::layer().with_writer(std::io::stderr).with_ansi(std::io::stderr().is_terminal()).boxed(),
        LogFormat::Json => {
            fmt::layer().json().with_current_span(true).with_span_list(true).with_writer(std::io::stderr).boxed()
        }
    };
    registry.with(logs.with_filter(filter)).init();
    Ok(Telemetry { exporting, provider, runtime })
}

impl Telemetry {
    /// Sends the spans still held and stops exporting.
    pub fn stop_export(&mut self) {
        self.exporting.store(false, Ordering::Relaxed);
        if let Some(p) = self.provider.take() {
            if let Err(err) = p.shutdown() {
                tracing::warn!(%err, "the last spans were not all exported");
            }
        }
        if let Some(rt) = self.runtime.take() {
            rt.shutdown_background();
        }
    }
}

/// An error and its causes, each said once: `outer: cause: root cause`.
///
/// Some errors (std's and HDF5's among them, and Calor's own that name a path)
/// already print their source in their message; a cause whose text the
/// message before it contains is left out rather than repeated.
pub fn report(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if text.is_empty() || out.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}

/// Keeps Mesa's Vulkan device-select layer from connecting to a Wayland
/// display where there is no desktop session.
///
/// The layer, which the Vulkan loader enables implicitly wherever Mesa is
/// installed, asks libwayland for a display while Calor enumerates adapters;
/// without a valid `XDG_RUNTIME_DIR` (a server, a container, a batch job)
/// libwayland prints "error: XDG_RUNTIME_DIR is invalid or not set" once per
/// enumeration, for a lookup that cannot succeed there and that Calor does not
/// need (it chooses its adapter itself, `docs/backends.md`). The layer is then
/// disabled (`NODEVICE_SELECT=1`), unless the user set `NODEVICE_SELECT` or
/// chose a device through `MESA_VK_DEVICE_SELECT` themselves.
///
/// Must run before any other thread starts: it sets an environment variable.
pub fn quiet_headless_vulkan() {
    let session = std::env::var_os("XDG_RUNTIME_DIR").map(std::path::PathBuf::from).is_some_and(|d| d.is_dir());
    let chosen = std::env::var_os("NODEVICE_SELECT").is_some() || std::env::var_os("MESA_VK_DEVICE_SELECT").is_some();
    if !session && !chosen {
        std::env::set_var("NODEVICE_SELECT", "1");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cause_the_message_already_holds_is_said_once() {
        let io = std::io::Error::from(std::io::ErrorKind::PermissionDenied);
        let text = io.to_string();
        #[derive(Debug, thiserror::Error)]
        #[error("/out/seed-cube: {source}")]
        struct Named {
            #[source]
            source: std::io::Error,
        }
        let e = anyhow::Error::new(Named { source: io }).context("creating the output folder");
        let said = report(&e);
        assert_eq!(said, format!("creating the output folder: /out/seed-cube: {text}"));
        assert_eq!(said.matches(&text).count(), 1, "{said}");
    }

    #[test]
    fn distinct_causes_are_all_said() {
        let e = anyhow::anyhow!("root").context("middle").context("outer");
        assert_eq!(report(&e), "outer: middle: root");
    }
}
