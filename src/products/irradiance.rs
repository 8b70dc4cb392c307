//! The irradiance cube `(1/pi) ∫ L(l) max(d.l, 0) dl`, by direct convolution: a sum over
//! every texel of a small level of the dim chain (normalised by the same sum of the cosine,
//! so a constant environment comes back exactly), plus the bright set integrated per pixel.

use crate::bright::BrightSet;
use crate::cube::{self, Cube, FACES};
use glam::Vec3;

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
    Cube::from_fn(size, |face, col, row| {
        let d = cube::texel_dir(face, size, col, row);
        let (mut acc, mut wsum) = (glam::DVec3::ZERO, 0.0f64);
        for &(dir, om, rad) in &texels {
            let c = d.dot(dir);
            if c > 0.0 {
                let w = (c * om) as f64;
                acc += rad.as_dvec3() * w;
                wsum += w;
            }
        }
        let mut e = (acc / wsum).as_vec3();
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
    })
}
