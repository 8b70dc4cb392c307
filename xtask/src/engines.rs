//! `cargo xtask engines` (part of `cargo xtask test`): the engines' own loaders read a bake.
//! Bakes `fixtures/sunrise.exr` seven ways into `target/engine-check/` (default; bevy, with
//! and without zstd, and as B10G11R11 and BC6H; babylon; filament into a directory named
//! `sunrise`, as `cmgen --deploy` names its files), then runs
//! - `engines/bevy-check` (a crate on `bevy_image` with `ktx2` + `zstd_rust`): Bevy's KTX2
//!   loader on every file of the bevy bakes (RGB9E5, B10G11R11 and BC6H, each with zstd);
//! - `engines/node/check.mjs` (npm `filament`, `ktx-parse`, `zstddec`, installed into
//!   `target/node-engines`): Filament's `Ktx1Bundle` on every KTX1 file, and every zstd level
//!   inflated by an independent decoder;
//! - `engines/node/babylon-env-check.mjs` (npm `@babylonjs/core`): Babylon's own `.env`
//!   reader on the `--profile babylon` bake's `.env` and on a bare container
//!   `iblbake::encode::env` writes (the sunrise skybox at 64 px, its chain to 1 px). That
//!   Babylon draws the profile's files as the CPU predicts is `cargo xtask renders`.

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
    let babylon = work.join("babylon");
    bake(&babylon, Profile::Babylon, None, None)?;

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

    let node = node_engines()?;
    // The .env container, from the sunrise skybox at 64 px and its box-filtered chain to 1 px
    // (a container check: the polynomial's numbers are placeholders, not an irradiance).
    let env_file = work.join("sunrise-container.env");
    write_env_container(&env_file)?;
    crate::run_command(
        "Filament's Ktx1Bundle and ktx-parse + zstddec (engines/node/check.mjs)",
        Command::new("node")
            .arg("check.mjs")
            .args([&filament, &default, &bevy, &plain, &packed, &blocks])
            .current_dir(&node),
    )?;
    crate::run_command(
        "Babylon.js' .env reader (engines/node/babylon-env-check.mjs)",
        Command::new("node")
            .arg("babylon-env-check.mjs")
            .arg(&env_file)
            .arg(babylon.join("sunrise.env"))
            .current_dir(&node),
    )
}

/// `target/node-engines`, with `engines/node`'s scripts and its npm packages installed.
pub fn node_engines() -> Result<std::path::PathBuf, String> {
    let node = root().join("target").join("node-engines");
    std::fs::create_dir_all(&node).map_err(|e| e.to_string())?;
    for f in ["package.json", "check.mjs", "babylon-env-check.mjs"] {
        std::fs::copy(root().join("engines/node").join(f), node.join(f))
            .map_err(|e| format!("{f}: {e}"))?;
    }
    let installed = ["filament/filament.wasm", "@babylonjs/core/package.json"]
        .iter()
        .all(|f| node.join("node_modules").join(f).exists());
    if !installed {
        crate::run_command(
            "npm install (filament, @babylonjs/core, ktx-parse, zstddec)",
            Command::new("npm")
                .args(["install", "--no-audit", "--no-fund", "--silent"])
                .current_dir(&node),
        )?;
    }
    Ok(node)
}

/// Writes sunrise's 64-px skybox and its chain to 1 px as a `.env` container to `path`.
fn write_env_container(path: &Path) -> Result<(), String> {
    let env = iblbake::input::load(
        &root().join("fixtures/sunrise.exr"),
        iblbake::NonFinitePolicy::Refuse,
    )
    .map_err(|e| e.to_string())?
    .env;
    let opts = iblbake::Options {
        products: iblbake::Products::SKYBOX,
        size: 64,
        ..iblbake::Options::default()
    };
    let baked = iblbake::bake::bake(&env, &opts).map_err(|e| e.to_string())?;
    let top = baked
        .skybox
        .and_then(|c| c.into_iter().next())
        .ok_or("no skybox baked")?;
    let chain = top.mip_chain();
    let (bytes, _) =
        iblbake::encode::env::encode(&chain, &[[0.0; 3]; 9], 1.0).map_err(|e| e.to_string())?;
    std::fs::write(path, bytes).map_err(|e| format!("{}: {e}", path.display()))
}
