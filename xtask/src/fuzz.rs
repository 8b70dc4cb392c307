//! `cargo xtask fuzz [--seconds N] [--targets a,b]`: runs every `cargo fuzz` target of fuzz/
//! (nightly; `cargo install cargo-fuzz`) for N seconds each (default 600), starting from the
//! committed corpus in fuzz/corpus/<target>/ (made here from small bakes and the fixtures
//! when a target has none), and copies whatever libFuzzer reports (crash, leak, timeout,
//! out-of-memory) into fuzz/regressions/<target>/, which tests/fuzz_corpus.rs replays with
//! the corpus on stable.

use crate::root;
use std::path::{Path, PathBuf};

const TARGETS: &[&str] = &["input", "ktx2", "ktx1", "dds", "gltf", "batch", "bake_json"];

pub fn run(args: &[String]) -> Result<(), String> {
    let mut seconds = 600u64;
    let mut targets: Vec<String> = TARGETS.iter().map(|s| s.to_string()).collect();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--seconds" => {
                seconds = it
                    .next()
                    .and_then(|v| v.parse().ok())
                    .ok_or("--seconds takes a whole number")?
            }
            "--targets" => {
                targets = it
                    .next()
                    .ok_or("--targets takes a list")?
                    .split(',')
                    .map(str::to_string)
                    .collect()
            }
            other => return Err(format!("fuzz: unknown argument {other}")),
        }
    }
    let fuzz = root().join("fuzz");
    seed(&fuzz)?;
    for t in &targets {
        let corpus = fuzz.join("corpus").join(t);
        let artifacts = fuzz.join("artifacts").join(t);
        std::fs::create_dir_all(&artifacts).map_err(|e| e.to_string())?;
        let before = files(&corpus).len();
        let t0 = std::time::Instant::now();
        let status = std::process::Command::new("cargo")
            .current_dir(&fuzz)
            .args(["+nightly", "fuzz", "run", "-O", t])
            .arg(&corpus)
            .arg("--")
            .arg(format!("-max_total_time={seconds}"))
            .arg(format!("-artifact_prefix={}/", artifacts.display()))
            .args([
                "-max_len=65536",
                "-rss_limit_mb=2048",
                "-timeout=20",
                "-print_final_stats=1",
            ])
            .status()
            .map_err(|e| format!("cargo fuzz: {e} (install it with `cargo install cargo-fuzz`)"))?;
        let found = files(&artifacts);
        let regressions = fuzz.join("regressions").join(t);
        for f in &found {
            std::fs::create_dir_all(&regressions).map_err(|e| e.to_string())?;
            std::fs::copy(f, regressions.join(f.file_name().unwrap()))
                .map_err(|e| e.to_string())?;
        }
        println!(
            "fuzz {t}: {:.0} s, corpus {before} -> {} files, {} finding(s){}",
            t0.elapsed().as_secs_f64(),
            files(&corpus).len(),
            found.len(),
            if status.success() {
                ""
            } else {
                " (libFuzzer stopped on one)"
            }
        );
    }
    Ok(())
}

fn files(dir: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(dir)
        .map(|d| {
            d.flatten()
                .map(|e| e.path())
                .filter(|p| p.is_file())
                .collect()
        })
        .unwrap_or_default()
}

