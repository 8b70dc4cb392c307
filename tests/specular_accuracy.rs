//! The specular chain against brute-force quadrature over every source pixel.

mod common;
use common::*;
use iblbake::{bake, Options, Products};

fn check_fixture(name: &str) {
    let env = load_fixture(name);
    let src = Source::from_env(&env);
    let opts = Options {
        products: Products::SPECULAR,
        ..Options::default()
    };
    let baked = bake::bake(&env, &opts).unwrap();
    let (plan, chain) = baked.specular.unwrap();
    let src_mean = src.mean();
    for (k, (level, cube)) in plan.iter().zip(&chain).enumerate() {
        let mean = cube.mean();
        let energy: Vec<f64> = (0..3).map(|c| mean[c] / src_mean[c]).collect();
        if level.size >= 8 {
            // The README's measured 0.15 % (worst of the fixtures); the bound is 2x.
            for e in &energy {
                assert!(
                    (e - 1.0).abs() < 0.003,
                    "{name} level {k}: mean ratio {energy:?}"
                );
            }
        }
        if level.roughness < 0.2 - 1e-6 {
            continue;
        }
        let picks = pick_texels(level.size, 256, k as u64 + 7);
        let r = level.roughness as f64;
        let err = compare(cube, &src, &picks, |d| src.specular(d, r));
        eprintln!(
            "{name} level {k} ({} px, r {:.1}, {} spp): rel RMSE {:.3}%, sun texel {:.3}%, energy {:.4?}",
            level.size,
            r,
            level.samples,
            100.0 * err.rel_rmse,
            100.0 * err.sun_rel,
            energy
        );
        assert!(
            err.rel_rmse <= 0.02,
            "{name} level {k}: rel RMSE {}",
            err.rel_rmse
        );
        assert!(
            err.sun_rel <= 0.05,
            "{name} level {k}: sun texel {}",
            err.sun_rel
        );
    }
}

#[test]
fn sunrise_specular_levels_match_brute_force_within_two_percent() {
    check_fixture("sunrise.exr");
}

#[test]
fn interior_specular_levels_match_brute_force_within_two_percent() {
    check_fixture("interior.exr");
}

#[test]
fn studio_specular_levels_match_brute_force_within_two_percent() {
    check_fixture("studio.exr");
}

#[test]
fn library_reference_mode_agrees_with_the_tests_own_brute_force() {
    // Two independent brute-force implementations of the same integrals.
    let env = iblbake::Environment::from_fn(128, 64, |d| {
        let sun = if d.x > 0.95 { 50.0 } else { 0.0 };
        [
            (0.5 + 0.3 * d.y) as f32 + sun,
            0.4,
            (0.2 + 0.1 * d.z) as f32,
        ]
    });
    let opts = Options {
        products: Products::SPECULAR | Products::IRRADIANCE,
        size: 8,
        irradiance_size: 4,
        quality: iblbake::Quality::Reference,
        ..Options::default()
    };
    let b = bake::bake(&env, &opts).unwrap();
    let src = Source::from_env(&env);
    let (plan, chain) = b.specular.unwrap();
    for (l, c) in plan.iter().zip(&chain).skip(1) {
        for f in 0..6 {
            for r in 0..l.size {
                for col in 0..l.size {
                    let want = src.specular(cube_dir(f, l.size, col, r), l.roughness as f64);
                    let got = c.texel(f, col, r);
                    for ch in 0..3 {
                        assert!(
                            (got[ch] as f64 - want[ch]).abs() <= 1e-5 * want[ch].abs().max(1e-3)
                        );
                    }
                }
            }
        }
    }
    let irr = b.irradiance.unwrap();
    for f in 0..6 {
        for r in 0..4 {
            for col in 0..4 {
                let want = src.irradiance(cube_dir(f, 4, col, r));
                let got = irr.texel(f, col, r);
                for ch in 0..3 {
                    assert!((got[ch] as f64 - want[ch]).abs() <= 1e-5 * want[ch].abs().max(1e-3));
                }
            }
        }
    }
}

#[test]
fn the_library_reference_converges_refined_twice_as_far_and_as_finely() {
    // The reference (`--quality reference`, and the truth of `cargo xtask accuracy`) refines
    // pixels near the lobe over at most 8 x 8 sub-cells within 6 alpha + 4 pixels. Refined to
    // 16 x 16 within 12 alpha + 8 pixels it must not move: what it leaves out is below 1e-4.
    use rayon::prelude::*;
    let env = load_fixture("sunrise.exr");
    let cells = iblbake::reference::Cells::new(&env);
    let dirs: Vec<glam::DVec3> = (0..8)
        .map(|i| {
            let y = 0.9 - 0.25 * i as f64;
            let phi = 2.399963 * i as f64;
            let r = (1.0 - y * y).sqrt();
            glam::DVec3::new(r * phi.cos(), y, r * phi.sin())
        })
        .collect();
    // (From r = 0.7 up, 12 alpha covers the sphere: every pixel is split 256 ways, and the
    // wide lobes are where refinement matters least; they are left out for time.)
    for r in [0.1f64, 0.2, 0.4] {
        let worst = dirs
            .par_iter()
            .map(|&d| {
                let (a, b) = (cells.specular_at(d, r), cells.specular_at_finer(d, r));
                ((a - b).abs() / b.abs().max(glam::DVec3::splat(1e-12))).max_element()
            })
            .reduce(|| 0.0, f64::max);
        eprintln!("reference at r {r}: refined further moves it by {worst:.2e} at most");
        assert!(
            worst <= 1e-4,
            "r {r}: the reference moves by {worst:.2e} when refined"
        );
    }
}

#[test]
fn the_tests_brute_force_converges_refined_twice_as_far_and_as_finely() {
    // The tests' own quadrature (tests/common: sub-cells at most alpha / 32 within 8 alpha +
    // 2 pixels, a rule of its own, not the library's) against itself with sub-cells half as
    // wide over a region twice as wide, on sunrise (a sun a few pixels wide): what it leaves
    // out is below 1e-4.
    use rayon::prelude::*;
    let env = load_fixture("sunrise.exr");
    let src = Source::from_env(&env);
    let sun = src.brightest_dir();
    // Directions near the sun (where a narrow lobe meets the sharpest pixels) and spread out.
    let mut dirs: Vec<V3> = (0..6)
        .map(|i| {
            let y = 0.9 - 0.3 * i as f64;
            let phi = 2.399963 * i as f64;
            let r = (1.0 - y * y).sqrt();
            [r * phi.cos(), y, r * phi.sin()]
        })
        .collect();
    dirs.push(normalize([sun[0] + 0.02, sun[1], sun[2]]));
    dirs.push(normalize([sun[0], sun[1] + 0.05, sun[2] - 0.03]));
    for r in [0.1f64, 0.2, 0.4, 0.7] {
        let worst = dirs
            .par_iter()
            .map(|&d| {
                let (a, b) = (src.specular(d, r), src.specular_split(d, r, 2));
                (0..3)
                    .map(|k| (a[k] - b[k]).abs() / b[k].abs().max(1e-12))
                    .fold(0.0, f64::max)
            })
            .reduce(|| 0.0, f64::max);
        eprintln!("tests' brute force at r {r}: refined further moves it by {worst:.2e} at most");
        assert!(
            worst <= 1e-4,
            "r {r}: the tests' brute force moves by {worst:.2e} when refined"
        );
    }
}
