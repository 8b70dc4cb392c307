//! Batch bakes for asset pipelines: a manifest (JSON or TOML) of jobs, each an environment
//! with its output directory and options; a deterministic shard of them per machine; one
//! failed job never stops the others.

use crate::bake::Options;
use crate::error::{Error, Result};
use crate::{Bake, GeometryTerm, OutputFormat, Precision, Products, Profile, Quality};
use std::path::{Path, PathBuf};

/// Options a job (or the manifest's `defaults`) may set; unset ones keep the defaults.
#[derive(Clone, Debug, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobOptions {
    /// Comma-separated products (`specular,sh9`, `all`).
    pub products: Option<String>,
    /// `ktx2`, `exr` or `both`.
    pub format: Option<OutputFormat>,
    /// `default`, `bevy` or `filament`: the engine the files are for (sets that engine's
    /// precision and zstd level; `precision` and `zstd` beside or below it override them).
    pub profile: Option<Profile>,
    /// `half`, `float32`, `rgb9e5`, `b10g11r11` or `bc6h`.
    pub precision: Option<Precision>,
    /// Zstandard level of KTX2 supercompression (0: none).
    pub zstd: Option<i32>,
    /// The `<name>` of the profile's file names.
    pub name: Option<String>,
    /// Face size of the skybox and specular level 0.
    pub size: Option<usize>,
    /// `draft`, `default`, `high` or `reference`.
    pub quality: Option<Quality>,
    /// Target relative RMSE per specular level.
    pub max_error: Option<f64>,
    /// Irradiance face size.
    pub irradiance_size: Option<usize>,
    /// LUT size.
    pub lut_size: Option<usize>,
    /// LUT geometry term.
    pub geometry: Option<GeometryTerm>,
    /// A glTF scene (relative to the manifest): bake only what it calls for (instead of
    /// `products`).
    pub scene: Option<PathBuf>,
    /// With `scene`: the environment is also seen as the background.
    pub background: Option<bool>,
    /// `off`, `extract`, `keep` or `extract-if-found`: what to do with the environment's sun.
    pub sun: Option<crate::SunMode>,
    /// The sun is the bright region nearest to this direction `[x, y, z]`.
    pub sun_direction: Option<[f64; 3]>,
    /// Yaw of the environment about +Y, degrees.
    pub rotate: Option<f64>,
    /// EXR layout: `strip`, `cross`, `faces` or `latlong`.
    pub layout: Option<crate::ExrLayout>,
    /// `auto`, `latlong`, `cross` or `strip`.
    pub input_layout: Option<crate::input::InputLayout>,
    /// Scale the input by `2^exposure` (EV).
    pub exposure: Option<f64>,
    /// With `scene`: turn the environment so its sun lines up with the scene's directional
    /// light.
    pub align_sun: Option<bool>,
}

/// One job of a manifest.
#[derive(Clone, Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Job {
    /// The environment (relative to the manifest's directory).
    pub input: PathBuf,
    /// The output directory (relative to the manifest's directory).
    pub out: PathBuf,
    /// This job's options, over the manifest's defaults.
    #[serde(flatten)]
    pub options: JobOptions,
}

/// A batch manifest.
#[derive(Clone, Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Options every job starts from.
    #[serde(default)]
    pub defaults: JobOptions,
    /// The jobs, in order (`[[job]]` in TOML, `"job": [...]` in JSON).
    pub job: Vec<Job>,
    /// Whether a job may write outside the manifest's directory (`allow_outside = true`).
    #[serde(default)]
    pub allow_outside: bool,
}

/// `path` made absolute and rid of `.` and `..` as written (and of symlinks where it exists).
fn normal(path: &Path) -> PathBuf {
    if let Ok(real) = path.canonicalize() {
        return real;
    }
    let out = crate::paths::lexical_absolute(path).unwrap_or_else(|_| path.to_path_buf());
    // A missing tail under an existing, linked head: resolve the head.
    let mut head = out.clone();
    let mut tail = Vec::new();
    while !head.exists() {
        match head.file_name() {
            Some(n) => tail.push(n.to_os_string()),
            None => return out,
        }
        head.pop();
    }
    let mut real = head.canonicalize().unwrap_or(head);
    real.extend(tail.iter().rev());
    real
}

