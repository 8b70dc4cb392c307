//! `cargo xtask renders [--engine babylon|filament] [--json FILE]` (part of `cargo xtask test`; one line says it was
//! skipped where Chromium cannot be installed): engines render a bake, in headless Chromium
//! on SwiftShader's WebGL2, each checked against the CPU render of its own lookup and against
//! the brute-force truth:
//! - `babylon.rs`: Babylon.js from a `--profile babylon` `.env`, and Babylon's own
//!   prefiltering of the HDRI;
//! - `filament.rs`: Filament (npm `filament`, gltfio's ubershaders) from a
//!   `--profile filament` bake's KTX1 and SH;
//! - `common.rs`: what both share (the pages' float images, per-sphere sums, PNGs);
//! - `glb.rs`: the sphere grid as a GLB, for Filament's gltfio.
//!
//! `--json FILE` writes every engine's, route's and sphere's numbers.

mod babylon;
mod common;
mod filament;
mod glb;

use std::path::PathBuf;

pub fn run(args: &[String]) -> Result<(), String> {
    let usage =
        || "usage: cargo xtask renders [--engine babylon|filament] [--json FILE]".to_string();
    let (mut json_out, mut engines): (Option<PathBuf>, Vec<&str>) =
        (None, vec!["babylon", "filament"]);
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match (a.as_str(), it.next()) {
            ("--json", Some(f)) => json_out = Some(PathBuf::from(f)),
            ("--engine", Some(e)) if e == "babylon" || e == "filament" => {
                engines = vec![if e == "babylon" {
                    "babylon"
                } else {
                    "filament"
                }]
            }
            _ => return Err(usage()),
        }
    }
    let Some(exe) = crate::browser::chromium_or_skip("renders")? else {
        return Ok(());
    };
    let mut report = Vec::new();
    for e in engines {
        report.extend(if e == "babylon" {
            babylon::run(&exe)?
        } else {
            filament::run(&exe)?
        });
    }
    if let Some(path) = json_out {
        std::fs::write(
            &path,
            serde_json::to_string_pretty(&report).unwrap_or_default(),
        )
        .map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(())
}
