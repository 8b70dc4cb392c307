//! Numerically hard cases: tiny very bright suns, SH ringing, parameter extremes, cube
//! geometry (edges, corners, poles, the u = 0/1 wrap), odd sizes.

mod common;
use common::*;
use iblbake::cube::{self, Cube};
use iblbake::{bake, Environment, Options, Products};

fn opts(products: Products, size: usize) -> Options {
    Options {
        products,
        size,
        irradiance_size: 8,
        lut_size: 16,
        lut_samples: Some(64),
        ..Options::default()
    }
}

/// A soft sky with a sun of `radiance` covering about `px` pixels around `sun`.
fn sunny(w: usize, h: usize, radiance: f32, sun: [f64; 3], px: f64) -> Environment {
    let sun = normalize(sun);
    let pixel = std::f64::consts::PI / h as f64;
    let cos_r = (px.sqrt() * pixel * 0.5).cos();
    Environment::from_fn(w, h, |d| {
        let sky = 0.3 + 0.2 * d.y.max(0.0) as f32;
        if dot([d.x, d.y, d.z], sun) > cos_r {
            [radiance, radiance * 0.95, radiance * 0.9]
        } else {
            [sky * 0.8, sky * 0.9, sky]
        }
    })
}

/// Largest ratio of a texel to the median of its 3x3 face neighbourhood (interior texels).
fn firefly_ratio(c: &Cube) -> f64 {
    let n = c.size;
    let lum = |t: [f32; 3]| 0.2126 * t[0] as f64 + 0.7152 * t[1] as f64 + 0.0722 * t[2] as f64;
    let mut worst = 0.0f64;
    for f in 0..6 {
        for r in 1..n - 1 {
            for col in 1..n - 1 {
                let mut nb: Vec<f64> = Vec::new();
                for dr in 0..3 {
                    for dc in 0..3 {
                        if (dr, dc) != (1, 1) {
                            nb.push(lum(c.texel(f, col + dc - 1, r + dr - 1)));
                        }
                    }
                }
                nb.sort_by(f64::total_cmp);
                let median = 0.5 * (nb[3] + nb[4]);
                worst = worst.max(lum(c.texel(f, col, r)) / median);
            }
        }
    }
    worst
}

/// A texel may exceed the median of its 8 neighbours by at most this factor at r >= 0.4.
const FIREFLY_FACTOR: f64 = 1.5;

fn check_sun(radiance: f32, px: f64) -> Vec<f64> {
    let env = sunny(512, 256, radiance, [0.4, 0.5, -0.7], px);
    let src_mean = Source::from_env(&env).mean();
    let o = opts(
        Products::SPECULAR | Products::IRRADIANCE | Products::SKYBOX,
        64,
    );
    let baked = bake::bake(&env, &o).unwrap();
    let (plan, chain) = baked.specular.unwrap();
    let mut ratios = Vec::new();
    for (level, c) in plan.iter().zip(&chain) {
        assert!(c.data.iter().flatten().all(|v| v.is_finite() && *v >= 0.0));
        let m = c.mean();
        for ch in 0..3 {
            let e = m[ch] / src_mean[ch];
            eprintln!(
                "sun {radiance}: r {:.2} channel {ch}: level mean / source mean - 1 = {:+.2e}",
                level.roughness,
                e - 1.0
            );
            // Measured at most 5.6e-4 (1e5 and 1e6 suns, every level): the bound is 2x.
            assert!(
                (e - 1.0).abs() < 1.2e-3,
                "sun {radiance}: r {} mean ratio {e}",
                level.roughness
            );
        }
        if level.roughness >= 0.4 - 1e-6 {
            ratios.push(firefly_ratio(c));
        }
    }
    let irr = baked.irradiance.unwrap();
    assert!(irr
        .data
        .iter()
        .flatten()
        .all(|v| v.is_finite() && *v >= 0.0));
    ratios
}

#[test]
fn sun_of_1e5_stays_finite_energy_conserving_and_free_of_fireflies() {
    for r in check_sun(1e5, 4.0) {
        eprintln!("sun 1e5: firefly ratio {r:.2}");
        assert!(r <= FIREFLY_FACTOR, "firefly ratio {r}");
    }
}

