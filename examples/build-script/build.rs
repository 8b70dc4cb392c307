//! Bakes the environment into OUT_DIR: SH9 (as `sh9.rs`) and a small BRDF LUT (as
//! `brdf_lut.rs`), both for `include!`. A rebuild with nothing changed does not rerun this
//! script (cargo:rerun-if-changed); a rerun with the same input and options writes nothing
//! (iblbake's content-hash cache).

use iblbake::{encode::code, products::lut, Bake, GeometryTerm, Products};
use std::path::PathBuf;

fn main() {
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    let sky = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/studio.exr");
    let baked = Bake::new(&sky)
        .products(Products::SH9)
        .out_dir(out.join("ibl"))
        .cargo_rerun(true)
        .run()
        .unwrap_or_else(|e| panic!("{e}"));
    println!("cargo:warning=iblbake: {}", if baked.cached { "cached" } else { "baked" });
    std::fs::copy(out.join("ibl/sh9.rs"), out.join("sh9.rs")).expect("sh9.rs written");
    let table = lut::bake_quadrature(16, 16, GeometryTerm::SmithGgxCorrelated);
    let src = code::lut(&table, None, GeometryTerm::SmithGgxCorrelated, code::Language::Rust);
    std::fs::write(out.join("brdf_lut.rs"), src).expect("OUT_DIR is writable");
    println!("cargo:rerun-if-changed=build.rs");
    // `cargo xtask bench` times a default full bake from here (with and without the
    // build-override above): set IBLBAKE_EXAMPLE_FULL_BAKE to any new value to rerun it.
    println!("cargo:rerun-if-env-changed=IBLBAKE_EXAMPLE_FULL_BAKE");
    if std::env::var_os("IBLBAKE_EXAMPLE_FULL_BAKE").is_some() {
        let sunrise = sky.with_file_name("sunrise.exr");
        let t = std::time::Instant::now();
        Bake::new(&sunrise)
            .out_dir(out.join("full"))
            .force(true)
            .run()
            .unwrap_or_else(|e| panic!("{e}"));
        let ms = t.elapsed().as_secs_f64() * 1e3;
        println!("cargo:warning=iblbake: full bake in {ms:.0} ms");
    }
}
