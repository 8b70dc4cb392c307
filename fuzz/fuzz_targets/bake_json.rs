//! `cargo fuzz run bake_json`: iblbake::fuzzing::bake_json on arbitrary bytes.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| iblbake::fuzzing::bake_json(data));
