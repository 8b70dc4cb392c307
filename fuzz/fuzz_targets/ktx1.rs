//! `cargo fuzz run ktx1`: iblbake::fuzzing::ktx1 on arbitrary bytes.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| iblbake::fuzzing::ktx1(data));
