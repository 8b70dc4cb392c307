//! What several subcommands share: writing a file atomically, the contact sheet of a bake, and a
//! scene's plan.

use iblbake::output;
use std::path::Path;

/// Renders the contact sheet of the bake in `dir` into `out` (atomically); its size.
pub fn write_preview(dir: &Path, out: &Path) -> Result<(usize, usize), String> {
    let products = iblbake::preview::Products::read(dir).map_err(|e| e.to_string())?;
    let sheet = iblbake::preview::render(&products);
    let png = sheet.png().map_err(|e| e.to_string())?;
    write_file(out, &png)?;
    Ok((sheet.width, sheet.height))
}

/// Writes `bytes` to `out` atomically (an exclusive temporary beside it, then renamed).
pub fn write_file(out: &Path, bytes: &[u8]) -> Result<(), String> {
    output::write_file(out, bytes).map_err(|e| e.to_string())
}

/// Reads `path` and plans its bake.
pub fn scene_plan(
    path: &Path,
    settings: iblbake::plan::Settings,
) -> Result<iblbake::plan::Plan, String> {
    if settings.size == 0 || settings.size > 8192 {
        return Err(format!(
            "invalid option: --size {} is outside 1..=8192",
            settings.size
        ));
    }
    let scene = iblbake::scene::load(path).map_err(|e| e.to_string())?;
    Ok(iblbake::plan::plan(&scene, settings))
}
