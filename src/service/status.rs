//! The one place where library errors become gRPC statuses: a code (the
//! table at the top of the proto file) and google.rpc error details —
//! an `ErrorInfo` on every error (domain `calor.v1`, the reason of
//! `calor.v1.ErrorReason` without its prefix, the diagnosis as metadata),
//! a `BadRequest.FieldViolation` naming a refused field, a `ResourceInfo`
//! for an unknown id.

use std::collections::HashMap;

use tonic::{Code, Status};
use tonic_types::{ErrorDetails, StatusExt};

use super::proto::ErrorReason;
use crate::error::CalorError;

/// The `domain` of every `ErrorInfo`.
pub(crate) const ERROR_DOMAIN: &str = "calor.v1";

/// The status code of an error (see the table at the top of the proto file).
pub fn code(e: &CalorError) -> Code {
    match e {
        CalorError::SceneFormat { .. } | CalorError::SceneInvalid { .. } | CalorError::InvalidArgument { .. } => {
            Code::InvalidArgument
        }
        CalorError::Geometry { .. } => Code::InvalidArgument,
        CalorError::NotFound { .. } => Code::NotFound,
        CalorError::Precondition { .. } => Code::FailedPrecondition,
        CalorError::Stale { .. } | CalorError::PartsMissing { .. } => Code::Aborted,
        CalorError::Limit { .. } => Code::ResourceExhausted,
        CalorError::Unavailable { .. } | CalorError::BackendUnavailable { .. } => Code::Unavailable,
        CalorError::Cancelled { .. } => Code::Cancelled,
        CalorError::DeadlineExceeded { .. } => Code::DeadlineExceeded,
        CalorError::Snapshot { .. } => Code::FailedPrecondition,
        // A solve that cannot go on from this state and these loads: the
        // caller's inputs, not a fault of the daemon.
        CalorError::SolverDiverged { .. }
        | CalorError::RadiationDiverged { .. }
        | CalorError::NonFinite { .. }
        | CalorError::StateRange { .. } => Code::FailedPrecondition,
        CalorError::Io { .. } | CalorError::Hdf5 { .. } | CalorError::Internal { .. } => Code::Internal,
    }
}

/// The error's reason and its diagnosis as `ErrorInfo` metadata.
fn reason(e: &CalorError) -> (ErrorReason, Vec<(&'static str, String)>) {
    use ErrorReason as R;
    let num = |v: f64| format!("{v:e}");
    match e {
        CalorError::SceneFormat { path, .. } => (R::InvalidScene, vec![("field", path.clone())]),
        CalorError::SceneInvalid { table, key, .. } => (R::InvalidScene, vec![("field", format!("{table}.{key}"))]),
        CalorError::Geometry { body, .. } => (R::InvalidScene, vec![("body", body.clone())]),
        CalorError::InvalidArgument { field, .. } => (R::InvalidArgument, vec![("field", field.clone())]),
        CalorError::NotFound { kind, name } => (R::NotFound, vec![("kind", kind.to_string()), ("name", name.clone())]),
        CalorError::Precondition { .. } => (R::FailedPrecondition, vec![]),
        CalorError::Stale { expected, committed } => {
            (R::StaleState, vec![("expected_time", num(*expected)), ("committed_time", num(*committed))])
        }
        CalorError::Limit { what, value, limit, flag } => (
            R::LimitExceeded,
            vec![
                ("what", what.to_string()),
                ("value", value.to_string()),
                ("limit", limit.to_string()),
                ("flag", flag.to_string()),
            ],
        ),
        CalorError::Unavailable { .. } => (R::ShuttingDown, vec![]),
        CalorError::BackendUnavailable { backend, .. } => (R::BackendUnavailable, vec![("backend", backend.clone())]),
        CalorError::Cancelled { time } => (R::Cancelled, vec![("time", num(*time))]),
        CalorError::DeadlineExceeded { seconds } => (R::DeadlineExceeded, vec![("deadline_seconds", num(*seconds))]),
        CalorError::PartsMissing { parts, missing, waited_seconds, .. } => (
            R::PartsMissing,
            vec![
                ("parts", parts.to_string()),
                ("missing_parts", missing.iter().map(|k| k.to_string()).collect::<Vec<_>>().join(",")),
                ("waited_seconds", num(*waited_seconds)),
            ],
        ),
        CalorError::Snapshot { .. } => (R::SnapshotUnusable, vec![]),
        CalorError::SolverDiverged { iterations, residual, tolerance, time } => (
            R::SolverDiverged,
            vec![
                ("iterations", iterations.to_string()),
                ("residual", num(*residual)),
                ("tolerance", num(*tolerance)),
                ("time", num(*time)),
            ],
        ),
        // The same reason as the linear solver's: a step's iteration that did not converge.
        CalorError::RadiationDiverged { iterations, change, tolerance, time } => (
            R::SolverDiverged,
            vec![
                ("solver", "radiation_newton".into()),
                ("iterations", iterations.to_string()),
                ("change", num(*change)),
                ("tolerance", num(*tolerance)),
                ("time", num(*time)),
            ],
        ),
        CalorError::NonFinite { particle, time } => {
            (R::NonFinite, vec![("particle", particle.to_string()), ("time", num(*time))])
        }
        CalorError::StateRange { limit, theta_origin } => {
            (R::StateOutOfRange, vec![("limit", num(*limit)), ("theta_origin", num(*theta_origin))])
        }
        CalorError::Io { .. } | CalorError::Hdf5 { .. } | CalorError::Internal { .. } => (R::Internal, vec![]),
    }
}

/// The `ErrorInfo.reason` string of a reason: its name without `ERROR_REASON_`.
pub(crate) fn reason_name(r: ErrorReason) -> &'static str {
    r.as_str_name().trim_start_matches("ERROR_REASON_")
}

