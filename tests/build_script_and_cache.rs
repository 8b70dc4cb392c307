//! The content-hash cache, and the example crate whose build script bakes with iblbake.

mod common;
use common::fixture;
use iblbake::{Bake, Options};
use std::time::SystemTime;

fn small() -> Options {
    Options {
        size: 32,
        irradiance_size: 8,
        lut_size: 16,
        ..Options::default()
    }
}

/// Every file of `dir` with its inode and mtime, and the directory's own inode: a bake
/// writes new files and swaps a new directory in, so a rewrite shows in the inodes even where
/// timestamps are too coarse to.
fn identities(dir: &std::path::Path) -> (u64, Vec<(String, u64, SystemTime)>) {
    use std::os::unix::fs::MetadataExt;
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            let m = e.metadata().unwrap();
            (
                e.file_name().into_string().unwrap(),
                m.ino(),
                m.modified().unwrap(),
            )
        })
        .collect();
    v.sort();
    (dir.metadata().unwrap().ino(), v)
}

#[test]
fn a_second_bake_with_the_same_key_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let first = Bake::new(fixture("studio.exr"))
        .out_dir(dir.path())
        .options(small())
        .run()
        .unwrap();
    assert!(!first.cached);
    let before = identities(dir.path());
    let second = Bake::new(fixture("studio.exr"))
        .out_dir(dir.path())
        .options(small())
        .run()
        .unwrap();
    assert!(second.cached && second.manifest.is_none());
    assert_eq!(before, identities(dir.path()), "files were touched");
    assert_eq!(second.sh9, first.sh9);
    assert_eq!(second.specular_levels, first.specular_levels);
    assert_eq!(second.files.len(), first.files.len());
}

#[test]
fn any_change_of_key_rebakes() {
    let dir = tempfile::tempdir().unwrap();
    Bake::new(fixture("studio.exr"))
        .out_dir(dir.path())
        .options(small())
        .run()
        .unwrap();
    // Another option.
    let o = Options {
        lut_samples: Some(128),
        ..small()
    };
    assert!(
        !Bake::new(fixture("studio.exr"))
            .out_dir(dir.path())
            .options(o)
            .run()
            .unwrap()
            .cached
    );
    // Other input bytes under the same name.
    let input = dir.path().join("env.exr");
    std::fs::copy(fixture("studio.exr"), &input).unwrap();
    let out = dir.path().join("out");
    Bake::new(&input)
        .out_dir(&out)
        .options(small())
        .run()
        .unwrap();
    std::fs::copy(fixture("interior.exr"), &input).unwrap();
    assert!(
        !Bake::new(&input)
            .out_dir(&out)
            .options(small())
            .run()
            .unwrap()
            .cached
    );
    // An output changed behind the cache's back.
    std::fs::write(out.join("irradiance.ktx2"), b"tampered").unwrap();
    assert!(
        !Bake::new(&input)
            .out_dir(&out)
            .options(small())
            .run()
            .unwrap()
            .cached
    );
    // Forced.
    assert!(
        !Bake::new(&input)
            .out_dir(&out)
            .options(small())
            .force(true)
            .run()
            .unwrap()
            .cached
    );
}

#[test]
fn example_build_script_crate_builds_runs_and_does_not_rebake() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let manifest = root.join("examples/build-script/Cargo.toml");
    let target = root.join("target/example-build-script");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let build = || {
        let o = std::process::Command::new(&cargo)
            .args(["build", "--offline", "--manifest-path"])
            .arg(&manifest)
            .env("CARGO_TARGET_DIR", &target)
            .output()
            .expect("cargo runs");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stderr).to_string()
    };
    build();
    let bake_json = || identities(&glob_out_dir(&target).join("ibl"));
    let t0 = bake_json();
    // The build script forced to rerun (its own file touched): the cache answers, and no
    // file is rewritten (the same inodes). (A plain rebuild would not rerun build.rs at all,
    // which is cargo's doing, not ours, so it is not asserted.)
    let bs = root.join("examples/build-script/build.rs");
    let f = std::fs::File::options().append(true).open(&bs).unwrap();
    f.set_modified(SystemTime::now()).unwrap();
    let log = build();
    assert!(log.contains("iblbake: cached"), "{log}");
    assert_eq!(t0, bake_json());
    let run = std::process::Command::new(target.join("debug/iblbake-example-build-script"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success() && text.contains("checksum") && text.contains("LUT 16x16"),
        "{text}"
    );
}

/// The OUT_DIR of the example's build script (the one holding `ibl/bake.json`).
fn glob_out_dir(target: &std::path::Path) -> std::path::PathBuf {
    let build = target.join("debug/build");
    std::fs::read_dir(&build)
        .unwrap()
        .map(|e| e.unwrap().path().join("out"))
        .find(|p| p.join("ibl/bake.json").exists())
        .expect("the build script wrote ibl/bake.json")
}

#[test]
fn cache_lookup_ignores_a_directory_without_a_matching_manifest() {
    let dir = tempfile::tempdir().unwrap();
    assert!(iblbake::cache::lookup(dir.path(), "abc").is_none());
    std::fs::write(dir.path().join("bake.json"), b"{not json").unwrap();
    assert!(iblbake::cache::lookup(dir.path(), "abc").is_none());
}
