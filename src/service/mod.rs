//! The coupling service: a tonic daemon over the core (`docs/method.md`, "Coupling"; the interface is `proto/calor/v1/calor.proto`).
//!
//! - `registry`: the domains and the verbs on them, transport-free;
//! - `batch`: batch runs of whole scenes;
//! - `gather`: the rendezvous of a partitioned participant's parts;
//! - `grpc`: the thin adapter (validate, convert, call the core);
//! - `metrics`: the Prometheus series `calor serve --metrics` serves, and
//!   `layer`, which counts and times every call;
//! - `status`: the one mapping of [`crate::CalorError`] to gRPC status codes;
//! - [`server`]: health, reflection, authentication, TLS, limits, shutdown
//!   (the public entry point, [`server::serve`]).

pub(crate) mod batch;
pub(crate) mod gather;
pub(crate) mod grpc;
pub(crate) mod layer;
pub(crate) mod metrics;
pub(crate) mod registry;
pub mod server;
pub(crate) mod status;

/// Code generated from `proto/calor/v1/calor.proto` at build time.
#[allow(missing_docs, clippy::all)]
pub mod proto {
    tonic::include_proto!("calor.v1");
    /// The encoded descriptors, for server reflection.
    pub(crate) const FILE_DESCRIPTOR_SET: &[u8] = tonic::include_file_descriptor_set!("calor_descriptor");
}

/// The daemon's limits (each has a `calor serve` flag).
#[derive(Debug, Clone)]
pub struct Limits {
    /// Particles per domain. Default 2·10⁷ (≈ 1.8 GB in f32 at 91 B per
    /// particle); range ≥ 1. Flag `--max-particles`.
    pub max_particles: usize,
    /// Memory of all domains together \[bytes\]. Default 16 GiB; range ≥ 1.
    /// Flag `--max-memory`.
    pub max_memory: u64,
    /// Largest gRPC message either way \[bytes\]. Default 64 MiB; range
    /// 64 KiB – 2 GiB. Flag `--max-message`. Fields are streamed in chunks below it.
    pub max_message: usize,
    /// Domains held at once. Default 64; range ≥ 1. Flag `--max-domains`.
    pub max_domains: usize,
    /// Integrator steps one coupling step may take (explicit substeps, or
    /// implicit steps of the scene's `time_step`): a dt far beyond the
    /// stability bound is refused instead of holding the domain for hours.
    /// Default 10⁶; range ≥ 1. Flag `--max-substeps`.
    pub max_substeps: u64,
    /// How long the parts of a collective call (a partitioned interface's
    /// registration, step, commit or rollback) wait for the last part \[s\]:
    /// past it the call fails for every part, naming the missing ones.
    /// A part's own deadline, when shorter, bounds its wait too. Default
    /// 60 s; range 0.001 – 86 400 s. Flag `--part-wait`.
    pub part_wait: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_particles: 20_000_000,
            max_memory: 16 << 30,
            max_message: 64 << 20,
            max_domains: 64,
            max_substeps: 1_000_000,
            part_wait: 60.0,
        }
    }
}

impl Limits {
    /// Doubles per chunk of a streamed field: the message limit less 4 KiB of
    /// headers, at 8 bytes per packed double.
    pub fn chunk_values(&self) -> usize {
        (self.max_message.saturating_sub(4096) / 8).max(1)
    }
}
