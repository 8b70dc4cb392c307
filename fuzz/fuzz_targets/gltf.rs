//! `cargo fuzz run gltf`: iblbake::fuzzing::gltf on arbitrary bytes.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| iblbake::fuzzing::gltf(data));