impl Manifest {
    /// Refuses, before any job runs, jobs whose output directories are the same or nest, a
    /// job whose input lies inside a job's output, and (without `allow_outside`) an output
    /// outside `base`, the manifest's directory.
    pub fn check(&self, base: &Path) -> Result<()> {
        let bad = |m: String| Err(Error::Option(m));
        let outs: Vec<PathBuf> = self
            .job
            .iter()
            .map(|j| normal(&base.join(&j.out)))
            .collect();
        let root = normal(base);
        for (i, a) in outs.iter().enumerate() {
            if !self.allow_outside && !a.starts_with(&root) {
                return bad(format!(
                    "batch job {i} writes {}, outside the manifest's directory {}; set allow_outside = true in the manifest to allow it",
                    a.display(),
                    root.display()
                ));
            }
            for (j, b) in outs.iter().enumerate().skip(i + 1) {
                if a.starts_with(b) || b.starts_with(a) {
                    return bad(format!(
                        "batch jobs {i} and {j} write {} and {}: one output directory each, neither inside the other",
                        a.display(),
                        b.display()
                    ));
                }
            }
        }
        for (i, job) in self.job.iter().enumerate() {
            for input in crate::input::input_files(&base.join(&job.input)) {
                let input = normal(&input);
                if let Some(k) = outs.iter().position(|o| input.starts_with(o)) {
                    return bad(format!(
                        "batch job {i} reads {}, inside job {k}'s output {}",
                        input.display(),
                        outs[k].display()
                    ));
                }
            }
        }
        Ok(())
    }
}

fn apply(o: &mut Options, j: &JobOptions) -> Result<()> {
    if let Some(p) = j.profile {
        *o = o.clone().with_profile(p);
    }
    if let Some(z) = j.zstd {
        o.zstd = (z != 0).then_some(z);
    }
    if j.name.is_some() {
        o.name = j.name.clone();
    }
    if let Some(p) = &j.products {
        o.products = Products::parse(p)?;
    }
    macro_rules! set {
        ($($f:ident),*) => { $( if let Some(v) = j.$f.clone() { o.$f = v; } )* };
    }
    set!(
        format,
        layout,
        precision,
        size,
        quality,
        irradiance_size,
        lut_size,
        geometry
    );
    if j.max_error.is_some() {
        o.max_error = j.max_error;
    }
    if let Some(v) = j.sun {
        o.sun = v;
    }
    if j.sun_direction.is_some() {
        o.sun_direction = j.sun_direction;
    }
    if let Some(v) = j.rotate {
        o.rotate_deg = v;
    }
    if let Some(v) = j.input_layout {
        o.input_layout = v;
    }
    if let Some(v) = j.exposure {
        o.exposure_ev = v;
    }
    Ok(())
}

/// Reads a manifest; JSON when the file ends in `.json`, TOML otherwise.
pub fn read_manifest(
    path: &Path,
    parse_toml: impl Fn(&str) -> std::result::Result<Manifest, String>,
) -> Result<Manifest> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let bad = |reason: String| Error::Decode {
        path: path.to_path_buf(),
        reason,
    };
    if path.extension().is_some_and(|e| e == "json") {
        serde_json::from_str(&text).map_err(|e| bad(format!("bad batch manifest: {e}")))
    } else {
        parse_toml(&text).map_err(|e| bad(format!("bad batch manifest: {e}")))
    }
}

