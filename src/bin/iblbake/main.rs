//! The `iblbake` command line: a thin layer over the library, one module a subcommand
//! (`bake`, `preview`, `plan`, `batch`, `stats`, `lut`, `info`), `common` for what several
//! share, and this file the dispatcher.

mod bake;
mod batch;
mod common;
mod info;
mod lut;
mod plan;
mod preview;
mod stats;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "iblbake",
    version,
    about = "Bake image-based lighting from an HDR environment"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// The most memory a file's header or the options may make iblbake allocate: bytes, or
    /// with K, M, G or T (binary). Default: half the machine's memory.
    #[arg(long, global = true, value_parser = iblbake::limits::parse_bytes)]
    max_memory: Option<u64>,
}

// Parsed once per run: the size of the `Bake` variant costs nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand)]
enum Command {
    /// Bake an environment (.exr, .hdr, .png, .jpg as lat-long, cross or strip; six face files;
    /// a KTX2 or DDS cube) into IBL products.
    Bake(bake::BakeArgs),
    /// Render a bake's contact sheet (PNG): every level as a lat-long strip and a sphere grid
    /// shaded from the baked files as an engine shades them.
    Preview(preview::PreviewArgs),
    /// Print what a glTF scene (.gltf or .glb) needs baked, and why.
    Plan(plan::PlanArgs),
    /// Bake many environments from a manifest (.toml or .json); see the README.
    Batch(batch::BatchArgs),
    /// Per-channel statistics of an image (as `oiiotool --stats` lays them out).
    Stats(stats::StatsArgs),
    /// Bake only the split-sum BRDF LUT (.ktx2 or .exr by the output's extension).
    Lut(lut::LutArgs),
    /// Describe KTX2, KTX1 or EXR files.
    Info(info::InfoArgs),
}

fn main() -> ExitCode {
    #[cfg(unix)]
    // SAFETY: restoring the default action at startup, before any thread exists: a closed
    // pipe (`iblbake info F | head`) ends the process quietly, as it ends other Unix tools.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    iblbake::interrupt::install_handlers();
    let code = run_cli();
    match iblbake::interrupt::signal() {
        // Stopped by a signal before its commit: the status a shell expects of it. A bake
        // that committed before the signal was seen succeeded, and says so.
        Some(sig) if code != ExitCode::SUCCESS => ExitCode::from((128 + sig).min(255) as u8),
        _ => code,
    }
}

fn run_cli() -> ExitCode {
    let cli = Cli::parse();
    if let Some(bytes) = cli.max_memory {
        iblbake::limits::set_max_memory(bytes);
    }
    if let Command::Batch(batch::BatchArgs {
        manifest,
        shard,
        shards,
        summary_dir,
        merge,
        json,
    }) = &cli.command
    {
        let result = match merge {
            Some(dirs) => batch::merge(manifest, dirs, *json),
            None => batch::batch(
                manifest,
                shard.as_deref(),
                *shards,
                summary_dir.as_deref(),
                *json,
            ),
        };
        return match result {
            Ok(true) => ExitCode::SUCCESS,
            Ok(false) => ExitCode::from(2),
            Err(e) => {
                eprintln!("iblbake: {e}");
                ExitCode::FAILURE
            }
        };
    }
    match run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("iblbake: {e}");
            ExitCode::FAILURE
        }
    }
}
fn run(cmd: Command) -> Result<(), String> {
    match cmd {
        Command::Bake(a) => bake::run(a),
        Command::Preview(a) => preview::run(a),
        Command::Plan(a) => plan::run(a),
        Command::Lut(a) => lut::run(a),
        Command::Stats(a) => stats::run(a),
        Command::Batch(_) => unreachable!("handled in main"),
        Command::Info(a) => info::run(a),
    }
}
