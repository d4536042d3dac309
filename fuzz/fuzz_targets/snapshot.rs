//! Snapshot files: reading (HDF5), the size and checksum checks, and restores.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let dir = std::env::temp_dir().join(format!("calor-fuzz-snapshot-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    calor::fuzzing::snapshot(data, &dir.join("snapshot.h5"));
});
