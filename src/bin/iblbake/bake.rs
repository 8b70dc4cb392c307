//! `iblbake bake`: Bake an environment (.exr, .hdr, .png, .jpg as lat-long, cross or strip; six face files; a KTX2 or DDS cube) into IBL products.

use super::common::{scene_plan, write_preview};
use iblbake::{
    bake::Options, encode::Precision, sampling::Sequence, GeometryTerm, NonFinitePolicy,
    OutputFormat, Products, Profile, Quality, SunMode,
};
use std::path::PathBuf;

/// The arguments of `iblbake bake`.
#[derive(clap::Args)]
pub struct BakeArgs {
    /// The environment (a file, a directory of six faces, or a path with {face} in it).
    pub input: PathBuf,
    /// Output directory.
    #[arg(short, long, default_value = "baked")]
    pub out: PathBuf,
    /// Products: skybox,specular,irradiance,sh9,brdf_lut,sheen or all (default: all but
    /// sheen, or what --scene calls for).
    #[arg(long)]
    pub products: Option<String>,
    /// Bake what this glTF scene's materials call for (see `iblbake plan`): the plan sets
    /// the products, chain sizes (at most --size) and levels.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// With --scene: the environment is also seen as the background (bake the skybox).
    #[arg(long, requires = "scene")]
    pub background: bool,
    /// With --scene: turn the environment about +Y so its sun lines up (in azimuth) with
    /// the scene's directional light.
    #[arg(long, requires = "scene", conflicts_with = "rotate")]
    pub align_sun: bool,
    /// The engine the files are for: its orientation, roughness per level, containers,
    /// names and (unless --precision/--zstd say otherwise) texel format.
    #[arg(long, value_enum, default_value = "default")]
    pub profile: Profile,
    /// The <name> in the profile's file names (bevy: the input's stem; filament: the
    /// output directory's name, as cmgen).
    #[arg(long)]
    pub name: Option<String>,
    /// File formats.
    #[arg(long, value_enum, default_value = "ktx2")]
    pub format: OutputFormat,
    /// How EXR files lay out a cube level.
    #[arg(long, value_enum, default_value = "strip")]
    pub layout: iblbake::ExrLayout,
    /// Face size of the skybox and specular level 0.
    #[arg(long, default_value_t = 256)]
    pub size: usize,
    /// Face size of the resample the filters read (default: matched to the input).
    #[arg(long)]
    pub source_size: Option<usize>,
    /// Specular levels (0: down to 8 px).
    #[arg(long, default_value_t = 0)]
    pub levels: usize,
    /// Sample-count preset.
    #[arg(long, value_enum, default_value = "default")]
    pub quality: Quality,
    /// Samples per specular level from level 1 on: one count for every level, or one per level, comma-separated (level 0 is the skybox); fixed work instead of the preset's error target.
    #[arg(long, value_delimiter = ',')]
    pub samples: Option<Vec<u32>>,
    /// Target relative RMSE per specular level (e.g. 0.005): samples rise until the
    /// level's error estimate reaches it.
    #[arg(long)]
    pub max_error: Option<f64>,
    /// Point set of the specular samples.
    #[arg(long, value_enum, default_value = "hammersley")]
    pub sequence: Sequence,
    /// Shift the point set differently for every texel.
    #[arg(long)]
    pub per_texel_rotation: bool,
    /// Plain importance sampling: every sample reads the finest source level.
    #[arg(long)]
    pub no_filtered: bool,
    /// Sample every texel of the specular levels instead of a coarser node grid interpolated where the lobe is wide.
    #[arg(long)]
    pub every_texel: bool,
    /// Source mip bias of filtered importance sampling.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub lod_bias: f32,
    /// Pixels brighter than this multiple of the mean luminance are integrated exactly (0: off).
    #[arg(long, default_value_t = 30.0)]
    pub bright_factor: f64,
    /// Face size of the irradiance cube.
    #[arg(long, default_value_t = 32)]
    pub irradiance_size: usize,
    /// BRDF LUT size.
    #[arg(long, default_value_t = 128)]
    pub lut_size: usize,
    /// Samples per LUT texel of the sampled estimator (default: the deterministic
    /// quadrature, more exact and faster).
    #[arg(long)]
    pub lut_samples: Option<u32>,
    /// Geometry term of the LUT.
    #[arg(long, value_enum, default_value = "smith-ggx-correlated")]
    pub geometry: GeometryTerm,
    /// KTX texel precision of the cubes (default: half, or the profile's; the LUT stays
    /// half unless float32).
    #[arg(long, value_enum)]
    pub precision: Option<Precision>,
    /// Zstandard supercompression of KTX2 files at this level, 1..=22 (0: none; default:
    /// none, or the profile's).
    #[arg(long)]
    pub zstd: Option<i32>,
    /// Replace NaN/Inf input values with 0 (counted) instead of refusing the file.
    #[arg(long)]
    pub replace_nonfinite: bool,
    /// How the input image is laid out (auto: 2:1 lat-long, 4:3/3:4 cross, 1:6/6:1 strip;
    /// a directory or a path with {face} is six face files; KTX2/DDS are cubes).
    #[arg(long, value_enum, default_value = "auto")]
    pub input_layout: iblbake::input::InputLayout,
    /// Scale every input value by 2^EV before anything else.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub exposure: f64,
    /// Turn the environment by this many degrees about +Y (right-hand rule) before
    /// anything else.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub rotate: f64,
    /// Find the sun, describe it (bake.json, sh9.rs, sun.h) as a light, and bake every
    /// product without it.
    #[arg(long, conflicts_with = "keep_sun")]
    pub extract_sun: bool,
    /// Find and describe the sun, but leave it in the products.
    #[arg(long)]
    pub keep_sun: bool,
    /// The sun is the bright region nearest to this direction X,Y,Z (world frame, +Y up,
    /// after --rotate); needs --extract-sun or --keep-sun.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub sun_direction: Option<Vec<f64>>,
    /// Also write lat-long EXR views of the skybox and each specular level (EXR output).
    #[arg(long)]
    pub latlong: bool,
    /// Worker threads (default: all cores; the output is the same).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Bake even if the output directory already holds this exact bake.
    #[arg(long)]
    pub force: bool,
    /// Also write the contact sheet (`iblbake preview`) as OUT/preview.png.
    #[arg(long)]
    pub preview: bool,
}

/// Runs `iblbake bake`.
pub fn run(args: BakeArgs) -> Result<(), String> {
    let BakeArgs {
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
    } = args;
    if products.is_some() && scene.is_some() {
        return Err("--products and --scene both choose the products: pass one of them".into());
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
