//! The bright set: source pixels far above the mean luminance (a sun, a lamp). They are
//! removed from what the samplers read and integrated exactly instead, which is what keeps
//! a 3e4 sun from turning into fireflies or a biased lobe (see docs/estimators.md).

use crate::equirect;
use crate::input::Environment;
use glam::Vec3;

/// Default threshold: a pixel is bright when its luminance exceeds this many times the mean.
pub const DEFAULT_FACTOR: f64 = 30.0;
/// At most this many pixels are treated exactly (the brightest, when more pass the threshold).
pub const DEFAULT_MAX: usize = 4096;

/// Rec. 709 luminance of linear RGB.
#[inline]
pub fn luminance(p: [f32; 3]) -> f64 {
    0.2126 * p[0] as f64 + 0.7152 * p[1] as f64 + 0.0722 * p[2] as f64
}

/// One source pixel integrated exactly.
#[derive(Clone, Debug)]
pub struct BrightPixel {
    /// Column in the source image.
    pub col: usize,
    /// Row in the source image.
    pub row: usize,
    /// Its radiance.
    pub radiance: Vec3,
    /// Direction of its centre.
    pub dir: Vec3,
    /// Its exact solid angle.
    pub solid_angle: f32,
}

/// The bright pixels of an environment and the rule that chose them.
#[derive(Clone, Debug)]
pub struct BrightSet {
    /// Solid-angle-weighted mean luminance of the source.
    pub mean_luminance: f64,
    /// Luminance above which a pixel is bright.
    pub threshold: f64,
    /// The chosen pixels, in source order.
    pub pixels: Vec<BrightPixel>,
    /// `mask[row * width + col]` is true for a bright pixel.
    pub mask: Vec<bool>,
}

impl BrightSet {
    /// Picks the pixels brighter than `factor` times the mean luminance, at most `max` of them.
    pub fn select(env: &Environment, factor: f64, max: usize) -> Self {
        let (w, h) = (env.width, env.height);
        let mean = env.mean();
        let mean_luminance = 0.2126 * mean[0] + 0.7152 * mean[1] + 0.0722 * mean[2];
        let threshold = factor * mean_luminance;
        let mut chosen: Vec<(f64, usize)> = env
            .pixels
            .iter()
            .enumerate()
            .map(|(i, p)| (luminance(*p), i))
            .filter(|&(y, _)| y > threshold && threshold > 0.0)
            .collect();
        if chosen.len() > max {
            chosen.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
            chosen.truncate(max);
            chosen.sort_by_key(|&(_, i)| i);
        }
        let mut mask = vec![false; w * h];
        let pixels = chosen
            .iter()
            .map(|&(_, i)| {
                mask[i] = true;
                let (col, row) = (i % w, i / w);
                BrightPixel {
                    col,
                    row,
                    radiance: Vec3::from_array(env.pixels[i]),
                    dir: equirect::pixel_dir(w, h, col, row).as_vec3(),
                    solid_angle: equirect::pixel_solid_angle(w, h, row) as f32,
                }
            })
            .collect();
        BrightSet {
            mean_luminance,
            threshold,
            pixels,
            mask,
        }
    }

    /// An empty set (nothing is treated exactly).
    pub fn none(env: &Environment) -> Self {
        BrightSet {
            mean_luminance: 0.0,
            threshold: f64::INFINITY,
            pixels: Vec::new(),
            mask: vec![false; env.width * env.height],
        }
    }

    /// Each pixel split into `m x m` sub-cells: `(direction, solid angle)`, `m * m` per pixel.
    pub fn subcells(&self, width: usize, height: usize, m: usize) -> Vec<(Vec3, f32)> {
        (0..self.pixels.len())
            .flat_map(|k| self.subcells_of(k, width, height, m))
            .collect()
    }

    /// Pixel `k` split into `m x m` sub-cells: `(direction, solid angle)`.
    pub fn subcells_of(&self, k: usize, width: usize, height: usize, m: usize) -> Vec<(Vec3, f32)> {
        let p = &self.pixels[k];
        let (t0, t1) = equirect::row_theta(height, p.row);
        let (p0, p1) = equirect::col_phi(width, p.col);
        let mut out = Vec::with_capacity(m * m);
        for a in 0..m {
            let ta = t0 + (t1 - t0) * a as f64 / m as f64;
            let tb = t0 + (t1 - t0) * (a + 1) as f64 / m as f64;
            for b in 0..m {
                let pa = p0 + (p1 - p0) * (b as f64 + 0.5) / m as f64;
                let omega = (p1 - p0) / m as f64 * (ta.cos() - tb.cos());
                out.push((equirect::dir(0.5 * (ta + tb), pa).as_vec3(), omega as f32));
            }
        }
        out
    }
}
