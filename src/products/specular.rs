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
//!   take the tile as one point at its energy centre.
//!
//! Every level estimates its own error: on a fixed pseudo-random subset of its texels
//! (about 1500, or all) the sampled part is also computed with half the samples, and
//! `|E(N) - E(N/2)|` estimates the error of `E(N)`. This is Richardson's argument for an
//! error that falls as `1/N` with the same sign (as low-discrepancy sets give here): then
//! `E(N/2) - I = 2 (E(N) - I)`, so the difference is the error itself. The tests check it
//! against the brute-force truth across fixtures and sample counts.

use crate::brdf::{self, Lobe};
use crate::bright::BrightSet;
use crate::cube::{self, Cube, SeamlessChain};
use crate::gather::{Tap, Taps};
use crate::sampling::{self, Sequence};
use glam::{DVec3, Vec3};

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
}

impl Default for Method {
    fn default() -> Self {
        Method {
            filtered: true,
            lod_bias: 0.0,
            sequence: Sequence::Hammersley,
            per_texel_rotation: false,
        }
    }
}

/// What filtering one level produced besides its texels.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct LevelReport {
    /// Samples per texel used.
    pub samples: u32,
    /// Estimated relative RMSE of the level's sampling (from `E(N)` vs `E(N/2)` on a subset
    /// of texels; solid-angle weighted, worst channel, over the level's mean); 0 for copied
    /// levels.
    pub estimated_rel_rmse: f64,
}

/// Samples `range` of an `n`-point set for `lobe` at `alpha`, the set shifted by `shift`;
/// each sample's solid angle is that of one of `n` samples.
fn sample_set(
    range: std::ops::Range<u32>,
    n: u32,
    (lobe, alpha): (Lobe, f64),
    source_size: usize,
    m: &Method,
    shift: (f64, f64),
) -> Vec<Tap> {
    let texel_omega = 4.0 * std::f64::consts::PI / (6.0 * (source_size * source_size) as f64);
    let exponent = brdf::charlie_exponent(alpha);
    range
        .filter_map(|i| {
            let u = m.sequence.point(i, n, shift);
            let (l, pdf) = match lobe {
                Lobe::Ggx => {
                    let h = sampling::ggx_half_vector(u, alpha);
                    // v = n = z: l = 2 (v.h) h - v
                    let l = [
                        2.0 * h[2] * h[0],
                        2.0 * h[2] * h[1],
                        2.0 * h[2] * h[2] - 1.0,
                    ];
                    (l, sampling::ggx_reflected_pdf(h[2], h[2], alpha))
                }
                Lobe::Charlie => {
                    let l = sampling::charlie_reflected(u, exponent);
                    (l, sampling::charlie_reflected_pdf(l[2], exponent))
                }
            };
            if l[2] <= 0.0 {
                return None;
            }
            let sample_omega = 1.0 / (n as f64 * pdf);
            let fis = if m.filtered {
                0.5 * (sample_omega / texel_omega).log2() as f32
            } else {
                0.0
            };
            // Both lobes: kernel / pdf is n.l up to a constant, which the ratio cancels.
            Some(Tap {
                dir: Vec3::new(l[0] as f32, l[1] as f32, l[2] as f32),
                weight: l[2] as f32,
                lod: (fis + m.lod_bias).max(0.0),
            })
        })
        .collect()
}

/// Orthonormal tangents of unit `n` (Duff et al. 2017).
#[inline]
fn tangents(n: Vec3) -> (Vec3, Vec3) {
    let sign = 1.0f32.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        Vec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}

/// The bright set's exact contribution for one lobe and roughness.
struct BrightTerm<'a> {
    bright: &'a BrightSet,
    lobe: Lobe,
    /// GGX alpha, or the Charlie exponent `m`.
    shape: f32,
    /// The kernel's integral (1 for Charlie, whose kernel comes normalised).
    norm: f32,
    /// Refine a pixel over sub-cells when `d . dir` lies in this range.
    near: (f32, f32),
    split: usize,
    subcells: Vec<(Vec3, f32)>,
    /// Per tile: a lobe centred where `d . tile.dir` is below this sees the tile as one point
    /// (GGX only; -2 where never).
    far: Vec<f32>,
}

/// A GGX lobe centred farther than this many tile radii beyond a tile sees it as one point
/// at its energy centre: the kernel's relative curvature there (its tail falls as angle^-4)
/// leaves an error below ~1e-3 of that tile's (already small) share.
pub const FAR_TILE_RADII: f32 = 40.0;

/// Most sub-cells kept for refining bright pixels next to a lobe (the split is coarsened
/// for very large bright sets).
const MAX_SUBCELLS: usize = 1 << 22;

