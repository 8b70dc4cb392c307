//! `cargo xtask oiio`: every file the baker writes, measured by OpenImageIO too.
//!
//! Sets up OpenImageIO from PyPI in a virtualenv under `target/` (no system install), then
//! for every fixture compares `oiiotool --stats` with `iblbake stats` on the input, on every
//! EXR of a default bake (with lat-long views) and, within half precision, on the matching
//! KTX2 level; checks invariants on OIIO's numbers; compares the lat-long view of specular
//! level 0 with the input through `idiff`; checks a constant environment's averages; and
//! shows that a broken writer (one value changed) makes the comparison fail.

use crate::root;
use iblbake::stats::{self, ImageStats};
use iblbake::{Bake, Options, OutputFormat};
use std::path::{Path, PathBuf};
use std::process::Command;

const FIXTURES: [&str; 3] = ["sunrise.exr", "interior.exr", "studio.exr"];
/// The lat-long view of specular level 0 against the input, both clamped at the bright-set
/// threshold (so the sun's few pixels, which a 256-px cube cannot hold at full height, are
/// excepted): PSNR at least this, in dB, on idiff's scale.
const MIN_PSNR_DB: f64 = 30.0;

/// Relative tolerance on the input's statistics for DWA-compressed EXRs (see `run`).
const DWA_REL: f64 = 1e-5;

fn is_dwa(path: &Path) -> bool {
    std::fs::read(path)
        .ok()
        .and_then(|b| exr::meta::MetaData::read_from_buffered(std::io::Cursor::new(b), false).ok())
        .is_some_and(|m| {
            m.headers.iter().any(|h| {
                matches!(
                    h.compression,
                    exr::compression::Compression::DWAA(_) | exr::compression::Compression::DWAB(_)
                )
            })
        })
}

pub struct Tools {
    pub oiiotool: PathBuf,
    pub idiff: PathBuf,
    pub python: PathBuf,
}

/// OpenImageIO's tools, installed into `target/oiio-venv` on first use. `Ok(None)` when they
/// cannot be installed here (no network) and this is not CI.
pub fn tools() -> Result<Option<Tools>, String> {
    let venv = root().join("target").join("oiio-venv");
    let bin = venv.join("bin");
    let t = Tools {
        oiiotool: bin.join("oiiotool"),
        idiff: bin.join("idiff"),
        python: bin.join("python"),
    };
    if t.oiiotool.exists() && t.idiff.exists() {
        return Ok(Some(t));
    }
    let ok = Command::new("python3")
        .args(["-m", "venv"])
        .arg(&venv)
        .status()
        .is_ok_and(|s| s.success())
        && Command::new(bin.join("pip"))
            .args([
                "install",
                "--quiet",
                "--disable-pip-version-check",
                "openimageio",
            ])
            .status()
            .is_ok_and(|s| s.success());
    if ok && t.oiiotool.exists() {
        return Ok(Some(t));
    }
    crate::skip(
        "oiio",
        "OpenImageIO could not be installed from PyPI (no network?)",
    )?;
    Ok(None)
}

/// OpenImageIO's statistics of `path` (`ImageBufAlgo.computePixelStats`, what
/// `oiiotool --stats` prints, read at full precision through OIIO's Python binding).
pub fn oiio_stats(t: &Tools, path: &Path) -> Result<ImageStats, String> {
    const SCRIPT: &str = "import sys, json, OpenImageIO as oiio\n\
b = oiio.ImageBuf(sys.argv[1])\n\
if b.has_error: sys.exit(b.geterror())\n\
s = oiio.ImageBufAlgo.computePixelStats(b)\n\
print(json.dumps({'names': list(b.spec().channelnames), 'w': b.spec().width, 'h': b.spec().height,\n\
 'min': list(s.min), 'max': list(s.max), 'avg': list(s.avg), 'stddev': list(s.stddev),\n\
 'nan': list(s.nancount), 'inf': list(s.infcount), 'finite': list(s.finitecount)}))\n";
    let out = Command::new(&t.python)
        .args(["-c", SCRIPT])
        .arg(path)
        .output()
        .map_err(|e| format!("python: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "OIIO stats of {}: {}",
            path.display(),
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).map_err(|e| e.to_string())?;
    let list = |k: &str| -> Vec<f64> {
        v[k].as_array()
            .map(|a| a.iter().filter_map(|x| x.as_f64()).collect())
            .unwrap_or_default()
    };
    let names: Vec<String> = v["names"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|x| x.as_str().map(String::from))
                .collect()
        })
        .unwrap_or_default();
    let (min, max, avg, sd, nan, inf, fin) = (
        list("min"),
        list("max"),
        list("avg"),
        list("stddev"),
        list("nan"),
        list("inf"),
        list("finite"),
    );
    let channels = (0..min.len())
        .map(|c| stats::ChannelStats {
            name: names.get(c).cloned().unwrap_or_default(),
            min: min[c],
            max: max[c],
            avg: avg[c],
            stddev: sd[c],
            nan: nan[c] as u64,
            inf: inf[c] as u64,
            finite: fin[c] as u64,
        })
        .collect();
    Ok(ImageStats {
        label: path.display().to_string(),
        width: v["w"].as_u64().unwrap_or(0) as usize,
        height: v["h"].as_u64().unwrap_or(0) as usize,
        channels,
    })
}

