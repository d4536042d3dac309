//! How the `calor` binary reports: its log lines (text for people, JSON for
//! machines), its error messages, and the Vulkan loader's environment on
//! machines without a desktop session.

use std::io::IsTerminal;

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

/// Installs the global subscriber: `RUST_LOG` filters (default `calor=info`).
pub fn init(format: LogFormat) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("calor=info"));
    let builder = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr);
    match format {
        LogFormat::Text => builder.with_ansi(std::io::stderr().is_terminal()).init(),
        LogFormat::Json => builder.json().with_current_span(true).with_span_list(true).init(),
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
