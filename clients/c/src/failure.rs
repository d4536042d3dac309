//! Errors as the C caller reads them: a status code (the gRPC code), a
//! message, the field at fault, the ErrorReason and its metadata.

use std::ffi::{c_char, CStr, CString};

use tonic_types::StatusExt;

/// `CALOR_OK` and the gRPC status codes of calor.h's `calor_status`.
pub(crate) mod code {
    pub const OK: i32 = 0;
    pub const INVALID_ARGUMENT: i32 = 3;
    pub const DEADLINE_EXCEEDED: i32 = 4;
    pub const NOT_FOUND: i32 = 5;
    pub const FAILED_PRECONDITION: i32 = 9;
    pub const INTERNAL: i32 = 13;
    pub const UNAVAILABLE: i32 = 14;
}

/// The names of the status codes, by number.
pub(crate) const NAMES: [&CStr; 17] = [
    c"OK",
    c"CANCELLED",
    c"UNKNOWN",
    c"INVALID_ARGUMENT",
    c"DEADLINE_EXCEEDED",
    c"NOT_FOUND",
    c"ALREADY_EXISTS",
    c"PERMISSION_DENIED",
    c"RESOURCE_EXHAUSTED",
    c"FAILED_PRECONDITION",
    c"ABORTED",
    c"OUT_OF_RANGE",
    c"UNIMPLEMENTED",
    c"INTERNAL",
    c"UNAVAILABLE",
    c"DATA_LOSS",
    c"UNAUTHENTICATED",
];

/// A failed call.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Failure {
    /// gRPC status code (never 0).
    pub code: i32,
    pub message: String,
    /// The request field or argument at fault; empty if none.
    pub field: String,
    /// calor.v1's ErrorReason without its prefix; empty if none.
    pub reason: String,
    /// The ErrorInfo's metadata (residual, limit, committed_time, ...).
    pub metadata: Vec<(String, String)>,
}

impl Failure {
    pub fn new(code: i32, message: impl Into<String>) -> Failure {
        Failure { code, message: message.into(), field: String::new(), reason: String::new(), metadata: Vec::new() }
    }

    /// An argument refused before anything is sent: INVALID_ARGUMENT naming it.
    pub fn argument(field: &str, reason: impl std::fmt::Display) -> Failure {
        Failure {
            field: field.to_string(),
            reason: "INVALID_ARGUMENT".into(),
            ..Failure::new(code::INVALID_ARGUMENT, format!("{field}: {reason}"))
        }
    }

    /// The daemon's answer: code, message and google.rpc details.
    pub fn from_status(s: &tonic::Status) -> Failure {
        let d = s.get_error_details();
        let mut f = Failure::new(s.code() as i32, s.message());
        if f.code == code::OK {
            // A status with code OK is never an error here; keep the call failed.
            f.code = code::INTERNAL;
        }
        if let Some(info) = d.error_info() {
            f.reason = info.reason.clone();
            let mut meta: Vec<_> = info.metadata.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
            meta.sort();
            f.metadata = meta;
        }
        if let Some(v) = d.bad_request().and_then(|b| b.field_violations.first()) {
            f.field = v.field.clone();
        }
        if f.message.is_empty() {
            f.message = format!("{} from the daemon", NAMES[f.code.clamp(0, 16) as usize].to_string_lossy());
        }
        f
    }

    /// A connection that could not be made or broke: UNAVAILABLE.
    pub fn transport(address: &str, e: &dyn std::error::Error) -> Failure {
        let mut msg = format!("no daemon answers at {address}: {e}");
        let mut src = e.source();
        while let Some(s) = src {
            msg.push_str(&format!(": {s}"));
            src = s.source();
        }
        Failure::new(code::UNAVAILABLE, msg)
    }
}

