//! STL files, ASCII and binary: the reader, the mesh checks, the cost check and small fills.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let dir = std::env::temp_dir().join(format!("calor-fuzz-stl-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    calor::fuzzing::stl(data, &dir.join("mesh.stl"));
});