/// Differences between two sets of statistics over their first `channels` channels:
/// counts exactly, values within `rel` relative (plus `abs`).
pub fn differences(
    a: &ImageStats,
    b: &ImageStats,
    channels: usize,
    rel: f64,
    abs: f64,
) -> Vec<String> {
    let mut out = Vec::new();
    if a.channels.len() < channels || b.channels.len() < channels {
        return vec![format!(
            "channel counts {} vs {}",
            a.channels.len(),
            b.channels.len()
        )];
    }
    for c in 0..channels {
        let (x, y) = (&a.channels[c], &b.channels[c]);
        for (what, p, q) in [
            ("min", x.min, y.min),
            ("max", x.max, y.max),
            ("avg", x.avg, y.avg),
            ("stddev", x.stddev, y.stddev),
        ] {
            if (p - q).abs() > rel * p.abs().max(q.abs()) + abs {
                out.push(format!("channel {c} {what}: {p} vs {q}"));
            }
        }
        for (what, p, q) in [
            ("nan", x.nan, y.nan),
            ("inf", x.inf, y.inf),
            ("finite", x.finite, y.finite),
        ] {
            if p != q {
                out.push(format!("channel {c} {what} count: {p} vs {q}"));
            }
        }
    }
    out
}

/// Per level, all faces as one image, of a KTX2 file.
fn ktx2_level_stats(path: &Path) -> Result<Vec<ImageStats>, String> {
    stats::of_file_levels(path).map_err(|e| e.to_string())
}

fn idiff_psnr(
    t: &Tools,
    a: &Path,
    b: &Path,
    clamp: f64,
    work: &Path,
) -> Result<(f64, f64), String> {
    let clamped = |p: &Path, tag: &str| -> Result<PathBuf, String> {
        let out = work.join(format!("clamped_{tag}.exr"));
        let s = Command::new(&t.oiiotool)
            .arg(p)
            .arg(format!("--clamp:max={clamp}"))
            .arg("-o")
            .arg(&out)
            .status()
            .map_err(|e| e.to_string())?;
        if !s.success() {
            return Err(format!("oiiotool --clamp failed on {}", p.display()));
        }
        Ok(out)
    };
    let (ca, cb) = (clamped(a, "a")?, clamped(b, "b")?);
    let out = Command::new(&t.idiff)
        .arg("-v")
        .arg(&ca)
        .arg(&cb)
        .output()
        .map_err(|e| format!("idiff: {e}"))?;
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    let num_after = |key: &str| -> Option<f64> {
        let i = text.find(key)? + key.len();
        text[i..]
            .split(|c: char| c == ',' || c.is_whitespace())
            .find(|w| !w.is_empty() && *w != "=")?
            .parse()
            .ok()
    };
    match (num_after("RMS error = "), num_after("Peak SNR = ")) {
        (Some(r), Some(p)) => Ok((r, p)),
        (Some(r), None) => Ok((r, f64::INFINITY)),
        _ => Err(format!("could not read idiff's output: {text}")),
    }
}

