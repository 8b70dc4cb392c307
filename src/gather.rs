//! Weighted means of trilinear cube lookups over a fixed set of directions rotated into each
//! texel's frame: the inner loop of the prefiltered chains, laid out sixteen taps at a time
//! (structure of arrays) so the direction, face and coordinate arithmetic vectorises, with an
//! AVX2 build of the same code chosen at run time. Both builds perform the same IEEE operations
//! in the same order (no fused multiply-add), so they give the same bits.

use crate::cube::{self, SeamlessChain};
use glam::{DVec3, Vec3, Vec4};

/// Taps per chunk.
pub const LANES: usize = 16;

/// Sixteen taps (two AVX2 registers a field; in a scratch benchmark faster than 8, 12 or 32
/// a chunk): directions in the tangent frame, and for each of the two levels a tap blends,
/// its weight, face width, padded stride and offset in the chain's array.
#[derive(Clone, Copy, Default)]
struct Chunk {
    x: [f32; LANES],
    y: [f32; LANES],
    z: [f32; LANES],
    w: [[f32; LANES]; 2],
    n: [[f32; LANES]; 2],
    stride: [[u32; LANES]; 2],
    offset: [[u32; LANES]; 2],
}

/// A tap set prepared for one chain: the taps that read a single level (bilinear) apart from
/// those that blend two (trilinear), each padded to whole chunks with zero-weight taps.
pub struct Taps {
    bilinear: Vec<Chunk>,
    trilinear: Vec<Chunk>,
    total_weight: f64,
}

/// One tap: a direction in the tangent frame (z along the texel's direction), its weight and
/// its fractional source level.
#[derive(Clone, Copy, Debug)]
pub struct Tap {
    /// Direction in the tangent frame.
    pub dir: Vec3,
    /// Weight in the mean.
    pub weight: f32,
    /// Fractional level of the chain it reads (clamped to the chain).
    pub lod: f32,
}

fn chunks(chain: &SeamlessChain, taps: &[(Tap, usize, f32)], two_levels: bool) -> Vec<Chunk> {
    let last = chain.levels() - 1;
    taps.chunks(LANES)
        .map(|group| {
            let mut c = Chunk::default();
            for j in 0..LANES {
                // Padding taps point along z with no weight and read level 0.
                let (tap, l0, t) = group.get(j).copied().unwrap_or((
                    Tap {
                        dir: Vec3::Z,
                        weight: 0.0,
                        lod: 0.0,
                    },
                    0,
                    0.0,
                ));
                c.x[j] = tap.dir.x;
                c.y[j] = tap.dir.y;
                c.z[j] = tap.dir.z;
                let levels = [l0, if two_levels { (l0 + 1).min(last) } else { l0 }];
                let weights = [tap.weight * (1.0 - t), tap.weight * t];
                for k in 0..2 {
                    let lv = chain.level(levels[k]);
                    c.w[k][j] = weights[k];
                    c.n[k][j] = lv.size as f32;
                    c.stride[k][j] = lv.stride as u32;
                    c.offset[k][j] = lv.offset as u32;
                }
            }
            c
        })
        .collect()
}

impl Taps {
    /// Lays out `taps` for lookups in `chain`.
    pub fn new(chain: &SeamlessChain, taps: &[Tap]) -> Taps {
        let max = (chain.levels() - 1) as f32;
        let (mut one, mut two) = (Vec::new(), Vec::new());
        for tap in taps {
            let lod = tap.lod.clamp(0.0, max);
            let l0 = lod as usize;
            let t = lod - l0 as f32;
            if t > 0.0 {
                two.push((*tap, l0, t));
            } else {
                one.push((*tap, l0, 0.0));
            }
        }
        Taps {
            bilinear: chunks(chain, &one, false),
            trilinear: chunks(chain, &two, true),
            total_weight: taps.iter().map(|t| t.weight as f64).sum(),
        }
    }