/// Writes the seed corpus of every target that has none.
fn seed(fuzz: &Path) -> Result<(), String> {
    let corpus = fuzz.join("corpus");
    let empty = |t: &str| files(&corpus.join(t)).is_empty();
    if !TARGETS.iter().any(|t| empty(t)) {
        return Ok(());
    }
    let tmp = root().join("target/fuzz-seeds");
    let _ = std::fs::remove_dir_all(&tmp);
    let mut seeds: Vec<(&str, String, Vec<u8>)> = Vec::new();
    // Small bakes of the studio fixture: lat-long EXRs, KTX2 cubes of every precision, zstd,
    // Filament's KTX1, bake.json.
    let studio = root().join("fixtures/studio.exr");
    let bake = |name: &str, opts: iblbake::Options| -> Result<PathBuf, String> {
        let out = tmp.join(name);
        iblbake::Bake::new(&studio)
            .options(opts)
            .out_dir(&out)
            .run()
            .map_err(|e| e.to_string())?;
        Ok(out)
    };
    let small = iblbake::Options {
        size: 4,
        irradiance_size: 2,
        lut_size: 4,
        products: iblbake::Products::SKYBOX | iblbake::Products::SH9,
        ..Default::default()
    };
    for (k, precision) in [
        iblbake::Precision::Half,
        iblbake::Precision::Float32,
        iblbake::Precision::Rgb9e5,
        iblbake::Precision::B10g11r11,
        iblbake::Precision::Bc6h,
    ]
    .into_iter()
    .enumerate()
    {
        for zstd in [None, Some(3)] {
            let out = bake(
                &format!("p{k}{}", zstd.is_some()),
                iblbake::Options {
                    precision,
                    zstd,
                    ..small.clone()
                },
            )?;
            let bytes = std::fs::read(out.join("skybox.ktx2")).map_err(|e| e.to_string())?;
            seeds.push((
                "ktx2",
                format!("skybox_{k}_{}.ktx2", zstd.is_some()),
                bytes.clone(),
            ));
            seeds.push((
                "input",
                format!("skybox_{k}_{}.ktx2", zstd.is_some()),
                bytes,
            ));
        }
    }
    let exr = bake(
        "exr",
        iblbake::Options {
            format: iblbake::OutputFormat::Both,
            layout: iblbake::ExrLayout::Latlong,
            ..small.clone()
        },
    )?;
    for f in files(&exr) {
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        let bytes = std::fs::read(&f).map_err(|e| e.to_string())?;
        if name.ends_with(".exr") && bytes.len() < 65536 {
            seeds.push(("input", name.clone(), bytes.clone()));
        }
        if name == "bake.json" {
            seeds.push(("bake_json", name, bytes));
        }
    }
    let filament = bake(
        "filament",
        iblbake::Options {
            size: 16,
            products: iblbake::Products::SKYBOX | iblbake::Products::SPECULAR,
            ..Default::default()
        }
        .with_profile(iblbake::Profile::Filament),
    )?;
    for f in files(&filament) {
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        if name.ends_with(".ktx") {
            seeds.push(("ktx1", name, std::fs::read(&f).map_err(|e| e.to_string())?));
        }
    }
    // Radiance HDR, PNG and JPEG lat-longs.
    let img = image::Rgb32FImage::from_fn(16, 8, |x, y| {
        image::Rgb([
            x as f32 * 0.3,
            y as f32 * 2.0,
            100.0 * (x == 3 && y == 2) as u8 as f32,
        ])
    });
    let mut hdr = Vec::new();
    image::codecs::hdr::HdrEncoder::new(&mut hdr)
        .encode(&img.pixels().copied().collect::<Vec<_>>(), 16, 8)
        .map_err(|e| e.to_string())?;
    seeds.push(("input", "sky.hdr".into(), hdr));
    let ldr = image::DynamicImage::ImageRgb32F(img).to_rgb8();
    for (name, format) in [
        ("sky.png", image::ImageFormat::Png),
        ("sky.jpg", image::ImageFormat::Jpeg),
    ] {
        let mut b = std::io::Cursor::new(Vec::new());
        ldr.write_to(&mut b, format).map_err(|e| e.to_string())?;
        seeds.push(("input", name.into(), b.into_inner()));
    }
    seeds.push(("dds", "cube.dds".into(), dds_cube(4)));
    seeds.push(("input", "cube.dds".into(), dds_cube(4)));
    // Scenes and batch manifests.
    for f in files(&root().join("fixtures/scenes")) {
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        let bytes = std::fs::read(&f).map_err(|e| e.to_string())?;
        if (name.ends_with(".gltf") || name.ends_with(".glb")) && bytes.len() < 65536 {
            seeds.push(("gltf", name, bytes));
        }
    }
    seeds.push((
        "batch",
        "pipeline.json".into(),
        br#"{"defaults": {"size": 16, "products": "specular,sh9"}, "job": [{"input": "a.exr", "out": "out/a"}, {"input": "b.hdr", "out": "out/b", "quality": "draft", "format": "exr"}]}"#.to_vec(),
    ));
    for (t, name, bytes) in seeds {
        if empty(t) || !corpus.join(t).join(&name).exists() {
            let dir = corpus.join(t);
            std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
            std::fs::write(dir.join(name), bytes).map_err(|e| e.to_string())?;
        }
    }
    Ok(())
}

/// A DDS cube of `n`-px RGBA16F faces (DX10 header), every texel 1.
fn dds_cube(n: u32) -> Vec<u8> {
    let mut b = Vec::new();
    let u = |b: &mut Vec<u8>, v: u32| b.extend_from_slice(&v.to_le_bytes());
    b.extend_from_slice(b"DDS ");
    u(&mut b, 124);
    u(&mut b, 0x1 | 0x2 | 0x4 | 0x1000); // caps, height, width, pixel format
    u(&mut b, n);
    u(&mut b, n);
    u(&mut b, n * 8); // pitch
    u(&mut b, 0);
    u(&mut b, 1); // mip count
    for _ in 0..11 {
        u(&mut b, 0);
    }
    u(&mut b, 32); // pixel format size
    u(&mut b, 0x4); // FOURCC
    b.extend_from_slice(b"DX10");
    for _ in 0..5 {
        u(&mut b, 0);
    }
    u(&mut b, 0x1000 | 0x8); // caps: texture, complex
    u(&mut b, 0x200 | 0xFC00); // caps2: cube map, all faces
    for _ in 0..3 {
        u(&mut b, 0);
    }
    u(&mut b, 10); // DXGI_FORMAT_R16G16B16A16_FLOAT
    u(&mut b, 3); // TEXTURE2D
    u(&mut b, 0x4); // TEXTURECUBE
    u(&mut b, 1); // array size
    u(&mut b, 0);
    for _ in 0..6 * n * n * 4 {
        b.extend_from_slice(&[0x00, 0x3C]); // 1.0 in half
    }
    b
}
