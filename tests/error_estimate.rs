//! Each bake's own error estimate against its true error (vs the brute-force reference),
//! and `--max-error` reaching its target.

mod common;
use common::load_fixture;
use iblbake::metrics::{compare_texels, texel_subset};
use iblbake::reference::Cells;
use iblbake::{bake, cube, Options, Products};

fn true_error(cells: &Cells, c: &cube::Cube, r: f32, seed: u64) -> f64 {
    let idx = texel_subset(c.size, 384, seed);
    let refs: Vec<[f64; 3]> = idx
        .iter()
        .map(|&i| {
            let n = c.size;
            let d = cube::texel_dir(i / (n * n), n, i % n, (i / n) % n).as_dvec3();
            cells.specular_at(d, r as f64).to_array()
        })
        .collect();
    compare_texels(c, &idx, &refs).rel_rmse
}

#[test]
fn error_estimate_tracks_the_true_error_within_a_factor_of_two() {
    for name in ["sunrise.exr", "interior.exr"] {
        let env = load_fixture(name);
        let cells = Cells::new(&env);
        for n in [32u32, 128, 512] {
            let opts = Options {
                products: Products::SPECULAR,
                size: 64,
                samples: Some(vec![0, n, n, n]),
                ..Options::default()
            };
            let b = bake::bake(&env, &opts).unwrap();
            let (plan, chain) = b.specular.unwrap();
            for (k, ((l, c), rep)) in plan
                .iter()
                .zip(&chain)
                .zip(&b.specular_reports)
                .enumerate()
                .skip(1)
            {
                let truth = true_error(&cells, c, l.roughness, k as u64);
                let ratio = rep.estimated_rel_rmse / truth;
                eprintln!(
                    "{name} N {n} level {k} r {:.2}: estimate {:.4}% true {:.4}% ratio {ratio:.2}",
                    l.roughness,
                    100.0 * rep.estimated_rel_rmse,
                    100.0 * truth
                );
                assert!(
                    (0.5..=2.0).contains(&ratio),
                    "{name} N {n} level {k}: ratio {ratio}"
                );
            }
        }
    }
}

#[test]
fn max_error_half_a_percent_holds_against_the_reference_on_every_fixture() {
    for name in ["sunrise.exr", "interior.exr", "studio.exr"] {
        let env = load_fixture(name);
        let cells = Cells::new(&env);
        let opts = Options {
            products: Products::SPECULAR,
            size: 64,
            max_error: Some(0.005),
            ..Options::default()
        };
        let b = bake::bake(&env, &opts).unwrap();
        let (plan, chain) = b.specular.unwrap();
        for (k, (l, c)) in plan.iter().zip(&chain).enumerate().skip(1) {
            let truth = true_error(&cells, c, l.roughness, 100 + k as u64);
            eprintln!(
                "{name} level {k} r {:.2}: {} spp, true {:.4}%",
                l.roughness,
                l.samples,
                100.0 * truth
            );
            assert!(truth <= 0.005, "{name} level {k}: true error {truth}");
        }
    }
}
