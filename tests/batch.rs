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

fn env_of(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
    let map: std::collections::HashMap<String, String> = pairs
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    move |k| map.get(k).cloned()
}

#[test]
fn shard_auto_reads_slurm_kubernetes_and_gitlab_and_refuses_what_does_not_add_up() {
    use iblbake::batch::shard_from_env;
    let at = |pairs: &[(&str, &str)], shards: Option<usize>| {
        shard_from_env(env_of(pairs), shards).map(|s| (s.index, s.count))
    };
    // Slurm: the count, or the min/max pair (an array 3-9 is 7 tasks, task 5 is the third).
    assert_eq!(
        at(
            &[
                ("SLURM_ARRAY_TASK_ID", "2"),
                ("SLURM_ARRAY_TASK_COUNT", "4")
            ],
            None
        )
        .unwrap(),
        (2, 4)
    );
    assert_eq!(
        at(
            &[
                ("SLURM_ARRAY_TASK_ID", "5"),
                ("SLURM_ARRAY_TASK_MIN", "3"),
                ("SLURM_ARRAY_TASK_MAX", "9")
            ],
            None
        )
        .unwrap(),
        (2, 7)
    );
    assert_eq!(
        at(
            &[
                ("SLURM_ARRAY_TASK_ID", "7"),
                ("SLURM_ARRAY_TASK_MIN", "1"),
                ("SLURM_ARRAY_TASK_MAX", "9"),
                ("SLURM_ARRAY_TASK_STEP", "2"),
                ("SLURM_ARRAY_TASK_COUNT", "5"),
            ],
            None
        )
        .unwrap(),
        (3, 5)
    );
    // Kubernetes: the index, the count from --shards or JOB_COMPLETION_COUNT.
    assert_eq!(
        at(&[("JOB_COMPLETION_INDEX", "0")], Some(3)).unwrap(),
        (0, 3)
    );
    assert_eq!(
        at(
            &[("JOB_COMPLETION_INDEX", "2"), ("JOB_COMPLETION_COUNT", "3")],
            None
        )
        .unwrap(),
        (2, 3)
    );
    // GitLab: 1-based.
    assert_eq!(
        at(&[("CI_NODE_INDEX", "1"), ("CI_NODE_TOTAL", "4")], None).unwrap(),
        (0, 4)
    );
    assert_eq!(
        at(&[("CI_NODE_INDEX", "4"), ("CI_NODE_TOTAL", "4")], None).unwrap(),
        (3, 4)
    );
    // What does not add up.
    for (pairs, shards, says) in [
        (vec![], None, "no scheduler"),
        (
            vec![("SLURM_ARRAY_TASK_ID", "1")],
            None,
            "without SLURM_ARRAY_TASK_COUNT",
        ),
        (
            vec![
                ("SLURM_ARRAY_TASK_ID", "x"),
                ("SLURM_ARRAY_TASK_COUNT", "2"),
            ],
            None,
            "not a whole number",
        ),
        (
            vec![
                ("SLURM_ARRAY_TASK_ID", "4"),
                ("SLURM_ARRAY_TASK_COUNT", "4"),
            ],
            None,
            "shard 4 of 4",
        ),
        (
            vec![
                ("SLURM_ARRAY_TASK_ID", "2"),
                ("SLURM_ARRAY_TASK_MIN", "0"),
                ("SLURM_ARRAY_TASK_MAX", "3"),
                ("SLURM_ARRAY_TASK_COUNT", "9"),
            ],
            None,
            "disagrees",
        ),
        (
            vec![
                ("SLURM_ARRAY_TASK_ID", "1"),
                ("SLURM_ARRAY_TASK_COUNT", "2"),
            ],
            Some(3),
            "disagrees",
        ),
        (vec![("JOB_COMPLETION_INDEX", "1")], None, "--shards"),
        (
            vec![("CI_NODE_INDEX", "0"), ("CI_NODE_TOTAL", "2")],
            None,
            "from 1",
        ),
        (vec![("CI_NODE_INDEX", "1")], None, "without CI_NODE_TOTAL"),
        (
            vec![
                ("CI_NODE_INDEX", "1"),
                ("CI_NODE_TOTAL", "2"),
                ("JOB_COMPLETION_INDEX", "0"),
            ],
            Some(2),
            "several schedulers",
        ),
    ] {
        let e = shard_from_env(env_of(&pairs), shards)
            .unwrap_err()
            .to_string();
        assert!(e.contains(says) && !e.contains('\n'), "{pairs:?}: {e}");
    }
}

