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
