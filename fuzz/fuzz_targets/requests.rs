//! gRPC requests: protobuf decoding, then the service's validation and the
//! registry, on a fresh daemon state with one small coupled domain.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

static REQUESTS: OnceLock<calor::fuzzing::Requests> = OnceLock::new();

fuzz_target!(|data: &[u8]| {
    REQUESTS.get_or_init(Default::default).run(data);
});
