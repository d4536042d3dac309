//! Typed errors of the library. Each variant carries its diagnosis: the
//! scene table and key, the offending value, or the solver's residual.
//! Binaries wrap them in `anyhow`; the service maps them to gRPC status codes
//! in one place (`service::status`).

use std::path::PathBuf;

/// Everything that can go wrong in Calor's core.
#[derive(Debug, thiserror::Error)]
pub enum CalorError {
    /// The scene text could not be read as TOML of the expected shape
    /// (syntax, unknown key, missing key, wrong type).
    #[error("scene: `{path}`: {reason}")]
    SceneFormat {
        /// Dotted path of the table and key, e.g. `numerics.spacing` or `body[1].shape`.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// The scene parsed, but a value is not acceptable.
    #[error("scene: [{table}] `{key}`: {reason}")]
    SceneInvalid {
        /// The table, e.g. `numerics` or `boundary[2]` (0-based index in the file).
        table: String,
        /// The key within that table.
        key: String,
        /// Why the value is rejected.
        reason: String,
    },
    /// A geometry could not be built (empty body, unreadable STL, ...).
    #[error("geometry of body `{body}`: {reason}")]
    Geometry {
        /// The body's name.
        body: String,
        /// What went wrong.
        reason: String,
    },
    /// The conjugate-gradient solve did not reach its tolerance.
    #[error(
        "conjugate gradients did not converge in {iterations} iterations: relative residual {residual:.3e} > tolerance {tolerance:.3e} (t = {time} s)"
    )]
    SolverDiverged {
        /// Iterations done.
        iterations: usize,
        /// Final relative residual ‖b − A x‖ / ‖b‖.
        residual: f64,
        /// The requested tolerance.
        tolerance: f64,
        /// Simulated time at which the step started \[s\].
        time: f64,
    },
    /// The Newton iteration of an implicit step with radiating walls did not
    /// settle the wall temperatures its radiation is linearised about.
    #[error(
        "the radiation Newton iteration did not converge in {iterations} iterations: wall temperatures still moved by {change:.3e} of themselves > tolerance {tolerance:.3e} (t = {time} s; a shorter time_step, or a larger radiation_max_iterations)"
    )]
    RadiationDiverged {
        /// Iterations done.
        iterations: usize,
        /// The largest relative change of a wall temperature in the last iteration [-].
        change: f64,
        /// The requested tolerance (`radiation_tolerance`) [-].
        tolerance: f64,
        /// Simulated time at which the step started \[s\].
        time: f64,
    },
    /// The state became non-finite (a NaN or infinity in the temperature).
    #[error("temperature became non-finite at particle {particle} at t = {time} s")]
    NonFinite {
        /// Particle index.
        particle: usize,
        /// Simulated time \[s\].
        time: f64,
    },
    /// The temperature left the range the GPU backend's fixed-point state holds.
    #[error("temperature left the GPU state's range |T − T_θ| < {limit} K (T_θ = {theta_origin} K, the state's origin): the run diverged or heats beyond it")]
    StateRange {
        /// Largest |T − T_θ| held \[K\].
        limit: f64,
        /// The origin T_θ of the state θ = T − T_θ (`Model::theta_origin`) \[K\].
        theta_origin: f64,
    },
    /// A value passed through the library API is not acceptable.
    #[error("argument `{field}`: {reason}")]
    InvalidArgument {
        /// The argument's name.
        field: String,
        /// Why it is rejected.
        reason: String,
    },
    /// The requested backend is not available here.
    #[error("backend `{backend}` is not available: {reason}")]
    BackendUnavailable {
        /// Backend name.
        backend: String,
        /// Why.
        reason: String,
    },
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A snapshot file cannot be used (truncated, corrupted, incompatible).
    #[error("snapshot {path}: {reason}")]
    Snapshot {
        /// The file.
        path: PathBuf,
        /// Why it is refused.
        reason: String,
    },
    /// A domain, interface or snapshot that does not exist.
    #[error("{kind} `{name}` not found")]
    NotFound {
        /// What was looked for: "domain", "interface", "snapshot".
        kind: &'static str,
        /// The name or id asked for.
        name: String,
    },
    /// A request out of order (a plain step while a tentative one is pending, ...).
    #[error("{reason}")]
    Precondition {
        /// What is out of order and how to fix it.
        reason: String,
    },
    /// A step asked to start from a committed state the domain is not in
    /// (its `expected_time`): nothing was applied.
    #[error(
        "the committed state is at t = {committed} s, not at the expected t = {expected} s: the step was not applied"
    )]
    Stale {
        /// The committed time the request expected \[s\].
        expected: f64,
        /// The domain's committed time \[s\].
        committed: f64,
    },
    /// A limit of the service would be exceeded.
    #[error("{what}: {value} exceeds the limit {limit} (raise it with {flag})")]
    Limit {
        /// The quantity limited.
        what: &'static str,
        /// The value asked for.
        value: u64,
        /// The limit.
        limit: u64,
        /// The daemon flag that sets it.
        flag: &'static str,
    },
    /// The service no longer takes work (it is shutting down).
    #[error("unavailable: {reason}")]
    Unavailable {
        /// Why.
        reason: String,
    },
    /// A failure inside the service that is not the caller's doing (a worker
    /// thread that panicked, a step's worker that ended without an answer).
    #[error("internal: {reason}")]
    Internal {
        /// What failed.
        reason: String,
    },
    /// A run was cancelled by its client.
    #[error("cancelled at t = {time} s")]
    Cancelled {
        /// Simulated time reached \[s\].
        time: f64,
    },
    /// A call that did not end before its caller's deadline (gRPC's
    /// `grpc-timeout`); a step is stopped and undone.
    #[error("the caller's deadline of {seconds} s passed before the call ended; nothing was applied")]
    DeadlineExceeded {
        /// The caller's deadline, from the call's start \[s\].
        seconds: f64,
    },
    /// A collective call of a partitioned participant that failed for every
    /// part: parts that did not arrive in time, or that were gone before it
    /// ended. Nothing was applied.
    #[error("{what} of {parts} parts failed, nothing applied: {reason} (missing parts: {})", list(missing))]
    PartsMissing {
        /// The call ("the step", "the registration of `wall`", ...).
        what: String,
        /// The participant's part count [-].
        parts: usize,
        /// The parts missing, by index.
        missing: Vec<usize>,
        /// What happened (the wait that passed, the part that left).
        reason: String,
        /// How long the first part waited \[s\].
        waited_seconds: f64,
    },
    /// An HDF5 call failed.
    #[error("HDF5 {path}: {source}")]
    Hdf5 {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: hdf5::Error,
    },
}

