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
    let main = dir.path().join("main.c");
    std::fs::write(
        &main,
        "#include <stdio.h>\n#include \"brdf_lut.h\"\nint main(void) { printf(\"%d %d %.6f %.6f\\n\", BRDF_LUT_WIDTH, BRDF_LUT_HEIGHT, brdf_lut[3][5][0], brdf_lut[3][5][1]); return 0; }\n",
    )
    .unwrap();
    let exe = dir.path().join("lut");
    let cc = Command::new("cc")
        .arg(&main)
        .arg("-o")
        .arg(&exe)
        .output()
        .expect("a C compiler");
    assert!(
        cc.status.success(),
        "{}",
        String::from_utf8_lossy(&cc.stderr)
    );
    let out = String::from_utf8(Command::new(&exe).output().unwrap().stdout).unwrap();
    let want = iblbake::products::lut::bake(8, 8, 512, iblbake::GeometryTerm::SmithGgxCorrelated);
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
