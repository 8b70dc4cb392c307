//! `cargo xtask test`: the whole test suite, as CI runs it: formatting, clippy with warnings
//! denied, every test of the workspace in release (the brute-force references are heavy),
//! then the OpenImageIO comparison (`cargo xtask oiio`) and the engines' own loaders
//! (`cargo xtask engines`) and the viewer page in headless Chromium (`cargo xtask browser`). `cargo xtask slurm` is not part of it (it installs packages
//! and starts daemons): one line says so.

use crate::root;
use std::process::Command;

fn step(name: &str, args: &[&str]) -> Result<(), String> {
    crate::run_command(
        name,
        Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
            .args(args)
            .current_dir(root()),
    )
}

pub fn run(args: &[String]) -> Result<(), String> {
    if !args.is_empty() {
        return Err("usage: cargo xtask test".into());
    }
    step("fmt", &["fmt", "--all", "--", "--check"])?;
    step(
        "clippy",
        &[
            "clippy",
            "--workspace",
            "--all-targets",
            "--",
            "-D",
            "warnings",
        ],
    )?;
    step("tests", &["test", "--release", "--workspace"])?;
    // The outputs measured by OpenImageIO (installs it under target/ on first use).
    println!("==> cargo xtask oiio");
    crate::oiio::run(&[])?;
    // The engines' own loaders on profile bakes (builds bevy_image, installs npm filament).
    println!("==> cargo xtask engines");
    crate::engines::run(&[])?;
    // The viewer page in headless Chromium (installs Debian's chromium; skipped in one line
    // where it cannot be installed).
    println!("==> cargo xtask browser");
    crate::browser::run(&[])?;
    println!("slurm: skipped (`cargo xtask slurm` installs slurm-wlm and munge, starts a one-node cluster and checks sharded batches against one machine; see docs/pipelines.md)");
    Ok(())
}
