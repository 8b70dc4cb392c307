//! A level's node grid when it is too coarse for the lobe: its estimate sees the
//! interpolation error, and a target refines the grid rather than adding samples.

use iblbake::brdf::Lobe;
use iblbake::bright::{BrightSet, DEFAULT_FACTOR, DEFAULT_MAX};
use iblbake::cube::{self, SeamlessChain};
use iblbake::metrics::{compare_texels, texel_subset};
use iblbake::products::{skybox, specular};
use iblbake::reference::Cells;
use iblbake::Environment;

/// A dim checkerboard of 0.3 rad cells (0.1 and 2.0), nothing in the bright set: edges the
/// r = 0.2 lobe (width 0.08 rad) blurs into ramps a few of its widths wide, which a grid of
/// 12 nodes a face (0.13 rad apart) cannot hold.
fn checker() -> Environment {
    Environment::from_fn(1024, 512, |d| {
        let th = d.y.clamp(-1.0, 1.0).acos();
        let ph = d.z.atan2(d.x);
        let odd = ((th / 0.3).floor() as i64 + (ph / 0.3).floor() as i64).rem_euclid(2);
        let v = if odd == 0 { 0.1 } else { 2.0 };
        [v as f32, v as f32, v as f32]
    })
}

#[test]
fn a_grid_too_coarse_for_its_lobe_is_estimated_and_refined_to_meet_the_target() {
    let env = checker();
    let bright = BrightSet::select(&env, DEFAULT_FACTOR, DEFAULT_MAX);
    assert!(bright.pixels.is_empty());
    let r = skybox::resample(&env, &bright, 256);
    let sky = r.skybox.mip_chain();
    let lookup = SeamlessChain::new(&r.dim.mip_chain());
    let src = specular::Sources {
        skybox: &sky,
        dim: &lookup,
        bright: &bright,
        source: (env.width, env.height),
    };
    let method = specular::Method::default();
    let cells = Cells::new(&env);
    let idx = texel_subset(128, 256, 5);
    let refs: Vec<[f64; 3]> = {
        use rayon::prelude::*;
        idx.par_iter()
            .map(|&i| {
                let d = cube::texel_dir(i / (128 * 128), 128, i % 128, (i / 128) % 128);
                cells.specular_at(d.as_dvec3(), 0.2).to_array()
            })
            .collect()
    };
    assert_eq!(specular::default_grid(Lobe::Ggx, 128, 0.2, &method), 50);

    // 12 nodes across where the rule asks for 50.
    let (coarse, est) =
        specular::filter_level((Lobe::Ggx, 128, 0.2, 384), 12, &src, &method, 1, None);
    let truth = compare_texels(&coarse, &idx, &refs).rel_rmse;
    eprintln!(
        "grid 12: true {:.3} %, estimate: interpolation {:.3} %, sampling {:.3} %",
        100.0 * truth,
        100.0 * est.interpolation,
        100.0 * est.sampling
    );
    assert!(est.interpolation > est.sampling, "{est:?}");
    let ratio = est.total() / truth;
    assert!((0.5..=2.0).contains(&ratio), "estimate / truth {ratio}");

    // Held to 1 % from that grid, the level refines its grid and meets the target.
    let level = specular::LevelPlan {
        size: 128,
        roughness: 0.2,
        samples: 384,
    };
    let (cube, rep) = specular::filter_level_to_target(
        Lobe::Ggx,
        &level,
        &src,
        &method,
        1,
        0.01,
        (384, 1 << 16),
        12,
    );
    let truth = compare_texels(&cube, &idx, &refs).rel_rmse;
    eprintln!(
        "to 1 %: grid {}, {} spp, estimate {:.3} %, true {:.3} %",
        rep.grid,
        rep.samples,
        100.0 * rep.estimated_rel_rmse,
        100.0 * truth
    );
    assert!(rep.grid > 12, "the grid was refined: {rep:?}");
    assert!(rep.estimated_rel_rmse <= 0.005);
    assert!(truth <= 0.01, "true error {truth}");
}
