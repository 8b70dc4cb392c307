//! Project tasks: `cargo xtask test` (the whole suite, as CI runs it), `cargo xtask bench`,
//! `cargo xtask accuracy`. Each writes the docs page whose
//! numbers it produces, so every number in docs/ is one command away from being reproduced.

use std::path::{Path, PathBuf};
use std::time::Instant;

mod accuracy;
mod bench;
mod engines;
mod formats;
mod golden;
mod oiio;
mod test;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let res = match args.first().map(String::as_str) {
        Some("bench") => bench::run(&args[1..]),
        Some("test") => test::run(&args[1..]),
        Some("accuracy") => accuracy::run(&args[1..]),
        Some("oiio") => oiio::run(&args[1..]),
        Some("golden") => golden::run(&args[1..]),
        Some("engines") => engines::run(&args[1..]),
        Some("formats") => formats::run(&args[1..]),
        _ => Err(
            "usage: cargo xtask <test | bench [--runs N] | accuracy [--runs N] | oiio | engines | formats | golden>"
                .to_string(),
        ),
    };
    if let Err(e) = res {
        eprintln!("xtask: {e}");
        std::process::exit(1);
    }
}

/// Median of a non-empty list.
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Seconds `f` takes.
pub fn time<T>(f: impl FnOnce() -> T) -> (f64, T) {
    let t = Instant::now();
    let r = f();
    (t.elapsed().as_secs_f64(), r)
}

/// A line describing this machine: cores and CPU model.
pub fn machine() -> String {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    format!("{cores} cores, {model}")
}
