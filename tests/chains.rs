//! What a chain's layout does to a highlight (docs/conventions.md, "Chain layout"): the
//! contact sheet's supersampled white-metal spheres against the brute force on `sunrise`,
//! per chain. `cargo xtask chains` prints the same numbers on five environments.

use iblbake::bake::{self, Options};
use iblbake::preview::{self, sheet::SphereNumbers, Products};
use iblbake::Profile;

mod common;

/// The sheet's numbers for a bake of `env` with `opts`.
fn spheres(env: &iblbake::Environment, opts: &Options) -> Vec<SphereNumbers> {
    let baked = bake::bake(env, opts).unwrap();
    preview::render(&Products::from_baked(&baked, "sunrise").with_reference(env)).spheres
}

fn at<'a>(s: &'a [SphereNumbers], material: &str, r: f64) -> &'a SphereNumbers {
    s.iter()
        .find(|n| n.material == material && (n.r - r).abs() < 1e-6)
        .unwrap()
}

/// The white metal's per-pixel errors summed over r = 0.1 .. 0.5.
fn summed(s: &[SphereNumbers]) -> f64 {
    (1..=5)
        .map(|c| at(s, "white metal", c as f64 / 10.0).rel_rms_per_pixel)
        .sum()
}

#[test]
fn on_sunrise_a_linear_chain_to_1_px_halves_the_highlights_per_pixel_error_at_r_0_1_and_0_3() {
    let env = common::load_fixture("sunrise.exr");
    let with = |levels| Options {
        specular_levels: levels,
        ..Options::default()
    };
    // Today's default chain: 256 px to 8 px, r_k = k / 5.
    let short = spheres(&env, &with(0));
    // The chain to 1 px, r_k = k / 8.
    let long = spheres(&env, &with(9));
    for r in [0.1, 0.3] {
        let (a, b) = (
            at(&short, "white metal", r).rel_rms_per_pixel,
            at(&long, "white metal", r).rel_rms_per_pixel,
        );
        println!(
            "r = {r}: per-pixel {:.1} % (to 8 px) -> {:.1} % (to 1 px)",
            100.0 * a,
            100.0 * b
        );
        assert!(b <= 0.5 * a, "r = {r}: {b} vs {a}");
    }
    assert!(summed(&long) < summed(&short));
    // The supersampled sheet's means, on the default chain: every metal sphere up to r = 0.3
    // within 5 % of the brute force, every dielectric within 1.5 %.
    for s in &short {
        let e = s.rel_error_of_mean.abs();
        match s.material.as_str() {
            "dielectric" => assert!(e <= 0.015, "dielectric r = {}: {e}", s.r),
            _ if s.r <= 0.3 + 1e-6 => assert!(e <= 0.05, "{} r = {}: {e}", s.material, s.r),
            _ => {}
        }
    }
}

#[test]
fn on_sunrise_filaments_chain_to_its_16_px_floor_shapes_highlights_better_than_a_shorter_one() {
    let env = common::load_fixture("sunrise.exr");
    let with = |levels| Options {
        profile: Profile::Filament,
        specular_levels: levels,
        ..Options::default()
    };
    let (five, four) = (
        summed(&spheres(&env, &with(5))),
        summed(&spheres(&env, &with(4))),
    );
    println!(
        "filament: summed per-pixel error r = 0.1..0.5: {:.0} % (to 16 px) vs {:.0} % (to 32 px)",
        100.0 * five,
        100.0 * four
    );
    assert!(five < four, "{five} vs {four}");
}
