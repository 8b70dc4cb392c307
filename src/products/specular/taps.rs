//! The taps of a level's importance sampling: a lobe's low-discrepancy directions with
//! their weights and source mip ([`sample_set`]), and the tangent frame they are turned into.

use super::*;
use crate::brdf::{self, Lobe};
use crate::gather::Tap;
use crate::sampling;
use glam::Vec3;

/// Samples `range` of an `n`-point set for `lobe` at `alpha`, the set shifted by `shift`;
/// each sample's solid angle is that of one of `n` samples.
pub(super) fn sample_set(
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
pub(super) fn tangents(n: Vec3) -> (Vec3, Vec3) {
    let sign = 1.0f32.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        Vec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}
