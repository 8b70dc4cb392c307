//! The presets are error targets: every specular level at r >= 0.2 of a `draft`, `default` or
//! `high` bake is within 3 %, 1 % or 0.3 % relative RMSE of the tests' own brute force, on
//! the fixtures and on environments made to be hard, at the default 256 px chain (whose r = 0.2
//! to 0.6 levels are sampled on node grids); on a 4k input (the splat resample), with the sun
//! extracted, and on a cube input (where `high` is not kept: see its test).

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
/// What a bake is held to: a preset's target, or `--max-error`.
#[derive(Clone, Copy, Debug)]
enum Target {
    Preset(Quality),
    MaxError(f64),
}

impl Target {
    /// `o` baked to this target.
    fn apply(self, o: Options) -> Options {
        match self {
            Target::Preset(quality) => Options { quality, ..o },
            Target::MaxError(e) => Options {
                max_error: Some(e),
                ..o
            },
        }
    }

    /// The relative RMSE every level must stay within.
    fn bound(self) -> f64 {
        match self {
            Target::Preset(q) => q.target().unwrap(),
            Target::MaxError(e) => e,
        }
    }
}

/// Every preset.
const ALL: [Target; 3] = [
    Target::Preset(Quality::Draft),
    Target::Preset(Quality::Default),
    Target::Preset(Quality::High),
];

/// Every preset and `--max-error 0.005`.
const ALL_AND_MAX_ERROR: [Target; 4] = [
    Target::Preset(Quality::Draft),
    Target::Preset(Quality::Default),
    Target::Preset(Quality::High),
    Target::MaxError(0.005),
];

fn check(name: &str, env: &Environment, size: usize) {
    let bake = |opts: &Options| bake::bake(env, opts).unwrap();
    check_against(name, &bake, env, (size, 192), Options::default(), &ALL);
}