    /// `Σ w L(frame · dir) / Σ w` over the taps, for the frame `(t, b, d)` (0 when no weight).
    #[inline]
    pub fn weighted_mean(&self, chain: &SeamlessChain, frame: [Vec3; 3]) -> DVec3 {
        #[cfg(target_arch = "x86_64")]
        if crate::simd::avx2() {
            // SAFETY: the CPU has AVX2 (crate::simd::avx2 checked it).
            return unsafe { self.weighted_mean_avx2(chain, frame) };
        }
        self.weighted_mean_portable(chain, frame)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn weighted_mean_avx2(&self, chain: &SeamlessChain, frame: [Vec3; 3]) -> DVec3 {
        self.weighted_mean_with::<true>(chain, frame)
    }

    fn weighted_mean_portable(&self, chain: &SeamlessChain, frame: [Vec3; 3]) -> DVec3 {
        self.weighted_mean_with::<false>(chain, frame)
    }

    /// The mean, its corner sums in AVX2 registers when `AVX2` (a caller with AVX2 only).
    #[inline(always)]
    fn weighted_mean_with<const AVX2: bool>(
        &self,
        chain: &SeamlessChain,
        frame: [Vec3; 3],
    ) -> DVec3 {
        if self.total_weight <= 0.0 {
            return DVec3::ZERO;
        }
        let texels = chain.texels();
        let mut sum = DVec3::ZERO;
        for c in &self.bilinear {
            sum += chunk_sum::<1, AVX2>(c, texels, frame).truncate().as_dvec3();
        }
        for c in &self.trilinear {
            sum += chunk_sum::<2, AVX2>(c, texels, frame).truncate().as_dvec3();
        }
        sum / self.total_weight
    }
}

/// The weighted sum of one chunk's lookups reading `LEVELS` levels, in f32 (the corner sums
/// in AVX2 registers when `AVX2`, which only a caller with AVX2 may ask for).
#[inline(always)]
fn chunk_sum<const LEVELS: usize, const AVX2: bool>(
    c: &Chunk,
    texels: &[Vec4],
    [t, b, d]: [Vec3; 3],
) -> Vec4 {
    let mut idx = [[0u32; LANES]; 8];
    let mut wt = [[0f32; LANES]; 8];
    for j in 0..LANES {
        let x = t.x * c.x[j] + b.x * c.y[j] + d.x * c.z[j];
        let y = t.y * c.x[j] + b.y * c.y[j] + d.y * c.z[j];
        let z = t.z * c.x[j] + b.z * c.y[j] + d.z * c.z[j];
        let (face, sc, tc) = cube::dir_to_face_lanes(x, y, z);
        for k in 0..LEVELS {
            let n = c.n[k][j];
            let fx = ((sc + 1.0) * 0.5 * n + 0.5).max(0.0).min(n + 0.999);
            let fy = ((tc + 1.0) * 0.5 * n + 0.5).max(0.0).min(n + 0.999);
            // SAFETY: fx, fy are finite and in [0, n + 1) with n < 2^16, so the truncation is
            // exact and in range (the unchecked form vectorises; `as` saturates lane by lane).
            let (x0, y0) = unsafe { (fx.to_int_unchecked::<u32>(), fy.to_int_unchecked::<u32>()) };
            let (ux, uy) = (fx - x0 as f32, fy - y0 as f32);
            let s = c.stride[k][j];
            let base = c.offset[k][j] + (face * s + y0) * s + x0;
            let w = c.w[k][j];
            idx[4 * k][j] = base;
            idx[4 * k + 1][j] = base + 1;
            idx[4 * k + 2][j] = base + s;
            idx[4 * k + 3][j] = base + s + 1;
            wt[4 * k][j] = w * (1.0 - ux) * (1.0 - uy);
            wt[4 * k + 1][j] = w * ux * (1.0 - uy);
            wt[4 * k + 2][j] = w * (1.0 - ux) * uy;
            wt[4 * k + 3][j] = w * ux * uy;
        }
    }
    #[cfg(target_arch = "x86_64")]
    if AVX2 {
        // SAFETY: only the AVX2 build asks for this (see `weighted_mean_avx2`).
        return unsafe { corner_sums_avx2::<LEVELS>(&idx, &wt, texels) };
    }
    // One accumulator per corner, so the additions do not wait on each other.
    let mut acc = [Vec4::ZERO; 8];
    for j in 0..LANES {
        for k in 0..4 * LEVELS {
            let i = idx[k][j] as usize;
            debug_assert!(i < texels.len());
            // SAFETY: x0, y0 <= n and face <= 5, so every corner lies inside its level's
            // padded faces, which the chain's array holds whole.
            acc[k] += unsafe { *texels.get_unchecked(i) } * wt[k][j];
        }
    }
    let quad = |a: &[Vec4]| (a[0] + a[1]) + (a[2] + a[3]);
    if LEVELS == 1 {
        quad(&acc[..4])
    } else {
        quad(&acc[..4]) + quad(&acc[4..])
    }
}

/// [`chunk_sum`]'s corner sums with AVX2: corners `2p` and `2p + 1` of a lookup are
/// neighbours in memory (`base`, `base + 1`), so one 256-bit load reads both and one
/// register holds both accumulators. Each corner's sum takes the same operations in the same
/// order as the portable loop, so the bits are the same.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn corner_sums_avx2<const LEVELS: usize>(
    idx: &[[u32; LANES]; 8],
    wt: &[[f32; LANES]; 8],
    texels: &[Vec4],
) -> Vec4 {
    use std::arch::x86_64::*;
    let ptr = texels.as_ptr() as *const f32;
    let mut acc = [_mm256_setzero_ps(); 4];
    for j in 0..LANES {
        for p in 0..2 * LEVELS {
            let i = idx[2 * p][j] as usize;
            debug_assert!(idx[2 * p + 1][j] as usize == i + 1 && i + 1 < texels.len());
            // SAFETY: corners i and i + 1 lie inside the chain's array (see `chunk_sum`).
            let v = unsafe { _mm256_loadu_ps(ptr.add(4 * i)) };
            let w = _mm256_set_m128(_mm_set1_ps(wt[2 * p + 1][j]), _mm_set1_ps(wt[2 * p][j]));
            acc[p] = _mm256_add_ps(acc[p], _mm256_mul_ps(v, w));
        }
    }
    let corner = |k: usize| {
        let a = acc[k / 2];
        Vec4::from(if k.is_multiple_of(2) {
            _mm256_castps256_ps128(a)
        } else {
            _mm256_extractf128_ps::<1>(a)
        })
    };
    let quad = |k: usize| (corner(k) + corner(k + 1)) + (corner(k + 2) + corner(k + 3));
    if LEVELS == 1 {
        quad(0)
    } else {
        quad(0) + quad(4)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cube::Cube;

    fn chain() -> SeamlessChain {
        let c = Cube::from_fn(16, |f, x, y| {
            [f as f32, x as f32 * 0.1, y as f32 * 0.01 + 1.0]
        });
        SeamlessChain::new(&c.mip_chain())
    }

    #[test]
    fn lane_lookups_equal_the_scalar_trilinear_lookup() {
        let chain = chain();
        let frame = [Vec3::X, Vec3::Y, Vec3::Z];
        for (i, lod) in [0.0f32, 0.3, 1.0, 2.75, 9.0].into_iter().enumerate() {
            for k in 0..40 {
                let a = k as f32 * 0.7 + i as f32;
                let dir = Vec3::new(a.cos(), (a * 1.3).sin(), (a * 0.4).cos() - 0.2).normalize();
                let taps = Taps::new(
                    &chain,
                    &[Tap {
                        dir,
                        weight: 0.5,
                        lod,
                    }],
                );
                let got = taps.weighted_mean(&chain, frame).as_vec3();
                let want = chain.sample(dir, lod);
                assert!(
                    (got - want).abs().max_element() < 1e-5,
                    "{dir} {lod}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn both_builds_give_the_same_bits() {
        let chain = chain();
        let taps: Vec<Tap> = (0..37)
            .map(|k| Tap {
                dir: Vec3::new((k as f32).sin(), (k as f32 * 2.1).cos(), 0.9).normalize(),
                weight: 1.0 + k as f32 * 0.01,
                lod: k as f32 * 0.11,
            })
            .collect();
        let taps = Taps::new(&chain, &taps);
        let frame = [Vec3::Y, Vec3::Z, Vec3::X];
        let a = taps.weighted_mean(&chain, frame);
        let b = taps.weighted_mean_portable(&chain, frame);
        assert_eq!(
            a.to_array().map(f64::to_bits),
            b.to_array().map(f64::to_bits)
        );
    }
}
