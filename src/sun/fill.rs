//! The sun's pixels replaced by the sky around them.
//!
//! The ring is every pixel that is not bright (at most the threshold) within two pixel
//! heights of the region's farthest pixel from its centre. Each region pixel takes the
//! ring's radiance weighted by solid angle over squared angular distance (so the fill
//! follows a gradient across the disc and shows no hole), never more than the pixel's own
//! radiance per channel: the fill invents no energy, and what is taken away, `S = L - fill`,
//! is never negative. `L = (L - S) + S` holds pixel by pixel, so the irradiance and specular
//! integrals of the original equal those of the filled environment plus those of `S`.

use super::find::{equivalent_radius, weighted_centre, Found};
use super::Sun;
use crate::bright::luminance;
use crate::cube::Rgb;
use crate::equirect;
use crate::input::Environment;
use glam::DVec3;
use rayon::prelude::*;
use std::f64::consts::PI;

/// At most this many ring pixels feed the fill.
const MAX_RING: usize = 1024;

/// The environment with the region filled, and what was taken from each region pixel.
pub struct Filled {
    /// The environment without the sun.
    pub env: Environment,
    /// `(pixel index, S)` for every region pixel, in pixel order.
    pub removed: Vec<(usize, [f64; 3])>,
}

/// Fills `found`'s region of `env` from the ring around it.
pub fn fill(env: &Environment, found: &Found) -> Filled {
    let (w, h) = (env.width, env.height);
    let region = &found.region;
    let dir = |i: usize| equirect::pixel_dir(w, h, i % w, i / w);
    let c = region.centre;
    let reach = region
        .pixels
        .iter()
        .map(|&i| c.dot(dir(i)).clamp(-1.0, 1.0).acos())
        .fold(0.0f64, f64::max)
        + 2.0 * PI / h as f64;
    let in_region = |i: usize| region.pixels.binary_search(&i).is_ok();
    // Rows the ring can reach: polar angles within `reach` of the centre's.
    let theta_c = c.y.clamp(-1.0, 1.0).acos();
    let row_of = |t: f64| ((t / PI * h as f64).floor().max(0.0) as usize).min(h - 1);
    let (r0, r1) = (row_of(theta_c - reach), row_of((theta_c + reach).min(PI)));
    let cos_reach = reach.min(PI).cos();
    let ring: Vec<(DVec3, f64, Rgb)> = (r0..=r1)
        .flat_map(|row| (0..w).map(move |col| row * w + col))
        .filter(|&i| {
            c.dot(dir(i)) >= cos_reach
                && !in_region(i)
                && luminance(env.pixels[i]) <= found.threshold
        })
        .map(|i| {
            (
                dir(i),
                equirect::pixel_solid_angle(w, h, i / w),
                env.pixels[i],
            )
        })
        .collect();
    // A huge ring (a sun at a pole of a very large input) is thinned to every k-th pixel,
    // each standing for k: the fill is a smooth blend, and its cost stays bounded.
    let stride = ring.len().div_ceil(MAX_RING).max(1);
    let ring: Vec<(DVec3, f64, Rgb)> = ring
        .into_iter()
        .step_by(stride)
        .map(|(d, om, l)| (d, om * stride as f64, l))
        .collect();
    let softening = (PI / h as f64).powi(2);
    let removed: Vec<(usize, [f64; 3])> = region
        .pixels
        .par_iter()
        .map(|&i| {
            let d = dir(i);
            let (mut acc, mut wsum) = ([0.0f64; 3], 0.0f64);
            for (rd, om, l) in &ring {
                let psi = d.dot(*rd).clamp(-1.0, 1.0).acos();
                let wt = om / (psi * psi + softening);
                for k in 0..3 {
                    acc[k] += wt * l[k] as f64;
                }
                wsum += wt;
            }
            let l = env.pixels[i];
            let s: [f64; 3] = std::array::from_fn(|k| {
                let f = if wsum > 0.0 { acc[k] / wsum } else { 0.0 };
                let f = f.min(l[k] as f64).max(0.0);
                l[k] as f64 - f
            });
            (i, s)
        })
        .collect();
    let mut out = env.clone();
    for &(i, s) in &removed {
        let l = &mut out.pixels[i];
        for k in 0..3 {
            // The fill, rounded to f32; S is what the original holds above it.
            l[k] = (l[k] as f64 - s[k]).max(0.0) as f32;
        }
    }
    Filled { env: out, removed }
}

impl Filled {
    /// The description of what was removed (`direction`: the user's, when given).
    pub fn describe(&self, env: &Environment, found: &Found, direction: Option<DVec3>) -> Sun {
        let (w, h) = (env.width, env.height);
        let omega = |i: usize| equirect::pixel_solid_angle(w, h, i / w);
        // Each removed pixel weighted by the luminance energy it gave up.
        let weighted: Vec<(usize, f64)> = self
            .removed
            .iter()
            .map(|&(i, s)| {
                (
                    i,
                    (0.2126 * s[0] + 0.7152 * s[1] + 0.0722 * s[2]) * omega(i),
                )
            })
            .collect();
        let (centre, lum_energy) = weighted_centre(w, h, &weighted);
        let d = direction.map_or(centre, |d| d.normalize());
        let radius = equivalent_radius(w, h, &weighted, d).max(super::light::MIN_RADIUS);
        let (mut energy, mut irradiance) = ([0.0f64; 3], [0.0f64; 3]);
        for &(i, s) in &self.removed {
            let cos = d.dot(equirect::pixel_dir(w, h, i % w, i / w)).max(0.0);
            for k in 0..3 {
                energy[k] += s[k] * omega(i);
                irradiance[k] += s[k] * omega(i) * cos;
            }
        }
        let disc = PI * radius.sin().powi(2);
        Sun {
            chosen_by: found.chosen_by.clone(),
            direction: d.to_array(),
            azimuth_deg: d.z.atan2(d.x).to_degrees(),
            elevation_deg: d.y.clamp(-1.0, 1.0).asin().to_degrees(),
            angular_radius_deg: radius.to_degrees(),
            solid_angle_sr: 2.0 * PI * (1.0 - radius.cos()),
            irradiance,
            mean_radiance: irradiance.map(|e| e / disc),
            pixels: self.removed.len(),
            removed: false,
            energy,
            energy_share: lum_energy / found.total_energy.max(f64::MIN_POSITIVE),
            next_region_share: found.next_energy / found.total_energy.max(f64::MIN_POSITIVE),
        }
    }
}