/// Indices as a message lists them: `1, 3`.
fn list(v: &[usize]) -> String {
    v.iter().map(|k| k.to_string()).collect::<Vec<_>>().join(", ")
}

impl CalorError {
    /// A copy of the error, for answering every part of a collective call
    /// the same failure: I/O and HDF5 errors, whose causes cannot be
    /// copied, become [`CalorError::Internal`] with their message (the same
    /// status code).
    pub(crate) fn duplicate(&self) -> CalorError {
        use CalorError as E;
        match self {
            E::SceneFormat { path, reason } => E::SceneFormat { path: path.clone(), reason: reason.clone() },
            E::SceneInvalid { table, key, reason } => {
                E::SceneInvalid { table: table.clone(), key: key.clone(), reason: reason.clone() }
            }
            E::Geometry { body, reason } => E::Geometry { body: body.clone(), reason: reason.clone() },
            E::SolverDiverged { iterations, residual, tolerance, time } => {
                E::SolverDiverged { iterations: *iterations, residual: *residual, tolerance: *tolerance, time: *time }
            }
            E::RadiationDiverged { iterations, change, tolerance, time } => {
                E::RadiationDiverged { iterations: *iterations, change: *change, tolerance: *tolerance, time: *time }
            }
            E::NonFinite { particle, time } => E::NonFinite { particle: *particle, time: *time },
            E::StateRange { limit, theta_origin } => E::StateRange { limit: *limit, theta_origin: *theta_origin },
            E::InvalidArgument { field, reason } => E::InvalidArgument { field: field.clone(), reason: reason.clone() },
            E::BackendUnavailable { backend, reason } => {
                E::BackendUnavailable { backend: backend.clone(), reason: reason.clone() }
            }
            E::Snapshot { path, reason } => E::Snapshot { path: path.clone(), reason: reason.clone() },
            E::NotFound { kind, name } => E::NotFound { kind, name: name.clone() },
            E::Precondition { reason } => E::Precondition { reason: reason.clone() },
            E::Stale { expected, committed } => E::Stale { expected: *expected, committed: *committed },
            E::Limit { what, value, limit, flag } => E::Limit { what, value: *value, limit: *limit, flag },
            E::Unavailable { reason } => E::Unavailable { reason: reason.clone() },
            E::Internal { reason } => E::Internal { reason: reason.clone() },
            E::Cancelled { time } => E::Cancelled { time: *time },
            E::DeadlineExceeded { seconds } => E::DeadlineExceeded { seconds: *seconds },
            E::PartsMissing { what, parts, missing, reason, waited_seconds } => E::PartsMissing {
                what: what.clone(),
                parts: *parts,
                missing: missing.clone(),
                reason: reason.clone(),
                waited_seconds: *waited_seconds,
            },
            E::Io { .. } | E::Hdf5 { .. } => E::Internal { reason: self.to_string() },
        }
    }

    /// Shorthand for [`CalorError::SceneInvalid`].
    pub(crate) fn invalid(table: impl Into<String>, key: impl Into<String>, reason: impl Into<String>) -> Self {
        CalorError::SceneInvalid { table: table.into(), key: key.into(), reason: reason.into() }
    }
}

/// Result alias of the library.
pub type Result<T, E = CalorError> = std::result::Result<T, E>;