pub fn run(args: &[String]) -> Result<(), String> {
    if !args.is_empty() {
        return Err("usage: cargo xtask oiio".into());
    }
    let Some(t) = tools()? else { return Ok(()) };
    let work = root().join("target").join("oiio-check");
    let _ = std::fs::remove_dir_all(&work);
    std::fs::create_dir_all(&work).map_err(|e| e.to_string())?;
    let mut failures: Vec<String> = Vec::new();
    let mut checked = 0usize;
    for f in FIXTURES {
        let input = root().join("fixtures").join(f);
        let theirs = oiio_stats(&t, &input)?;
        let ours = &stats::of_file(&input, false).map_err(|e| e.to_string())?[0];
        // The exr crate's DWAA/DWAB decoder is not bit-exact with OpenEXR's (a few values
        // differ by a few half-float steps: 375 of 1.5M values, at most 0.46 %, in
        // studio.exr), which moves averages by up to ~4e-6; other codecs are lossless.
        let rel = if is_dwa(&input) { DWA_REL } else { 1e-6 };
        for d in differences(ours, &theirs, 3, rel, 1e-9) {
            failures.push(format!("{f} (input): {d}"));
        }
        checked += 1;
        let src_max: Vec<f64> = theirs.channels.iter().map(|c| c.max).collect();

        let out = work.join(f.trim_end_matches(".exr"));
        let opts = Options {
            format: OutputFormat::Both,
            latlong: true,
            ..Options::default()
        };
        let res = Bake::new(&input)
            .out_dir(&out)
            .options(opts)
            .force(true)
            .run()
            .map_err(|e| e.to_string())?;
        let manifest = res
            .manifest
            .as_ref()
            .ok_or("a forced bake has a manifest")?;
        let threshold = manifest
            .input
            .as_ref()
            .and_then(|i| i.bright.as_ref())
            .map_or(1e30, |b| b.threshold);
        for file in &manifest
            .products
            .skybox
            .iter()
            .chain(&manifest.products.specular.as_ref().map(|s| s.cube.clone()))
            .chain(&manifest.products.irradiance)
            .flat_map(|c| c.files.clone())
            .collect::<Vec<_>>()
        {
            if file.container == "exr" {
                checked += check_cube_exr(&t, &out, file, &src_max, f, &mut failures)?;
            }
        }
        let (rms, psnr) = idiff_psnr(
            &t,
            &out.join("specular_mip0_latlong.exr"),
            &input,
            threshold,
            &work,
        )?;
        println!("{f}: specular level 0 lat-long view vs input (clamped at {threshold:.2}): RMS {rms:.4}, PSNR {psnr:.1} dB");
        if psnr < MIN_PSNR_DB {
            failures.push(format!("{f}: lat-long view of specular level 0 vs input: PSNR {psnr:.1} dB < {MIN_PSNR_DB}"));
        }
    }

    // A scene plan with sheen: the sheen chain's EXR levels and the three-channel LUT.
    {
        let f = "interior.exr (cloth.gltf plan)";
        let input = root().join("fixtures").join("interior.exr");
        let src_max: Vec<f64> = oiio_stats(&t, &input)?
            .channels
            .iter()
            .map(|c| c.max)
            .collect();
        let out = work.join("cloth");
        let opts = Options {
            format: OutputFormat::Both,
            ..Options::default()
        };
        let res = Bake::new(&input)
            .out_dir(&out)
            .options(opts)
            .scene(root().join("fixtures/scenes/cloth.gltf"), false)
            .force(true)
            .run()
            .map_err(|e| e.to_string())?;
        let manifest = res
            .manifest
            .as_ref()
            .ok_or("a forced bake has a manifest")?;
        let sheen = manifest
            .products
            .sheen
            .as_ref()
            .ok_or("the cloth plan bakes a sheen chain")?;
        for file in sheen.cube.files.iter().filter(|f| f.container == "exr") {
            checked += check_cube_exr(&t, &out, file, &src_max, f, &mut failures)?;
        }
        // The LUT: EXR RGB against the KTX2's first three channels; the sheen albedo is
        // finite and non-negative.
        let exr = oiio_stats(&t, &out.join("brdf_lut.exr"))?;
        let ktx = ktx2_level_stats(&out.join("brdf_lut.ktx2"))?;
        if exr.channels.len() != 3 {
            failures.push(format!(
                "{f}: brdf_lut.exr has {} channels, expected 3",
                exr.channels.len()
            ));
        }
        match ktx.first() {
            Some(k) => {
                for d in differences(k, &exr, 3, 1e-3, 1e-6) {
                    failures.push(format!("{f}: brdf_lut.exr vs brdf_lut.ktx2: {d}"));
                }
            }
            None => failures.push(format!("{f}: brdf_lut.ktx2 has no level")),
        }
        if let Some(b) = exr.channels.get(2) {
            if b.nan != 0 || b.inf != 0 || b.min < 0.0 || b.avg <= 0.0 {
                failures.push(format!("{f}: sheen albedo channel {b:?}"));
            }
        }
        checked += 2;
    }

    // A constant environment: every EXR's average is the constant.
    let c = [0.5f32, 0.25, 2.0];
    let const_in = work.join("constant.exr");
    let bytes = iblbake::encode::exr::encode_latlong(
        &iblbake::cube::Cube::filled(4, c),
        128,
        64,
        &const_in,
    )
    .map_err(|e| e.to_string())?;
    std::fs::write(&const_in, bytes).map_err(|e| e.to_string())?;
    let out = work.join("constant");
    let opts = Options {
        format: OutputFormat::Exr,
        size: 32,
        irradiance_size: 8,
        products: iblbake::Products::SKYBOX
            | iblbake::Products::SPECULAR
            | iblbake::Products::IRRADIANCE,
        ..Options::default()
    };
    let res = Bake::new(&const_in)
        .out_dir(&out)
        .options(opts)
        .run()
        .map_err(|e| e.to_string())?;
    for p in res
        .files
        .iter()
        .filter(|p| p.extension().is_some_and(|e| e == "exr"))
    {
        let s = oiio_stats(&t, p)?;
        for ch in 0..3 {
            let avg = s.channels[ch].avg;
            if (avg - c[ch] as f64).abs() > 1e-5 * c[ch] as f64 {
                failures.push(format!(
                    "constant {}: OIIO avg {avg} in channel {ch}, expected {}",
                    p.display(),
                    c[ch]
                ));
            }
        }
        checked += 1;
    }

    // A broken writer must be seen: one texel changed in an EXR level.
    let sun_out = work.join("sunrise");
    let ktx = ktx2_level_stats(&sun_out.join("specular.ktx2"))?;
    let good = iblbake::input::load(&root().join("fixtures/sunrise.exr"), Default::default())
        .map_err(|e| e.to_string())?;
    let baked = iblbake::bake::bake(
        &good.env,
        &Options {
            products: iblbake::Products::SPECULAR,
            ..Options::default()
        },
    )
    .map_err(|e| e.to_string())?;
    let mut level = baked.specular.ok_or("no specular")?.1.swap_remove(1);
    let top = level.data.iter().flatten().cloned().fold(0.0f32, f32::max);
    level.data[1234][1] = 10.0 * top;
    let broken = work.join("broken_specular_mip1.exr");
    std::fs::write(
        &broken,
        iblbake::encode::exr::encode_cube_level(&level, &broken).map_err(|e| e.to_string())?,
    )
    .map_err(|e| e.to_string())?;
    let seen = !differences(&ktx[1], &oiio_stats(&t, &broken)?, 3, 1e-3, 1e-6).is_empty();
    if !seen {
        failures.push("a writer that changes one value goes unnoticed by the comparison".into());
    } else {
        println!("self-check: a writer that changes one value is caught");
    }

    if failures.is_empty() {
        println!("OIIO check: every comparison agrees");
        println!("oiio: {checked} passed, 0 failed");
        Ok(())
    } else {
        for x in &failures {
            eprintln!("  {x}");
        }
        println!("oiio: {checked} passed, {} failed", failures.len());
        Err(format!("OIIO check: {} disagreements", failures.len()))
    }
}

