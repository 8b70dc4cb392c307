//! `iblbake batch`: Bake many environments from a manifest (.toml or .json); see the README.

use super::common::write_file;
use std::path::{Path, PathBuf};

/// The arguments of `iblbake batch`.
#[derive(clap::Args)]
pub struct BatchArgs {
    /// The manifest.
    pub manifest: PathBuf,
    /// Bake only shard i of n (0-based): jobs i, i + n, i + 2n, ...; `auto` takes it from
    /// the scheduler (Slurm array, Kubernetes Indexed Job, GitLab parallel).
    #[arg(long)]
    pub shard: Option<String>,
    /// With --shard auto: the number of shards, where the scheduler does not say
    /// (Kubernetes: the Job's completions).
    #[arg(long)]
    pub shards: Option<usize>,
    /// Write this shard's summary to DIR/shard-<i>-of-<n>.json (for --merge).
    #[arg(long, conflicts_with = "merge")]
    pub summary_dir: Option<PathBuf>,
    /// Check the shard summaries in these directories against the manifest (every job
    /// once, every file's BLAKE3) and write the merged summary to the first one's
    /// merged.json; nothing is baked.
    #[arg(long, num_args = 1.., conflicts_with = "shard")]
    pub merge: Option<Vec<PathBuf>>,
    /// Print a machine-readable summary on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Reads a batch manifest (TOML or JSON) and the BLAKE3 of its bytes.
fn read_batch_manifest(path: &Path) -> Result<(iblbake::batch::Manifest, String), String> {
    let m = iblbake::batch::read_manifest(path, |t| {
        toml::from_str(t).map_err(|e| {
            let line = e.span().map_or(0, |s| t[..s.start].lines().count().max(1));
            format!("line {line}: {}", e.message())
        })
    })
    .map_err(|e| e.to_string())?;
    let hash = iblbake::input::hash_file(path).map_err(|e| e.to_string())?;
    Ok((m, hash))
}

/// `batch --merge`: `Ok(false)` when a merged job had failed.
pub fn merge(path: &Path, dirs: &[PathBuf], json: bool) -> Result<bool, String> {
    let (m, hash) = read_batch_manifest(path)?;
    let base = path.parent().unwrap_or(Path::new("."));
    let merged = iblbake::batch::merge(&m, &hash, base, dirs).map_err(|e| e.to_string())?;
    let text = serde_json::to_string_pretty(&merged).map_err(|e| e.to_string())?;
    let out = dirs[0].join("merged.json");
    write_file(&out, text.as_bytes())?;
    if json {
        println!("{text}");
    }
    eprintln!(
        "merged {} jobs from the shard summaries in {} director{} into {}: every job once, every file's BLAKE3 checked; {} failed",
        merged.jobs.len(),
        dirs.len(),
        if dirs.len() == 1 { "y" } else { "ies" },
        out.display(),
        merged.failed
    );
    Ok(merged.failed == 0)
}

/// Runs a batch; `Ok(false)` when some job failed.
pub fn batch(
    path: &Path,
    shard: Option<&str>,
    shards: Option<usize>,
    summary_dir: Option<&Path>,
    json: bool,
) -> Result<bool, String> {
    use iblbake::batch;
    use std::io::IsTerminal;
    let (m, manifest_hash) = read_batch_manifest(path)?;
    if shards.is_some() && shard != Some("auto") {
        return Err("invalid option: --shards goes with --shard auto".into());
    }
    let shard = match shard {
        Some("auto") => {
            let s = batch::shard_from_env(|v| std::env::var(v).ok(), shards)
                .map_err(|e| e.to_string())?;
            eprintln!("shard {}/{} from {}", s.index, s.count, s.source);
            Some((s.index, s.count))
        }
        Some(s) => Some(batch::parse_shard(s).map_err(|e| e.to_string())?),
        None => None,
    };
    let jobs = batch::shard_jobs(m.job.len(), shard.unwrap_or((0, 1)));
    let base = path.parent().unwrap_or(Path::new("."));
    m.check(base)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let tty = std::io::stderr().is_terminal();
    let mut reports = Vec::new();
    for &k in &jobs {
        let bar = tty.then(|| {
            let b = indicatif::ProgressBar::new_spinner();
            b.set_message(format!("job {k}: {}", m.job[k].input.display()));
            b.enable_steady_tick(std::time::Duration::from_millis(120));
            b
        });
        if !tty {
            eprintln!(
                "job {k}: {} -> {}",
                m.job[k].input.display(),
                m.job[k].out.display()
            );
        }
        if iblbake::interrupt::requested() {
            break;
        }
        let r = batch::run_job(&m, k, base);
        let line = match &r.error {
            Some(e) => format!("job {k}: failed: {e}"),
            None => format!("job {k}: {} in {:.2} s", r.status, r.seconds),
        };
        match bar {
            Some(b) => b.finish_with_message(line),
            None => eprintln!("{line}"),
        }
        reports.push(r);
    }
    let failed = reports.iter().filter(|r| r.status == "failed").count();
    if let Some(dir) = summary_dir {
        let summary = batch::ShardSummary {
            manifest: manifest_hash,
            shard: shard.map(|(i, n)| format!("{i}/{n}")),
            jobs: reports.iter().map(batch::MergedJob::of).collect(),
            failed,
        };
        let text = serde_json::to_vec_pretty(&summary).map_err(|e| e.to_string())?;
        write_file(&dir.join(batch::summary_name(shard)), &text)?;
    }
    if json {
        let summary = serde_json::json!({
            "jobs": reports,
            "shard": shard.map(|(i, n)| format!("{i}/{n}")),
            "failed": failed,
        });
        println!(
            "{}",
            serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())?
        );
    } else {
        eprintln!("{} jobs, {failed} failed", reports.len());
    }
    Ok(failed == 0)
}