/// Parses `i/n` (0-based `i < n`).
pub fn parse_shard(s: &str) -> Result<(usize, usize)> {
    let bad = || Error::Option(format!("--shard {s}: expected i/n with 0 <= i < n"));
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (
        i.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if n == 0 || i >= n {
        return Err(bad());
    }
    Ok((i, n))
}

/// The indices of the jobs shard `(i, n)` bakes: every n-th job starting at i, so each job
/// lands on exactly one shard, the same one on every machine.
pub fn shard_jobs(count: usize, (i, n): (usize, usize)) -> Vec<usize> {
    (0..count).filter(|k| k % n == i).collect()
}

/// What one job did.
#[derive(Clone, Debug, serde::Serialize)]
pub struct JobReport {
    /// Index in the manifest.
    pub index: usize,
    /// Input as written in the manifest.
    pub input: String,
    /// Output directory as written in the manifest.
    pub out: String,
    /// `baked`, `cached` or `failed`.
    pub status: &'static str,
    /// Files and their BLAKE3 (empty when failed).
    pub files: Vec<(String, String)>,
    /// Wall time, seconds.
    pub seconds: f64,
    /// The error, when failed.
    pub error: Option<String>,
}

/// `bake` limited to the job's scene plan, when the job (or the defaults) names a scene.
fn with_scene(bake: Bake, m: &Manifest, job: &Job, base: &Path) -> Result<Bake> {
    let Some(scene) = job.options.scene.as_ref().or(m.defaults.scene.as_ref()) else {
        return Ok(bake);
    };
    if job.options.products.is_some() || m.defaults.products.is_some() {
        return Err(Error::Option(
            "products and scene both choose the products: set one of them".into(),
        ));
    }
    let background = job
        .options
        .background
        .or(m.defaults.background)
        .unwrap_or(false);
    let align = job
        .options
        .align_sun
        .or(m.defaults.align_sun)
        .unwrap_or(false);
    #[cfg(feature = "scene")]
    return Ok(bake.scene(base.join(scene), background).align_sun(align));
    #[cfg(not(feature = "scene"))]
    {
        let _ = (base, background, align);
        Err(Error::Option(format!(
            "{}: a scene needs iblbake built with the scene feature",
            scene.display()
        )))
    }
}

/// Runs one job of `m` (paths relative to `base`).
pub fn run_job(m: &Manifest, index: usize, base: &Path) -> JobReport {
    let job = &m.job[index];
    let t = std::time::Instant::now();
    let result = (|| {
        let mut o = Options::default();
        apply(&mut o, &m.defaults)?;
        apply(&mut o, &job.options)?;
        let bake = Bake::new(base.join(&job.input))
            .out_dir(base.join(&job.out))
            .options(o);
        with_scene(bake, m, job, base)?.run()
    })();
    let (status, files, error) = match result {
        Ok(out) => {
            let files = out
                .files
                .iter()
                .map(|p| {
                    let h = std::fs::read(p)
                        .map(|b| blake3::hash(&b).to_hex().to_string())
                        .unwrap_or_default();
                    (p.display().to_string(), h)
                })
                .collect();
            (if out.cached { "cached" } else { "baked" }, files, None)
        }
        Err(e) => ("failed", Vec::new(), Some(e.to_string())),
    };
    JobReport {
        index,
        input: job.input.display().to_string(),
        out: job.out.display().to_string(),
        status,
        files,
        seconds: t.elapsed().as_secs_f64(),
        error,
    }
}

/// Where `--shard auto` found its shard.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct AutoShard {
    /// 0-based shard index.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
    /// The scheduler and the variables read, for the log.
    pub source: String,
}

