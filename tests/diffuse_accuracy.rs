//! Irradiance and SH9 against brute force over every source pixel.

mod common;
use common::*;
use iblbake::{bake, Options, Products};

fn check(name: &str) {
    let env = load_fixture(name);
    let src = Source::from_env(&env);
    let opts = Options {
        products: Products::IRRADIANCE | Products::SH9,
        ..Options::default()
    };
    let baked = bake::bake(&env, &opts).unwrap();
    let irr = baked.irradiance.unwrap();
    let picks = pick_texels(irr.size, 512, 3);
    let err = compare(&irr, &src, &picks, |d| src.irradiance(d));
    eprintln!("{name}: irradiance rel RMSE {:.4}%", 100.0 * err.rel_rmse);
    // Measured at most 0.135 % (interior; sunrise and studio 0.04 %): the bound is 2x that.
    assert!(
        err.rel_rmse <= 0.0027,
        "{name}: irradiance rel RMSE {}",
        err.rel_rmse
    );
    assert!(irr
        .data
        .iter()
        .all(|t| t.iter().all(|v| *v >= 0.0 && v.is_finite())));

    // SH9 by plain midpoint projection over every pixel.
    let mut want = [[0.0f64; 3]; 9];
    for row in 0..env.height {
        let (t0, t1) = (
            std::f64::consts::PI * row as f64 / env.height as f64,
            std::f64::consts::PI * (row + 1) as f64 / env.height as f64,
        );
        let om = 2.0 * std::f64::consts::PI / env.width as f64 * (t0.cos() - t1.cos());
        for col in 0..env.width {
            let phi = 2.0 * std::f64::consts::PI * ((col as f64 + 0.5) / env.width as f64 - 0.5);
            let [x, y, z] = ll_dir(0.5 * (t0 + t1), phi);
            let basis = [
                0.282095,
                0.488603 * y,
                0.488603 * z,
                0.488603 * x,
                1.092548 * x * y,
                1.092548 * y * z,
                0.315392 * (3.0 * z * z - 1.0),
                1.092548 * x * z,
                0.546274 * (x * x - y * y),
            ];
            let p = env.pixels[row * env.width + col];
            for i in 0..9 {
                for c in 0..3 {
                    want[i][c] += basis[i] * p[c] as f64 * om;
                }
            }
        }
    }
    let sh = baked.sh9.unwrap();
    let mut worst = 0.0f64;
    for c in 0..3 {
        for i in 0..9 {
            worst = worst.max((sh.radiance[i][c] - want[i][c]).abs() / want[0][c].abs());
        }
    }
    eprintln!("{name}: SH9 off the midpoint projection by {worst:.2e} of L0 at most");
    // The bake integrates each pixel's basis exactly, the midpoint rule only to second order
    // in the pixel's size: measured at most 1.3e-5 of L0 over the fixtures (with a 5 % basis
    // constant mistyped it would be 5e-2); the bound is 2x.
    assert!(
        worst <= 2.6e-5,
        "{name}: SH9 {worst:.2e} of L0 off the midpoint projection"
    );
}

#[test]
fn sunrise_irradiance_and_sh9_match_brute_force() {
    check("sunrise.exr");
}

#[test]
fn interior_irradiance_and_sh9_match_brute_force() {
    check("interior.exr");
}

#[test]
fn studio_irradiance_and_sh9_match_brute_force() {
    check("studio.exr");
}

#[test]
fn a_band_2_sky_irradiates_with_the_quarter_factor_in_closed_form() {
    // L = 1 + 3y^2 = 2 P0 + 2 P2(y) with P2 = (3y^2 - 1)/2. The clamped cosine passes band 0
    // whole and band 2 at a quarter (Funk-Hecke: A_2 / A_0 = (pi/4) / pi), so the irradiance
    // product (1/pi) ∫ L max(d.n, 0) is E(n) = 2 + (3 n_y^2 - 1)/4 in closed form. A factor of
    // pi/4 in place of 1/4, or a band dropped, moves E by 0.25 or more at the poles.
    let env = iblbake::Environment::from_fn(512, 256, |d| {
        let v = (1.0 + 3.0 * d.y * d.y) as f32;
        [v, v, v]
    });
    let opts = Options {
        products: Products::IRRADIANCE | Products::SH9,
        ..Options::default()
    };
    let baked = bake::bake(&env, &opts).unwrap();
    let e = |n: glam::DVec3| 2.0 + (3.0 * n.y * n.y - 1.0) / 4.0;
    let sh = baked.sh9.unwrap();
    let (mut worst_sh, mut worst_cube) = (0.0f64, 0.0f64);
    for i in 0..64 {
        // Directions from pole to pole, around in azimuth.
        let y = 1.0 - 2.0 * (i as f64 + 0.5) / 64.0;
        let phi = 2.399963 * i as f64;
        let r = (1.0 - y * y).sqrt();
        let n = glam::DVec3::new(r * phi.cos(), y, r * phi.sin());
        let got = iblbake::sh::evaluate(&sh.irradiance, n);
        for g in got {
            worst_sh = worst_sh.max((g - e(n)).abs() / e(n));
        }
    }
    let irr = baked.irradiance.unwrap();
    for f in 0..6 {
        for row in 0..irr.size {
            for col in 0..irr.size {
                let [x, y, z] = cube_dir(f, irr.size, col, row);
                let n = glam::DVec3::new(x, y, z);
                for g in irr.texel(f, col, row) {
                    worst_cube = worst_cube.max((g as f64 - e(n)).abs() / e(n));
                }
            }
        }
    }
    println!(
        "band-2 sky: SH9 irradiance off the closed form by {:.2e}, the cube by {:.2e} (relative, worst)",
        worst_sh, worst_cube
    );
    // SH9 holds L exactly (bands 0 and 2 only), so what is left is the lat-long's piecewise
    // constant rows, of the order of (pi/256)^2/24 ~ 6e-6 (measured 1.1e-5); the cube is the
    // filter's estimate (measured 6.5e-4). Both bounds are about 2x what was measured (the
    // bake is deterministic), far below what a wrong band factor moves (>= 0.1).
    assert!(
        worst_sh <= 2.5e-5,
        "SH9 irradiance {worst_sh:.2e} off the closed form"
    );
    assert!(
        worst_cube <= 1.5e-3,
        "irradiance cube {worst_cube:.2e} off the closed form"
    );
}