/// Each of `presets`' bakes (by `bake`, of `base` with the target and `size`) against the
/// brute force over `truth`, on `picks` texels a level.
fn check_against(
    name: &str,
    bake: &dyn Fn(&Options) -> bake::Baked,
    truth: &Environment,
    (size, picks): (usize, usize),
    base: Options,
    presets: &[Target],
) {
    let src = Source::from_env(truth);
    let bakes: Vec<_> = presets
        .iter()
        .map(|&t| {
            bake(&t.apply(Options {
                products: Products::SPECULAR,
                size,
                ..base.clone()
            }))
        })
        .collect();
    let (plan, _) = bakes[0].specular.as_ref().unwrap();
    for (k, level) in plan.iter().enumerate() {
        if level.roughness < 0.2 - 1e-6 {
            continue;
        }
        let n = level.size;
        let picks = pick_texels(n, picks, 31 + k as u64);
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
            let target = q.bound();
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

/// sunrise.exr upsampled `k` times (every pixel repeated): its content at a finer grid.
fn sunrise_at(k: usize) -> Environment {
    let src = load_fixture("sunrise.exr");
    let (w, h) = (src.width * k, src.height * k);
    Environment {
        width: w,
        height: h,
        pixels: (0..w * h)
            .map(|i| src.pixels[(i / w / k) * src.width + (i % w) / k])
            .collect(),
    }
}

#[test]
fn presets_hold_their_error_targets_on_a_4k_input_through_the_splat() {
    let env = sunrise_at(4);
    assert!(iblbake::products::skybox::splats(env.width, 256));
    let bake = |opts: &Options| bake::bake(&env, opts).unwrap();
    check_against(
        "sunrise 4096x2048",
        &bake,
        &env,
        (256, 32),
        Options::default(),
        &ALL_AND_MAX_ERROR,
    );
}

#[test]
fn presets_hold_their_error_targets_with_the_sun_extracted() {
    // The products are of the sky with its sun taken out (the light carries it): the truth is
    // the brute force over that filled sky.
    let env = load_fixture("sunrise.exr");
    let (_, filled) = iblbake::sun::extract(&env, iblbake::SunMode::Extract, None)
        .unwrap()
        .expect("sunrise has a sun");
    let filled = filled.expect("extract fills the sun's disc");
    let bake = |opts: &Options| bake::bake(&env, opts).unwrap();
    let base = Options {
        sun: iblbake::SunMode::Extract,
        ..Options::default()
    };
    check_against(
        "sunrise, sun extracted",
        &bake,
        &filled,
        (256, 96),
        base,
        &ALL_AND_MAX_ERROR,
    );
}

#[test]
fn presets_hold_their_error_targets_on_a_cube_input() {
    // A 64 px cube (sunrise's own skybox) read as a strip. The truth is the cube itself, on a
    // lat-long 32 times its width (each pixel the texel its centre falls in, by the tests'
    // own mapping), not the lat-long the bake makes of it.
    let n = 64;
    let cube = bake::bake(
        &load_fixture("sunrise.exr"),
        &Options {
            products: Products::SKYBOX,
            size: n,
            ..Options::default()
        },
    )
    .unwrap()
    .skybox
    .unwrap()
    .remove(0);
    for f in 0..6 {
        for (c, r) in [(0, 0), (5, 60), (63, 31)] {
            assert_eq!(
                cube_texel(n, cube_dir(f, n, c, r)),
                (f, c, r),
                "the inverse"
            );
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let strip = dir.path().join("strip.exr");
    exr::prelude::write_rgb_file(&strip, n, 6 * n, |x, y| {
        let t = cube.texel(y / n, x, y % n);
        (t[0], t[1], t[2])
    })
    .unwrap();
    let loaded = iblbake::input::load(&strip, iblbake::NonFinitePolicy::Refuse).unwrap();
    assert!(loaded.cube.is_some());
    // Each pixel's texel, then every texel's pixels scaled so that together they hold exactly
    // the texel's energy (its solid angle by the area element between its corners): point
    // sampling alone would give a one-texel sun 64 +- 8 pixels' worth, 3 % of the total here.
    use std::f64::consts::PI;
    let (w, h) = (32 * n, 16 * n);
    let texel_of: Vec<(usize, usize, usize)> = (0..w * h)
        .map(|i| {
            let theta = PI * ((i / w) as f64 + 0.5) / h as f64;
            let phi = 2.0 * PI * (((i % w) as f64 + 0.5) / w as f64 - 0.5);
            cube_texel(n, ll_dir(theta, phi))
        })
        .collect();
    let pixel_omega = |i: usize| {
        let (t0, t1) = (
            PI * (i / w) as f64 / h as f64,
            PI * (i / w + 1) as f64 / h as f64,
        );
        (t0.cos() - t1.cos()) * 2.0 * PI / w as f64
    };
    let mut coverage = vec![0.0f64; 6 * n * n];
    for (i, &(f, c, r)) in texel_of.iter().enumerate() {
        coverage[(f * n + r) * n + c] += pixel_omega(i);
    }
    let truth = Environment {
        width: w,
        height: h,
        pixels: texel_of
            .iter()
            .map(|&(f, c, r)| {
                let k = (texel_omega(n, c, r) / coverage[(f * n + r) * n + c]) as f32;
                cube.texel(f, c, r).map(|v| v * k)
            })
            .collect(),
    };
    let bake = |opts: &Options| bake::bake_loaded(&loaded, opts).unwrap();
    // `high` is not held here: the filters read the lat-long made from the cube, whose
    // per-texel energy scale leaves a floor of ~0.34 % (level 1, r = 0.33, against an
    // estimate of 0.06 %) above its 0.3 %; the README says so. draft and default hold.
    check_against(
        "sunrise as a 64 px strip",
        &bake,
        &truth,
        (64, 96),
        Options::default(),
        &[
            Target::Preset(Quality::Draft),
            Target::Preset(Quality::Default),
            Target::MaxError(0.005),
        ],
    );
}