/// The shard `--shard auto` takes from a scheduler's environment (`var` reads a variable):
/// Slurm array jobs (`SLURM_ARRAY_TASK_ID` with `SLURM_ARRAY_TASK_COUNT`, or the
/// `SLURM_ARRAY_TASK_MIN`/`MAX` pair and `SLURM_ARRAY_TASK_STEP`), Kubernetes Indexed Jobs
/// (`JOB_COMPLETION_INDEX`, the count from `shards` or `JOB_COMPLETION_COUNT`) and GitLab
/// `parallel:` (`CI_NODE_INDEX`/`CI_NODE_TOTAL`, 1-based). `shards` (`--shards N`) must agree
/// with a scheduler that states its count. An absent, unparsable or inconsistent variable,
/// or two schedulers at once, is a one-line error.
pub fn shard_from_env(
    var: impl Fn(&str) -> Option<String>,
    shards: Option<usize>,
) -> Result<AutoShard> {
    let bad = |m: String| Error::Option(format!("--shard auto: {m}"));
    let num = |name: &str| -> Result<Option<usize>> {
        match var(name) {
            None => Ok(None),
            Some(v) => v
                .trim()
                .parse::<usize>()
                .map(Some)
                .map_err(|_| bad(format!("{name}={v} is not a whole number"))),
        }
    };
    let present: Vec<&str> = [
        ("SLURM_ARRAY_TASK_ID", "Slurm"),
        ("JOB_COMPLETION_INDEX", "Kubernetes"),
        ("CI_NODE_INDEX", "GitLab"),
    ]
    .iter()
    .filter(|(v, _)| var(v).is_some())
    .map(|(_, s)| *s)
    .collect();
    if present.len() > 1 {
        return Err(bad(format!(
            "variables of several schedulers are set ({}): run under one",
            present.join(", ")
        )));
    }
    let agree = |count: usize, from: &str| -> Result<()> {
        match shards {
            Some(s) if s != count => {
                Err(bad(format!("--shards {s} disagrees with {from} = {count}")))
            }
            _ => Ok(()),
        }
    };
    let checked = |index: usize, count: usize, source: String| -> Result<AutoShard> {
        if count == 0 || index >= count {
            return Err(bad(format!("{source} gives shard {index} of {count}")));
        }
        Ok(AutoShard {
            index,
            count,
            source,
        })
    };
    match present.first().copied() {
        Some("Slurm") => {
            let id = num("SLURM_ARRAY_TASK_ID")?.expect("present");
            let (min, max) = (num("SLURM_ARRAY_TASK_MIN")?, num("SLURM_ARRAY_TASK_MAX")?);
            let step = num("SLURM_ARRAY_TASK_STEP")?.unwrap_or(1).max(1);
            let stated = num("SLURM_ARRAY_TASK_COUNT")?;
            let (index, count) = match (min, max, stated) {
                (Some(lo), Some(hi), c) => {
                    if hi < lo || id < lo || id > hi || (id - lo) % step != 0 {
                        return Err(bad(format!(
                            "SLURM_ARRAY_TASK_ID={id} is not in the array {lo}-{hi}:{step}"
                        )));
                    }
                    let count = (hi - lo) / step + 1;
                    if let Some(c) = c.filter(|&c| c != count) {
                        return Err(bad(format!(
                            "SLURM_ARRAY_TASK_COUNT={c} disagrees with the array {lo}-{hi}:{step} ({count} tasks)"
                        )));
                    }
                    ((id - lo) / step, count)
                }
                (None, None, Some(c)) => (id, c),
                _ => {
                    return Err(bad(
                        "SLURM_ARRAY_TASK_ID is set without SLURM_ARRAY_TASK_COUNT or the SLURM_ARRAY_TASK_MIN/MAX pair".into(),
                    ))
                }
            };
            agree(count, "the Slurm array's task count")?;
            checked(index, count, format!("Slurm array task {id} ({index} of {count})"))
        }
        Some("Kubernetes") => {
            let index = num("JOB_COMPLETION_INDEX")?.expect("present");
            let count = match (shards, num("JOB_COMPLETION_COUNT")?) {
                (Some(s), Some(c)) if s != c => {
                    return Err(bad(format!("--shards {s} disagrees with JOB_COMPLETION_COUNT={c}")))
                }
                (Some(s), _) => s,
                (None, Some(c)) => c,
                (None, None) => {
                    return Err(bad(
                        "JOB_COMPLETION_INDEX is set, but not the count: pass --shards N (the Job's completions) or set JOB_COMPLETION_COUNT".into(),
                    ))
                }
            };
            checked(index, count, format!("Kubernetes Indexed Job completion {index} of {count}"))
        }
        Some(_) => {
            let index = num("CI_NODE_INDEX")?.expect("present");
            let total = num("CI_NODE_TOTAL")?.ok_or_else(|| {
                bad("CI_NODE_INDEX is set without CI_NODE_TOTAL".into())
            })?;
            if index == 0 {
                return Err(bad("CI_NODE_INDEX=0, but GitLab counts nodes from 1".into()));
            }
            agree(total, "CI_NODE_TOTAL")?;
            checked(index - 1, total, format!("GitLab parallel node {index} of {total}"))
        }
        None => Err(bad(
            "no scheduler's variables are set (SLURM_ARRAY_TASK_ID, JOB_COMPLETION_INDEX or CI_NODE_INDEX)".into(),
        )),
    }
}

/// One shard's summary as `iblbake batch --summary-dir` writes it.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct ShardSummary {
    /// BLAKE3 of the manifest's bytes.
    pub manifest: String,
    /// `i/n`, or `null` for the whole batch.
    pub shard: Option<String>,
    /// The jobs this shard ran.
    pub jobs: Vec<MergedJob>,
    /// Jobs that failed.
    pub failed: usize,
}

/// A job as a shard summary records it.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MergedJob {
    /// Index in the manifest.
    pub index: usize,
    /// Input as written in the manifest.
    pub input: String,
    /// Output directory as written in the manifest.
    pub out: String,
    /// `baked`, `cached` or `failed`.
    pub status: String,
    /// File names in the output directory and their BLAKE3.
    pub files: Vec<(String, String)>,
    /// The error, when failed.
    pub error: Option<String>,
}

