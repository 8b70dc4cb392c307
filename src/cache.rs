//! The content-hash cache: a bake's key is the BLAKE3 of the crate version, every option and
//! the BLAKE3 of the input's bytes (not its path). A bake into a directory whose `bake.json` carries the
//! same key, with every file it lists present and unchanged, writes nothing.

use crate::bake::Options;
use std::path::{Path, PathBuf};

/// The cache key of baking the input whose BLAKE3 (hex) is `input_blake3` with `opts`, hex.
pub fn key(input_blake3: &str, opts: &Options) -> String {
    let mut h = blake3::Hasher::new();
    h.update(b"iblbake-cache-v2\0");
    h.update(env!("CARGO_PKG_VERSION").as_bytes());
    h.update(b"\0");
    // Options serialise without the thread count, which does not change the output.
    h.update(serde_json::to_string(opts).unwrap_or_default().as_bytes());
    h.update(b"\0");
    h.update(input_blake3.as_bytes());
    h.finalize().to_hex().to_string()
}

/// What an earlier bake in `out_dir` with key `key` left, if it is complete and unchanged:
/// its files (bake.json last) and its parsed manifest.
pub fn lookup(out_dir: &Path, key: &str) -> Option<(Vec<PathBuf>, serde_json::Value)> {
    let (files, m) = verify(out_dir).ok()?;
    (m.get("cache_key")?.as_str()? == key).then_some((files, m))
}

/// Checks that `dir` holds one complete bake: a bake.json whose every listed file is present
/// with the BLAKE3 it records. Its files (bake.json last) and manifest, or what is wrong.
pub fn verify(dir: &Path) -> Result<(Vec<PathBuf>, serde_json::Value), String> {
    let manifest_path = dir.join("bake.json");
    let m = crate::manifest::read(dir)?;
    let mut files = Vec::new();
    for (name, hash) in crate::manifest::listed_files(&m) {
        let path = dir.join(&name);
        let mut h = blake3::Hasher::new();
        let f = std::fs::File::open(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        std::io::copy(&mut std::io::BufReader::new(f), &mut h)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        if h.finalize().to_hex().as_str() != hash {
            return Err(format!(
                "{}: BLAKE3 differs from bake.json's",
                path.display()
            ));
        }
        files.push(path);
    }
    files.push(manifest_path);
    Ok((files, m))
}