/// Checks one cube EXR a bake wrote against OIIO: our statistics, OIIO's invariants (no
/// NaN/Inf, min >= 0, max <= the source's), and the same level of the product's KTX2.
/// Returns how many comparisons it made.
fn check_cube_exr(
    t: &Tools,
    out: &Path,
    file: &iblbake::manifest::FileInfo,
    src_max: &[f64],
    f: &str,
    failures: &mut Vec<String>,
) -> Result<usize, String> {
    let mut checked = 0;
    let path = out.join(&file.path);
    let theirs = oiio_stats(t, &path)?;
    let ours = &stats::of_file(&path, false).map_err(|e| e.to_string())?[0];
    for d in differences(ours, &theirs, 3, 1e-6, 1e-9) {
        failures.push(format!("{f} {}: iblbake stats vs OIIO: {d}", file.path));
    }
    checked += 1;
    // Invariants on OIIO's numbers.
    for (c, ch) in theirs.channels.iter().enumerate().take(3) {
        if ch.nan != 0 || ch.inf != 0 {
            failures.push(format!("{f} {}: NaN/Inf in channel {c}", file.path));
        }
        if ch.min < 0.0 {
            failures.push(format!("{f} {}: min {} < 0", file.path, ch.min));
        }
        if ch.max > src_max[c] * (1.0 + 1e-6) {
            failures.push(format!(
                "{f} {}: max {} above the source's {}",
                file.path, ch.max, src_max[c]
            ));
        }
    }
    // The same level in the KTX2, within half precision.
    if !file.path.ends_with("_latlong.exr") {
        let product = file.path.split(['_', '.']).next().unwrap_or("");
        let level: usize = file.levels.parse().unwrap_or(0);
        let ktx = ktx2_level_stats(&out.join(format!("{product}.ktx2")))?;
        match ktx.get(level) {
            Some(k) => {
                for d in differences(k, &theirs, 3, 1e-3, 1e-6) {
                    failures.push(format!(
                        "{f} {} vs {product}.ktx2 level {level}: {d}",
                        file.path
                    ));
                }
            }
            None => failures.push(format!("{f}: {product}.ktx2 has no level {level}")),
        }
        checked += 1;
    }
    Ok(checked)
}
