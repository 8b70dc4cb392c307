//! Environments whose products are known in closed form.

mod common;
use common::*;
use iblbake::{bake, Environment, Options, Products};

fn small_opts(products: Products) -> Options {
    Options {
        products,
        size: 32,
        irradiance_size: 8,
        lut_size: 16,
        ..Options::default()
    }
}

#[test]
fn constant_environment_gives_the_constant_in_every_product() {
    let l = [0.5f32, 1.0, 2.0];
    let env = Environment::from_fn(128, 64, |_| l);
    let baked = bake::bake(&env, &small_opts(Products::ALL)).unwrap();
    let close = |got: [f32; 3], what: &str| {
        for c in 0..3 {
            assert!(
                (got[c] - l[c]).abs() <= 1e-5 * l[c],
                "{what}: {got:?} vs {l:?}"
            );
        }
    };
    for (k, level) in baked.skybox.as_ref().unwrap().iter().enumerate() {
        level
            .data
            .iter()
            .for_each(|t| close(*t, &format!("skybox level {k}")));
    }
    let (_, chain) = baked.specular.as_ref().unwrap();
    for (k, level) in chain.iter().enumerate() {
        level
            .data
            .iter()
            .for_each(|t| close(*t, &format!("specular level {k}")));
    }
    baked
        .irradiance
        .as_ref()
        .unwrap()
        .data
        .iter()
        .for_each(|t| close(*t, "irradiance"));
    let sh = baked.sh9.unwrap();
    let l0 = 2.0 * std::f64::consts::PI.sqrt();
    for c in 0..3 {
        let want = l0 * l[c] as f64;
        assert!(
            (sh.radiance[0][c] - want).abs() < 1e-9 * want,
            "L0 {:?}",
            sh.radiance[0]
        );
        assert!((sh.irradiance[0][c] - want).abs() < 1e-9 * want);
        for i in 1..9 {
            assert!(
                sh.radiance[i][c].abs() < 1e-9 * want,
                "L{i} = {:?}",
                sh.radiance[i]
            );
        }
    }
}

#[test]
fn linear_environment_gives_irradiance_a_plus_two_thirds_b_y() {
    let (a, b) = (1.0f64, 0.6f64);
    let env = Environment::from_fn(512, 256, |d| [(a + b * d.y) as f32; 3]);
    let opts = Options {
        irradiance_size: 16,
        ..small_opts(Products::IRRADIANCE)
    };
    let irr = bake::bake(&env, &opts).unwrap().irradiance.unwrap();
    let n = irr.size;
    let mut worst = 0.0f64;
    for f in 0..6 {
        for r in 0..n {
            for c in 0..n {
                let d = cube_dir(f, n, c, r);
                let want = a + 2.0 / 3.0 * b * d[1];
                let got = irr.texel(f, c, r)[0] as f64;
                worst = worst.max((got - want).abs() / want);
            }
        }
    }
    assert!(worst < 2e-3, "worst relative error {worst}");
}

#[test]
fn linear_environment_projects_onto_the_first_two_sh_bands_only() {
    // L = a + b y: L0 = 2 sqrt(pi) a, L1 (the y term) = b * sqrt(4 pi / 3), the rest 0.
    let (a, b) = (1.0f64, 0.6f64);
    let env = Environment::from_fn(256, 128, |d| [(a + b * d.y) as f32; 3]);
    let sh = bake::bake(&env, &small_opts(Products::SH9))
        .unwrap()
        .sh9
        .unwrap();
    let pi = std::f64::consts::PI;
    // Pixels are constant per cell, so the projection is of the pixelated function:
    // agreement to the pixelisation error (~1/H^2), far below the 0.5 % of L0 demanded.
    let l0 = 2.0 * pi.sqrt() * a;
    assert!((sh.radiance[0][0] - l0).abs() < 1e-4 * l0);
    assert!((sh.radiance[1][0] - b * (4.0 * pi / 3.0).sqrt()).abs() < 1e-3 * l0);
    for i in 2..9 {
        assert!(
            sh.radiance[i][0].abs() < 1e-4 * l0,
            "L{i} = {}",
            sh.radiance[i][0]
        );
    }
    assert!((sh.irradiance[1][0] - sh.radiance[1][0] * 2.0 / 3.0).abs() < 1e-12);
}

