//! The prefiltered chains: GGX specular (split sum, Karis 2013) and, with the same machinery,
//! the Charlie sheen chain ([`Lobe::Charlie`]).
//!
//! Level `k` holds `∫ L(l) D(h) n.l dl / ∫ D(h) n.l dl` with `n = v = d` at roughness `r_k`.
//! The integral is split in two:
//! - the *dim* environment (bright set removed) by filtered importance sampling
//!   (Křivánek & Colbert 2008): GGX-distributed low-discrepancy samples, each read from the
//!   mip whose texel solid angle matches the sample's, with the ratio estimator
//!   `Σ L n.l / Σ n.l`, which is exact for a constant environment;
//! - the *bright set* exactly: every bright source pixel's kernel integral, over sub-cells
//!   where the lobe is narrow next to the pixel, divided by the kernel's exact normaliser;
//!   GGX lobes far from a tile of bright pixels (more than [`FAR_TILE_RADII`] of its radii)
//!   take the tile as one point at its energy centre, and lobes nearer the tile but that far
//!   from one of its 4x4-pixel quarters take the quarter so.
//!
//! Where a GGX lobe spans several texels, the sampled part is taken on a coarser grid of
//! nodes on each face ([`node_grid`]: at least 2.5 nodes across the lobe's width `2 alpha`,
//! evenly spaced in angle) and interpolated to the texels (quintic Lagrange in the angles
//! `atan` of the face coordinates); the result is band-limited by the lobe, so a few nodes
//! across it hold it, and at the default chain's r = 0.2 level this is
//! (50 + 4)^2 / 128^2 = 0.18 of the samples. The bright set is still
//! integrated at every texel.
//!
//! Every level estimates its own error: on a fixed pseudo-random subset of its texels
//! (about 1500, or all) the sampled part is also computed with half the samples, and
//! `|E(N) - E(N/2)|` estimates the error of `E(N)`. This is Richardson's argument for an
//! error that falls as `1/N` with the same sign (as low-discrepancy sets give here): then
//! `E(N/2) - I = 2 (E(N) - I)`, so the difference is the error itself. The tests check it
//! against the brute-force truth across fixtures and sample counts. On a node grid the same
//! subset texels are also sampled directly with `N`, and the interpolated values' RMS
//! difference from those is the interpolation's part ([`Estimate`]).
//!
//! Inside: `level.rs` (the level loop and the chain), `taps.rs` (the sample directions),
//! `bright.rs` (the bright set's exact term), `grid.rs` (node grids), `estimate.rs` (a level's
//! error estimate and pilots), `target.rs` (error targets).

mod bright;
mod estimate;
mod grid;
mod level;
mod taps;
mod target;

pub use bright::FAR_TILE_RADII;
pub use estimate::{Estimate, Pilot};
pub use grid::{node_grid, NODES_PER_WIDTH};
pub use level::{copies_skybox, default_grid, filter_level, pilot_estimate, prefilter};
pub use target::{filter_level_to_target, next_count, TARGET_SAFETY};

use crate::bright::BrightSet;
use crate::cube::{Cube, SeamlessChain};
use crate::sampling::Sequence;

/// How one level of the chain is filtered.
#[derive(Clone, Debug, PartialEq)]
pub struct LevelPlan {
    /// Face width in texels.
    pub size: usize,
    /// Perceptual roughness `r_k`.
    pub roughness: f32,
    /// Importance samples per texel (0 for a level copied from the skybox).
    pub samples: u32,
}

/// How the sampled part of a level is estimated.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Method {
    /// Filtered importance sampling (each sample reads the level matching its solid angle)
    /// or plain importance sampling (the finest level).
    pub filtered: bool,
    /// Added to every sample's source level.
    pub lod_bias: f32,
    /// The point set.
    pub sequence: Sequence,
    /// A different random shift of the point set for every texel (else one per level).
    pub per_texel_rotation: bool,
    /// Sample GGX levels on a node grid coarser than their texels where the lobe is wide
    /// enough ([`node_grid`]) and interpolate (else at every texel). Off under per-texel
    /// rotation, which has no one point set for the nodes to share.
    pub node_grid: bool,
}

impl Method {
    /// Whether wide GGX lobes are sampled on node grids: asked for, and one point set is
    /// shared by all texels (not under per-texel rotation).
    pub fn uses_node_grids(&self) -> bool {
        self.node_grid && !self.per_texel_rotation
    }
}

impl Default for Method {
    fn default() -> Self {
        Method {
            filtered: true,
            lod_bias: 0.0,
            sequence: Sequence::Hammersley,
            per_texel_rotation: false,
            node_grid: true,
        }
    }
}