#[test]
fn merge_checks_every_job_once_and_every_files_hash() {
    let dir = tempfile::tempdir().unwrap();
    let m = write_manifest(dir.path());
    let sums = dir.path().join("summaries");
    let ms = m.to_str().unwrap();
    let s = sums.to_str().unwrap();
    // Shard 0 of 2 through Slurm's variables, shard 1 through GitLab's.
    let o = Command::new(env!("CARGO_BIN_EXE_iblbake"))
        .args(["batch", ms, "--shard", "auto", "--summary-dir", s])
        .env("SLURM_ARRAY_TASK_ID", "0")
        .env("SLURM_ARRAY_TASK_COUNT", "2")
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("from Slurm array task 0"));
    // Only one shard: job 1 is missing.
    let (code, _, err) = batch(&[ms, "--merge", s]);
    assert_eq!(code, 1);
    assert!(err.contains("no shard ran job(s) 1"), "{err}");
    let o = Command::new(env!("CARGO_BIN_EXE_iblbake"))
        .args(["batch", ms, "--shard", "auto", "--summary-dir", s])
        .env("CI_NODE_INDEX", "2")
        .env("CI_NODE_TOTAL", "2")
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("GitLab parallel node 2 of 2"));
    // Both: every job once (job 1 failed in its shard: the merge says so in its exit code).
    let (code, v, err) = batch(&[ms, "--merge", s, "--json"]);
    assert_eq!(code, 2, "{err}");
    let idx: Vec<u64> = v["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j["index"].as_u64().unwrap())
        .collect();
    assert_eq!(idx, [0, 1, 2]);
    assert_eq!(v["failed"], 1);
    assert!(sums.join("merged.json").exists());
    // A job twice.
    std::fs::copy(
        sums.join("shard-0000-of-0002.json"),
        sums.join("shard-0000-of-0002-copy.json"),
    )
    .unwrap();
    let (code, _, err) = batch(&[ms, "--merge", s]);
    assert_eq!(code, 1);
    assert!(
        err.contains("job 0 is in") && err.contains("must run once"),
        "{err}"
    );
    std::fs::remove_file(sums.join("shard-0000-of-0002-copy.json")).unwrap();
    // A file changed after its shard recorded it.
    std::fs::write(dir.path().join("out/studio/sh9.rs"), "// changed\n").unwrap();
    let (code, _, err) = batch(&[ms, "--merge", s]);
    assert_eq!(code, 1);
    assert!(err.contains("sh9.rs") && err.contains("BLAKE3"), "{err}");
}

#[test]
fn overlapping_outputs_inputs_inside_outputs_and_outside_outputs_are_refused_before_any_job() {
    let dir = tempfile::tempdir().unwrap();
    let studio = fixture("studio.exr");
    let job = |input: &str, out: &str| format!("[[job]]\ninput = \"{input}\"\nout = \"{out}\"\n");
    let s = studio.to_str().unwrap();
    let cases = [
        (job(s, "out/a") + &job(s, "out/a"), "jobs 0 and 1"),
        (job(s, "out/a") + &job(s, "out/./b/../a"), "jobs 0 and 1"),
        (job(s, "out") + &job(s, "out/b"), "jobs 0 and 1"),
        (
            job(s, "out/a") + &job("out/a/skybox.ktx2", "out/b"),
            "inside job 0's output",
        ),
        (job(s, "../elsewhere"), "allow_outside"),
    ];
    for (text, why) in cases {
        let p = dir.path().join("pipeline.toml");
        std::fs::write(
            &p,
            format!("[defaults]\nsize = 8\nproducts = \"sh9\"\n{text}"),
        )
        .unwrap();
        let (code, _, err) = batch(&[p.to_str().unwrap()]);
        assert_eq!(code, 1, "{text}: {err}");
        assert!(
            err.contains(why) && err.trim().lines().count() == 1,
            "{text}: {err}"
        );
        assert!(!dir.path().join("out").exists(), "{text}: a job ran");
    }
    // The opt-in: the same outside output, allowed.
    let inner = dir.path().join("inner");
    std::fs::create_dir(&inner).unwrap();
    let p2 = inner.join("pipeline.toml");
    std::fs::write(
        &p2,
        format!(
            "allow_outside = true\n[defaults]\nsize = 8\nproducts = \"sh9\"\n{}",
            job(s, "../elsewhere")
        ),
    )
    .unwrap();
    let (code, _, err) = batch(&[p2.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(dir.path().join("elsewhere/bake.json").exists());
}
