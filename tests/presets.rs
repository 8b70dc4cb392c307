//! The presets are error targets: every specular level at r >= 0.2 of a `draft`, `default` or
//! `high` bake is within 3 %, 1 % or 0.3 % relative RMSE of the tests' own brute force, on
//! the fixtures and on environments made to be hard, at the default 256 px chain (whose r = 0.2
//! to 0.6 levels are sampled on node grids).

mod common;
use common::*;
use iblbake::metrics::compare_texels;
use iblbake::{bake, Environment, Options, Products, Quality};

/// A dim sky with a per-pixel pseudo-random texture over it (dense foliage: detail at every
/// scale down to the pixel).
fn dense_texture(w: usize, h: usize) -> Environment {
    let hash = |i: u64| {
        let mut z = i.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 29)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        ((z ^ (z >> 32)) >> 11) as f64 / (1u64 << 53) as f64
    };
    let px = (0..w * h)
        .map(|i| {
            let v = 0.2 + 1.8 * hash(i as u64);
            [
                v as f32,
                (0.8 * v) as f32,
                (0.5 + 0.3 * hash(i as u64 + 7)) as f32,
            ]
        })
        .collect();
    Environment {
        width: w,
        height: h,
        pixels: px,
    }
}

/// A sky of 0.5 with a 1e5 sun on 2 x 2 pixels, 30 degrees above the horizon.
fn small_sun(w: usize, h: usize) -> Environment {
    let mut env = Environment::from_fn(w, h, |d| {
        let v = 0.3 + 0.2 * d.y.max(0.0);
        [v as f32, v as f32, (v * 1.2) as f32]
    });
    let (row, col) = (h / 3, w / 3);
    for (r, c) in [
        (row, col),
        (row, col + 1),
        (row + 1, col),
        (row + 1, col + 1),
    ] {
        env.pixels[r * w + c] = [1e5, 9e4, 8e4];
    }
    env
}

/// A dark interior (0.05) with a window of 190 x 200 = 38 000 pixels of 200, all of them
/// above the bright threshold (30 x the mean).
fn big_window(w: usize, h: usize) -> Environment {
    let mut env = Environment::from_fn(w, h, |d| {
        let v = 0.05 + 0.02 * d.x;
        [v as f32, v as f32, v as f32]
    });
    let (r0, c0) = (h / 2 - 100, w / 4);
    for r in r0..r0 + 200 {
        for c in c0..c0 + 190 {
            env.pixels[r * w + c] = [200.0, 190.0, 170.0];
        }
    }
    env
}

/// Bakes `env` at each preset and checks every level at r >= 0.2 against the brute force
/// (computed once per level, on 192 texels).
fn check(name: &str, env: &Environment, size: usize) {
    let src = Source::from_env(env);
    let presets = [Quality::Draft, Quality::Default, Quality::High];
    let bakes: Vec<_> = presets
        .iter()
        .map(|&quality| {
            let opts = Options {
                products: Products::SPECULAR,
                size,
                quality,
                ..Options::default()
            };
            bake::bake(env, &opts).unwrap()
        })
        .collect();
    let (plan, _) = bakes[0].specular.as_ref().unwrap();
    for (k, level) in plan.iter().enumerate() {
        if level.roughness < 0.2 - 1e-6 {
            continue;
        }
        let n = level.size;
        let picks = pick_texels(n, 192, 31 + k as u64);
        let idx: Vec<usize> = picks.iter().map(|&(f, c, r)| (f * n + r) * n + c).collect();
        let refs: Vec<[f64; 3]> = {
            use rayon::prelude::*;
            picks
                .par_iter()
                .map(|&(f, c, r)| src.specular(cube_dir(f, n, c, r), level.roughness as f64))
                .collect()
        };
        for (q, b) in presets.iter().zip(&bakes) {
            let (plan, chain) = b.specular.as_ref().unwrap();
            let target = q.target().unwrap();
            let err = compare_texels(&chain[k], &idx, &refs).rel_rmse;
            let est = b.specular_reports[k].estimated_rel_rmse;
            eprintln!(
                "{name} {q:?} level {k} ({n} px, r {:.2}, {} spp): true {:.3}% (estimate {:.3}%, target {:.1}%)",
                level.roughness,
                plan[k].samples,
                100.0 * err,
                100.0 * est,
                100.0 * target
            );
            assert!(
                err <= target,
                "{name} {q:?} level {k}: true error {err} above the preset's {target}"
            );
        }
    }
}

#[test]
fn presets_hold_their_error_targets_on_the_fixtures() {
    for name in ["sunrise.exr", "interior.exr", "studio.exr"] {
        check(name, &load_fixture(name), 256);
    }
}

#[test]
fn presets_hold_their_error_targets_on_a_dense_high_frequency_texture() {
    check("dense texture", &dense_texture(1024, 512), 256);
}

#[test]
fn presets_hold_their_error_targets_under_a_small_1e5_sun() {
    check("small sun", &small_sun(1024, 512), 256);
}

#[test]
fn presets_hold_their_error_targets_with_a_window_of_38000_bright_pixels() {
    let env = big_window(2048, 1024);
    let bright = iblbake::bright::BrightSet::select(
        &env,
        iblbake::bright::DEFAULT_FACTOR,
        iblbake::bright::DEFAULT_MAX,
    );
    assert_eq!(bright.pixels.len(), 38_000, "every window pixel is bright");
    check("big window", &env, 256);
}

#[test]
fn bake_json_states_the_target_each_level_was_held_to() {
    let dir = tempfile::tempdir().unwrap();
    let small = Options {
        products: Products::SPECULAR,
        size: 32,
        ..Options::default()
    };
    let run = |opts: Options, sub: &str| {
        iblbake::Bake::new(fixture("studio.exr"))
            .out_dir(dir.path().join(sub))
            .options(opts)
            .run()
            .unwrap()
            .manifest
            .unwrap()
            .products
            .specular
            .unwrap()
    };
    let preset = run(small.clone(), "preset");
    assert_eq!(preset.error_target, Some(0.01));
    for l in preset.levels.iter().filter(|l| l.filtered) {
        assert!(
            l.estimated_rel_rmse <= 0.5 * 0.01,
            "level {}: estimate {}",
            l.level,
            l.estimated_rel_rmse
        );
    }
    let fixed = run(
        Options {
            samples: Some(vec![0, 64, 64]),
            ..small
        },
        "fixed",
    );
    assert_eq!(fixed.error_target, None, "--samples is fixed work");
}
