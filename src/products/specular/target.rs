//! Error targets: raising a level's sample count (or its node grid) until its estimate
//! meets `--max-error` with [`TARGET_SAFETY`] in hand.

use super::*;
use super::{bright::*, estimate::*, level::*};
use crate::brdf::Lobe;
use crate::cube::Cube;

/// How far below a `--max-error` target the estimate must fall: the estimate is tested never
/// to fall below half the true error, so half the target bounds the truth.
pub const TARGET_SAFETY: f64 = 0.5;

/// The sample count at which an estimate `e` at `n` samples falls to `goal` if the error
/// falls as `1 / N` (as the estimate itself assumes), with a tenth more in hand: at least
/// 5/4 of `n`, a multiple of 16, at most `max`.
pub fn next_count(n: u32, e: f64, goal: f64, max: u32) -> u32 {
    let ratio = if e.is_finite() && goal > 0.0 {
        (1.1 * e / goal).clamp(1.25, 64.0)
    } else {
        2.0
    };
    let want = (n as f64 * ratio).ceil() as u32;
    want.div_ceil(16).saturating_mul(16).min(max)
}

/// Filters one level with few samples (from `start`, each miss raised to the count the last
/// estimate predicts, [`next_count`], at most `max`) whose
/// estimated relative RMSE is at most `target * TARGET_SAFETY`, starting on a node grid
/// `grid` wide ([`default_grid`] unless testing); where the estimate misses and its
/// interpolation part outweighs its sampling part, the grid doubles instead (up to every
/// texel).
#[allow(clippy::too_many_arguments)]
pub fn filter_level_to_target(
    lobe: Lobe,
    level: &LevelPlan,
    src: &Sources,
    method: &Method,
    level_key: u64,
    target: f64,
    (start, max): (u32, u32),
    grid: usize,
) -> (Cube, LevelReport) {
    let copy = copies_skybox(lobe, level.roughness, level.samples);
    let key = (lobe, level.size, level.roughness);
    let mut n = if copy { 0 } else { start.max(2) };
    let mut grid = grid.min(level.size);
    let goal = target * TARGET_SAFETY;
    // Pilots on the estimate's texels find the count; the level is then filtered once (and
    // refined again in the rare case its own estimate, over the whole level's mean, misses).
    // Every pilot is kept, and the estimate subset of each whole run: their texels serve a
    // run at the same count (on a finer grid) and lend E(N/2) to one at twice it.
    let mut runs: Vec<Pilot> = Vec::new();
    // The bright set's term, made once for the level's pilots and runs.
    let term = (!copy).then(|| {
        BrightTerm::new(
            src.bright,
            src.source,
            lobe,
            level_alpha(lobe, level.roughness),
        )
    });
    let with_term = (src, term.as_ref());
    loop {
        // A small level's subset is most of it: filtering it whole costs no more.
        let pilots = 6 * level.size * level.size >= 4 * 1536;
        let at = |runs: &[Pilot], count: u32| runs.iter().position(|p| p.samples == count);
        while pilots && !copy && n < max {
            if runs.iter().any(|p| p.samples == n && p.estimate <= goal) {
                break; // met at this count before the grid was refined
            }
            let previous = at(&runs, n / 2).map(|k| &runs[k]);
            let p = run_level(
                (key.0, key.1, key.2, n),
                level.size,
                with_term,
                method,
                level_key,
                None,
                previous,
            )
            .2
            .expect("a pilot's texels");
            let e = p.estimate;
            runs.push(p);
            if e <= goal {
                break;
            }
            n = next_count(n, e, goal, max);
        }
        let (same, previous) = (at(&runs, n), at(&runs, n / 2));
        let (cube, est, texels) = run_level(
            (key.0, key.1, key.2, n),
            grid,
            with_term,
            method,
            level_key,
            Some(same.map(|k| &runs[k])),
            previous.map(|k| &runs[k]),
        );
        let cube = cube.expect("every texel filtered");
        // This run's subset replaces a pilot's at the same count (the same sampled values).
        runs.retain(|p| p.samples != n);
        runs.extend(texels);
        let refine_grid = grid < level.size && est.interpolation > est.sampling;
        if est.total() <= goal || copy || (n >= max && !refine_grid) {
            return (
                cube,
                LevelReport {
                    samples: n,
                    grid: if copy { 0 } else { grid },
                    estimated_rel_rmse: est.total(),
                },
            );
        }
        if refine_grid {
            grid = if 2 * grid > level.size / 2 {
                level.size
            } else {
                2 * grid
            };
        } else {
            n = next_count(n, est.total(), goal, max);
        }
    }
}
