//! Project tasks: `cargo xtask test` (the whole suite, as CI runs it), `cargo xtask bench`,
//! `cargo xtask accuracy`. Each writes the docs page whose
//! numbers it produces, so every number in docs/ is one command away from being reproduced.

use std::path::{Path, PathBuf};
use std::time::Instant;

mod accuracy;
mod bench;
mod browser;
mod chains;
mod claims;
mod engines;
mod formats;
mod fuzz;
mod golden;
mod mutants;
mod oiio;
mod peers;
mod renders;
mod sheets;
mod slurm;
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
        Some("fuzz") => fuzz::run(&args[1..]),
        Some("peers") => peers::run(&args[1..]),
        Some("slurm") => slurm::run(&args[1..]),
        Some("browser") => browser::run(&args[1..]),
        Some("sheets") => sheets::run(&args[1..]),
        Some("renders") => renders::run(&args[1..]),
        Some("claims") => claims::run(&args[1..]),
        Some("chains") => chains::run(&args[1..]),
        Some("mutants") => mutants::run(&args[1..]),
        _ => Err(
            "usage: cargo xtask <test | bench [--runs N | --sizes] | accuracy [--runs N] | peers [--runs N] | slurm | browser | renders [--json FILE] | sheets | chains [--profile NAME] | oiio | engines | formats | golden [--accept-worse] | claims [--list] | mutants [--shard K/N] [--wide] | fuzz [--seconds N] [--targets a,b]>"
                .to_string(),
        ),
    };
    if let Err(e) = res {
        eprintln!("xtask: {e}");
        std::process::exit(1);
    }
}

/// Runs `cmd`, announcing it as `what`; an error names `what` when it cannot start or fails.
pub fn run_command(what: &str, cmd: &mut std::process::Command) -> Result<(), String> {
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

/// Checks that could not run in this process, with why (for `cargo xtask test`'s summary).
static SKIPPED: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());

/// Records that check `what` cannot run here because of `why`, in one printed line; under
/// `CI` nothing may be skipped, so it is an error there.
pub fn skip(what: &str, why: &str) -> Result<(), String> {
    if std::env::var_os("CI").is_some() {
        return Err(format!("{what} cannot be skipped under CI: {why}"));
    }
    println!("{what}: skipped ({why})");
    if let Ok(mut s) = SKIPPED.lock() {
        s.push(format!("{what}: {why}"));
    }
    Ok(())
}

/// What [`skip`] recorded so far.
pub fn skipped() -> Vec<String> {
    SKIPPED.lock().map(|s| s.clone()).unwrap_or_default()
}

/// Installs Debian packages with apt-get (no recommends, no prompts); an error names them.
pub fn apt_install(packages: &[&str]) -> Result<(), String> {
    run_command(
        &format!("apt-get install {}", packages.join(" ")),
        std::process::Command::new("apt-get")
            .args(["install", "-y", "--no-install-recommends"])
            .args(packages)
            .env("DEBIAN_FRONTEND", "noninteractive"),
    )
}

/// The median wall time of `runs` calls of `f`, in ms, and the last result.
pub fn median_ms<T>(runs: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..runs.max(1) {
        let (s, r) = time(&mut f);
        times.push(1e3 * s);
        last = Some(r);
    }
    (median(times), last.expect("at least one run"))
}

/// Smallest and largest of `v` (`(inf, 0)` when empty).
pub fn min_max(v: &[f64]) -> (f64, f64) {
    (
        v.iter().cloned().fold(f64::INFINITY, f64::min),
        v.iter().cloned().fold(0.0, f64::max),
    )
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

/// Writes a `w x h` RGB float EXR (ZIP, lossless) whose pixel `(x, y)` is `px(x, y)`.
pub fn write_exr(
    path: &std::path::Path,
    (w, h): (usize, usize),
    px: impl Fn(usize, usize) -> [f32; 3] + Sync,
) -> Result<(), String> {
    use exr::prelude::*;
    let channels = SpecificChannels::rgb(|p: Vec2<usize>| {
        let v = px(p.x(), p.y());
        (v[0], v[1], v[2])
    });
    let layer = Layer::new(
        (w, h),
        LayerAttributes::named("rgb"),
        Encoding::SMALL_LOSSLESS,
        channels,
    );
    Image::from_layer(layer)
        .write()
        .to_file(path)
        .map_err(|e| format!("{}: {e}", path.display()))
}
