//! The sheen (Charlie) chain and the LUT's sheen channel against independent quadratures.

mod common;
use common::*;
use iblbake::{bake, Options, Products};
use std::f64::consts::PI;

#[test]
fn sheen_levels_above_r_0_match_brute_force_on_interior_within_twice_what_was_measured() {
    let env = load_fixture("interior.exr");
    let src = Source::from_env(&env);
    let opts = Options {
        products: Products::SHEEN,
        // 64 px: levels at r = 0, 1/3, 2/3, 1; r >= 0.3 are compared.
        sheen_size: Some(64),
        ..Options::default()
    };
    let baked = bake::bake(&env, &opts).unwrap();
    let (plan, chain, reports) = baked.sheen.unwrap();
    assert!(
        baked.specular.is_none(),
        "only the sheen chain was asked for"
    );
    for (k, (level, cube)) in plan.iter().zip(&chain).enumerate() {
        assert!(
            level.samples > 0,
            "level {k}: every sheen level is filtered"
        );
        let r = level.roughness as f64;
        if r < 0.3 {
            continue;
        }
        let picks = pick_texels(level.size, 128, k as u64 + 3);
        let err = compare(cube, &src, &picks, |d| src.sheen(d, r));
        eprintln!(
            "sheen level {k} ({} px, r {r:.2}): rel RMSE {:.3}% (estimated {:.3}%)",
            level.size,
            100.0 * err.rel_rmse,
            100.0 * reports[k].estimated_rel_rmse
        );
        // Measured 0.69 % (r = 1/3), 0.33 % and 0.21 %: the bound is 2x the worst. (r = 0 is
        // not compared: this brute force has no answer for a ring thinner than a pixel, and
        // docs/plans.md states the 2.4 % floor the bake and --quality reference leave there.)
        assert!(
            err.rel_rmse <= 0.013,
            "level {k}: rel RMSE {}",
            err.rel_rmse
        );
    }
}

#[test]
fn sheen_of_a_constant_environment_is_that_constant_at_every_roughness() {
    let env = iblbake::Environment::from_fn(64, 32, |_| [0.25, 0.5, 2.0]);
    let opts = Options {
        products: Products::SHEEN,
        sheen_size: Some(16),
        ..Options::default()
    };
    let (_, chain, _) = bake::bake(&env, &opts).unwrap().sheen.unwrap();
    for cube in &chain {
        for t in &cube.data {
            for (c, want) in [0.25f32, 0.5, 2.0].iter().enumerate() {
                assert!((t[c] - want).abs() <= 1e-4 * want, "{t:?}");
            }
        }
    }
}

/// The Charlie distribution as `KHR_materials_sheen` states it: `(2 + 1/alpha) sin(θh)^(1/alpha)
/// / 2pi`, written here from the extension's text, not taken from the library.
fn spec_d_charlie(nh: f64, alpha: f64) -> f64 {
    let sin_h = (1.0 - nh * nh).max(0.0).sqrt();
    (2.0 + 1.0 / alpha) * sin_h.powf(1.0 / alpha) / (2.0 * PI)
}

/// The Charlie visibility of `KHR_materials_sheen` (Estevez and Kulla's fit of Λ, its
/// `lambdaSheenNumericHelper` and `lambdaSheen`), written here from the extension's text.
fn spec_v_charlie(nv: f64, nl: f64, alpha: f64) -> f64 {
    let helper = |x: f64| {
        let one_minus_alpha_sq = (1.0 - alpha) * (1.0 - alpha);
        let mix = |a: f64, b: f64| a * (1.0 - one_minus_alpha_sq) + b * one_minus_alpha_sq;
        let a = mix(21.5473, 25.3245);
        let b = mix(3.82987, 3.32435);
        let c = mix(0.19823, 0.16801);
        let d = mix(-1.97760, -1.27393);
        let e = mix(-4.32054, -4.85967);
        a / (1.0 + b * x.powf(c)) + d * x + e
    };
    let lambda = |cos: f64| {
        if cos.abs() < 0.5 {
            helper(cos.abs()).exp()
        } else {
            (2.0 * helper(0.5) - helper(1.0 - cos.abs())).exp()
        }
    };
    1.0 / ((1.0 + lambda(nv) + lambda(nl)) * (4.0 * nv * nl))
}

#[test]
fn the_charlie_terms_follow_khr_materials_sheen() {
    // Where the library's own D and V feed the LUT, a slip in them would pass any test that
    // integrates them; here they meet the extension's formulas.
    for alpha in [0.01, 0.1, 0.3, 0.6, 1.0] {
        for i in 1..20 {
            let c = i as f64 / 20.0;
            for (got, want) in [
                (iblbake::brdf::d_charlie(c, alpha), spec_d_charlie(c, alpha)),
                (
                    iblbake::brdf::v_charlie(c, 1.0 - 0.9 * c, alpha),
                    spec_v_charlie(c, 1.0 - 0.9 * c, alpha),
                ),
            ] {
                assert!(
                    (got - want).abs() <= 1e-12 * want.abs().max(1e-300),
                    "alpha {alpha}, cos {c}: {got} vs {want}"
                );
            }
        }
    }
}