impl MergedJob {
    /// The record of `r`, with file names relative to the job's output directory.
    pub fn of(r: &JobReport) -> Self {
        MergedJob {
            index: r.index,
            input: r.input.clone(),
            out: r.out.clone(),
            status: r.status.to_string(),
            files: r
                .files
                .iter()
                .map(|(p, h)| {
                    let name = Path::new(p)
                        .file_name()
                        .map_or_else(|| p.clone(), |n| n.to_string_lossy().into_owned());
                    (name, h.clone())
                })
                .collect(),
            error: r.error.clone(),
        }
    }
}

/// The file name of shard `i` of `n`'s summary.
pub fn summary_name(shard: Option<(usize, usize)>) -> String {
    match shard {
        Some((i, n)) => format!("shard-{i:04}-of-{n:04}.json"),
        None => "shard-all.json".into(),
    }
}

/// Merges the shard summaries found in `dirs` (`shard-*.json`) for manifest `m` (whose bytes
/// hash to `manifest_hash`, paths relative to `base`): every job exactly once, each with the
/// manifest's input and output, every file present with its recorded BLAKE3. The merged
/// summary lists the jobs in order.
pub fn merge(
    m: &Manifest,
    manifest_hash: &str,
    base: &Path,
    dirs: &[PathBuf],
) -> Result<ShardSummary> {
    let bad = |m: String| Error::Option(format!("--merge: {m}"));
    let mut seen: Vec<Option<(MergedJob, PathBuf)>> = vec![None; m.job.len()];
    let mut summaries = 0;
    for dir in dirs {
        let mut names: Vec<PathBuf> = std::fs::read_dir(dir)
            .map_err(|source| Error::Read {
                path: dir.clone(),
                source,
            })?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with("shard-") && n.ends_with(".json"))
            })
            .collect();
        names.sort();
        for p in names {
            let text = std::fs::read(&p).map_err(|source| Error::Read {
                path: p.clone(),
                source,
            })?;
            let s: ShardSummary = serde_json::from_slice(&text).map_err(|e| Error::Decode {
                path: p.clone(),
                reason: format!("not a shard summary: {e}"),
            })?;
            if s.manifest != manifest_hash {
                return Err(bad(format!(
                    "{} was made from another manifest (BLAKE3 {} against {manifest_hash})",
                    p.display(),
                    s.manifest
                )));
            }
            summaries += 1;
            for j in s.jobs {
                let Some(slot) = seen.get_mut(j.index) else {
                    return Err(bad(format!(
                        "{} holds job {}, but the manifest has {} jobs",
                        p.display(),
                        j.index,
                        m.job.len()
                    )));
                };
                if let Some((_, first)) = slot {
                    return Err(bad(format!(
                        "job {} is in {} and in {}: a job must run once",
                        j.index,
                        first.display(),
                        p.display()
                    )));
                }
                let want = &m.job[j.index];
                if j.input != want.input.display().to_string()
                    || j.out != want.out.display().to_string()
                {
                    return Err(bad(format!(
                        "{}: job {} is {} -> {}, but the manifest says {} -> {}",
                        p.display(),
                        j.index,
                        j.input,
                        j.out,
                        want.input.display(),
                        want.out.display()
                    )));
                }
                *slot = Some((j, p.clone()));
            }
        }
    }
    if summaries == 0 {
        return Err(bad(
            "no shard-*.json summaries in the directories given".into()
        ));
    }
    let missing: Vec<String> = seen
        .iter()
        .enumerate()
        .filter(|(_, s)| s.is_none())
        .map(|(k, _)| k.to_string())
        .collect();
    if !missing.is_empty() {
        return Err(bad(format!("no shard ran job(s) {}", missing.join(", "))));
    }
    let jobs: Vec<MergedJob> = seen.into_iter().map(|s| s.expect("checked").0).collect();
    for j in &jobs {
        let dir = base.join(&j.out);
        for (name, h) in &j.files {
            let path = dir.join(name);
            let bytes = std::fs::read(&path).map_err(|source| Error::Read {
                path: path.clone(),
                source,
            })?;
            let got = blake3::hash(&bytes).to_hex().to_string();
            if &got != h {
                return Err(bad(format!(
                    "{}: BLAKE3 {got}, but job {}'s summary recorded {h}",
                    path.display(),
                    j.index
                )));
            }
        }
    }
    let failed = jobs.iter().filter(|j| j.status == "failed").count();
    Ok(ShardSummary {
        manifest: manifest_hash.into(),
        shard: None,
        jobs,
        failed,
    })
}