/// A string from C: not NULL and UTF-8, or an INVALID_ARGUMENT naming `field`.
///
/// # Safety
/// `p` is NULL or points to a NUL-terminated string.
pub(crate) unsafe fn text<'a>(p: *const c_char, field: &str) -> Result<&'a str, Failure> {
    if p.is_null() {
        return Err(Failure::argument(field, "is NULL"));
    }
    CStr::from_ptr(p).to_str().map_err(|e| Failure::argument(field, format!("is not UTF-8 ({e})")))
}

/// An optional string from C: NULL and "" are None.
///
/// # Safety
/// As [`text`].
pub(crate) unsafe fn optional_text<'a>(p: *const c_char, field: &str) -> Result<Option<&'a str>, Failure> {
    if p.is_null() {
        return Ok(None);
    }
    text(p, field).map(|s| Some(s).filter(|s| !s.is_empty()))
}

/// A C string (interior NULs, which no message should hold, become spaces).
pub(crate) fn c_string(s: &str) -> CString {
    CString::new(s.replace('\0', " ")).unwrap_or_default()
}

/// A handle's last error as C strings that live until the next call.
#[derive(Default)]
pub(crate) struct LastError {
    message: CString,
    field: CString,
    reason: CString,
    metadata: Vec<(String, CString)>,
}

impl LastError {
    pub fn set(&mut self, f: Option<&Failure>) {
        *self = match f {
            None => LastError::default(),
            Some(f) => LastError {
                message: c_string(&f.message),
                field: c_string(&f.field),
                reason: c_string(&f.reason),
                metadata: f.metadata.iter().map(|(k, v)| (k.clone(), c_string(v))).collect(),
            },
        }
    }
    pub fn message(&self) -> *const c_char {
        self.message.as_ptr()
    }
    pub fn field(&self) -> *const c_char {
        self.field.as_ptr()
    }
    pub fn reason(&self) -> *const c_char {
        self.reason.as_ptr()
    }
    pub fn detail(&self, key: &str) -> *const c_char {
        self.metadata.iter().find(|(k, _)| k == key).map_or(std::ptr::null(), |(_, v)| v.as_ptr())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tonic_types::ErrorDetails;

    #[test]
    fn a_status_with_details_gives_code_field_reason_and_metadata() {
        let mut d = ErrorDetails::new();
        d.set_error_info("SOLVER_DIVERGED", "calor.v1", [("residual".to_string(), "0.5".to_string())]);
        d.add_bad_request_violation("loads[0].flux.q[3]", "is NaN");
        let s = tonic::Status::with_error_details(tonic::Code::FailedPrecondition, "diverged", d);
        let f = Failure::from_status(&s);
        assert_eq!(f.code, code::FAILED_PRECONDITION);
        assert_eq!(
            (f.message.as_str(), f.field.as_str(), f.reason.as_str()),
            ("diverged", "loads[0].flux.q[3]", "SOLVER_DIVERGED")
        );
        let mut e = LastError::default();
        e.set(Some(&f));
        let v = unsafe { CStr::from_ptr(e.detail("residual")) };
        assert_eq!(v.to_str().unwrap(), "0.5");
        assert!(e.detail("limit").is_null());
        e.set(None);
        assert_eq!(unsafe { CStr::from_ptr(e.message()) }.to_bytes(), b"");
    }

    #[test]
    fn a_plain_status_keeps_its_code_and_message() {
        let f = Failure::from_status(&tonic::Status::unavailable(""));
        assert_eq!(f.code, code::UNAVAILABLE);
        assert_eq!(f.message, "UNAVAILABLE from the daemon");
        assert!(f.field.is_empty() && f.reason.is_empty());
    }

    #[test]
    fn strings_from_c_are_checked() {
        assert_eq!(unsafe { text(std::ptr::null(), "scene_toml") }.unwrap_err().field, "scene_toml");
        let bad = [0xffu8, 0];
        let e = unsafe { text(bad.as_ptr().cast(), "name") }.unwrap_err();
        assert!(e.message.contains("not UTF-8"), "{}", e.message);
        assert_eq!(unsafe { optional_text(c"".as_ptr(), "token") }.unwrap(), None);
    }
}
