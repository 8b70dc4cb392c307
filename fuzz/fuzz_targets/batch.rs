//! `cargo fuzz run batch`: iblbake::fuzzing::batch on arbitrary bytes.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| iblbake::fuzzing::batch(data));
