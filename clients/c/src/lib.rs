//! Calor's C client library: the C ABI of `include/calor.h` over the same
//! tonic stack as the daemon, so that a C, C++ or Fortran flow code couples
//! to `calor serve` without building gRPC C++.
//!
//! Layers: `failure` turns a gRPC status (with its google.rpc details) or a
//! refused argument into the per-handle last error; `conn` holds one
//! connection and its runtime; `handle` the two opaque handles; `step`
//! the retry-safe coupling step; `ffi` the `extern "C"` functions, each a
//! panic boundary.

mod conn;
mod failure;
mod ffi;
mod handle;
mod step;

/// The generated client of calor.v1 (`proto/calor/v1/calor.proto`).
#[allow(missing_docs, clippy::all)]
mod proto {
    tonic::include_proto!("calor.v1");
}
