//! Generates the client side of the gRPC service from the repository's
//! `proto/` (the same file the daemon and the Python client are built from).
//! Needs `protoc` (Debian: protobuf-compiler).

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let proto = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../proto");
    println!("cargo:rerun-if-changed={}", proto.display());
    // The shared library's soname: programs linked against 0.x find
    // libcalor_client.so.0 (the install step's links).
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("linux") {
        println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libcalor_client.so.0");
    }
    tonic_prost_build::configure()
        .build_server(false)
        .compile_protos(&[proto.join("calor/v1/calor.proto")], &[proto])?;
    Ok(())
}
