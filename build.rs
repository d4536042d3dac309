//! Generates the gRPC service code from `proto/` (the same files the Python
//! client is generated from). Needs `protoc` (Debian: protobuf-compiler).

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR")?);
    println!("cargo:rerun-if-changed=proto");
    tonic_prost_build::configure()
        .file_descriptor_set_path(out.join("calor_descriptor.bin"))
        .compile_protos(&["proto/calor/v1/calor.proto"], &["proto"])?;
    Ok(())
}
