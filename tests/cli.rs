//! The `iblbake` binary: the commands the README shows, and one-line errors.

mod common;
use common::fixture;
use std::process::Command;

fn iblbake(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_iblbake"))
        .args(args)
        .output()
        .expect("binary runs")
}

/// `iblbake bake IN -o OUT --products specular` with `extra` arguments.
fn bake_specular(
    input: &std::path::Path,
    out: &std::path::Path,
    extra: &[&str],
) -> std::process::Output {
    let mut args = vec![
        "bake",
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--products",
        "specular",
    ];
    args.extend(extra);
    iblbake(&args)
}

/// The specular levels bake.json in `out` describes.
fn specular_levels(out: &std::path::Path) -> Vec<serde_json::Value> {
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("bake.json")).unwrap()).unwrap();
    m["products"]["specular"]["levels"]
        .as_array()
        .unwrap()
        .clone()
}

#[test]
fn bake_writes_every_product_and_a_manifest() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let input = fixture("sunrise.exr");
    let o = iblbake(&[
        "bake",
        input.to_str().unwrap(),
        "-o",
        out,
        "--size",
        "32",
        "--lut-size",
        "16",
        "--format",
        "both",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "skybox.ktx2",
        "specular.ktx2",
        "irradiance.ktx2",
        "brdf_lut.ktx2",
        "bake.json",
        "specular_mip0.exr",
        "irradiance.exr",
        "brdf_lut.exr",
    ] {
        assert!(dir.path().join(f).exists(), "{f} missing");
    }
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("bake.json")).unwrap()).unwrap();
    assert_eq!(m["input"]["width"], 1024);
    assert!(
        m["input"]["report"]["clamped_negative"].as_u64().unwrap() > 0,
        "DWAB negatives counted"
    );
    let levels = m["products"]["specular"]["levels"].as_array().unwrap();
    assert_eq!(levels.len(), 3); // 32, 16, 8
    assert_eq!(levels[1]["roughness"], 0.5);
    assert_eq!(
        m["products"]["brdf_lut"]["geometry_term"],
        "smith-ggx-correlated"
    );
    assert_eq!(
        m["products"]["sh9"]["radiance"].as_array().unwrap().len(),
        9
    );
    assert!(m["input"]["blake3"].as_str().unwrap().len() == 64);
}