impl From<CalorError> for Status {
    fn from(e: CalorError) -> Status {
        let c = code(&e);
        if c == Code::Internal {
            tracing::warn!(error = %e, "request failed");
        }
        let (r, meta) = reason(&e);
        let mut details = ErrorDetails::new();
        let metadata: HashMap<String, String> = meta.iter().map(|(k, v)| (k.to_string(), v.clone())).collect();
        details.set_error_info(reason_name(r), ERROR_DOMAIN, metadata);
        match &e {
            CalorError::InvalidArgument { field, reason } => {
                details.add_bad_request_violation(field.clone(), reason.clone());
            }
            CalorError::SceneInvalid { table, key, reason } => {
                details.add_bad_request_violation(format!("scene_toml: [{table}] {key}"), reason.clone());
            }
            CalorError::SceneFormat { path, reason } => {
                details.add_bad_request_violation(format!("scene_toml: {path}"), reason.clone());
            }
            CalorError::Geometry { body, reason } => {
                details.add_bad_request_violation(format!("scene_toml: body `{body}`"), reason.clone());
            }
            CalorError::NotFound { kind, name } => {
                details.set_resource_info(kind.to_string(), name.clone(), "", e.to_string());
            }
            _ => {}
        }
        Status::with_error_details(c, client_message(&e), details)
    }
}

/// The message a client reads: the error's, with the daemon's folders cut
/// from the paths it names (a client learns file names, never where the
/// daemon keeps them; the log has the full message).
pub(crate) fn client_message(e: &CalorError) -> String {
    let msg = e.to_string();
    let path = match e {
        CalorError::Io { path, .. } | CalorError::Snapshot { path, .. } | CalorError::Hdf5 { path, .. } => path,
        _ => return msg,
    };
    match path.parent().map(|p| p.display().to_string()).filter(|p| !p.is_empty()) {
        Some(folder) => {
            tracing::warn!(error = %msg, "request failed on a daemon file");
            msg.replace(&format!("{folder}/"), "").replace(&folder, ".")
        }
        None => msg,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_files_without_the_daemons_folders() {
        let e = CalorError::Snapshot {
            path: "/srv/calor/state/a.h5".into(),
            reason: "not a readable HDF5 file (unable to open /srv/calor/state/a.h5)".into(),
        };
        let s = Status::from(e);
        assert!(!s.message().contains("/srv"), "{}", s.message());
        assert!(s.message().contains("a.h5"), "{}", s.message());
    }

    #[test]
    fn codes_messages_and_details_carry_the_diagnosis() {
        let e = CalorError::InvalidArgument { field: "loads[0].flux.q[3]".into(), reason: "NaN".into() };
        let s = Status::from(e);
        assert_eq!(s.code(), Code::InvalidArgument);
        assert!(s.message().contains("loads[0].flux.q[3]"));
        let d = s.get_error_details();
        let v = &d.bad_request().expect("BadRequest").field_violations[0];
        assert_eq!((v.field.as_str(), v.description.as_str()), ("loads[0].flux.q[3]", "NaN"));
        let info = d.error_info().expect("ErrorInfo");
        assert_eq!((info.reason.as_str(), info.domain.as_str()), ("INVALID_ARGUMENT", ERROR_DOMAIN));

        let s = Status::from(CalorError::NotFound { kind: "domain", name: "dx".into() });
        assert_eq!((s.code(), s.message()), (Code::NotFound, "domain `dx` not found"));
        let r = s.get_error_details().resource_info().cloned().expect("ResourceInfo");
        assert_eq!((r.resource_type.as_str(), r.resource_name.as_str()), ("domain", "dx"));

        let s = Status::from(CalorError::Limit { what: "particles", value: 9, limit: 3, flag: "--max-particles" });
        assert_eq!(s.code(), Code::ResourceExhausted);
        assert!(s.message().contains("--max-particles"));
        assert_eq!(s.get_error_details().error_info().unwrap().metadata["flag"], "--max-particles");

        // Divergence is the caller's precondition, not a daemon fault, and carries the residual.
        let s = Status::from(CalorError::SolverDiverged { iterations: 50, residual: 3e-4, tolerance: 1e-8, time: 2.0 });
        assert_eq!(s.code(), Code::FailedPrecondition);
        let info = s.get_error_details().error_info().cloned().unwrap();
        assert_eq!(info.reason, "SOLVER_DIVERGED");
        assert_eq!(info.metadata["residual"].parse::<f64>().unwrap(), 3e-4);
        assert_eq!(info.metadata["iterations"], "50");
    }
}