#[test]
fn sun_of_1e6_on_two_pixels_stays_finite_energy_conserving_and_free_of_fireflies() {
    for r in check_sun(1e6, 2.0) {
        eprintln!("sun 1e6: firefly ratio {r:.2}");
        assert!(r <= FIREFLY_FACTOR, "firefly ratio {r}");
    }
}

#[test]
fn without_exact_bright_pixels_the_same_sun_makes_fireflies() {
    // The firefly check can fail: plain importance sampling (no source filtering, bright set
    // off) trips it.
    let env = sunny(512, 256, 1e6, [0.4, 0.5, -0.7], 2.0);
    let o = Options {
        bright_factor: 0.0,
        filtered: false,
        ..opts(Products::SPECULAR, 64)
    };
    let (plan, chain) = bake::bake(&env, &o).unwrap().specular.unwrap();
    let worst = plan
        .iter()
        .zip(&chain)
        .filter(|(l, _)| l.roughness >= 0.4)
        .map(|(_, c)| firefly_ratio(c))
        .fold(0.0, f64::max);
    eprintln!("plain sampling: firefly ratio {worst:.2}");
    assert!(worst > FIREFLY_FACTOR, "plain sampling ratio {worst}");
}

#[test]
fn real_fixtures_have_no_fireflies_at_rough_levels() {
    for name in ["sunrise.exr", "interior.exr", "studio.exr"] {
        let env = load_fixture(name);
        let (plan, chain) = bake::bake(&env, &opts(Products::SPECULAR, 256))
            .unwrap()
            .specular
            .unwrap();
        for (l, c) in plan.iter().zip(&chain) {
            if l.roughness >= 0.4 - 1e-6 {
                let r = firefly_ratio(c);
                eprintln!("{name} r {:.1}: firefly ratio {r:.2}", l.roughness);
                assert!(r <= FIREFLY_FACTOR, "{name} r {}: ratio {r}", l.roughness);
            }
        }
    }
}

#[test]
fn windowed_sh9_irradiance_is_non_negative_with_l0_unchanged() {
    let env = load_fixture("sunrise.exr");
    let sh = bake::bake(&env, &opts(Products::SH9, 8))
        .unwrap()
        .sh9
        .unwrap();
    let dirs: Vec<glam::DVec3> = (0..200_000u64)
        .map(|i| {
            // Fibonacci sphere, denser than the bake's own search grid and offset from it.
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / 200_000.0;
            let phi = i as f64 * 2.399963229728653;
            let s = (1.0 - z * z).sqrt();
            glam::DVec3::new(s * phi.cos(), z, s * phi.sin())
        })
        .collect();
    let raw = iblbake::products::sh9::reconstruction_min(&sh.irradiance, &dirs);
    assert!(
        raw.iter().any(|m| *m < 0.0),
        "the sunrise SH9 rings negative: {raw:?}"
    );
    let win = iblbake::products::sh9::reconstruction_min(&sh.windowed.irradiance, &dirs);
    assert!(win.iter().all(|m| *m >= 0.0), "windowed minimum {win:?}");
    assert_eq!(sh.windowed.irradiance[0], sh.irradiance[0]);
    let g = sh.windowed.gamma;
    assert!(g > 0.0);
    // The window is exp(-gamma l (l + 1)) band by band, and gamma is the smallest that keeps
    // the reconstruction above its margin (1e-3 of the largest channel's mean irradiance,
    // E_0 Y_00, so that it stays >= 0 between the search's grid points): 1 % less falls
    // below the margin.
    let band = |i: usize| [0, 1, 1, 1, 2, 2, 2, 2, 2][i] as f64;
    let damped = |gamma: f64| {
        let mut c = sh.irradiance;
        for (i, ci) in c.iter_mut().enumerate() {
            let w = (-gamma * band(i) * (band(i) + 1.0)).exp();
            *ci = ci.map(|v| v * w);
        }
        c
    };
    for (i, (a, b)) in damped(g).iter().zip(&sh.windowed.irradiance).enumerate() {
        for c in 0..3 {
            assert!(
                (a[c] - b[c]).abs() <= 1e-12 * a[c].abs(),
                "coefficient {i}: {a:?} vs {b:?}"
            );
        }
    }
    let margin = 1e-3 * sh.irradiance[0].iter().cloned().fold(0.0, f64::max) * 0.5
        / std::f64::consts::PI.sqrt();
    let less = iblbake::products::sh9::reconstruction_min(&damped(0.99 * g), &dirs);
    assert!(
        less.iter().any(|m| *m < margin),
        "gamma {g} is not the smallest: {less:?} against a margin of {margin}"
    );
}

