//! Hostile files and absurd options: each gets a one-line error naming the file (or the
//! option) and the problem, exit status 1, before any large allocation, and never a panic,
//! an abort or a wrong success. Forged files are made here from real bakes, with one header
//! field changed.

mod common;
use common::fixture;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn iblbake(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_iblbake"))
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("binary runs")
}

/// The run failed as a user error: status 1, one line on stderr holding every one of `needles`.
#[track_caller]
fn refused(o: &Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "status {:?}: {err}", o.status);
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "{n:?} missing from: {err}");
    }
}

/// A 16-px skybox KTX2 bake with `extra` options; the file's bytes.
fn skybox_ktx2(dir: &Path, extra: &[&str]) -> Vec<u8> {
    let out = dir.join("sky");
    let mut args: Vec<String> = vec![
        "bake".into(),
        fixture("studio.exr").to_str().unwrap().to_owned(),
        "-o".into(),
        out.to_str().unwrap().to_owned(),
        "--products".into(),
        "skybox".into(),
        "--size".into(),
        "16".into(),
        "--force".into(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let a: Vec<&str> = args.iter().map(|s| s.as_str()).collect();
    let o = iblbake(&a);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::read(out.join("skybox.ktx2")).unwrap()
}

fn put_u32(b: &mut [u8], at: usize, v: u32) {
    b[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

fn put_u64(b: &mut [u8], at: usize, v: u64) {
    b[at..at + 8].copy_from_slice(&v.to_le_bytes());
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().unwrap())
}

/// KTX2's level index starts at byte 80: per level, offset, length, uncompressed length.
const LEVEL0: usize = 80;

/// Runs every command that reads a cube file on `file`: bake, info, stats and plan --env
/// (preview reads bake directories, below).
fn every_reader_refuses(dir: &Path, file: &Path, needles: &[&str]) {
    let f = file.to_str().unwrap();
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    refused(&iblbake(&["bake", f, "-o", o, "--size", "8"]), needles);
    refused(&iblbake(&["stats", f]), needles);
    refused(&iblbake(&["info", f]), needles);
    let scene = fixture("scenes/rough.gltf");
    if scene.exists() {
        refused(
            &iblbake(&["plan", scene.to_str().unwrap(), "--env", f]),
            needles,
        );
    }
    assert!(!out.exists(), "a refused bake wrote {}", out.display());
}

/// A 16-px skybox baked with `extra`, changed by `forge`, written as `name`: every reader
/// must refuse it with `needles` (the file's name among them).
fn forged_ktx2_is_refused(
    extra: &[&str],
    name: &str,
    forge: impl Fn(&mut Vec<u8>),
    needles: &[&str],
) {
    let dir = tempfile::tempdir().unwrap();
    let mut b = skybox_ktx2(dir.path(), extra);
    forge(&mut b);
    let f = dir.path().join(name);
    std::fs::write(&f, &b).unwrap();
    let mut needles = needles.to_vec();
    needles.push(name);
    every_reader_refuses(dir.path(), &f, &needles);
}

#[test]
fn a_zstd_level_declaring_a_terabyte_is_refused_before_allocating() {
    forged_ktx2_is_refused(
        &["--zstd", "3"],
        "tb.ktx2",
        |b| put_u64(b, LEVEL0 + 16, 1 << 40),
        &["1099511627776"],
    );
}

#[test]
fn a_bc6h_level_shorter_than_its_blocks_is_refused_not_filled() {
    forged_ktx2_is_refused(
        &["--precision", "bc6h"],
        "short.ktx2",
        |b| {
            let len = u64_at(b, LEVEL0 + 8);
            put_u64(b, LEVEL0 + 8, len - 16);
        },
        &["takes"],
    );
}

#[test]
fn a_ktx2_whose_width_is_smaller_than_its_data_is_refused_not_mis_sliced() {
    // 16 px declared as 8 (pixelWidth at 20, pixelHeight at 24): level 0 holds 4x the data.
    forged_ktx2_is_refused(
        &[],
        "narrow.ktx2",
        |b| {
            put_u32(b, 20, 8);
            put_u32(b, 24, 8);
        },
        &[],
    );
}

#[test]
fn a_ktx2_claiming_huge_faces_is_refused_before_allocating() {
    forged_ktx2_is_refused(
        &[],
        "huge.ktx2",
        |b| {
            put_u32(b, 20, 1 << 30);
            put_u32(b, 24, 1 << 30);
        },
        &[],
    );
}

/// An 8-bit sRGB image as PNG or JPEG bytes.
fn ldr(format: image::ImageFormat) -> Vec<u8> {
    let img = image::RgbImage::from_fn(128, 64, |x, y| {
        image::Rgb([(x * 2) as u8, (y * 4) as u8, ((x ^ y) * 3) as u8])
    });
    let mut bytes = std::io::Cursor::new(Vec::new());
    img.write_to(&mut bytes, format).unwrap();
    bytes.into_inner()
}

#[test]
fn truncated_jpeg_and_png_are_errors_not_grey() {
    let dir = tempfile::tempdir().unwrap();
    for (name, format) in [
        ("cut.jpg", image::ImageFormat::Jpeg),
        ("cut.png", image::ImageFormat::Png),
    ] {
        let whole = ldr(format);
        // The whole file bakes: the truncation, not the format, is what is refused.
        let f = dir.path().join(name);
        std::fs::write(&f, &whole).unwrap();
        let o = iblbake(&[
            "bake",
            f.to_str().unwrap(),
            "-o",
            dir.path().join("ok").to_str().unwrap(),
            "--products",
            "sh9",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        for keep in [whole.len() / 2, whole.len() * 9 / 10, whole.len() - 2] {
            std::fs::write(&f, &whole[..keep]).unwrap();
            let o = iblbake(&[
                "bake",
                f.to_str().unwrap(),
                "-o",
                dir.path().join("out").to_str().unwrap(),
                "--products",
                "sh9",
            ]);
            refused(&o, &[name]);
        }
    }
}

/// Writes a `w x h` RGB float EXR whose pixel (x, y) is `f(x, y)`.
fn exr(path: &Path, w: usize, h: usize, f: impl Fn(usize, usize) -> f32 + Sync) {
    exr::prelude::write_rgb_file(path, w, h, |x, y| {
        let v = f(x, y);
        (v, v, v)
    })
    .unwrap();
}

#[test]
fn values_past_what_the_products_integrate_are_refused_not_written_as_inf() {
    let dir = tempfile::tempdir().unwrap();
    // One 1e30 pixel, then lifted 2^64 by --exposure.
    let sun = dir.path().join("sun.exr");
    exr(
        &sun,
        64,
        32,
        |x, y| if (x, y) == (10, 10) { 1e30 } else { 1.0 },
    );
    let out = dir.path().join("out");
    let o = iblbake(&[
        "bake",
        sun.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--exposure",
        "64",
        "--size",
        "16",
    ]);
    refused(&o, &["--exposure 64", "col 10, row 10"]);
    assert!(!out.exists());
    // An environment of 1e38: its sums would pass f32's largest value.
    let big = dir.path().join("big.exr");
    exr(&big, 64, 32, |_, _| 1e38);
    let o = iblbake(&[
        "bake",
        big.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--size",
        "16",
    ]);
    refused(&o, &["big.exr", "above"]);
    assert!(!out.exists());
    // Just under the bound, every product and sh9.rs are finite: the bound is where it must be.
    let edge = dir.path().join("edge.exr");
    exr(
        &edge,
        64,
        32,
        |x, y| if (x + y) % 7 == 0 { 1e30 } else { 0.5 },
    );
    let plain = dir.path().join("plain.exr");
    exr(&plain, 64, 32, |_, _| 0.5);
    let bake = |input: &Path, out: &Path| {
        let o = iblbake(&[
            "bake",
            input.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--size",
            "16",
            "--precision",
            "float32",
            "--format",
            "both",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let m: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("bake.json")).unwrap()).unwrap();
        null_paths(&m, String::new())
    };
    // serde_json writes NaN and Inf as null: the edge bake has no null a plain one lacks.
    assert_eq!(bake(&edge, &out), bake(&plain, &dir.path().join("plain")));
    let code = std::fs::read_to_string(out.join("sh9.rs")).unwrap();
    assert!(!code.contains("inf") && !code.contains("NaN"), "{code}");
    for e in std::fs::read_dir(&out).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "exr") {
            let s = Command::new(env!("CARGO_BIN_EXE_iblbake"))
                .args(["stats", p.to_str().unwrap(), "--json"])
                .output()
                .unwrap();
            assert!(s.status.success());
            let stats: serde_json::Value = serde_json::from_slice(&s.stdout).unwrap();
            for level in stats.as_array().unwrap() {
                for c in level["channels"].as_array().unwrap() {
                    assert!(
                        c["nan"] == 0 && c["inf"] == 0 && c["max"].is_f64(),
                        "{}: {c}",
                        p.display()
                    );
                }
            }
        }
    }
}

/// The paths of every `null` in `v`, array indices left out.
fn null_paths(v: &serde_json::Value, at: String) -> std::collections::BTreeSet<String> {
    match v {
        serde_json::Value::Null => [at].into(),
        serde_json::Value::Array(a) => a
            .iter()
            .flat_map(|x| null_paths(x, at.clone() + "[]"))
            .collect(),
        serde_json::Value::Object(o) => o
            .iter()
            .flat_map(|(k, x)| null_paths(x, format!("{at}.{k}")))
            .collect(),
        _ => Default::default(),
    }
}

#[test]
fn absurd_options_are_refused_before_work_saying_what_fits() {
    let dir = tempfile::tempdir().unwrap();
    let sky = fixture("sunrise.exr");
    let s = sky.to_str().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    let lut = dir.path().join("lut.ktx2");
    let l = lut.to_str().unwrap();
    let cases: &[(&[&str], &[&str])] = &[
        (
            &["bake", s, "-o", o, "--threads", "100000"],
            &["--threads 100000", "1..=256"],
        ),
        (&["bake", s, "-o", o, "--threads", "0"], &["--threads 0"]),
        (
            &["bake", s, "-o", o, "--samples", "4000000000"],
            &["--samples 4000000000", "65536"],
        ),
        (
            &["bake", s, "-o", o, "--samples", "0"],
            &["--samples 0", "16"],
        ),
        (
            &["bake", s, "-o", o, "--max-error", "1e-9"],
            &["--max-error"],
        ),
        (
            &["bake", s, "-o", o, "--max-error", "NaN"],
            &["--max-error"],
        ),
        (
            &["bake", s, "-o", o, "--size", "8192"],
            &["--size 8192", "--max-memory"],
        ),
        (
            &["bake", s, "-o", o, "--size", "1024", "--max-memory", "64M"],
            &["--size 1024", "64.0 MiB"],
        ),
        (
            &[
                "bake",
                s,
                "-o",
                o,
                "--lut-size",
                "4096",
                "--lut-samples",
                "1000000",
            ],
            &["--lut-samples 1000000"],
        ),
        (
            &["lut", "-o", l, "--size", "0", "--emit", "c"],
            &["--size 0"],
        ),
        (
            &["lut", "-o", l, "--size", "100000"],
            &["--size 100000", "4096"],
        ),
        (&["lut", "-o", l, "--size", "20000"], &["--size 20000"]),
        (
            &["lut", "-o", l, "--size", "2048", "--samples", "100000"],
            &["--samples 100000"],
        ),
    ];
    for (args, needles) in cases {
        let t = std::time::Instant::now();
        let r = iblbake(args);
        refused(&r, needles);
        assert!(
            t.elapsed().as_secs_f64() < 5.0,
            "{args:?} ran {:?} before refusing",
            t.elapsed()
        );
        assert!(!out.exists() && !lut.exists(), "{args:?} wrote");
    }
}

#[test]
fn a_broken_pipe_ends_quietly_as_unix_tools_do() {
    use std::os::unix::process::ExitStatusExt;
    let mut child = Command::new(env!("CARGO_BIN_EXE_iblbake"))
        .args(["stats", fixture("sunrise.exr").to_str().unwrap(), "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // the reader goes away, as `| head -c0` does
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{err}");
    // Killed by SIGPIPE (status 141 in a shell), or done before it wrote: never a panic's 101.
    assert!(
        o.status.signal() == Some(13) || o.status.success(),
        "{:?}: {err}",
        o.status
    );
}

fn gltf_with_image_uri(dir: &Path, uri: &str) -> PathBuf {
    let doc = serde_json::json!({
        "asset": {"version": "2.0"},
        "materials": [{"pbrMetallicRoughness": {"metallicRoughnessTexture": {"index": 0}}}],
        "textures": [{"source": 0}],
        "images": [{"uri": uri}],
    });
    let p = dir.join("scene.gltf");
    std::fs::write(&p, serde_json::to_vec(&doc).unwrap()).unwrap();
    p
}

#[test]
fn scene_uris_read_only_regular_files_under_the_scene_folder() {
    let root = tempfile::tempdir().unwrap();
    let dir = root.path().join("scene");
    std::fs::create_dir(&dir).unwrap();
    std::fs::write(root.path().join("secret.png"), ldr(image::ImageFormat::Png)).unwrap();
    std::os::unix::fs::symlink(root.path().join("secret.png"), dir.join("link.png")).unwrap();
    std::fs::write(dir.join("ok.png"), ldr(image::ImageFormat::Png)).unwrap();
    for (uri, why) in [
        ("%e9%", "not found"),         // an escape cut by a multibyte character
        ("%\u{e9}x.png", "not found"), // a '%' before a multibyte character
        ("../secret.png", "leads out"),
        ("link.png", "leads out"),
        ("/etc/passwd", "relative"),
        ("file:///etc/passwd", "relative"),
        ("https://example.invalid/x.png", "relative"),
        ("/dev/zero", "relative"),
    ] {
        let scene = gltf_with_image_uri(&dir, uri);
        let o = iblbake(&["plan", scene.to_str().unwrap(), "--json"]);
        let err = String::from_utf8_lossy(&o.stderr);
        // A texture that cannot be read is a warning: the plan stays conservative.
        assert!(o.status.success(), "{uri}: {err}");
        let warnings = plan_warnings(&o);
        assert!(
            warnings.len() == 1 && warnings[0].contains(why),
            "{uri}: expected {why:?} in {warnings:?}"
        );
    }
    let scene = gltf_with_image_uri(&dir, "ok.png");
    let o = iblbake(&["plan", scene.to_str().unwrap(), "--json"]);
    assert!(o.status.success());
    assert_eq!(plan_warnings(&o), Vec::<String>::new());
}

fn plan_warnings(o: &Output) -> Vec<String> {
    let plan: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    plan["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap().to_string())
        .collect()
}

/// Runs the CLI with `args` and returns its peak resident set in bytes (`VmHWM`, read from
/// /proc until it exits), after checking that it succeeded.
fn peak_rss(args: &[&str]) -> u64 {
    let mut child = Command::new(env!("CARGO_BIN_EXE_iblbake"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let status = format!("/proc/{}/status", child.id());
    let mut peak = 0u64;
    loop {
        if let Ok(s) = std::fs::read_to_string(&status) {
            if let Some(kb) = s
                .lines()
                .find_map(|l| l.strip_prefix("VmHWM:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
            {
                peak = peak.max(kb * 1024);
            }
        }
        if let Some(st) = child.try_wait().unwrap() {
            assert!(st.success(), "iblbake {args:?} failed");
            return peak;
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
}

#[test]
fn a_radiance_hdr_peaks_no_higher_than_the_same_exr() {
    if !Path::new("/proc/self/status").exists() {
        common::skip(
            "hostile: .hdr peak memory",
            "no /proc to read a process's peak memory from",
        );
        return;
    }
    // 4096 x 2048 (100 MB decoded) baked to SH9 alone, so the decode is the peak; the .hdr
    // path once copied the decoder's image into the environment (2x the decoded size).
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (4096usize, 2048usize);
    let px = |x: usize, y: usize| [(x % 97) as f32 / 9.0, (y % 31) as f32 / 3.0, 0.5];
    let exr_path = dir.path().join("big.exr");
    exr::prelude::write_rgb_file(&exr_path, w, h, |x, y| {
        let p = px(x, y);
        (p[0], p[1], p[2])
    })
    .unwrap();
    let hdr_path = dir.path().join("big.hdr");
    let data: Vec<image::Rgb<f32>> = (0..w * h).map(|i| image::Rgb(px(i % w, i / w))).collect();
    image::codecs::hdr::HdrEncoder::new(std::io::BufWriter::new(
        std::fs::File::create(&hdr_path).unwrap(),
    ))
    .encode(&data, w, h)
    .unwrap();
    drop(data);
    let peak = |input: &Path| {
        let out = dir.path().join("out");
        let (i, o) = (input.to_str().unwrap(), out.to_str().unwrap());
        peak_rss(&["bake", i, "-o", o, "--products", "sh9", "--force"])
    };
    let (exr_peak, hdr_peak) = (peak(&exr_path), peak(&hdr_path));
    let decoded = (w * h * 12) as f64;
    println!(
        "peak / decoded: exr {:.2}x, hdr {:.2}x",
        exr_peak as f64 / decoded,
        hdr_peak as f64 / decoded
    );
    assert!(
        hdr_peak <= exr_peak,
        "the .hdr peaked at {:.2}x the decoded input, the .exr at {:.2}x",
        hdr_peak as f64 / decoded,
        exr_peak as f64 / decoded
    );
}
