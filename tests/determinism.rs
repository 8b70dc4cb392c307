//! The same bytes whatever the thread count, and a failed bake loses nothing.

mod common;
use common::fixture;
use iblbake::{Bake, Options, OutputFormat, Products};

fn opts(threads: usize) -> Options {
    Options {
        // Every product, the sheen chain and the LUT's sheen channel included.
        products: Products::ALL | Products::SHEEN,
        size: 32,
        irradiance_size: 8,
        lut_size: 16,
        format: OutputFormat::Both,
        threads: Some(threads),
        ..Options::default()
    }
}

fn without_timings(json: &[u8]) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_slice(json).unwrap();
    v.as_object_mut().unwrap().remove("timings_ms");
    v
}

#[test]
fn outputs_are_byte_identical_at_1_2_and_16_threads() {
    let input = fixture("sunrise.exr");
    let runs: Vec<_> = [1, 2, 16]
        .iter()
        .map(|&t| {
            let dir = tempfile::tempdir().unwrap();
            Bake::new(&input)
                .out_dir(dir.path())
                .options(opts(t))
                .run()
                .unwrap();
            (dir, t)
        })
        .collect();
    let base = files(runs[0].0.path());
    for (dir, t) in &runs[1..] {
        let other = files(dir.path());
        assert_eq!(base.len(), other.len());
        for ((na, a), (nb, b)) in base.iter().zip(&other) {
            assert_eq!(na, nb);
            if na == "bake.json" {
                assert_eq!(
                    without_timings(a),
                    without_timings(b),
                    "bake.json at {t} threads"
                );
            } else {
                assert!(a == b, "{na} differs at {t} threads");
            }
        }
    }
}

#[test]
fn a_failed_bake_leaves_the_earlier_outputs_untouched() {
    let dir = tempfile::tempdir().unwrap();
    bake_studio_into(dir.path());
    let before = files(dir.path());
    // Same directory, an input that fails to decode: nothing may change.
    let bad = dir.path().join("broken.exr");
    let mut bytes = std::fs::read(fixture("studio.exr")).unwrap();
    bytes.truncate(bytes.len() / 2);
    std::fs::write(&bad, &bytes).unwrap();
    let err = Bake::new(&bad)
        .out_dir(dir.path())
        .options(opts(2))
        .run()
        .unwrap_err();
    assert!(err.to_string().contains("broken.exr"), "{err}");
    std::fs::remove_file(&bad).unwrap();
    assert_eq!(before, files(dir.path()));
}

#[test]
fn a_bake_never_overwrites_its_own_input() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("specular_mip0.exr");
    std::fs::copy(fixture("studio.exr"), &input).unwrap();
    let o = Options {
        products: Products::SPECULAR,
        format: OutputFormat::Exr,
        ..opts(2)
    };
    let err = Bake::new(&input)
        .out_dir(dir.path())
        .options(o)
        .run()
        .unwrap_err();
    assert!(err.to_string().contains("overwrite"), "{err}");
    assert_eq!(
        std::fs::read(&input).unwrap(),
        std::fs::read(fixture("studio.exr")).unwrap()
    );
}

#[test]
fn a_bake_failing_halfway_through_writing_leaves_the_earlier_outputs_untouched() {
    let dir = tempfile::tempdir().unwrap();
    bake_studio_into(dir.path());
    // Something in the way of one output: the bake computes and stages everything, then
    // cannot put irradiance.ktx2 in place.
    std::fs::remove_file(dir.path().join("irradiance.ktx2")).unwrap();
    std::fs::create_dir(dir.path().join("irradiance.ktx2")).unwrap();
    let before = files(dir.path());
    let err = Bake::new(fixture("sunrise.exr"))
        .out_dir(dir.path())
        .options(opts(2))
        .run()
        .unwrap_err();
    assert!(err.to_string().contains("irradiance.ktx2"), "{err}");
    assert_eq!(
        before,
        files(dir.path()),
        "earlier files changed or temporaries left"
    );
}

/// An earlier, successful bake in `dir`.
fn bake_studio_into(dir: &std::path::Path) {
    Bake::new(fixture("studio.exr"))
        .out_dir(dir)
        .options(opts(2))
        .run()
        .unwrap();
}

/// Every file (not directory) in `dir` with its bytes, sorted by name.
fn files(dir: &std::path::Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap())
        .filter(|e| e.path().is_file())
        .map(|e| {
            (
                e.file_name().into_string().unwrap(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

/// Asserts that `b` holds the same files as `a`, byte for byte (bake.json without timings).
fn same_files(a: &std::path::Path, b: &std::path::Path, what: &str) {
    let (fa, fb) = (files(a), files(b));
    let names = |f: &[(String, Vec<u8>)]| f.iter().map(|x| x.0.clone()).collect::<Vec<_>>();
    assert_eq!(names(&fa), names(&fb), "{what}: different files");
    for ((name, x), (_, y)) in fa.iter().zip(&fb) {
        if name == "bake.json" {
            assert_eq!(without_timings(x), without_timings(y), "bake.json, {what}");
        } else {
            assert!(x == y, "{name} differs, {what}");
        }
    }
}

#[test]
fn default_bakes_where_node_grids_and_the_splat_run_are_byte_identical_across_threads_and_simd_paths(
) {
    // 256 px: the default bake, whose specular levels run on node grids; 64 px: a 1024-wide
    // source is then more than 4x the cube, so the resample is the sub-cell splat. Each at 1,
    // 2 and 16 threads in this process (AVX2 loops where the CPU has them), and by the CLI
    // with IBLBAKE_PORTABLE=1 (the portable loops).
    #[cfg(target_arch = "x86_64")]
    let avx2 = std::arch::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    let avx2 = false;
    let avx2 = avx2 && std::env::var_os("IBLBAKE_PORTABLE").is_none();
    eprintln!(
        "simd paths compared: {}",
        if avx2 {
            "AVX2 (threads 1, 2, 16) against portable (IBLBAKE_PORTABLE=1)"
        } else {
            "portable only"
        }
    );
    if !avx2 {
        common::skip(
            "determinism: AVX2 against portable",
            "this CPU has no AVX2 (or IBLBAKE_PORTABLE is set): only the portable loops ran",
        );
    }
    let input = fixture("sunrise.exr");
    let root = tempfile::tempdir().unwrap();
    for size in [256usize, 64] {
        let dir = |t: &str| root.path().join(format!("{size}-{t}"));
        for t in [1usize, 2, 16] {
            let o = Options {
                size,
                threads: Some(t),
                ..Options::default()
            };
            Bake::new(&input)
                .out_dir(dir(&t.to_string()))
                .options(o)
                .run()
                .unwrap();
        }
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_iblbake"))
            .args(["bake", input.to_str().unwrap(), "-o"])
            .arg(dir("portable"))
            .args(["--size", &size.to_string(), "--threads", "2"])
            .env("IBLBAKE_PORTABLE", "1")
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        for other in ["2", "16", "portable"] {
            same_files(
                &dir("1"),
                &dir(other),
                &format!("{size} px: 1 thread against {other}"),
            );
        }
    }
}
