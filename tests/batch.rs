//! `iblbake batch`: many jobs, shared cache, shards, failures that do not stop the others.

mod common;
use common::fixture;
use std::process::Command;

fn write_manifest(dir: &std::path::Path) -> std::path::PathBuf {
    let studio = fixture("studio.exr");
    let sunrise = fixture("sunrise.exr");
    let m = format!(
        r#"
[defaults]
size = 16
irradiance_size = 8
lut_size = 8
products = "specular,sh9"

[[job]]
input = "{}"
out = "out/studio"

[[job]]
input = "missing.exr"
out = "out/missing"

[[job]]
input = "{}"
out = "out/sunrise"
format = "exr"
quality = "draft"
"#,
        studio.display(),
        sunrise.display()
    );
    let p = dir.join("pipeline.toml");
    std::fs::write(&p, m).unwrap();
    p
}

fn batch(args: &[&str]) -> (i32, serde_json::Value, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_iblbake"))
        .arg("batch")
        .args(args)
        .output()
        .unwrap();
    let v = serde_json::from_slice(&o.stdout).unwrap_or(serde_json::Value::Null);
    (
        o.status.code().unwrap_or(-1),
        v,
        String::from_utf8_lossy(&o.stderr).to_string(),
    )
}

#[test]
fn a_failed_job_does_not_stop_the_others_and_the_exit_code_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let m = write_manifest(dir.path());
    let (code, v, err) = batch(&[m.to_str().unwrap(), "--json"]);
    assert_eq!(code, 2, "{err}");
    let jobs = v["jobs"].as_array().unwrap();
    let status: Vec<&str> = jobs.iter().map(|j| j["status"].as_str().unwrap()).collect();
    assert_eq!(status, ["baked", "failed", "baked"]);
    assert!(jobs[1]["error"].as_str().unwrap().contains("missing.exr"));
    assert!(dir.path().join("out/sunrise/specular_mip0.exr").exists());
    assert!(dir.path().join("out/studio/specular.ktx2").exists());
    // Again: the cache answers for the jobs that succeeded.
    let (_, v, _) = batch(&[m.to_str().unwrap(), "--json"]);
    let status: Vec<&str> = v["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j["status"].as_str().unwrap())
        .collect();
    assert_eq!(status, ["cached", "failed", "cached"]);
}

#[test]
fn shards_split_the_jobs_deterministically_and_outputs_match_an_unsharded_bake() {
    let dir = tempfile::tempdir().unwrap();
    let m = write_manifest(dir.path());
    let (_, a, _) = batch(&[m.to_str().unwrap(), "--json", "--shard", "0/2"]);
    let (_, b, _) = batch(&[m.to_str().unwrap(), "--json", "--shard", "1/2"]);
    let idx = |v: &serde_json::Value| -> Vec<u64> {
        v["jobs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|j| j["index"].as_u64().unwrap())
            .collect()
    };
    assert_eq!(idx(&a), [0, 2]);
    assert_eq!(idx(&b), [1]);
    // The same job baked elsewhere gives the same bytes (a content-addressed farm cache).
    let other = tempfile::tempdir().unwrap();
    let m2 = write_manifest(other.path());
    let (_, c, _) = batch(&[m2.to_str().unwrap(), "--json", "--shard", "0/2"]);
    let hashes = |v: &serde_json::Value| -> Vec<String> {
        v["jobs"][0]["files"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|f| !f[0].as_str().unwrap().ends_with("bake.json"))
            .map(|f| f[1].as_str().unwrap().to_string())
            .collect()
    };
    assert_eq!(hashes(&a), hashes(&c));
    let (code, _, err) = batch(&[m.to_str().unwrap(), "--shard", "2/2"]);
    assert_eq!(code, 1, "{err}");
}

#[test]
fn a_bad_manifest_is_refused_in_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.toml");
    std::fs::write(&p, "[[job]]\ninput = 3\n").unwrap();
    let (code, _, err) = batch(&[p.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(
        err.contains("bad.toml") && err.trim().lines().count() == 1,
        "{err}"
    );
}

#[test]
fn a_job_with_a_scene_bakes_its_plan_and_scene_with_products_fails_alone() {
    let dir = tempfile::tempdir().unwrap();
    let sunrise = fixture("sunrise.exr");
    let scene = fixture("scenes").join("rough.gltf");
    let m = format!(
        r#"
[defaults]
lut_size = 8

[[job]]
input = "{0}"
out = "out/rough"
scene = "{1}"

[[job]]
input = "{0}"
out = "out/both"
scene = "{1}"
products = "specular"
"#,
        sunrise.display(),
        scene.display()
    );
    let p = dir.path().join("pipeline.toml");
    std::fs::write(&p, m).unwrap();
    let (code, v, _) = batch(&[p.to_str().unwrap(), "--json"]);
    assert_eq!(code, 2, "{v}");
    assert_eq!(v["jobs"][0]["status"], "baked");
    assert_eq!(v["jobs"][1]["status"], "failed");
    assert!(v["jobs"][1]["error"]
        .as_str()
        .unwrap()
        .contains("products and scene"));
    let bake: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("out/rough/bake.json")).unwrap())
            .unwrap();
    assert!(bake["options"]["scene_plan"]["scene"]
        .as_str()
        .unwrap()
        .ends_with("rough.gltf"));
    assert!(bake["products"].get("skybox").is_none());
}

#[test]
fn a_manifest_job_can_name_an_engine_profile() {
    let dir = tempfile::tempdir().unwrap();
    let input = common::fixture("sunrise.exr");
    let manifest = dir.path().join("m.json");
    std::fs::write(
        &manifest,
        serde_json::json!({
            "defaults": {"size": 16, "quality": "draft", "products": "skybox,specular,irradiance"},
            "job": [
                {"input": input, "out": "bevy", "profile": "bevy", "name": "sky"},
                {"input": input, "out": "plain", "profile": "bevy", "zstd": 0},
            ]
        })
        .to_string(),
    )
    .unwrap();
    let m = iblbake::batch::read_manifest(&manifest, |_| Err("json only".into())).unwrap();
    for k in 0..2 {
        let r = iblbake::batch::run_job(&m, k, dir.path());
        assert!(r.error.is_none(), "{:?}", r.error);
    }
    assert!(dir
        .path()
        .join("bevy/sky_specular_rgb9e5_zstd.ktx2")
        .exists());
    assert!(dir
        .path()
        .join("plain/sunrise_specular_rgb9e5.ktx2")
        .exists());
}