impl<'a> BrightTerm<'a> {
    fn new(bright: &'a BrightSet, (width, height): (usize, usize), lobe: Lobe, alpha: f64) -> Self {
        let pixel = std::f64::consts::PI / height as f64;
        // The lobe's width (in radians) sets how finely pixels next to it are split.
        let (shape, norm, width_rad, near) = match lobe {
            Lobe::Ggx => {
                let near = 4.0 * (alpha + pixel);
                (
                    alpha,
                    brdf::specular_kernel_norm(alpha),
                    alpha,
                    // Only pixels above the horizon, as GGX with n = v has nothing below it.
                    (near.min(std::f64::consts::PI).cos().max(0.0) as f32, 2.0),
                )
            }
            Lobe::Charlie => {
                // Peaks at n.l = 1 / (m + 1): refine from just below the horizon to well past it.
                let m = brdf::charlie_exponent(alpha);
                let w = 1.0 / (m + 2.0);
                (
                    m,
                    1.0,
                    w,
                    (-2.0 * pixel as f32, (12.0 * w + 2.0 * pixel) as f32),
                )
            }
        };
        let mut split = ((16.0 * pixel / width_rad).ceil() as usize).clamp(1, 8);
        while split > 1 && bright.pixels.len() * split * split > MAX_SUBCELLS {
            split -= 1;
        }
        let far = bright
            .tiles
            .iter()
            .map(|t| match lobe {
                Lobe::Ggx => ((FAR_TILE_RADII + 1.0) * t.radius)
                    .min(std::f32::consts::PI)
                    .cos(),
                Lobe::Charlie => -2.0,
            })
            .collect();
        BrightTerm {
            bright,
            lobe,
            shape: shape as f32,
            norm: norm as f32,
            near,
            split,
            subcells: if split > 1 {
                bright.subcells(width, height, split)
            } else {
                Vec::new()
            },
            far,
        }
    }

    #[inline]
    fn kernel(&self, c: f32) -> f32 {
        match self.lobe {
            Lobe::Ggx => brdf::specular_kernel(c, self.shape),
            Lobe::Charlie => brdf::charlie_kernel(c, self.shape),
        }
    }

