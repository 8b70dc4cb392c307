//! The level loop: filtering one level (its sampled part at every texel or on a node grid,
//! tile by tile, plus the bright set's term), a pilot over its estimate subset, and the
//! chain ([`prefilter`]).

use super::*;
use super::{bright::*, estimate::*, grid::*, taps::*};
use crate::brdf::{self, Lobe};
use crate::cube::{self, Cube};
use crate::gather::Taps;
use crate::sampling;
use glam::{DVec3, Vec3};

/// Side of the square tiles of texels filtered one after another.
pub(super) const TILE: usize = 8;

/// Every texel index of a level `size` wide, tile by tile ([`TILE`] x [`TILE`] within each
/// face): neighbouring texels' lobes read mostly the same source texels, so a tile's reads
/// stay in the nearest cache where a row's would not.
pub(super) fn tile_order(size: usize) -> Vec<usize> {
    let mut order = Vec::with_capacity(6 * size * size);
    for face in 0..6 {
        for ty in (0..size).step_by(TILE) {
            for tx in (0..size).step_by(TILE) {
                for y in ty..(ty + TILE).min(size) {
                    for x in tx..(tx + TILE).min(size) {
                        order.push((face * size + y) * size + x);
                    }
                }
            }
        }
    }
    order
}

/// Filters one level with `samples` per texel, its sampled part on a node grid `grid` wide
/// (`size`: at every texel), reusing the subset texels of a `pilot` at the same count;
/// returns the level and its estimated relative RMSE.
pub fn filter_level(
    level: (Lobe, usize, f32, u32),
    grid: usize,
    src: &Sources,
    method: &Method,
    level_key: u64,
    pilot: Option<&Pilot>,
) -> (Cube, Estimate) {
    let (cube, est, _) = run_level(
        level,
        grid,
        (src, None),
        method,
        level_key,
        Some(pilot),
        None,
    );
    (cube.expect("every texel filtered"), est)
}

/// The estimated relative RMSE of sampling [`filter_level`] would report, from the texels of
/// the estimate's subset alone (their mean standing in for the level's): a pilot, ~1.5 % of
/// a large level's work. A `previous` pilot at half the count lends its values as this
/// one's `E(N/2)` (the same point set).
pub fn pilot_estimate(
    level: (Lobe, usize, f32, u32),
    src: &Sources,
    method: &Method,
    level_key: u64,
    previous: Option<&Pilot>,
) -> Pilot {
    run_level(
        level,
        level.1,
        (src, None),
        method,
        level_key,
        None,
        previous,
    )
    .2
    .expect("a pilot's texels")
}