#[test]
fn roughness_zero_level_is_the_resampled_source_exactly() {
    let env = load_fixture("studio.exr");
    let b = bake::bake(&env, &opts(Products::SPECULAR | Products::SKYBOX, 32)).unwrap();
    assert_eq!(b.specular.unwrap().1[0], b.skybox.unwrap()[0]);
}

#[test]
fn lut_extremes_stay_finite_bounded_and_energy_conserving() {
    use iblbake::products::lut::{integrate, Quadrature, QUADRATURE_NODES};
    let q = Quadrature::new(QUADRATURE_NODES.0, QUADRATURE_NODES.1);
    for g in [
        iblbake::GeometryTerm::SmithGgxCorrelated,
        iblbake::GeometryTerm::SchlickGgx,
    ] {
        for nv in [0.0, 1e-6, 1e-3, 0.5, 1.0] {
            for r in [0.0, 1e-4, 1e-2, 0.5, 1.0] {
                // The sampled estimator and the default quadrature alike.
                for [a, b] in [integrate(nv, r, 256, g), q.integrate(nv, r, g)] {
                    assert!(a.is_finite() && b.is_finite(), "{g:?} nv {nv} r {r}");
                    assert!(
                        (0.0..=1.0).contains(&a) && (0.0..=1.0).contains(&b),
                        "{g:?} {nv} {r}: {a} {b}"
                    );
                    assert!(
                        a + b <= 1.0 + 1e-3,
                        "{g:?} nv {nv} r {r}: A + B = {}",
                        a + b
                    );
                }
            }
        }
    }
}

#[test]
fn ggx_at_alpha_zero_is_clamped_not_infinite() {
    assert!(iblbake::brdf::d_ggx(1.0, 0.0).is_finite());
    assert!(iblbake::brdf::specular_kernel(1.0, 0.0).is_finite());
    assert!(iblbake::brdf::specular_kernel_norm(0.0).is_finite());
}

/// Mean absolute luminance difference between texels adjacent across face edges and
/// between texels adjacent inside faces.
fn seam_statistics(c: &Cube) -> (f64, f64) {
    let n = c.size;
    let lum = |t: [f32; 3]| 0.2126 * t[0] as f64 + 0.7152 * t[1] as f64 + 0.0722 * t[2] as f64;
    let (mut inside, mut ni, mut across, mut na) = (0.0, 0.0, 0.0, 0.0);
    for f in 0..6 {
        for r in 0..n {
            for col in 0..n {
                let here = lum(c.texel(f, col, r));
                if col + 1 < n {
                    inside += (here - lum(c.texel(f, col + 1, r))).abs();
                    ni += 1.0;
                }
                if r + 1 < n {
                    inside += (here - lum(c.texel(f, col, r + 1))).abs();
                    ni += 1.0;
                }
                // Step one texel past each edge this texel touches.
                let step = 2.0 / n as f32;
                let (sc, tc) = (cube::texel_coord(n, col), cube::texel_coord(n, r));
                let mut beyond = Vec::new();
                if col == 0 {
                    beyond.push((sc - step, tc));
                }
                if col == n - 1 {
                    beyond.push((sc + step, tc));
                }
                if r == 0 {
                    beyond.push((sc, tc - step));
                }
                if r == n - 1 {
                    beyond.push((sc, tc + step));
                }
                for (s, t) in beyond {
                    let d = cube::face_point(f, s, t);
                    across += (here - lum(c.data[cube::dir_to_index(n, d)])).abs();
                    na += 1.0;
                }
            }
        }
    }
    (across / na, inside / ni)
}

#[test]
fn no_seams_across_face_edges_and_corners() {
    let env = load_fixture("interior.exr");
    let b = bake::bake(&env, &opts(Products::SPECULAR | Products::SKYBOX, 64)).unwrap();
    let (plan, chain) = b.specular.unwrap();
    for (l, c) in plan.iter().zip(&chain) {
        let (across, inside) = seam_statistics(c);
        assert!(
            across <= 1.5 * inside,
            "r {}: across {across} vs inside {inside}",
            l.roughness
        );
    }
}

