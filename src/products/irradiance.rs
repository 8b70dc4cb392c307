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
        for p in &bright.pixels {
            let c = d.dot(p.dir);
            if c > 0.0 {
                e += p.radiance * (c * p.solid_angle * inv_pi);
            }
        }
        e.to_array()
    })
}
