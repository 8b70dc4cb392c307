//! The GGX prefiltered specular chain (split sum, Karis 2013).
//!
//! Level `k` holds `∫ L(l) D(h) n.l dl / ∫ D(h) n.l dl` with `n = v = d` at roughness `r_k`.
//! The integral is split in two:
//! - the *dim* environment (bright set removed) by filtered importance sampling
//!   (Křivánek & Colbert 2008): GGX-distributed Hammersley samples, each read from the
//!   mip whose texel solid angle matches the sample's, with the ratio estimator
//!   `Σ L n.l / Σ n.l`, which is exact for a constant environment;
//! - the *bright set* exactly: every bright source pixel's kernel integral, over sub-cells
//!   where the lobe is narrow next to the pixel, divided by the kernel's exact normaliser.

use crate::brdf;
use crate::bright::BrightSet;
use crate::cube::{self, Cube, SeamlessChain};
use crate::sampling;
use glam::Vec3;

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

/// One importance sample in the tangent frame, with its weight and source level.
struct Sample {
    dir: Vec3,
    weight: f32,
    lod: f32,
}

/// How samples choose the source level they read.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lookup {
    /// Filtered importance sampling (the level matching the sample's solid angle) or not
    /// (the finest level).
    pub filtered: bool,
    /// Added to the level.
    pub lod_bias: f32,
}

fn samples(n: u32, alpha: f64, source_size: usize, lookup: Lookup) -> Vec<Sample> {
    let texel_omega = 4.0 * std::f64::consts::PI / (6.0 * (source_size * source_size) as f64);
    (0..n)
        .filter_map(|i| {
            let h = sampling::ggx_half_vector(sampling::hammersley(i, n), alpha);
            // v = n = z: l = 2 (v.h) h - v
            let l = [
                2.0 * h[2] * h[0],
                2.0 * h[2] * h[1],
                2.0 * h[2] * h[2] - 1.0,
            ];
            if l[2] <= 0.0 {
                return None;
            }
            let pdf = sampling::ggx_reflected_pdf(h[2], h[2], alpha);
            let sample_omega = 1.0 / (n as f64 * pdf);
            let fis = if lookup.filtered {
                0.5 * (sample_omega / texel_omega).log2() as f32
            } else {
                0.0
            };
            let lod = fis + lookup.lod_bias;
            Some(Sample {
                dir: Vec3::new(l[0] as f32, l[1] as f32, l[2] as f32),
                weight: l[2] as f32,
                lod: lod.max(0.0),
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

/// The bright set's exact contribution for one roughness.
struct BrightTerm<'a> {
    bright: &'a BrightSet,
    alpha: f32,
    norm: f32,
    /// Refine a pixel over sub-cells when `d . dir` exceeds this.
    near_cos: f32,
    split: usize,
    subcells: Vec<(Vec3, f32)>,
}

impl<'a> BrightTerm<'a> {
    fn new(bright: &'a BrightSet, width: usize, height: usize, alpha: f64) -> Self {
        let pixel = std::f64::consts::PI / height as f64;
        let split = ((16.0 * pixel / alpha).ceil() as usize).clamp(1, 8);
        let near = 4.0 * (alpha + pixel);
        BrightTerm {
            bright,
            alpha: alpha as f32,
            norm: brdf::specular_kernel_norm(alpha) as f32,
            near_cos: near.min(std::f64::consts::PI).cos() as f32,
            split,
            subcells: if split > 1 {
                bright.subcells(width, height, split)
            } else {
                Vec::new()
            },
        }
    }

    #[inline]
    fn eval(&self, d: Vec3) -> Vec3 {
        let m2 = self.split * self.split;
        let mut sum = Vec3::ZERO;
        for (k, p) in self.bright.pixels.iter().enumerate() {
            let c = d.dot(p.dir);
            if c <= 0.0 {
                continue;
            }
            let k_int = if self.split > 1 && c > self.near_cos {
                self.subcells[k * m2..(k + 1) * m2]
                    .iter()
                    .map(|&(dir, omega)| brdf::specular_kernel(d.dot(dir), self.alpha) * omega)
                    .sum::<f32>()
            } else {
                brdf::specular_kernel(c, self.alpha) * p.solid_angle
            };
            sum += p.radiance * k_int;
        }
        sum / self.norm
    }
}

/// Filters every level of `plan`; `skybox` is the resampled chain (level 0 and r = 0 levels
/// are copied from it), `dim` the lookup chain without the bright set.
#[allow(clippy::too_many_arguments)]
pub fn prefilter(
    plan: &[LevelPlan],
    skybox: &[Cube],
    dim: &SeamlessChain,
    bright: &BrightSet,
    source: (usize, usize),
    lookup: Lookup,
) -> Vec<Cube> {
    plan.iter()
        .map(|level| {
            let alpha = (level.roughness as f64).powi(2);
            if level.roughness <= 0.0 || level.samples == 0 {
                return skybox
                    .iter()
                    .find(|c| c.size == level.size)
                    .cloned()
                    .unwrap_or_else(|| skybox[0].downsample(level.size));
            }
            let set = samples(level.samples, alpha, dim.base_size(), lookup);
            let wsum: f64 = set.iter().map(|s| s.weight as f64).sum();
            let term = BrightTerm::new(bright, source.0, source.1, alpha);
            Cube::from_fn(level.size, |face, col, row| {
                let d = cube::texel_dir(face, level.size, col, row);
                let (t, b) = tangents(d);
                let mut acc = glam::DVec3::ZERO;
                for s in &set {
                    let l = t * s.dir.x + b * s.dir.y + d * s.dir.z;
                    acc += (dim.sample(l, s.lod) * s.weight).as_dvec3();
                }
                let v = (acc / wsum).as_vec3() + term.eval(d);
                v.to_array()
            })
        })
        .collect()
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
