//! The irradiance cube `(1/pi) ∫ L(l) max(d.l, 0) dl`, by direct convolution: a sum over
//! every texel of a small level of the dim chain (normalised by the same sum of the cosine,
//! so a constant environment comes back exactly), plus the bright set integrated per pixel.

use crate::bright::BrightSet;
use crate::cube::{self, Cube, FACES};
use glam::Vec3;

/// Output texels whose sums over the dim level run side by side.
const GROUP: usize = 8;

/// Default face width of the dim-chain level the convolution sums over.
pub const SOURCE_SIZE: usize = 16;

/// Convolves the level of `dim_chain` (finest first) `source_size` wide (or the finest below
/// it) and `bright` into an irradiance cube `size` wide.
pub fn convolve(size: usize, source_size: usize, dim_chain: &[Cube], bright: &BrightSet) -> Cube {
    let src = dim_chain
        .iter()
        .find(|c| c.size <= source_size)
        .unwrap_or(&dim_chain[dim_chain.len() - 1]);
    let n = src.size;
    let omega = cube::face_solid_angles(n);
    // (direction, solid angle, radiance) of every source texel.
    let texels: Vec<(Vec3, f32, Vec3)> = (0..FACES * n * n)
        .map(|i| {
            let (face, k) = (i / (n * n), i % (n * n));
            (
                cube::texel_dir(face, n, k % n, k / n),
                omega[k] as f32,
                Vec3::from_array(src.data[i]),
            )
        })
        .collect();
    let inv_pi = std::f32::consts::FRAC_1_PI;
    // A tile wholly above a texel's horizon gives `moment . d / pi` exactly (the cosine is
    // linear there); one wholly below gives nothing; the rest go pixel by pixel.
    // Per tile: (sin, cos) of its radius.
    let tiles: Vec<_> = bright
        .tiles
        .iter()
        .map(|t| (t, t.radius.min(std::f32::consts::PI).sin_cos()))
        .collect();
    // `e` (a texel's dim part) plus the bright set's, at direction `d`.
    let with_bright = |d: Vec3, mut e: Vec3| {
        for &(t, (sin_r, cos_r)) in &tiles {
            let c = d.dot(t.dir).clamp(-1.0, 1.0);
            // cos of the angle from d to the tile's farthest and nearest points.
            let s_theta = (1.0 - c * c).max(0.0).sqrt();
            let lowest = c * cos_r - s_theta * sin_r; // cos(angle + radius)
            let highest = c * cos_r + s_theta * sin_r; // cos(angle - radius), radius < angle
            if lowest > 0.0 {
                e += Vec3::new(t.moment[0].dot(d), t.moment[1].dot(d), t.moment[2].dot(d)) * inv_pi;
            } else if highest < 0.0 && c < cos_r {
                continue;
            } else {
                for &k in &t.pixels {
                    let p = &bright.pixels[k as usize];
                    let c = d.dot(p.dir);
                    if c > 0.0 {
                        e += p.radiance * (c * p.solid_angle * inv_pi);
                    }
                }
            }
        }
        e.to_array()
    };
    // The sums over the dim level for `GROUP` texels at once: each texel's sums take the
    // same additions in the same order as one texel alone (a texel below a source texel's
    // horizon adds +0, which leaves its non-negative sums as they are), but the groups'
    // independent additions overlap instead of waiting on one another.
    let texel_dir = |i: usize| {
        let (face, rem) = (i / (size * size), i % (size * size));
        cube::texel_dir(face, size, rem % size, rem / size)
    };
    let total = FACES * size * size;
    use rayon::prelude::*;
    let groups: Vec<[cube::Rgb; GROUP]> = (0..total.div_ceil(GROUP))
        .into_par_iter()
        .map(|g| {
            let ds: [Vec3; GROUP] =
                std::array::from_fn(|j| texel_dir((g * GROUP + j).min(total - 1)));
            let (mut acc, mut wsum) = ([[0.0f64; 3]; GROUP], [0.0f64; GROUP]);
            for &(dir, om, rad) in &texels {
                let c: [f32; GROUP] = std::array::from_fn(|j| ds[j].dot(dir));
                // Below every texel's horizon it would add +0 to each sum: skipped.
                if c.iter().all(|&c| c <= 0.0) {
                    continue;
                }
                let r = rad.as_dvec3();
                for j in 0..GROUP {
                    let c = c[j];
                    let w = if c > 0.0 { (c * om) as f64 } else { 0.0 };
                    acc[j][0] += r.x * w;
                    acc[j][1] += r.y * w;
                    acc[j][2] += r.z * w;
                    wsum[j] += w;
                }
            }
            std::array::from_fn(|j| {
                let dim = (glam::DVec3::from_array(acc[j]) / wsum[j]).as_vec3();
                with_bright(ds[j], dim)
            })
        })
        .collect();
    Cube {
        size,
        data: groups.into_iter().flatten().take(total).collect(),
    }
}
