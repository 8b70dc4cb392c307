//! `cargo xtask engines` (part of `cargo xtask test`): the engines' own loaders read a bake.
//! Bakes `fixtures/sunrise.exr` four ways into `target/engine-check/` (default; bevy, with
//! and without zstd; filament into a directory named `sunrise`, as `cmgen --deploy` names its
//! files), then runs
//! - `engines/bevy-check` (a crate on `bevy_image` with `ktx2` + `zstd_rust`): Bevy's KTX2
//!   loader on every file of the bevy bake;
//! - `engines/node/check.mjs` (npm `filament`, `ktx-parse`, `zstddec`, installed into
//!   `target/node-engines`): Filament's `Ktx1Bundle` on every KTX1 file, and every zstd level
//!   inflated by an independent decoder.

use crate::root;
use iblbake::{Bake, Profile};
use std::path::Path;
use std::process::Command;

fn bake(out: &Path, profile: Profile, zstd: Option<Option<i32>>) -> Result<(), String> {
    let mut b = Bake::new(root().join("fixtures/sunrise.exr"))
        .out_dir(out)
        .profile(profile)
        .force(true);
    if let Some(z) = zstd {
        b = b.zstd(z);
    }
    b.run()
        .map(|_| ())
        .map_err(|e| format!("{}: {e}", out.display()))
}

fn run_step(what: &str, cmd: &mut Command) -> Result<(), String> {
    println!("==> {what}");
    let status = cmd
        .status()
        .map_err(|e| format!("{what}: cannot start: {e}"))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("{what} failed ({status})"))
    }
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
    bake(&default, Profile::Default, None)?;
    bake(&bevy, Profile::Bevy, None)?;
    bake(&plain, Profile::Bevy, Some(None))?;
    bake(&filament, Profile::Filament, None)?;

    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    run_step(
        "Bevy's KTX2 loader (engines/bevy-check)",
        Command::new(&cargo)
            .args(["run", "--quiet", "--release", "--locked", "--manifest-path"])
            .arg(root().join("engines/bevy-check/Cargo.toml"))
            .arg("--")
            .arg(&bevy)
            .arg(&default)
            .env("CARGO_TARGET_DIR", root().join("target/bevy-check")),
    )?;

    let node = root().join("target").join("node-engines");
    std::fs::create_dir_all(&node).map_err(|e| e.to_string())?;
    for f in ["package.json", "check.mjs"] {
        std::fs::copy(root().join("engines/node").join(f), node.join(f))
            .map_err(|e| format!("{f}: {e}"))?;
    }
    if !node.join("node_modules/filament/filament.wasm").exists() {
        run_step(
            "npm install (filament, ktx-parse, zstddec)",
            Command::new("npm")
                .args(["install", "--no-audit", "--no-fund", "--silent"])
                .current_dir(&node),
        )?;
    }
    run_step(
        "Filament's Ktx1Bundle and ktx-parse + zstddec (engines/node/check.mjs)",
        Command::new("node")
            .arg("check.mjs")
            .args([&filament, &default, &bevy, &plain])
            .current_dir(&node),
    )
}