#[test]
fn bake_of_selected_products_writes_only_those() {
    let dir = tempfile::tempdir().unwrap();
    let input = fixture("studio.exr");
    let o = iblbake(&[
        "bake",
        input.to_str().unwrap(),
        "-o",
        dir.path().to_str().unwrap(),
        "--size",
        "16",
        "--products",
        "specular,sh9",
        "--format",
        "exr",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert!(
        names
            .iter()
            .all(|n| n.starts_with("specular_mip") || n == "bake.json" || n == "sh9.rs"),
        "{names:?}"
    );
    assert!(names.iter().any(|n| n == "sh9.rs"), "SH9 as Rust constants");
}

#[test]
fn lut_command_writes_a_ktx2_that_info_describes() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("brdf_lut.ktx2");
    let o = iblbake(&["lut", "-o", path.to_str().unwrap(), "--size", "32"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = iblbake(&["info", path.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success());
    assert!(
        text.contains("R16G16_SFLOAT") && text.contains("32 x 32"),
        "{text}"
    );
    assert!(
        text.contains("KTXorientation") && text.contains("rd"),
        "{text}"
    );
}

#[test]
fn missing_input_fails_with_one_line_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let o = iblbake(&[
        "bake",
        "no/such/env.exr",
        "-o",
        dir.path().to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("no/such/env.exr"), "{err}");
}

/// Compiles the C program `source` in `dir` (headers from `include`), runs it, returns stdout.
fn compile_and_run(dir: &std::path::Path, source: &str, include: &std::path::Path) -> String {
    let main = dir.join("main.c");
    std::fs::write(&main, source).unwrap();
    let exe = dir.join("main");
    let cc = Command::new("cc")
        .arg(&main)
        .arg("-I")
        .arg(include)
        .arg("-o")
        .arg(&exe)
        .output()
        .expect("a C compiler");
    assert!(
        cc.status.success(),
        "{}",
        String::from_utf8_lossy(&cc.stderr)
    );
    String::from_utf8(Command::new(&exe).output().unwrap().stdout).unwrap()
}

#[test]
fn lut_emit_c_compiles_and_holds_the_baked_values() {
    let dir = tempfile::tempdir().unwrap();
    let header = dir.path().join("brdf_lut.h");
    let o = iblbake(&[
        "lut",
        "-o",
        header.to_str().unwrap(),
        "--size",
        "8",
        "--emit",
        "c",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&header).unwrap();
    assert!(text.contains("n.v = (i + 0.5) / W") && text.contains("smith-ggx-correlated"));
    let out = compile_and_run(
        dir.path(),
        "#include <stdio.h>\n#include \"brdf_lut.h\"\nint main(void) { printf(\"%d %d %.6f %.6f\\n\", BRDF_LUT_WIDTH, BRDF_LUT_HEIGHT, brdf_lut[3][5][0], brdf_lut[3][5][1]); return 0; }\n",
        dir.path(),
    );
    let want =
        iblbake::products::lut::bake_quadrature(8, 8, iblbake::GeometryTerm::SmithGgxCorrelated);
    let t = want.data[3 * 8 + 5];
    let parts: Vec<&str> = out.split_whitespace().collect();
    assert_eq!(&parts[..2], ["8", "8"]);
    assert!(
        (parts[2].parse::<f32>().unwrap() - t[0]).abs() < 1e-6,
        "{out}"
    );
    assert!(
        (parts[3].parse::<f32>().unwrap() - t[1]).abs() < 1e-6,
        "{out}"
    );
}

/// An EXR of a constant sky with a 2x2 sun far above what half floats hold.
fn write_sun_exr(path: &std::path::Path, sun: f32) {
    exr::prelude::write_rgb_file(path, 64, 32, |x, y| {
        if (30..32).contains(&x) && (10..12).contains(&y) {
            (sun, sun, sun)
        } else {
            (0.5, 0.5, 0.5)
        }
    })
    .unwrap();
}

#[test]
fn a_format_that_clamps_says_how_much_energy_it_removed_and_what_keeps_it() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("sun.exr");
    write_sun_exr(&input, 1e6);
    let bake = |precision: &str, out: &str| {
        let out = dir.path().join(out);
        let o = iblbake(&[
            "bake",
            input.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--size",
            "16",
            "--products",
            "skybox,irradiance",
            "--precision",
            precision,
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let m: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("bake.json")).unwrap()).unwrap();
        (String::from_utf8_lossy(&o.stderr).to_string(), m)
    };
    let (stderr, m) = bake("half", "half");
    let share = m["products"]["skybox"]["clamped"]["energy_share"]
        .as_f64()
        .unwrap();
    let values = m["products"]["skybox"]["clamped"]["values"]
        .as_u64()
        .unwrap();
    assert!(
        values > 0 && share > 0.0 && share < 1.0,
        "{values} values, share {share}"
    );
    let line = stderr
        .lines()
        .find(|l| l.starts_with("warning: skybox:"))
        .unwrap_or_else(|| panic!("no skybox warning in: {stderr}"));
    assert!(
        line.contains(&format!("{values} values above 65504")),
        "{line}"
    );
    assert!(line.contains(&format!("{:.3} %", 100.0 * share)), "{line}");
    assert!(line.contains("--precision float32 keeps it"), "{line}");
    assert!(line.contains("--extract-sun"), "{line}");
    // The irradiance cube (E / pi of a sky whose sun is a few pixels) holds nothing above
    // the half range, so it gets no warning.
    assert!(!stderr.contains("warning: irradiance"), "{stderr}");
    let (stderr, m) = bake("float32", "float");
    assert!(!stderr.contains("warning:"), "{stderr}");
    assert_eq!(m["products"]["skybox"]["clamped"]["values"], 0);
}

#[test]
fn bake_with_a_profile_prints_it_and_writes_the_engines_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("pisa");
    let input = fixture("sunrise.exr");
    let o = iblbake(&[
        "bake",
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--profile",
        "filament",
        "--quality",
        "draft",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("profile filament: C(s) = L(s.z, s.y, -s.x)"),
        "{stdout}"
    );
    for f in ["pisa_ibl.ktx", "pisa_skybox.ktx", "sh.txt", "bake.json"] {
        assert!(out.join(f).exists(), "{f}");
    }
    let o = iblbake(&[
        "bake",
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--profile",
        "filament",
        "--levels",
        "6",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("at least 16 px"), "{err}");
}

#[test]
fn extract_sun_takes_a_1e6_sun_out_of_the_half_floats_and_writes_a_header_that_compiles() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("sun.exr");
    write_sun_exr(&input, 1e6);
    let out = dir.path().join("out");
    let o = iblbake(&[
        "bake",
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--size",
        "16",
        "--products",
        "skybox,irradiance,sh9",
        "--extract-sun",
    ]);
    let (stdout, stderr) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    assert!(o.status.success(), "{stderr}");
    // The sun is a light now: nothing is left for the half floats to clamp.
    assert!(!stderr.contains("warning:"), "{stderr}");
    assert!(stdout.contains("sun extracted: direction"), "{stdout}");
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("bake.json")).unwrap()).unwrap();
    assert_eq!(m["products"]["skybox"]["clamped"]["values"], 0);
    let e: Vec<f64> = m["sun"]["irradiance"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(std::fs::read_to_string(out.join("sh9.rs"))
        .unwrap()
        .contains("pub const SUN_IRRADIANCE"));
    let printed = compile_and_run(
        dir.path(),
        "#include <stdio.h>\n#include \"sun.h\"\nint main(void) { printf(\"%.6e %d\\n\", sun_irradiance[0], SUN_REMOVED); return 0; }\n",
        &out,
    );
    let parts: Vec<&str> = printed.split_whitespace().collect();
    let got: f64 = parts[0].parse().unwrap();
    assert!((got - e[0]).abs() <= 1e-6 * e[0], "{printed} vs {}", e[0]);
    assert_eq!(parts[1], "1");
    // --keep-sun describes the same sun and leaves the skybox as a plain bake makes it.
    let keep = dir.path().join("keep");
    let o = iblbake(&[
        "bake",
        input.to_str().unwrap(),
        "-o",
        keep.to_str().unwrap(),
        "--size",
        "16",
        "--products",
        "skybox",
        "--keep-sun",
    ]);
    assert!(o.status.success());
    let k: serde_json::Value =
        serde_json::from_slice(&std::fs::read(keep.join("bake.json")).unwrap()).unwrap();
    assert_eq!(k["sun"]["irradiance"], m["sun"]["irradiance"]);
    assert_eq!(k["sun"]["removed"], false);
    let plain = dir.path().join("plain");
    let o = iblbake(&[
        "bake",
        input.to_str().unwrap(),
        "-o",
        plain.to_str().unwrap(),
        "--size",
        "16",
        "--products",
        "skybox",
    ]);
    assert!(o.status.success());
    assert_eq!(
        std::fs::read(keep.join("skybox.ktx2")).unwrap(),
        std::fs::read(plain.join("skybox.ktx2")).unwrap()
    );
}

/// The README shows `--extract-sun`'s report on sunrise; it must be what the CLI prints now
/// (the tests in tests/sun.rs hold that the extraction is right; this holds the README).
#[test]
fn the_readmes_extract_sun_report_is_what_the_cli_prints_on_sunrise() {
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    let shown = readme
        .lines()
        .find(|l| l.starts_with("sun extracted: "))
        .expect("the README shows a sun report");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = iblbake(&[
        "bake",
        fixture("sunrise.exr").to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--products",
        "sh9",
        "--extract-sun",
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let printed = stdout
        .lines()
        .find(|l| l.starts_with("sun extracted: "))
        .unwrap_or_else(|| panic!("no sun report in {stdout}"));
    assert_eq!(printed, shown, "README.md shows an old report");
}

#[test]
fn extract_sun_on_a_studio_refuses_in_one_line_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let studio = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/studio.exr");
    let out = dir.path().join("out");
    let o = iblbake(&[
        "bake",
        studio.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--extract-sun",
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("studio.exr") && err.contains("no sun to extract"),
        "{err}"
    );
    assert!(!out.join("bake.json").exists());
    let o = iblbake(&[
        "bake",
        studio.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--sun-direction",
        "0,1,0",
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--extract-sun or --keep-sun"));
}

#[test]
fn every_texel_flag_samples_every_texel_and_bake_json_names_each_levels_grid() {
    let dir = tempfile::tempdir().unwrap();
    let input = fixture("studio.exr");
    let grids = |flag: Option<&str>, sub: &str| -> Vec<(u64, u64)> {
        let out = dir.path().join(sub);
        let mut extra = vec!["--samples", "16,16,16,16,16"];
        extra.extend(flag);
        let o = bake_specular(&input, &out, &extra);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        specular_levels(&out)
            .iter()
            .map(|l| {
                (
                    l["size"].as_u64().unwrap(),
                    l["node_grid"].as_u64().unwrap(),
                )
            })
            .collect()
    };
    let default = grids(None, "grid");
    let every = grids(Some("--every-texel"), "every");
    // Level 0 is the skybox (no samples); the r = 0.2 level (128 px) is sampled on 50 nodes.
    assert_eq!(default[0].1, 0);
    assert_eq!(default[1], (128, 50));
    for (k, (size, grid)) in every.iter().enumerate().skip(1) {
        assert_eq!(grid, size, "level {k} sampled at every texel");
    }
}

#[test]
fn samples_takes_one_count_for_every_level_or_one_per_level_and_names_the_mismatch() {
    let dir = tempfile::tempdir().unwrap();
    let input = fixture("studio.exr");
    let out = dir.path().join("one");
    let bake = |counts: &str, out: &std::path::Path| {
        bake_specular(&input, out, &["--size", "32", "--samples", counts])
    };
    let o = bake("24", &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let samples: Vec<u64> = specular_levels(&out)
        .iter()
        .map(|l| l["samples"].as_u64().unwrap())
        .collect();
    assert_eq!(samples[0], 0, "level 0 is the skybox");
    assert!(
        samples.len() > 2 && samples[1..].iter().all(|&s| s == 24),
        "{samples:?}"
    );
    // One count per level is taken; one too many is refused, counted as the user gave them.
    let filtered = samples.len() - 1;
    let per_level = vec!["24"; filtered].join(",");
    assert!(bake(&per_level, &dir.path().join("each")).status.success());
    let o = bake(&format!("{per_level},24"), &dir.path().join("more"));
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    let want = format!("--samples lists {} counts", filtered + 1);
    assert!(
        err.contains(&want) && err.contains(&format!("{filtered} levels after level 0")),
        "{err}"
    );
}
