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
    let manifest_path = out_dir.join("bake.json");
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(&manifest_path).ok()?).ok()?;
    if m.get("cache_key")?.as_str()? != key {
        return None;
    }
    let mut files = Vec::new();
    for product in m.get("products")?.as_object()?.values() {
        for f in product
            .get("files")
            .and_then(|f| f.as_array())
            .into_iter()
            .flatten()
        {
            let path = out_dir.join(f.get("path")?.as_str()?);
            let bytes = std::fs::read(&path).ok()?;
            if blake3::hash(&bytes).to_hex().as_str() != f.get("blake3")?.as_str()? {
                return None;
            }
            files.push(path);
        }
    }
    files.push(manifest_path);
    Some((files, m))
}
