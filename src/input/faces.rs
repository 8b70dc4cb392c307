//! Six face files: a directory holding one file per face, or a path with `{face}` in it.
//! Face names: `px nx py ny pz nz` or `posx negx posy negy posz negz` (any case), each face
//! in CONVENTIONS.md's texel orientation (as KTX2, DDS and `cmft`'s face lists store them).

use std::path::{Path, PathBuf};

/// The face-name sets tried, in face order.
pub const NAMES: [[&str; 6]; 2] = [
    ["px", "nx", "py", "ny", "pz", "nz"],
    ["posx", "negx", "posy", "negy", "posz", "negz"],
];

/// Extensions of face files.
const EXTENSIONS: [&str; 5] = ["exr", "hdr", "png", "jpg", "jpeg"];

/// Whether `path` names six face files rather than one image.
pub fn is_faces(path: &Path) -> bool {
    path.is_dir() || path.to_string_lossy().contains("{face}")
}

/// The six files `path` names, in face order, or the one-line reason it names none.
pub fn resolve(path: &Path) -> Result<[PathBuf; 6], String> {
    let text = path.to_string_lossy();
    if text.contains("{face}") {
        for set in NAMES {
            let files: Vec<PathBuf> = set
                .iter()
                .map(|f| PathBuf::from(text.replace("{face}", f)))
                .collect();
            if files.iter().all(|f| f.is_file()) {
                return Ok(files.try_into().expect("six"));
            }
        }
        let missing: Vec<String> = NAMES[0]
            .iter()
            .map(|f| text.replace("{face}", f))
            .filter(|f| !Path::new(f).is_file())
            .collect();
        return Err(format!(
            "the pattern names no six face files (with px..nz: missing {}; posx..negz tried too)",
            missing.join(", ")
        ));
    }
    let entries: Vec<PathBuf> = std::fs::read_dir(path)
        .map_err(|e| format!("cannot list the directory: {e}"))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
        })
        .collect();
    let stem = |p: &Path| {
        p.file_stem()
            .and_then(|s| s.to_str())
            .map(|s| s.to_ascii_lowercase())
            .unwrap_or_default()
    };
    for set in NAMES {
        let mut found: Vec<PathBuf> = Vec::new();
        for f in set {
            let mut hits: Vec<&PathBuf> = entries.iter().filter(|p| stem(p) == f).collect();
            hits.sort();
            match hits.len() {
                1 => found.push(hits[0].clone()),
                0 => break,
                _ => {
                    return Err(format!(
                        "holds {} files for face {f} ({}): one is needed",
                        hits.len(),
                        hits.iter()
                            .map(|p| p.display().to_string())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ))
                }
            }
        }
        if found.len() == 6 {
            return Ok(found.try_into().expect("six"));
        }
    }
    Err("is a directory holding no six face files named px, nx, py, ny, pz, nz (or posx..negz) with an .exr, .hdr, .png or .jpg extension".into())
}