/// Filters a level (`whole`, with an optional pilot to reuse) or only its estimate subset
/// (`None`: a pilot), taking `E(N/2)` from a `previous` pilot at half the count where given,
/// and the bright set's term from `term` where given (else made here).
pub(super) fn run_level(
    (lobe, size, roughness, samples): (Lobe, usize, f32, u32),
    grid: usize,
    (src, term): (&Sources, Option<&BrightTerm>),
    method: &Method,
    level_key: u64,
    whole: Option<Option<&Pilot>>,
    previous: Option<&Pilot>,
) -> (Option<Cube>, Estimate, Option<Pilot>) {
    if copies_skybox(lobe, roughness, samples) {
        let c = match src.skybox.iter().find(|c| c.size == size) {
            // Copied in parallel: level 0 is megabytes of fresh pages.
            Some(c) => {
                use rayon::prelude::*;
                Cube {
                    size,
                    data: c.data.par_iter().copied().collect(),
                }
            }
            None => src.skybox[0].downsample(size),
        };
        return (Some(c), Estimate::default(), None);
    }
    let subset_only = whole.is_none();
    let pilot = whole.flatten();
    let alpha = level_alpha(lobe, roughness);
    let (n, half) = (samples.max(2), (samples / 2).max(1));
    let base = src.dim.base_size();
    let sets = |shift| {
        [
            Taps::new(
                src.dim,
                &sample_set(0..n, n, (lobe, alpha), base, method, shift),
            ),
            Taps::new(
                src.dim,
                &sample_set(0..half, half, (lobe, alpha), base, method, shift),
            ),
        ]
    };
    let fixed = (!method.per_texel_rotation).then(|| sets((0.0, 0.0)));
    // Nodes need one point set for all (the grid is off under per-texel rotation).
    let nodes = match &fixed {
        Some([full, _]) if grid < size && !subset_only => {
            let g = NodeGrid::new(grid, |d| {
                let (t, b) = tangents(d);
                full.weighted_mean(src.dim, [t, b, d])
            });
            // The weights of a texel column (or row), shared by every texel in it.
            let w = g.texel_weights(size);
            Some((g, w))
        }
        _ => None,
    };
    let own;
    let term = match term {
        Some(t) => t,
        None => {
            own = BrightTerm::new(src.bright, src.source, lobe, alpha);
            &own
        }
    };
    let texels: Vec<usize> = if subset_only {
        (0..6 * size * size)
            .filter(|&i| in_estimate_subset(i, size))
            .collect()
    } else {
        tile_order(size)
    };
    // Per texel: its value, and on the estimate's subset (~1.5 % of texels, boxed so the
    // rest stay small) what the estimate is made of.
    type Texel = (Vec3, Option<Box<SubsetTexel>>);
    let per_texel: Vec<Texel> = {
        use rayon::prelude::*;
        texels
            .par_iter()
            .map(|&i| {
                let (face, k) = (i / (size * size), i % (size * size));
                let (sc, tc) = (
                    cube::texel_coord(size, k % size),
                    cube::texel_coord(size, k / size),
                );
                let d = cube::face_point(face, sc, tc).normalize();
                // Before the bright set: interpolated from the nodes where there is a grid.
                let interpolated = nodes
                    .as_ref()
                    .map(|(g, w)| g.at(face, &w[k % size], &w[k / size]));
                let texel = |v: DVec3, bright: Vec3| v.max(DVec3::ZERO).as_vec3() + bright;
                let subset = in_estimate_subset(i, size);
                if let Some(p) = pilot.filter(|_| subset).and_then(|p| p.get(n, i)) {
                    let value = interpolated.unwrap_or(p.full);
                    return (
                        texel(value, p.bright),
                        Some(Box::new(SubsetTexel { value, ..*p })),
                    );
                }
                let bright = term.eval(d);
                if let (Some(v), false) = (interpolated, subset) {
                    return (texel(v, bright), None);
                }
                let (t, b) = tangents(d);
                let own;
                let [full, coarse] = match &fixed {
                    Some(s) => s,
                    None => {
                        own = sets(sampling::shift_for((level_key << 40) ^ i as u64));
                        &own
                    }
                };
                let frame = [t, b, d];
                let e = full.weighted_mean(src.dim, frame);
                let value = interpolated.unwrap_or(e);
                if !subset {
                    return (texel(value, bright), None);
                }
                let half = match previous.and_then(|p| p.get(half, i)) {
                    Some(t) => t.full,
                    None => coarse.weighted_mean(src.dim, frame),
                };
                let sub = SubsetTexel {
                    index: i,
                    full: e,
                    half,
                    value,
                    bright,
                };
                (texel(value, bright), Some(Box::new(sub)))
            })
            .collect()
    };
    // Back to index order (the subset is in it already).
    let mut values = vec![Vec3::ZERO; if subset_only { 0 } else { texels.len() }];
    let mut subset: Vec<SubsetTexel> = Vec::new();
    for (&i, (v, sub)) in texels.iter().zip(per_texel) {
        if !subset_only {
            values[i] = v;
        }
        if let Some(t) = sub {
            subset.push(*t);
        }
    }
    if !subset_only {
        subset.sort_by_key(|t| t.index);
    }
    let omega = cube::face_solid_angles(size);
    let (mut wsum, mut mean, mut esum) = (0.0f64, DVec3::ZERO, 0.0f64);
    let (mut var_s, mut var_i) = (DVec3::ZERO, DVec3::ZERO);
    let mut add = |i: usize, v: Vec3| {
        let w = omega[i % (size * size)];
        wsum += w;
        mean += v.as_dvec3() * w;
    };
    if subset_only {
        // A pilot's texels are all in the subset: each one's value as the level has it.
        for t in &subset {
            add(t.index, t.value.max(DVec3::ZERO).as_vec3() + t.bright);
        }
    } else {
        for (i, &v) in values.iter().enumerate() {
            add(i, v);
        }
    }
    for t in &subset {
        // E(N/2) - E(N), and the interpolated value - E(N) (0 without a grid).
        let w = omega[t.index % (size * size)];
        let (s, d) = (t.half - t.full, t.value - t.full);
        esum += w;
        var_s += s * s * w;
        var_i += d * d * w;
    }
    let mean = mean / wsum;
    let rel = |var: DVec3| {
        (0..3)
            .map(|c| {
                if mean[c] > 0.0 {
                    (var[c] / esum).sqrt() / mean[c]
                } else {
                    0.0
                }
            })
            .fold(0.0, f64::max)
    };
    let est = Estimate {
        sampling: rel(var_s),
        interpolation: if nodes.is_some() { rel(var_i) } else { 0.0 },
    };
    if subset_only {
        let pilot = Pilot {
            samples: n,
            texels: subset,
            estimate: est.sampling,
        };
        return (None, est, Some(pilot));
    }
    let cube = Cube {
        size,
        data: values.iter().map(|v| v.to_array()).collect(),
    };
    // The subset's texels, for a run at this count on another grid or at twice it.
    let texels = Pilot {
        samples: n,
        texels: subset,
        estimate: est.sampling,
    };
    (Some(cube), est, Some(texels))
}

