//! The one place where library errors become gRPC status codes.

use tonic::{Code, Status};

use crate::error::CalorError;

/// The status code of an error (see the table at the top of the proto file).
pub fn code(e: &CalorError) -> Code {
    match e {
        CalorError::SceneFormat { .. } | CalorError::SceneInvalid { .. } | CalorError::InvalidArgument { .. } => {
            Code::InvalidArgument
        }
        CalorError::Geometry { .. } => Code::InvalidArgument,
        CalorError::NotFound { .. } => Code::NotFound,
        CalorError::Precondition { .. } => Code::FailedPrecondition,
        CalorError::Limit { .. } => Code::ResourceExhausted,
        CalorError::Unavailable { .. } | CalorError::BackendUnavailable { .. } => Code::Unavailable,
        CalorError::Cancelled { .. } => Code::Cancelled,
        CalorError::Snapshot { .. } => Code::FailedPrecondition,
        CalorError::SolverDiverged { .. } | CalorError::NonFinite { .. } | CalorError::StateRange { .. } => {
            Code::Internal
        }
        CalorError::Io { .. } | CalorError::Hdf5 { .. } | CalorError::Internal { .. } => Code::Internal,
    }
}

impl From<CalorError> for Status {
    fn from(e: CalorError) -> Status {
        let c = code(&e);
        if c == Code::Internal {
            tracing::warn!(error = %e, "request failed");
        }
        Status::new(c, e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_and_messages_carry_the_field() {
        let e = CalorError::InvalidArgument { field: "loads[0].flux.q[3]".into(), reason: "NaN".into() };
        let s = Status::from(e);
        assert_eq!(s.code(), Code::InvalidArgument);
        assert!(s.message().contains("loads[0].flux.q[3]"));
        let s = Status::from(CalorError::NotFound { kind: "domain", name: "dx".into() });
        assert_eq!((s.code(), s.message()), (Code::NotFound, "domain `dx` not found"));
        let s = Status::from(CalorError::Limit { what: "particles", value: 9, limit: 3, flag: "--max-particles" });
        assert_eq!(s.code(), Code::ResourceExhausted);
        assert!(s.message().contains("--max-particles"));
    }
}
