//! `cargo xtask engines` (part of `cargo xtask test`): the engines' own loaders read a bake.
//! Bakes `fixtures/sunrise.exr` six ways into `target/engine-check/` (default; bevy, with
//! and without zstd, and as B10G11R11 and BC6H; filament into a directory named `sunrise`, as `cmgen --deploy` names its
//! files), then runs
//! - `engines/bevy-check` (a crate on `bevy_image` with `ktx2` + `zstd_rust`): Bevy's KTX2
//!   loader on every file of the bevy bakes (RGB9E5, B10G11R11 and BC6H, each with zstd);
//! - `engines/node/check.mjs` (npm `filament`, `ktx-parse`, `zstddec`, installed into
//!   `target/node-engines`): Filament's `Ktx1Bundle` on every KTX1 file, and every zstd level
//!   inflated by an independent decoder.

use crate::root;
use iblbake::{Bake, Precision, Profile};
use std::path::Path;
use std::process::Command;

fn bake(
    out: &Path,
    profile: Profile,
    zstd: Option<Option<i32>>,
    precision: Option<Precision>,
) -> Result<(), String> {
    let mut b = Bake::new(root().join("fixtures/sunrise.exr"))
        .out_dir(out)
        .profile(profile)
        .force(true);
    if let Some(z) = zstd {
        b = b.zstd(z);
    }
    if let Some(p) = precision {
        b = b.precision(p);
    }
    b.run()
        .map(|_| ())
        .map_err(|e| format!("{}: {e}", out.display()))
}

pub fn run(args: &[String]) -> Result<(), String> {
    if !args.is_empty() {
        return Err("usage: cargo xtask engines".into());
    }
    let work = root().join("target").join("engine-check");
    let _ = std::fs::remove_dir_all(&work);
    let (default, bevy, plain, filament) = (
        work.join("default"),
        work.join("bevy"),
        work.join("bevy-plain"),
        work.join("sunrise"),
    );
    let (packed, blocks) = (work.join("bevy-b10g11r11"), work.join("bevy-bc6h"));
    bake(&default, Profile::Default, None, None)?;
    bake(&bevy, Profile::Bevy, None, None)?;
    bake(&plain, Profile::Bevy, Some(None), None)?;
    bake(&packed, Profile::Bevy, None, Some(Precision::B10g11r11))?;
    bake(&blocks, Profile::Bevy, None, Some(Precision::Bc6h))?;
    bake(&filament, Profile::Filament, None, None)?;

    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    crate::run_command(
        "Bevy's KTX2 loader (engines/bevy-check)",
        Command::new(&cargo)
            .args(["run", "--quiet", "--release", "--locked", "--manifest-path"])
            .arg(root().join("engines/bevy-check/Cargo.toml"))
            .arg("--")
            .arg(&default)
            .args([&bevy, &packed, &blocks])
            .env("CARGO_TARGET_DIR", root().join("target/bevy-check")),
    )?;

    let node = root().join("target").join("node-engines");
    std::fs::create_dir_all(&node).map_err(|e| e.to_string())?;
    for f in ["package.json", "check.mjs"] {
        std::fs::copy(root().join("engines/node").join(f), node.join(f))
            .map_err(|e| format!("{f}: {e}"))?;
    }
    if !node.join("node_modules/filament/filament.wasm").exists() {
        crate::run_command(
            "npm install (filament, ktx-parse, zstddec)",
            Command::new("npm")
                .args(["install", "--no-audit", "--no-fund", "--silent"])
                .current_dir(&node),
        )?;
    }
    crate::run_command(
        "Filament's Ktx1Bundle and ktx-parse + zstddec (engines/node/check.mjs)",
        Command::new("node")
            .arg("check.mjs")
            .args([&filament, &default, &bevy, &plain, &packed, &blocks])
            .current_dir(&node),
    )
}
