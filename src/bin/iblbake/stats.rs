//! `iblbake stats`: Per-channel statistics of an image (as `oiiotool --stats` lays them out).

use std::path::PathBuf;

/// The arguments of `iblbake stats`.
#[derive(clap::Args)]
pub struct StatsArgs {
    /// An .hdr/.exr input or a KTX2/EXR this tool wrote.
    pub file: PathBuf,
    /// Every level and cube face of a KTX2 separately.
    #[arg(long)]
    pub all_levels: bool,
    /// Machine-readable output.
    #[arg(long)]
    pub json: bool,
}

/// Runs `iblbake stats`.
pub fn run(args: StatsArgs) -> Result<(), String> {
    let StatsArgs {
        file,
        all_levels,
        json,
    } = args;
    let stats = iblbake::stats::of_file(&file, all_levels).map_err(|e| e.to_string())?;
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&stats).map_err(|e| e.to_string())?
        );
    } else {
        for s in &stats {
            print!("{}", iblbake::stats::format_like_oiiotool(s));
        }
    }
    Ok(())
}
