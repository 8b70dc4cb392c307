//! `iblbake plan` and `iblbake bake --scene`: the plan printed, baked exactly, and recorded.

mod common;
use common::*;
use std::process::Command;

fn iblbake(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_iblbake"))
        .args(args)
        .output()
        .expect("binary runs")
}

fn scene(name: &str) -> String {
    fixture("scenes").join(name).to_str().unwrap().to_string()
}

fn manifest(dir: &std::path::Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("bake.json")).unwrap()).unwrap()
}

#[test]
fn plan_prints_each_product_with_the_material_that_asked_for_it() {
    let o = iblbake(&["plan", &scene("cloth.gltf")]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout).unwrap();
    for want in [
        "sheen",
        "#0 'velvet': KHR_materials_sheen.sheenRoughness = 0.5",
        "charlie sheen albedo",
        "irradiance",
    ] {
        assert!(text.contains(want), "missing {want:?} in\n{text}");
    }
    assert!(!text.contains("skybox"), "no background asked for:\n{text}");
    let o = iblbake(&["plan", &scene("cloth.gltf"), "--background", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["background"], true);
    assert!(v["products"]
        .as_array()
        .unwrap()
        .iter()
        .any(|p| p == "skybox"));
    assert_eq!(v["sheen"]["roughness"][0], 0.5);
}

#[test]
fn bake_with_a_scene_makes_exactly_the_plan_and_records_it() {
    let dir = tempfile::tempdir().unwrap();
    let input = fixture("interior.exr");
    let o = iblbake(&[
        "bake",
        input.to_str().unwrap(),
        "--scene",
        &scene("cloth.gltf"),
        "-o",
        dir.path().to_str().unwrap(),
        "--lut-size",
        "16",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m = manifest(dir.path());
    let plan = &m["options"]["scene_plan"];
    let planned: Vec<&str> = plan["products"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p.as_str().unwrap())
        .collect();
    assert_eq!(m["options"]["products"], plan["products"]);
    for p in ["specular", "sheen", "irradiance", "sh9", "brdf_lut"] {
        assert_eq!(planned.contains(&p), m["products"].get(p).is_some(), "{p}");
    }
    assert!(m["products"].get("skybox").is_none());
    assert!(!dir.path().join("skybox.ktx2").exists());
    // Chain sizes and filtered levels are the plan's.
    for (chain, key) in [("specular", "specular"), ("sheen", "sheen")] {
        let levels = m["products"][chain]["levels"].as_array().unwrap();
        assert_eq!(m["products"][chain]["face_size"], plan[key]["size"]);
        let [lo, hi] = [0, 1].map(|i| plan[key]["filtered"][i].as_u64().unwrap() as usize);
        for (k, l) in levels.iter().enumerate() {
            let filtered = k >= lo && k <= hi && !(chain == "specular" && k == 0);
            assert_eq!(l["filtered"], filtered, "{chain} level {k}");
            assert_eq!(
                l["samples"].as_u64().unwrap() > 0,
                filtered,
                "{chain} level {k}"
            );
        }
    }
    assert_eq!(
        m["products"]["brdf_lut"]["channels"][2],
        "charlie-sheen-albedo"
    );
    assert!(m["conventions"]["lut_sheen_channel"]
        .as_str()
        .unwrap()
        .contains("alpha = r^2"));
    // The KTX2 LUT holds four channels (A, B, sheen albedo, 1).
    let bytes = std::fs::read(dir.path().join("brdf_lut.ktx2")).unwrap();
    let r = ktx2::Reader::new(&bytes[..]).unwrap();
    assert_eq!(r.header().format, Some(ktx2::Format::R16G16B16A16_SFLOAT));
}

#[test]
fn an_unlit_scene_bakes_nothing_but_bake_json() {
    let dir = tempfile::tempdir().unwrap();
    let input = fixture("sunrise.exr");
    let o = iblbake(&[
        "bake",
        input.to_str().unwrap(),
        "--scene",
        &scene("unlit.gltf"),
        "-o",
        dir.path().to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert_eq!(names, ["bake.json"]);
    assert_eq!(
        manifest(dir.path())["options"]["products"],
        serde_json::json!([])
    );
}

#[test]
fn scene_and_products_together_are_refused_in_one_line() {
    let o = iblbake(&[
        "bake",
        fixture("sunrise.exr").to_str().unwrap(),
        "--scene",
        &scene("rough.gltf"),
        "--products",
        "specular",
        "-o",
        "/nonexistent",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8(o.stderr).unwrap();
    assert!(
        e.contains("--products and --scene") && e.lines().count() == 1,
        "{e}"
    );
    let o = iblbake(&["plan", &scene("missing.gltf")]);
    let e = String::from_utf8(o.stderr).unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(e.contains("missing.gltf") && e.lines().count() == 1, "{e}");
}

#[test]
fn a_planned_level_is_as_accurate_as_a_default_one_and_skipped_levels_are_the_skybox() {
    use iblbake::{bake, plan};
    let env = load_fixture("interior.exr");
    let src = Source::from_env(&env);
    let s = iblbake::scene::load(&fixture("scenes").join("rough.gltf")).unwrap();
    let p = plan::plan(&s, plan::Settings::default());
    let opts = p.apply(&iblbake::Options::default());
    let baked = bake::bake(&env, &opts).unwrap();
    let (levels, chain) = baked.specular.unwrap();
    let sky = iblbake::bake::bake(
        &env,
        &iblbake::Options {
            products: iblbake::Products::SKYBOX,
            ..iblbake::Options::default()
        },
    )
    .unwrap()
    .skybox
    .unwrap();
    let [lo, hi] = p.specular.unwrap().filtered;
    for (k, (l, cube)) in levels.iter().zip(&chain).enumerate() {
        if k >= lo && k <= hi && l.roughness > 0.0 {
            let picks = pick_texels(l.size, 256, k as u64);
            let r = l.roughness as f64;
            let err = compare(cube, &src, &picks, |d| src.specular(d, r));
            assert!(err.rel_rmse <= 0.02, "level {k}: {}", err.rel_rmse);
        } else {
            let same = sky.iter().find(|c| c.size == l.size).unwrap();
            assert_eq!(cube.data, same.data, "level {k} is the skybox at its size");
        }
    }
}

#[test]
fn the_library_bakes_a_scene_plan_and_its_cache_follows_the_plan() {
    let dir = tempfile::tempdir().unwrap();
    let input = fixture("sunrise.exr");
    let run = |scene: &str, bg: bool| {
        iblbake::Bake::new(&input)
            .out_dir(dir.path())
            .scene(fixture("scenes").join(scene), bg)
            .run()
            .unwrap()
    };
    let first = run("rough.gltf", false);
    assert!(!first.cached);
    assert!(!first.files.iter().any(|f| f.ends_with("skybox.ktx2")));
    assert!(
        run("rough.gltf", false).cached,
        "same scene, same plan: the cache answers"
    );
    let bg = run("rough.gltf", true);
    assert!(!bg.cached, "the background flag changes the plan");
    assert!(bg.files.iter().any(|f| f.ends_with("skybox.ktx2")));
}

#[test]
fn the_readme_plan_example_is_what_the_binary_prints() {
    let root = env!("CARGO_MANIFEST_DIR");
    let readme = std::fs::read_to_string(format!("{root}/README.md")).unwrap();
    let cmd = "$ iblbake plan fixtures/scenes/cloth.gltf\n";
    let start = readme.find(cmd).expect("README shows a plan") + cmd.len();
    let shown = &readme[start..start + readme[start..].find("```").unwrap()];
    let o = Command::new(env!("CARGO_BIN_EXE_iblbake"))
        .args(["plan", "fixtures/scenes/cloth.gltf"])
        .current_dir(root)
        .output()
        .unwrap();
    assert_eq!(String::from_utf8(o.stdout).unwrap(), shown);
}
