//! The `iblbake` command line: a thin layer over the library.

use clap::{Parser, Subcommand};
use iblbake::{
    bake::Options, encode::code::Language, encode::Precision, output, sampling::Sequence,
    GeometryTerm, NonFinitePolicy, OutputFormat, Products, Profile, Quality, SunMode,
};
use std::path::{Path, PathBuf};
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
    Bake {
        /// The environment (a file, a directory of six faces, or a path with {face} in it).
        input: PathBuf,
        /// Output directory.
        #[arg(short, long, default_value = "baked")]
        out: PathBuf,
        /// Products: skybox,specular,irradiance,sh9,brdf_lut,sheen or all (default: all but
        /// sheen, or what --scene calls for).
        #[arg(long)]
        products: Option<String>,
        /// Bake what this glTF scene's materials call for (see `iblbake plan`): the plan sets
        /// the products, chain sizes (at most --size) and levels.
        #[arg(long)]
        scene: Option<PathBuf>,
        /// With --scene: the environment is also seen as the background (bake the skybox).
        #[arg(long, requires = "scene")]
        background: bool,
        /// With --scene: turn the environment about +Y so its sun lines up (in azimuth) with
        /// the scene's directional light.
        #[arg(long, requires = "scene", conflicts_with = "rotate")]
        align_sun: bool,
        /// The engine the files are for: its orientation, roughness per level, containers,
        /// names and (unless --precision/--zstd say otherwise) texel format.
        #[arg(long, value_enum, default_value = "default")]
        profile: Profile,
        /// The <name> in the profile's file names (bevy: the input's stem; filament: the
        /// output directory's name, as cmgen).
        #[arg(long)]
        name: Option<String>,
        /// File formats.
        #[arg(long, value_enum, default_value = "ktx2")]
        format: OutputFormat,
        /// How EXR files lay out a cube level.
        #[arg(long, value_enum, default_value = "strip")]
        layout: iblbake::ExrLayout,
        /// Face size of the skybox and specular level 0.
        #[arg(long, default_value_t = 256)]
        size: usize,
        /// Face size of the resample the filters read (default: matched to the input).
        #[arg(long)]
        source_size: Option<usize>,
        /// Specular levels (0: down to 8 px).
        #[arg(long, default_value_t = 0)]
        levels: usize,
        /// Sample-count preset.
        #[arg(long, value_enum, default_value = "default")]
        quality: Quality,
        /// Samples per specular level from level 1 on: one count for every level, or one per level, comma-separated (level 0 is the skybox); fixed work instead of the preset's error target.
        #[arg(long, value_delimiter = ',')]
        samples: Option<Vec<u32>>,
        /// Target relative RMSE per specular level (e.g. 0.005): samples rise until the
        /// level's error estimate reaches it.
        #[arg(long)]
        max_error: Option<f64>,
        /// Point set of the specular samples.
        #[arg(long, value_enum, default_value = "hammersley")]
        sequence: Sequence,
        /// Shift the point set differently for every texel.
        #[arg(long)]
        per_texel_rotation: bool,
        /// Plain importance sampling: every sample reads the finest source level.
        #[arg(long)]
        no_filtered: bool,
        /// Sample every texel of the specular levels instead of a coarser node grid interpolated where the lobe is wide.
        #[arg(long)]
        every_texel: bool,
        /// Source mip bias of filtered importance sampling.
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
        lod_bias: f32,
        /// Pixels brighter than this multiple of the mean luminance are integrated exactly (0: off).
        #[arg(long, default_value_t = 30.0)]
        bright_factor: f64,
        /// Face size of the irradiance cube.
        #[arg(long, default_value_t = 32)]
        irradiance_size: usize,
        /// BRDF LUT size.
        #[arg(long, default_value_t = 128)]
        lut_size: usize,
        /// Samples per LUT texel of the sampled estimator (default: the deterministic
        /// quadrature, more exact and faster).
        #[arg(long)]
        lut_samples: Option<u32>,
        /// Geometry term of the LUT.
        #[arg(long, value_enum, default_value = "smith-ggx-correlated")]
        geometry: GeometryTerm,
        /// KTX texel precision of the cubes (default: half, or the profile's; the LUT stays
        /// half unless float32).
        #[arg(long, value_enum)]
        precision: Option<Precision>,
        /// Zstandard supercompression of KTX2 files at this level, 1..=22 (0: none; default:
        /// none, or the profile's).
        #[arg(long)]
        zstd: Option<i32>,
        /// Replace NaN/Inf input values with 0 (counted) instead of refusing the file.
        #[arg(long)]
        replace_nonfinite: bool,
        /// How the input image is laid out (auto: 2:1 lat-long, 4:3/3:4 cross, 1:6/6:1 strip;
        /// a directory or a path with {face} is six face files; KTX2/DDS are cubes).
        #[arg(long, value_enum, default_value = "auto")]
        input_layout: iblbake::input::InputLayout,
        /// Scale every input value by 2^EV before anything else.
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
        exposure: f64,
        /// Turn the environment by this many degrees about +Y (right-hand rule) before
        /// anything else.
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
        rotate: f64,
        /// Find the sun, describe it (bake.json, sh9.rs, sun.h) as a light, and bake every
        /// product without it.
        #[arg(long, conflicts_with = "keep_sun")]
        extract_sun: bool,
        /// Find and describe the sun, but leave it in the products.
        #[arg(long)]
        keep_sun: bool,
        /// The sun is the bright region nearest to this direction X,Y,Z (world frame, +Y up,
        /// after --rotate); needs --extract-sun or --keep-sun.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        sun_direction: Option<Vec<f64>>,
        /// Also write lat-long EXR views of the skybox and each specular level (EXR output).
        #[arg(long)]
        latlong: bool,
        /// Worker threads (default: all cores; the output is the same).
        #[arg(long)]
        threads: Option<usize>,
        /// Bake even if the output directory already holds this exact bake.
        #[arg(long)]
        force: bool,
        /// Also write the contact sheet (`iblbake preview`) as OUT/preview.png.
        #[arg(long)]
        preview: bool,
    },
    /// Render a bake's contact sheet (PNG): every level as a lat-long strip and a sphere grid
    /// shaded from the baked files as an engine shades them.
    Preview {
        /// The bake directory (any profile; KTX2, KTX1 or .env).
        dir: PathBuf,
        /// The PNG to write (default: sheet.png, unless --html or --json alone is given).
        #[arg(short, long)]
        out: Option<PathBuf>,
        /// Also (or only) write a self-contained WebGL2 viewer page of the bake.
        #[arg(long)]
        html: Option<PathBuf>,
        /// Also write the sheet's numbers as JSON: each brute-force sphere's material, r,
        /// split-sum and brute-force mean luminance, per-pixel RMS and error of the mean.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Print what a glTF scene (.gltf or .glb) needs baked, and why.
    Plan {
        /// The scene.
        scene: PathBuf,
        /// The environment is also seen as the background (the skybox is needed).
        #[arg(long)]
        background: bool,
        /// Display face size: the skybox's, and the largest chain base.
        #[arg(long, default_value_t = 256)]
        size: usize,
        /// The environment: the plan also says how far its sun is from the scene's
        /// directional light, and the --rotate value that lines them up.
        #[arg(long)]
        env: Option<PathBuf>,
        /// Machine-readable output.
        #[arg(long)]
        json: bool,
    },
    /// Bake many environments from a manifest (.toml or .json); see the README.
    Batch {
        /// The manifest.
        manifest: PathBuf,
        /// Bake only shard i of n (0-based): jobs i, i + n, i + 2n, ...; `auto` takes it from
        /// the scheduler (Slurm array, Kubernetes Indexed Job, GitLab parallel).
        #[arg(long)]
        shard: Option<String>,
        /// With --shard auto: the number of shards, where the scheduler does not say
        /// (Kubernetes: the Job's completions).
        #[arg(long)]
        shards: Option<usize>,
        /// Write this shard's summary to DIR/shard-<i>-of-<n>.json (for --merge).
        #[arg(long, conflicts_with = "merge")]
        summary_dir: Option<PathBuf>,
        /// Check the shard summaries in these directories against the manifest (every job
        /// once, every file's BLAKE3) and write the merged summary to the first one's
        /// merged.json; nothing is baked.
        #[arg(long, num_args = 1.., conflicts_with = "shard")]
        merge: Option<Vec<PathBuf>>,
        /// Print a machine-readable summary on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Per-channel statistics of an image (as `oiiotool --stats` lays them out).
    Stats {
        /// An .hdr/.exr input or a KTX2/EXR this tool wrote.
        file: PathBuf,
        /// Every level and cube face of a KTX2 separately.
        #[arg(long)]
        all_levels: bool,
        /// Machine-readable output.
        #[arg(long)]
        json: bool,
    },
    /// Bake only the split-sum BRDF LUT (.ktx2 or .exr by the output's extension).
    Lut {
        /// Output file.
        #[arg(short, long, default_value = "brdf_lut.ktx2")]
        out: PathBuf,
        /// Width and height.
        #[arg(long, default_value_t = 128)]
        size: usize,
        /// Samples per texel of the sampled estimator (default: the deterministic quadrature).
        #[arg(long)]
        samples: Option<u32>,
        /// Geometry term.
        #[arg(long, value_enum, default_value = "smith-ggx-correlated")]
        geometry: GeometryTerm,
        /// KTX2 texel precision (half or float32).
        #[arg(long, value_enum, default_value = "half")]
        precision: Precision,
        /// Write source code instead of an image: a Rust or C array with its size and
        /// conventions in comments.
        #[arg(long, value_enum)]
        emit: Option<Language>,
    },
    /// Describe KTX2, KTX1 or EXR files.
    Info {
        /// The files.
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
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
    if let Command::Batch {
        manifest,
        shard,
        shards,
        summary_dir,
        merge,
        json,
    } = &cli.command
    {
        let result = match merge {
            Some(dirs) => batch_merge(manifest, dirs, *json),
            None => batch(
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
        Command::Bake {
            input,
            out,
            products,
            scene,
            background,
            align_sun,
            profile,
            name,
            format,
            layout,
            size,
            source_size,
            levels,
            quality,
            samples,
            max_error,
            sequence,
            per_texel_rotation,
            no_filtered,
            every_texel,
            lod_bias,
            bright_factor,
            irradiance_size,
            lut_size,
            lut_samples,
            geometry,
            precision,
            zstd,
            replace_nonfinite,
            input_layout,
            exposure,
            rotate,
            extract_sun,
            keep_sun,
            sun_direction,
            latlong,
            threads,
            force,
            preview,
        } => {
            if products.is_some() && scene.is_some() {
                return Err(
                    "--products and --scene both choose the products: pass one of them".into(),
                );
            }
            if sun_direction.as_ref().is_some_and(|v| v.len() != 3) {
                return Err("invalid option: --sun-direction takes three numbers X,Y,Z".into());
            }
            let base = Options::default().with_profile(profile);
            let opts = Options {
                products: match &products {
                    Some(p) => Products::parse(p).map_err(|e| e.to_string())?,
                    None => Products::ALL,
                },
                format,
                layout,
                precision: precision.unwrap_or(base.precision),
                zstd: match zstd {
                    Some(0) => None,
                    Some(z) => Some(z),
                    None => base.zstd,
                },
                name,
                size,
                source_size,
                specular_levels: levels,
                quality,
                samples: None,
                filtered: !no_filtered,
                sequence,
                per_texel_rotation,
                node_grid: !every_texel,
                max_error,
                lod_bias,
                bright_factor,
                irradiance_size,
                irradiance_source_size: Options::default().irradiance_source_size,
                lut_size,
                lut_samples,
                geometry,
                nonfinite: if replace_nonfinite {
                    NonFinitePolicy::Replace
                } else {
                    NonFinitePolicy::Refuse
                },
                input_layout,
                exposure_ev: exposure,
                rotate_deg: rotate,
                sun: match (extract_sun, keep_sun) {
                    (true, _) => SunMode::Extract,
                    (_, true) => SunMode::Keep,
                    _ => SunMode::Off,
                },
                sun_direction: sun_direction.map(|v| [v[0], v[1], v[2]]),
                latlong,
                threads,
                ..base
            };
            let opts = match &scene {
                Some(path) => {
                    let settings = iblbake::plan::Settings {
                        align_sun,
                        ..iblbake::plan::Settings::of(&opts, background)
                    };
                    let plan = scene_plan(path, settings)?;
                    for w in &plan.warnings {
                        eprintln!("warning: {w}");
                    }
                    plan.apply(&opts)
                }
                None => opts,
            };
            let opts = with_samples(opts, samples.as_deref())?;
            let t = std::time::Instant::now();
            let res = iblbake::Bake::new(&input)
                .out_dir(&out)
                .options(opts)
                .force(force)
                .run()
                .map_err(|e| e.to_string())?;
            summary(&res, t.elapsed().as_secs_f64());
            if preview {
                let sheet = write_preview(&out, &out.join("preview.png"))?;
                println!(
                    "wrote {} ({}x{})",
                    out.join("preview.png").display(),
                    sheet.0,
                    sheet.1
                );
            }
            Ok(())
        }
        Command::Preview {
            dir,
            out,
            html,
            json,
        } => {
            let t = std::time::Instant::now();
            if let Some(page) = &html {
                let products = iblbake::preview::Products::read(&dir).map_err(|e| e.to_string())?;
                let text = iblbake::preview::viewer::html(&products)
                    .map_err(|e| format!("{}: {e}", dir.display()))?;
                write_file(page, text.as_bytes())?;
                println!("wrote {} ({} KB)", page.display(), text.len() / 1024);
            }
            let out = match (out, &html, &json) {
                (Some(o), _, _) => Some(o),
                (None, None, None) => Some(PathBuf::from("sheet.png")),
                (None, _, _) => None,
            };
            if out.is_some() || json.is_some() {
                let products = iblbake::preview::Products::read(&dir).map_err(|e| e.to_string())?;
                let sheet = iblbake::preview::render(&products);
                if let Some(path) = &json {
                    let text =
                        serde_json::to_string_pretty(&sheet.spheres).map_err(|e| e.to_string())?;
                    write_file(path, text.as_bytes())?;
                    println!("wrote {} ({} spheres)", path.display(), sheet.spheres.len());
                }
                let Some(out) = out else { return Ok(()) };
                let png = sheet.png().map_err(|e| e.to_string())?;
                write_file(&out, &png)?;
                let (w, h) = (sheet.width, sheet.height);
                println!(
                    "wrote {} ({w}x{h}) in {:.2} s",
                    out.display(),
                    t.elapsed().as_secs_f64()
                );
            }
            Ok(())
        }
        Command::Plan {
            scene,
            background,
            size,
            env,
            json,
        } => {
            let settings = iblbake::plan::Settings {
                background,
                size,
                ..Default::default()
            };
            let mut plan = scene_plan(&scene, settings)?;
            if let Some(path) = &env {
                let loaded = iblbake::input::load(path, NonFinitePolicy::Refuse)
                    .map_err(|e| e.to_string())?;
                plan.sun
                    .with_environment(&path.display().to_string(), &loaded.env);
            }
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&plan).map_err(|e| e.to_string())?
                );
            } else {
                print!("{}", plan.to_text());
            }
            Ok(())
        }
        Command::Lut {
            out,
            size,
            samples,
            geometry,
            precision,
            emit,
        } => {
            iblbake::limits::check_lut(size, samples, ("--size", "--samples"))
                .map_err(|e| format!("invalid option: {e}"))?;
            let lut = match samples {
                None => iblbake::products::lut::bake_quadrature(size, size, geometry),
                Some(n) => iblbake::products::lut::bake(size, size, n, geometry),
            };
            let bytes = if let Some(lang) = emit {
                iblbake::encode::code::lut(&lut, samples, geometry, lang).into_bytes()
            } else if out.extension().is_some_and(|e| e == "exr") {
                iblbake::encode::exr::encode_rg(size, size, &lut.data, &out)
                    .map_err(|e| e.to_string())?
            } else {
                output::lut_ktx2(&lut, precision)
                    .map_err(|e| e.to_string())?
                    .0
            };
            write_file(&out, &bytes)?;
            let method = samples.map_or("quadrature".to_string(), |n| format!("{n} samples"));
            println!(
                "wrote {} ({size}x{size}, {method}, {})",
                out.display(),
                geometry.name()
            );
            Ok(())
        }
        Command::Stats {
            file,
            all_levels,
            json,
        } => {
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
        Command::Batch { .. } => unreachable!("handled in main"),
        Command::Info { files } => {
            // Every file is described; the first failure is reported after the others.
            let mut first_error = None;
            for file in &files {
                match iblbake::info::describe(file) {
                    Ok(s) => print!("{s}"),
                    Err(e) if files.len() == 1 => return Err(e.to_string()),
                    Err(e) => {
                        eprintln!("iblbake: {e}");
                        first_error = Some(e);
                    }
                }
            }
            match first_error {
                Some(_) => Err("some of the files could not be described (see above)".into()),
                None => Ok(()),
            }
        }
    }
}

/// Renders the contact sheet of the bake in `dir` into `out` (atomically); its size.
fn write_preview(dir: &Path, out: &Path) -> Result<(usize, usize), String> {
    let products = iblbake::preview::Products::read(dir).map_err(|e| e.to_string())?;
    let sheet = iblbake::preview::render(&products);
    let png = sheet.png().map_err(|e| e.to_string())?;
    write_file(out, &png)?;
    Ok((sheet.width, sheet.height))
}

/// Writes `bytes` to `out` atomically (an exclusive temporary beside it, then renamed).
fn write_file(out: &Path, bytes: &[u8]) -> Result<(), String> {
    output::write_file(out, bytes).map_err(|e| e.to_string())
}

/// Reads `path` and plans its bake.
fn scene_plan(
    path: &Path,
    settings: iblbake::plan::Settings,
) -> Result<iblbake::plan::Plan, String> {
    if settings.size == 0 || settings.size > 8192 {
        return Err(format!(
            "invalid option: --size {} is outside 1..=8192",
            settings.size
        ));
    }
    let scene = iblbake::scene::load(path).map_err(|e| e.to_string())?;
    Ok(iblbake::plan::plan(&scene, settings))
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
fn batch_merge(path: &Path, dirs: &[PathBuf], json: bool) -> Result<bool, String> {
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
fn batch(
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

fn summary(out: &iblbake::Outputs, seconds: f64) {
    let Some(m) = &out.manifest else {
        let dir = out
            .files
            .last()
            .and_then(|p| p.parent())
            .map(|p| p.display().to_string());
        println!(
            "up to date: {} holds this bake already (same input bytes, options and version); nothing written ({seconds:.3} s)",
            dir.unwrap_or_default()
        );
        return;
    };
    if let Some(i) = &m.input {
        if let Some(w) = &i.report.warning {
            eprintln!("warning: {w}");
        }
        println!(
            "input {} ({}): {} negative values clamped, {} non-finite replaced, {} bright pixels integrated exactly",
            i.path,
            i.report.layout,
            i.report.clamped_negative,
            i.report.replaced_nonfinite,
            i.bright.as_ref().map_or(0, |b| b.count)
        );
    }
    if let Some(why) = m.sun.as_ref().and_then(|s| s.not_found.as_ref()) {
        println!("sun: none extracted: {why}");
    }
    if m.conventions.input_rotation.starts_with("the input turned") {
        println!("rotation: {}", m.conventions.input_rotation);
    }
    if let Some(s) = m.sun.as_ref().and_then(|s| s.sun.as_ref()) {
        println!(
            "sun {}: direction ({:.4}, {:.4}, {:.4}) (azimuth {:.2}, elevation {:.2} degrees), radius {:.3} degrees, E_sun ({:.4e}, {:.4e}, {:.4e}), {:.1} % of the energy{}",
            if s.removed { "extracted" } else { "described, kept in the IBL" },
            s.direction[0],
            s.direction[1],
            s.direction[2],
            s.azimuth_deg,
            s.elevation_deg,
            s.angular_radius_deg,
            s.irradiance[0],
            s.irradiance[1],
            s.irradiance[2],
            100.0 * s.energy_share,
            if s.removed { " removed" } else { "" }
        );
    }
    if let Some(s) = &m.products.specular {
        for l in &s.levels {
            println!(
                "  specular {:>4} px  r {:.2}  {:>5} spp  estimated rel. RMSE {:.3} %",
                l.size,
                l.roughness,
                l.samples,
                100.0 * l.estimated_rel_rmse
            );
        }
    }
    let p = &m.products;
    let cubes = [
        ("skybox", p.skybox.as_ref()),
        ("specular", p.specular.as_ref().map(|s| &s.cube)),
        ("sheen", p.sheen.as_ref().map(|s| &s.cube)),
        ("irradiance", p.irradiance.as_ref()),
    ];
    for (name, cube) in cubes {
        let Some(c) = cube.map(|c| c.clamped).filter(|c| c.values > 0) else {
            continue;
        };
        eprintln!(
            "warning: {name}: {} values above {} clamped by --precision {}, removing {:.3} % of the product's energy; --precision float32 keeps it{}",
            c.values,
            c.format_max[0],
            m.options.precision.name(),
            100.0 * c.energy_share,
            if m.sun.as_ref().and_then(|s| s.sun.as_ref()).is_some_and(|s| s.removed) {
                ""
            } else {
                ", or --extract-sun takes the sun out as a light"
            }
        );
    }
    if m.options.profile != Profile::Default {
        println!(
            "profile {}: {}; {}",
            m.options.profile.name(),
            m.conventions.cube_orientation,
            m.conventions.roughness_mapping
        );
    }
    for f in &out.files {
        println!("wrote {}", f.display());
    }
    println!("baked in {seconds:.2} s");
}

/// `opts` with `--samples`' counts for the final chain (after a scene's plan): one count for
/// every level after level 0, or one per level; level 0 (the skybox) takes none.
fn with_samples(opts: Options, samples: Option<&[u32]>) -> Result<Options, String> {
    let Some(s) = samples else {
        return Ok(opts);
    };
    let filtered = opts.specular_plan().len().saturating_sub(1);
    let counts = match s.len() {
        1 => vec![s[0]; filtered],
        n if n == filtered => s.to_vec(),
        n => {
            return Err(format!(
                "invalid option: --samples lists {n} counts, but the specular chain has {filtered} levels after level 0: give one count for all of them, or one per level"
            ))
        }
    };
    Ok(Options {
        samples: Some(std::iter::once(0).chain(counts).collect()),
        ..opts
    })
}