/// What filtering one level produced besides its texels.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct LevelReport {
    /// Samples per texel used.
    pub samples: u32,
    /// Face width of the node grid the sampled part was computed on and interpolated from
    /// (the level's own width: at every texel; 0 for copied levels).
    pub grid: usize,
    /// Estimated relative RMSE of the level ([`Estimate::total`]: from `E(N)` vs `E(N/2)`
    /// and, on a node grid, the interpolated vs the sampled values, on a subset of texels;
    /// solid-angle weighted, worst channel, over the level's mean); 0 for copied levels.
    pub estimated_rel_rmse: f64,
}

/// What a level's filter reads.
pub struct Sources<'a> {
    /// The resampled chain (level 0 and r = 0 levels are copied from it).
    pub skybox: &'a [Cube],
    /// The lookup chain without the bright set.
    pub dim: &'a SeamlessChain,
    /// The bright set, integrated exactly.
    pub bright: &'a BrightSet,
    /// Width and height of the lat-long source.
    pub source: (usize, usize),
}

/// Roughness of level `k` of `levels` under the default linear mapping `r_k = k / (levels - 1)`.
pub fn linear_roughness(k: usize, levels: usize) -> f32 {
    if levels <= 1 {
        0.0
    } else {
        k as f32 / (levels - 1) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::bright::{outer, BrightTerm};
    use super::grid::{NodeGrid, MARGIN, MIN_NODES};
    use super::taps::tangents;
    use super::*;
    use crate::brdf::{self, Lobe};
    use glam::{DVec3, Vec3};
    use std::f64::consts::FRAC_PI_4;

    #[test]
    fn next_count_is_where_the_estimate_meets_the_goal_under_the_1_over_n_law() {
        // Twice the goal at 384: 1.1 * 2 * 384 = 844.8, up to whole chunks of 16.
        assert_eq!(next_count(384, 0.02, 0.01, 1 << 16), 848);
        // Barely over: still a quarter more, so a noisy estimate cannot creep up.
        assert_eq!(next_count(384, 0.0101, 0.01, 1 << 16), 480);
        // Never past the cap; an estimate that is not a number doubles.
        assert_eq!(next_count(4096, 0.5, 0.01, 8192), 8192);
        assert_eq!(next_count(96, f64::NAN, 0.01, 1 << 16), 192);
        for (n, e) in [(96u32, 0.031), (100, 0.013), (2048, 0.0077), (3000, 0.02)] {
            let m = next_count(n, e, 0.005, 1 << 20);
            assert_eq!(m % 16, 0, "{n} {e}: {m}");
            // At m the law puts the estimate at or below the goal.
            assert!(e * n as f64 / m as f64 <= 0.005, "{n} {e}: {m}");
        }
    }

    #[test]
    fn far_tiles_seen_as_points_with_their_moments_are_within_1e_3_of_their_pixels() {
        use crate::input::Environment;
        // Bright regions of three shapes, coloured unevenly: a full window at the equator,
        // a sparse scatter (tiles with gaps, whose centres are off their squares'), and a
        // patch near the pole where pixels are far from square.
        let (w, h) = (1024, 512);
        let mut env = Environment::from_fn(w, h, |_| [0.5; 3]);
        let mut light = |r: usize, c: usize| {
            env.pixels[r * w + c] = [2e3 + 40.0 * (c % 7) as f32, 1.5e3 + 9.0 * r as f32, 1e3]
        };
        for r in 240..264 {
            (100..124).for_each(|c| light(r, c));
            (400..432)
                .filter(|c| (r * 3 + c) % 5 < 2)
                .for_each(|c| light(r, c));
        }
        for r in 3..12 {
            (700..716).for_each(|c| light(r, c));
        }
        let set = BrightSet::select(&env, crate::bright::DEFAULT_FACTOR, 1 << 20);
        assert!(set.tiles.len() > 20);
        for alpha in [0.04f64, 0.16, 0.36, 0.64, 1.0] {
            let term = BrightTerm::new(&set, (w, h), Lobe::Ggx, alpha);
            let mut checked = 0;
            let far = term.tile_chunks.iter().flat_map(|c| c.far);
            let groups = set.tiles.iter().zip(far).chain(
                set.tiles
                    .iter()
                    .zip(&term.far_quarters)
                    .flat_map(|(t, f)| t.quarters.iter().zip(f.iter().copied())),
            );
            for (tile, far) in groups {
                let (t, b) = tangents(tile.dir);
                // Its far bound: FAR_TILE_RADII + 1 radii, or past the refined ring.
                let bound = far.clamp(-1.0, 1.0).acos();
                assert!(bound >= (FAR_TILE_RADII + 1.0) * tile.radius - 1e-6);
                for step in [1.0f32, 1.5, 2.5, 4.0] {
                    let angle = step * bound + 1e-4;
                    // Lobes above the horizon of the whole tile.
                    if angle + tile.radius >= 0.5 * std::f32::consts::PI {
                        continue;
                    }
                    for k in 0..12 {
                        let phi = k as f32 * std::f32::consts::PI / 6.0;
                        let d = (tile.dir * angle.cos()
                            + (t * phi.cos() + b * phi.sin()) * angle.sin())
                        .normalize();
                        let dd = outer(d);
                        let got = term.as_point(tile, far, d, &dd).expect("a far lobe");
                        let want = tile.pixels.iter().fold(DVec3::ZERO, |acc, &i| {
                            let p = &set.pixels[i as usize];
                            let c = d.as_dvec3().dot(p.dir.as_dvec3());
                            let kernel = brdf::d_ggx(((1.0 + c) / 2.0).sqrt(), alpha) * c;
                            acc + p.radiance.as_dvec3() * (p.solid_angle as f64 * kernel)
                        });
                        for ch in 0..3 {
                            let err = (got[ch] as f64 - want[ch]).abs() / want[ch];
                            assert!(
                                err <= 1e-3,
                                "alpha {alpha}, tile of {} px at {}, {step} x far: {} vs {} ({err:.1e})",
                                tile.pixels.len(),
                                tile.dir,
                                got[ch],
                                want[ch]
                            );
                        }
                        checked += 1;
                    }
                }
            }
            assert!(checked > 1000, "{checked} lobes checked at alpha {alpha}");
        }
    }

    #[test]
    fn node_grid_interpolation_is_exact_for_quintic_polynomials_in_the_angles_up_to_the_face_edges()
    {
        // In the angles u = atan(c) / (pi / 4) of the face coordinates, which the nodes are
        // evenly spaced in.
        let p = |x: f64, y: f64| 1.0 + x - 2.0 * x.powi(5) + 0.5 * x * x * y.powi(3) + y.powi(5);
        let angle = |c: f64| c.atan() / FRAC_PI_4;
        let m = 12;
        let w = m + 2 * MARGIN;
        let c = |k: usize| 2.0 * (k as f64 - MARGIN as f64 + 0.5) / m as f64 - 1.0;
        let values = (0..6 * w * w)
            .map(|k| {
                let (f, r) = (k / (w * w), k % (w * w));
                DVec3::splat(p(c(r % w), c(r / w)) * (f + 1) as f64)
            })
            .collect();
        let grid = NodeGrid { m, values };
        for f in 0..6 {
            for (sc, tc) in [(-0.999, 0.3), (0.0, 0.0), (0.97, -0.999), (0.42, 0.999)] {
                let got = grid.at(f, &grid.weights(sc), &grid.weights(tc)).x;
                let want = p(angle(sc as f64), angle(tc as f64)) * (f + 1) as f64;
                assert!(
                    (got - want).abs() < 1e-9 * want.abs().max(1.0),
                    "{got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn node_grids_only_where_the_lobe_spans_several_texels() {
        // r = 0.2 at 128 px: 2.5 (pi / 4) / 0.04 = 49.1 nodes; at 64 px that is not half as
        // fine.
        assert_eq!(node_grid(Lobe::Ggx, 0.04, 128), 50);
        assert_eq!(node_grid(Lobe::Ggx, 0.04, 64), 64);
        // Never coarser than MIN_NODES, and a 16 px level cannot halve that.
        assert_eq!(node_grid(Lobe::Ggx, 1.0, 32), MIN_NODES);
        assert_eq!(node_grid(Lobe::Ggx, 1.0, 16), 16);
        assert_eq!(node_grid(Lobe::Charlie, 0.5, 128), 128);
    }

    #[test]
    fn tangent_frames_are_orthonormal_even_at_the_poles() {
        for n in [
            Vec3::Z,
            -Vec3::Z,
            Vec3::X,
            Vec3::new(0.3, -0.5, 0.81).normalize(),
        ] {
            let (t, b) = tangents(n);
            assert!(t.dot(b).abs() < 1e-6 && t.dot(n).abs() < 1e-6 && b.dot(n).abs() < 1e-6);
            assert!((t.length() - 1.0).abs() < 1e-6 && (b.length() - 1.0).abs() < 1e-6);
        }
    }
}
