//! `cargo fuzz run input`: iblbake::fuzzing::input on arbitrary bytes.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| iblbake::fuzzing::input(data));
