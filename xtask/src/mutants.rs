//! `cargo xtask mutants [--shard K/N] [--wide]`: mutation testing with `cargo-mutants`
//! (installed with `cargo install cargo-mutants` when missing) over the files docs/testing.md
//! names. Every mutant costs a rebuild (~1 min here), so a run takes one round-robin shard of
//! them (default 0/40, 45 mutants, about an hour on 2 cores) against the fast test files that
//! exercise those modules; `--wide` adds the slower ones (profiles, inputs, hard cases, the
//! CLI, goldens, ...), which is how docs/testing.md re-checks what the fast set missed.
//! It writes cargo-mutants' report under target/mutants/ (`missed.txt`, `caught.txt`).

use crate::root;
use std::process::Command;

/// The files whose mutants are made (issue #31's list).
const FILES: &[&str] = &[
    "src/sh.rs",
    "src/brdf.rs",
    "src/cube.rs",
    "src/encode/*.rs",
    "src/products/irradiance.rs",
    "src/products/sh9.rs",
];

/// The test targets each mutant meets: fast ones, then (`--wide`) the rest that reach these
/// modules.
const FAST: &[&str] = &[
    "brdf_lut",
    "files_round_trip",
    "analytic_environments",
    "properties",
    "diffuse_accuracy",
    "resample",
];
const WIDE: &[&str] = &[
    "sheen",
    "hard_cases",
    "inputs",
    "profiles",
    "bad_input",
    "hostile",
    "cli",
    "fuzz_corpus",
    "golden",
];

pub fn run(args: &[String]) -> Result<(), String> {
    let (mut shard, mut wide) = ("0/40".to_string(), false);
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--shard" => shard = it.next().ok_or("--shard takes K/N")?.clone(),
            "--wide" => wide = true,
            other => return Err(format!("mutants: unknown argument {other}")),
        }
    }
    let installed = Command::new("cargo")
        .args(["mutants", "--version"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !installed {
        crate::run_command(
            "cargo install cargo-mutants",
            Command::new("cargo").args(["install", "cargo-mutants", "--locked"]),
        )?;
    }
    let mut cmd = Command::new("cargo");
    cmd.current_dir(root()).args([
        "mutants",
        "-j",
        "1",
        "--shard",
        &shard,
        "--sharding",
        "round-robin",
        "--minimum-test-timeout",
        "120",
        "-o",
        "target/mutants",
    ]);
    for f in FILES {
        cmd.args(["-f", f]);
    }
    cmd.args(["--", "--lib"]);
    let tests = FAST.iter().chain(if wide { WIDE } else { &[] });
    for t in tests {
        cmd.args(["--test", t]);
    }
    // cargo-mutants exits non-zero when a mutant is missed; that is its report, not a failure.
    let status = cmd
        .status()
        .map_err(|e| format!("cargo mutants: cannot start: {e}"))?;
    println!(
        "cargo mutants exited with {status}; the report: target/mutants/mutants.out/{{missed,caught,unviable}}.txt"
    );
    Ok(())
}