/// `∫ D V n.l dl` over the upper hemisphere of `l` on a fine (θ, φ) midpoint grid: no
/// half-vector sampling and the extension's own D and V, so it shares nothing with the baker.
fn sheen_albedo_brute_force(nv: f64, r: f64, clamp_visibility: bool) -> f64 {
    let alpha = r * r;
    let v = [(1.0 - nv * nv).sqrt(), 0.0, nv];
    let (nt, np) = (1500, 1500);
    let mut s = 0.0;
    for i in 0..nt {
        let t = 0.5 * PI * (i as f64 + 0.5) / nt as f64;
        let dt = 0.5 * PI / nt as f64;
        for j in 0..np {
            let p = 2.0 * PI * (j as f64 + 0.5) / np as f64;
            let l = [t.sin() * p.cos(), t.sin() * p.sin(), t.cos()];
            let h = normalize([l[0] + v[0], l[1] + v[1], l[2] + v[2]]);
            let d = spec_d_charlie(h[2], alpha);
            // The Sample Viewer's V_Sheen: the visibility fit clamped to [0, 1].
            let vis = spec_v_charlie(nv, l[2], alpha);
            let vis = if clamp_visibility {
                vis.clamp(0.0, 1.0)
            } else {
                vis
            };
            s += d * vis * l[2] * t.sin() * dt * (2.0 * PI / np as f64);
        }
    }
    s
}

#[test]
fn lut_sheen_channel_matches_a_hemisphere_quadrature_and_stays_in_range() {
    let opts = Options {
        products: Products::BRDF_LUT | Products::SHEEN,
        lut_size: 16,
        sheen_size: Some(8),
        ..Options::default()
    };
    let env = iblbake::Environment::from_fn(16, 8, |_| [1.0; 3]);
    let lut = bake::bake(&env, &opts).unwrap().lut.unwrap();
    let e = lut
        .sheen
        .expect("the sheen channel is baked with the sheen chain");
    for v in &e {
        assert!(v.is_finite() && *v >= 0.0, "albedo {v}");
    }
    // The clamp is what the contract asks for: in the first texel (grazing n.v, low
    // roughness) the unclamped fit gives an albedo above 1; the baked channel follows the
    // clamped quadrature and stays below 1 there.
    let (nv, r) = (0.5 / 16.0, 0.5 / 16.0);
    let unclamped = sheen_albedo_brute_force(nv, r, false);
    let clamped = sheen_albedo_brute_force(nv, r, true);
    assert!(
        (clamped - e[0] as f64).abs() < 5e-3 * clamped.max(1.0),
        "{clamped} vs {}",
        e[0]
    );
    assert!(
        unclamped > 1.0 && e[0] < 1.0,
        "unclamped {unclamped} vs baked {}",
        e[0]
    );
    let mut worst = 0.0f64;
    for (i, j) in [(1, 6), (4, 8), (8, 10), (12, 15), (15, 12), (6, 5), (2, 1)] {
        let nv = (i as f64 + 0.5) / 16.0;
        let r = (j as f64 + 0.5) / 16.0;
        let want = sheen_albedo_brute_force(nv, r, true);
        let got = e[j * 16 + i] as f64;
        eprintln!("n.v {nv:.3} r {r:.3}: baked {got:.5}, quadrature {want:.5}");
        worst = worst.max((got - want).abs());
    }
    assert!(worst < 5e-3, "largest difference {worst}");
    // Without the sheen chain the LUT stays two channels.
    let plain = bake::bake(
        &env,
        &Options {
            products: Products::BRDF_LUT,
            lut_size: 16,
            ..Options::default()
        },
    )
    .unwrap();
    assert!(plain.lut.unwrap().sheen.is_none());
}

#[test]
fn reference_quality_sheen_agrees_with_the_sampled_chain() {
    let env = load_fixture("sunrise.exr");
    let base = Options {
        products: Products::SHEEN,
        sheen_size: Some(8),
        ..Options::default()
    };
    let fast = bake::bake(&env, &base).unwrap().sheen.unwrap();
    let reference = bake::bake(
        &env,
        &Options {
            quality: iblbake::Quality::Reference,
            ..base
        },
    )
    .unwrap()
    .sheen
    .unwrap();
    for (k, (a, b)) in fast.1.iter().zip(&reference.1).enumerate() {
        assert_eq!(reference.0[k].samples, 0, "the reference samples nothing");
        let rel = iblbake::metrics::compare_cubes(a, b).rel_rmse;
        eprintln!(
            "level {k} (r {}): rel RMSE vs reference {:.3}%",
            fast.0[k].roughness,
            100.0 * rel
        );
        assert!(rel < 0.02, "level {k}: {rel}");
    }
}

#[test]
fn the_reference_sheen_is_finite_in_the_direction_of_a_source_pixel() {
    // An f32 cube direction widened to f64 can be a hair longer than 1, so that n.l rounds
    // above 1 for the pixel at d; the kernel must not turn that into NaN.
    let env = iblbake::Environment::from_fn(64, 32, |d| [1.0 + d.y as f32, 1.0, 1.0]);
    let cells = iblbake::reference::Cells::new(&env);
    for (col, row) in [(0usize, 5usize), (17, 16), (40, 30)] {
        let d = iblbake::equirect::pixel_dir(64, 32, col, row) * (1.0 + 1e-7);
        for r in [0.05, 1.0 / 3.0, 1.0] {
            let v = cells.sheen_at(d, r);
            assert!(
                v.is_finite() && v.min_element() > 0.0,
                "pixel ({col}, {row}) r {r}: {v}"
            );
        }
    }
}
