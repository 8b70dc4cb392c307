//! Entry points of every parser for the `cargo fuzz` targets (fuzz/) and for the stable test
//! that replays their corpus (tests/fuzz_corpus.rs): each takes untrusted bytes, may fail,
//! and must never panic or abort. Not part of the API.

use std::path::Path;

/// The memory budget the fuzz targets run under (libFuzzer's own limit is 2 GiB).
pub const BUDGET: u64 = 256 << 20;

fn budget() {
    crate::limits::set_max_memory(BUDGET);
}

/// Any input file through the input layer: EXR, Radiance HDR, PNG, JPEG, KTX2 or DDS, told
/// apart by content, laid out by shape, validated.
pub fn input(bytes: &[u8]) {
    budget();
    let _ = crate::input::from_bytes(
        Path::new("fuzz-input"),
        bytes.to_vec(),
        crate::input::NonFinitePolicy::Replace,
    );
}

/// A KTX2 file as `info`, `stats` and the cube input read it.
pub fn ktx2(bytes: &[u8]) {
    budget();
    let _ = crate::encode::ktx2::check(bytes);
    let _ = crate::encode::ktx2::decode_levels(bytes, 3);
    let _ = crate::input::containers::ktx2_cube(bytes);
}

/// A KTX1 file (Filament's): its header, key/values and every level.
pub fn ktx1(bytes: &[u8]) {
    budget();
    if let Ok(k) = crate::encode::ktx1::read(bytes) {
        let _ = k.check();
        for level in 0..k.levels.len().min(4) {
            let _ = k.level_rgb(level);
        }
    }
}

/// A DDS cube.
pub fn dds(bytes: &[u8]) {
    budget();
    let _ = crate::input::containers::dds_cube(bytes);
}

/// A glTF (JSON) or GLB scene, planned.
#[cfg(feature = "scene")]
pub fn gltf(bytes: &[u8]) {
    budget();
    if let Ok(scene) = crate::scene::from_bytes(Path::new("/nonexistent/fuzz.gltf"), bytes) {
        let opts = crate::bake::Options::default();
        let settings = crate::scene::plan::Settings::of(&opts, false);
        let _ = crate::scene::plan::plan(&scene, settings);
    }
}

/// A batch manifest (JSON), checked as `iblbake batch` checks it before running jobs.
pub fn batch(bytes: &[u8]) {
    budget();
    if let Ok(m) = serde_json::from_slice::<crate::batch::Manifest>(bytes) {
        let _ = m.check(Path::new("/nonexistent/batch"));
    }
}

/// A bake.json, read as the cache and the commit read an earlier bake's.
pub fn bake_json(bytes: &[u8]) {
    budget();
    if bytes.len() as u64 > crate::manifest::MAX_MANIFEST_BYTES {
        return;
    }
    if let Ok(m) = serde_json::from_slice::<serde_json::Value>(bytes) {
        let files = crate::manifest::listed_files(&m);
        let _ =
            crate::output::cached_outputs(files.into_iter().map(|(p, _)| p.into()).collect(), &m);
    }
}

/// A fuzz target's entry point.
pub type Target = fn(&[u8]);

/// Every target by name, as the corpus directories are named.
pub const TARGETS: &[(&str, Target)] = &[
    ("input", input),
    ("ktx2", ktx2),
    ("ktx1", ktx1),
    ("dds", dds),
    #[cfg(feature = "scene")]
    ("gltf", gltf),
    ("batch", batch),
    ("bake_json", bake_json),
];