/// `m(alpha)`: the mean of `l.d` under the specular weight `D(h) max(d.l, 0)` with `n = v = d`
/// (CONVENTIONS.md), by 1-D quadrature over the angle `t` between `l` and `d` (then
/// `d.h = cos(t / 2)`), on a grid packed towards `t = 0` where narrow lobes live.
fn ggx_mean_cosine(alpha: f64) -> f64 {
    use std::f64::consts::FRAC_PI_2;
    let a2 = alpha * alpha;
    let d = |c: f64| a2 / (std::f64::consts::PI * (c * c * (a2 - 1.0) + 1.0).powi(2));
    let (mut num, mut den) = (0.0f64, 0.0f64);
    const N: usize = 200_000;
    for i in 0..N {
        // t = (pi/2) s^3, dt = (3 pi / 2) s^2 ds, midpoints in s.
        let s = (i as f64 + 0.5) / N as f64;
        let t = FRAC_PI_2 * s * s * s;
        let dt = 1.5 * std::f64::consts::PI * s * s / N as f64;
        let w = d((0.5 * t).cos()) * t.cos() * t.sin() * dt;
        num += t.cos() * w;
        den += w;
    }
    num / den
}

#[test]
fn linear_environment_gives_every_specular_level_a_plus_b_m_alpha_d_dot_e() {
    // L = a + b (l.e). The lobe is symmetric about d, so level k holds a + b m(alpha_k) (d.e),
    // m the lobe's mean cosine, from the tests' own quadrature: a wrong roughness per level, a
    // wider or narrower lobe, or a face out of place each moves it.
    let (a, b) = (1.0f64, 0.8f64);
    let e = normalize([0.3, 0.8, -0.5]);
    let env = Environment::from_fn(1024, 512, |d| {
        let v = (a + b * dot([d.x, d.y, d.z], e)) as f32;
        [v, v, v]
    });
    let opts = Options {
        products: Products::SPECULAR,
        ..Options::default()
    };
    // The quadrature itself: at alpha = 1, D is 1/pi and the mean cosine is exactly 2/3.
    assert!((ggx_mean_cosine(1.0) - 2.0 / 3.0).abs() < 1e-6);
    let baked = bake::bake(&env, &opts).unwrap();
    let (plan, chain) = baked.specular.unwrap();
    for (l, c) in plan.iter().zip(&chain) {
        let r = l.roughness as f64;
        let m = ggx_mean_cosine((r * r).max(1e-4));
        let n = c.size;
        let (mut se, mut worst, mut count) = (0.0f64, 0.0f64, 0usize);
        for f in 0..6 {
            for row in 0..n {
                for col in 0..n {
                    let d = cube_dir(f, n, col, row);
                    let want = a + b * m * dot(d, e);
                    let got = c.texel(f, col, row)[0] as f64;
                    let err = (got - want).abs() / want;
                    se += err * err;
                    worst = worst.max(err);
                    count += 1;
                }
            }
        }
        let rms = (se / count as f64).sqrt();
        eprintln!("r {r:.2} ({n} px): m {m:.5}, relative RMS {rms:.2e}, largest {worst:.2e}");
        // Measured at most 1.5e-3 RMS and 5.8e-3 at a texel (r = 0.2); the bounds are 2x.
        // alpha = r in place of r^2 moves r = 0.2 by ~5 %.
        assert!(
            rms < 3e-3 && worst < 1.2e-2,
            "r {r}: RMS {rms}, largest {worst}"
        );
    }
}
