//! `cargo fuzz run ktx2`: iblbake::fuzzing::ktx2 on arbitrary bytes.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| iblbake::fuzzing::ktx2(data));