/// GGX alpha, or the Charlie lobe's, of perceptual roughness `r`.
pub(super) fn level_alpha(lobe: Lobe, r: f32) -> f64 {
    match lobe {
        Lobe::Ggx => (r as f64).powi(2),
        Lobe::Charlie => brdf::charlie_alpha(r as f64),
    }
}

/// The node grid [`filter_level`] uses for a level unless told otherwise.
pub fn default_grid(lobe: Lobe, size: usize, roughness: f32, method: &Method) -> usize {
    if !method.uses_node_grids() {
        size
    } else {
        node_grid(lobe, level_alpha(lobe, roughness), size)
    }
}

/// Whether a level is a copy of the skybox's level of its size rather than filtered: GGX at
/// r = 0 (a mirror), or any level planned with no samples (outside a scene's range).
pub fn copies_skybox(lobe: Lobe, roughness: f32, samples: u32) -> bool {
    samples == 0 || (lobe == Lobe::Ggx && roughness <= 0.0)
}

/// Filters every level of `plan` with `lobe`.
pub fn prefilter(
    lobe: Lobe,
    plan: &[LevelPlan],
    src: &Sources,
    method: &Method,
) -> Vec<(Cube, LevelReport)> {
    plan.iter()
        .enumerate()
        .map(|(k, level)| {
            let grid = default_grid(lobe, level.size, level.roughness, method);
            let (cube, est) = filter_level(
                (lobe, level.size, level.roughness, level.samples),
                grid,
                src,
                method,
                k as u64,
                None,
            );
            let samples = if copies_skybox(lobe, level.roughness, level.samples) {
                0
            } else {
                level.samples.max(2)
            };
            (
                cube,
                LevelReport {
                    samples,
                    grid: if samples == 0 { 0 } else { grid },
                    estimated_rel_rmse: est.total(),
                },
            )
        })
        .collect()
}