#[test]
fn smooth_environment_resamples_correctly_at_the_poles_and_the_wrap() {
    // x is -1 at the u = 0/1 seam of the lat-long image; y^2 peaks at both poles.
    let f = |d: [f64; 3]| 1.0 + 0.5 * d[0] + 0.3 * d[1] * d[1];
    let env = Environment::from_fn(512, 256, |d| [f([d.x, d.y, d.z]) as f32; 3]);
    let sky = bake::bake(&env, &opts(Products::SKYBOX, 32))
        .unwrap()
        .skybox
        .unwrap();
    let c = &sky[0];
    for face in 0..6 {
        for r in 0..32 {
            for col in 0..32 {
                let want = f(cube_dir(face, 32, col, r));
                let got = c.texel(face, col, r)[0] as f64;
                assert!(
                    (got - want).abs() < 0.01,
                    "face {face} ({col},{r}): {got} vs {want}"
                );
            }
        }
    }
}

#[test]
fn tiny_inputs_of_1x1_and_2x1_bake_every_product() {
    for (w, h) in [(1, 1), (2, 1)] {
        let env = Environment::from_fn(w, h, |_| [2.0, 1.0, 0.5]);
        let b = bake::bake(&env, &opts(Products::ALL, 16)).unwrap();
        for t in &b.skybox.unwrap()[0].data {
            assert_eq!(*t, [2.0, 1.0, 0.5]);
        }
        // A constant is every lobe's and the clamped cosine's fixed point: each normalised
        // estimate gives it back up to f32 summation (~1e-6; 1e-5 is the bound).
        let want = [2.0f32, 1.0, 0.5];
        let cubes = b.specular.unwrap().1.into_iter().chain(b.irradiance);
        for (k, c) in cubes.enumerate() {
            for t in &c.data {
                for ch in 0..3 {
                    assert!(
                        (t[ch] - want[ch]).abs() <= 1e-5 * want[ch],
                        "{w}x{h}: cube {k} texel {t:?} for {want:?}"
                    );
                }
            }
        }
    }
}

#[test]
fn inputs_not_two_to_one_are_read_with_a_warning() {
    let mut env = Environment::from_fn(100, 100, |_| [1.0; 3]);
    let r = env
        .validate(std::path::Path::new("square.exr"), Default::default())
        .unwrap();
    let w = r.warning.expect("a warning for a square image");
    assert!(w.contains("square.exr") && w.contains("100x100"), "{w}");
    let b = bake::bake(&env, &opts(Products::SKYBOX, 8)).unwrap();
    assert!(b.skybox.unwrap()[0].data.iter().all(|t| *t == [1.0; 3]));
}

#[test]
fn face_sizes_1_2_and_3_bake_every_product() {
    let env = Environment::from_fn(64, 32, |_| [1.0, 2.0, 3.0]);
    for n in [1, 2, 3] {
        let o = Options {
            irradiance_size: n,
            ..opts(Products::ALL, n)
        };
        let b = bake::bake(&env, &o).unwrap();
        let sky = b.skybox.unwrap();
        assert_eq!(sky[0].size, n);
        assert_eq!(sky.last().unwrap().size, 1);
        for c in sky
            .iter()
            .chain(&b.specular.unwrap().1)
            .chain([&b.irradiance.unwrap()])
        {
            for t in &c.data {
                for ch in 0..3 {
                    assert!(
                        (t[ch] - [1.0, 2.0, 3.0][ch]).abs() < 1e-5,
                        "size {n}: {t:?}"
                    );
                }
            }
        }
    }
}

#[test]
fn face_size_2048_skybox_resamples_a_small_source() {
    let env = Environment::from_fn(64, 32, |d| [(1.0 + d.y) as f32; 3]);
    let sky = bake::bake(&env, &opts(Products::SKYBOX, 2048))
        .unwrap()
        .skybox
        .unwrap();
    assert_eq!(sky.len(), 12);
    assert!(sky[0]
        .data
        .iter()
        .flatten()
        .all(|v| v.is_finite() && (0.0..=2.0).contains(v)));
    // The 1-px level is the sphere's mean: 1.
    assert!((sky[11].mean()[0] - 1.0).abs() < 1e-3);
}

#[test]
fn exact_solid_angles_of_a_2048_face_sum_to_the_sphere() {
    let total: f64 = cube::face_solid_angles(2048).iter().sum::<f64>() * 6.0;
    assert!((total - 4.0 * std::f64::consts::PI).abs() < 1e-9, "{total}");
}