    #[inline]
    fn eval(&self, d: Vec3) -> Vec3 {
        let m2 = self.split * self.split;
        let mut sum = Vec3::ZERO;
        for (tile, &far) in self.bright.tiles.iter().zip(&self.far) {
            let c = d.dot(tile.dir);
            if c < far {
                if c > 0.0 {
                    sum += tile.energy * self.kernel(c);
                }
                continue;
            }
            for &k in &tile.pixels {
                let k = k as usize;
                let p = &self.bright.pixels[k];
                let c = d.dot(p.dir);
                let refine = self.split > 1 && c > self.near.0 && c < self.near.1;
                if c <= 0.0 && !refine {
                    continue;
                }
                let k_int = if refine {
                    self.subcells[k * m2..(k + 1) * m2]
                        .iter()
                        .map(|&(dir, omega)| self.kernel(d.dot(dir)) * omega)
                        .sum::<f32>()
                } else {
                    self.kernel(c) * p.solid_angle
                };
                sum += p.radiance * k_int;
            }
        }
        sum / self.norm
    }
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

/// Texels of a level `size` wide whose error is estimated: about 1500 of them, or all.
fn in_estimate_subset(i: usize, size: usize) -> bool {
    let stride = (6 * size * size / 1536).max(1) as u64;
    stride == 1 || sampling_hash(i as u64) % stride == 0
}

fn sampling_hash(x: u64) -> u64 {
    let mut z = x.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z ^ (z >> 31)
}

/// Side of the square tiles of texels filtered one after another.
const TILE: usize = 8;

/// Every texel index of a level `size` wide, tile by tile ([`TILE`] x [`TILE`] within each
/// face): neighbouring texels' lobes read mostly the same source texels, so a tile's reads
/// stay in the nearest cache where a row's would not.
fn tile_order(size: usize) -> Vec<usize> {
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

/// Filters one level with `samples` per texel; returns the level and its estimated
/// relative RMSE.
pub fn filter_level(
    level: (Lobe, usize, f32, u32),
    src: &Sources,
    method: &Method,
    level_key: u64,
) -> (Cube, f64) {
    let (cube, est) = run_level(level, src, method, level_key, false);
    (cube.expect("every texel filtered"), est)
}

/// The estimated relative RMSE [`filter_level`] would report, from the texels of the
/// estimate's subset alone (their mean standing in for the level's): a pilot, ~1.5 % of a
/// large level's work.
pub fn pilot_estimate(
    level: (Lobe, usize, f32, u32),
    src: &Sources,
    method: &Method,
    level_key: u64,
) -> f64 {
    run_level(level, src, method, level_key, true).1
}

fn run_level(
    (lobe, size, roughness, samples): (Lobe, usize, f32, u32),
    src: &Sources,
    method: &Method,
    level_key: u64,
    subset_only: bool,
) -> (Option<Cube>, f64) {
    if copies_skybox(lobe, roughness, samples) {
        let c = src
            .skybox
            .iter()
            .find(|c| c.size == size)
            .cloned()
            .unwrap_or_else(|| src.skybox[0].downsample(size));
        return (Some(c), 0.0);
    }
    let alpha = match lobe {
        Lobe::Ggx => (roughness as f64).powi(2),
        Lobe::Charlie => brdf::charlie_alpha(roughness as f64),
    };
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
    let term = BrightTerm::new(src.bright, src.source, lobe, alpha);
    let texels: Vec<usize> = if subset_only {
        (0..6 * size * size)
            .filter(|&i| in_estimate_subset(i, size))
            .collect()
    } else {
        tile_order(size)
    };
    let per_texel: Vec<(Vec3, Option<DVec3>)> = {
        use rayon::prelude::*;
        texels
            .par_iter()
            .map(|&i| {
                let (face, k) = (i / (size * size), i % (size * size));
                let d = cube::texel_dir(face, size, k % size, k / size);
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
                let diff =
                    in_estimate_subset(i, size).then(|| e - coarse.weighted_mean(src.dim, frame));
                (e.as_vec3() + term.eval(d), diff)
            })
            .collect()
    };
    // Back to index order (the subset is in it already).
    let (texels, per_texel) = if subset_only {
        (texels, per_texel)
    } else {
        let mut ordered = vec![(Vec3::ZERO, None); per_texel.len()];
        for (&i, v) in texels.iter().zip(per_texel) {
            ordered[i] = v;
        }
        ((0..ordered.len()).collect(), ordered)
    };
    let omega = cube::face_solid_angles(size);
    let (mut wsum, mut mean, mut esum, mut var) = (0.0f64, DVec3::ZERO, 0.0f64, DVec3::ZERO);
    for (&i, (v, diff)) in texels.iter().zip(&per_texel) {
        let w = omega[i % (size * size)];
        wsum += w;
        mean += v.as_dvec3() * w;
        if let Some(dd) = diff {
            esum += w;
            var += *dd * *dd * w;
        }
    }
    let (mean, var) = (mean / wsum, var / esum);
    let est = (0..3)
        .map(|c| {
            if mean[c] > 0.0 {
                var[c].sqrt() / mean[c]
            } else {
                0.0
            }
        })
        .fold(0.0, f64::max);
    let cube = (!subset_only).then(|| Cube {
        size,
        data: per_texel.iter().map(|(v, _)| v.to_array()).collect(),
    });
    (cube, est)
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
            let (cube, est) = filter_level(
                (lobe, level.size, level.roughness, level.samples),
                src,
                method,
                k as u64,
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
                    estimated_rel_rmse: est,
                },
            )
        })
        .collect()
}

/// How far below a `--max-error` target the estimate must fall: the estimate is tested to
/// stay within a factor of 2 of the true error, so half the target bounds the truth.
pub const TARGET_SAFETY: f64 = 0.5;

/// Filters one level with the fewest samples (doubling from `start`, at most `max`) whose
/// estimated relative RMSE is at most `target * TARGET_SAFETY`.
pub fn filter_level_to_target(
    lobe: Lobe,
    level: &LevelPlan,
    src: &Sources,
    method: &Method,
    level_key: u64,
    target: f64,
    (start, max): (u32, u32),
) -> (Cube, LevelReport) {
    let copy = copies_skybox(lobe, level.roughness, level.samples);
    let key = (lobe, level.size, level.roughness);
    let mut n = if copy { 0 } else { start.max(2) };
    // Pilots on the estimate's texels find the count; the level is then filtered once (and
    // doubled again in the rare case its own estimate, over the whole level's mean, misses).
    loop {
        // A small level's subset is most of it: filtering it whole costs no more.
        let pilots = 6 * level.size * level.size >= 4 * 1536;
        while pilots
            && !copy
            && n < max
            && pilot_estimate((key.0, key.1, key.2, n), src, method, level_key)
                > target * TARGET_SAFETY
        {
            n = (n * 2).min(max);
        }
        let (cube, est) = filter_level((key.0, key.1, key.2, n), src, method, level_key);
        if est <= target * TARGET_SAFETY || n >= max || copy {
            return (
                cube,
                LevelReport {
                    samples: n,
                    estimated_rel_rmse: est,
                },
            );
        }
        n = (n * 2).min(max);
    }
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
    use super::*;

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
