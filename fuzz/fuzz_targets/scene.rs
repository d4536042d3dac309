//! Scene text: parsing, validation, the cost check and small builds.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let dir = std::env::temp_dir().join(format!("calor-fuzz-scene-{}", std::process::id()));
        let _ = std::fs::create_dir_all(&dir);
        calor::fuzzing::scene(text, &dir);
    }
});
