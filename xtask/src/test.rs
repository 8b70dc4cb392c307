//! `cargo xtask test`: the whole test suite, as CI runs it: formatting, the docs' figures
//! (`cargo xtask claims`), clippy with warnings
//! denied, every test of the workspace in release (the brute-force references are heavy),
//! then the OpenImageIO comparison (`cargo xtask oiio`) and the engines' own loaders
//! (`cargo xtask engines`), the viewer page in headless Chromium (`cargo xtask browser`) and
//! the engines' renders of a bake (`cargo xtask renders`).
//! `cargo xtask slurm` is not part of it (it installs packages and starts daemons): one line
//! says so. It ends with a summary: what ran, and every check that could not run here with
//! its reason (tests record theirs in target/tmp/skipped.log); under `CI` a skip fails.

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

/// An xtask's entry point.
type Check = fn(&[String]) -> Result<(), String>;

pub fn run(args: &[String]) -> Result<(), String> {
    if !args.is_empty() {
        return Err("usage: cargo xtask test".into());
    }
    step("fmt", &["fmt", "--all", "--", "--check"])?;
    // Every figure in README.md and docs/ held by a test or a named xtask.
    println!("==> cargo xtask claims");
    crate::claims::run(&[])?;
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
    // Tests record what they cannot run here in this file (tests/common's `skip`).
    let skip_log = root().join("target/tmp/skipped.log");
    let _ = std::fs::remove_file(&skip_log);
    let t = std::time::Instant::now();
    step("tests", &["test", "--release", "--workspace"])?;
    let mut ran = vec![format!(
        "fmt, claims, clippy; cargo test --release --workspace ({:.0} s)",
        t.elapsed().as_secs_f64()
    )];
    let mut skipped: Vec<String> = std::fs::read_to_string(&skip_log)
        .unwrap_or_default()
        .lines()
        .map(|l| format!("test {l}"))
        .collect();
    // The outputs measured by OpenImageIO (installs it under target/ on first use).
    let checks: [(&str, Check); 4] = [
        ("oiio", crate::oiio::run),
        // The engines' own loaders on profile bakes (builds bevy_image, installs npm filament).
        ("engines", crate::engines::run),
        // The viewer page in headless Chromium (installs Debian's chromium; skipped in one
        // line where it cannot be installed).
        ("browser", crate::browser::run),
        // Babylon.js and Filament render their profiles' bakes in headless Chromium.
        ("renders", crate::renders::run),
    ];
    for (name, check) in checks {
        println!("==> cargo xtask {name}");
        let before = crate::skipped().len();
        let t = std::time::Instant::now();
        check(&[])?;
        if crate::skipped().len() == before {
            ran.push(format!(
                "cargo xtask {name} ({:.0} s)",
                t.elapsed().as_secs_f64()
            ));
        }
    }
    skipped.extend(crate::skipped());
    println!("slurm: not part of this suite (`cargo xtask slurm` installs slurm-wlm and munge, starts a one-node cluster and checks sharded batches against one machine; see docs/pipelines.md)");
    println!("\n==> summary");
    for r in &ran {
        println!("ran: {r}");
    }
    for s in &skipped {
        println!("skipped: {s}");
    }
    println!(
        "{} ran, {} skipped{}",
        ran.len(),
        skipped.len(),
        if std::env::var_os("CI").is_some() {
            " (CI: nothing may be skipped)"
        } else {
            ""
        }
    );
    Ok(())
}
