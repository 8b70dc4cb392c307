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
    assert!(
        err.rel_rmse <= 0.01,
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
    for c in 0..3 {
        let l0 = want[0][c].abs();
        for i in 0..9 {
            let d = (sh.radiance[i][c] - want[i][c]).abs();
            assert!(
                d <= 0.005 * l0,
                "{name} L{i}[{c}]: {} vs {}",
                sh.radiance[i][c],
                want[i][c]
            );
        }
    }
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
