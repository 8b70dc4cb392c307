//! `cargo fuzz run dds`: iblbake::fuzzing::dds on arbitrary bytes.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| iblbake::fuzzing::dds(data));
