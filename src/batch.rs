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
