//! What every engine's render check shares: decoding the page's float images, per-sphere
//! sums, PNGs of the renders, and the source as an `.hdr`.

use base64::Engine as _;
use std::path::Path;

/// A page's base64 little-endian float32 RGBA image.
pub(super) fn floats(b64: &serde_json::Value) -> Result<Vec<[f32; 4]>, String> {
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(b64.as_str().ok_or("an image is not a string")?)
        .map_err(|e| format!("base64: {e}"))?;
    Ok(bytes
        .chunks_exact(16)
        .map(|c| {
            std::array::from_fn(|k| {
                f32::from_le_bytes([c[4 * k], c[4 * k + 1], c[4 * k + 2], c[4 * k + 3]])
            })
        })
        .collect())
}

/// Per-pixel luminances of one render beside another, summed per sphere.
#[derive(Clone, Copy, Default)]
pub(super) struct Sums {
    got: f64,
    want: f64,
    diff2: f64,
    count: usize,
}

impl Sums {
    pub(super) fn add(&mut self, got: f64, want: f64) {
        self.got += got;
        self.want += want;
        self.diff2 += (got - want) * (got - want);
        self.count += 1;
    }
    pub(super) fn mean(&self) -> (f64, f64) {
        let c = self.count.max(1) as f64;
        (self.got / c, self.want / c)
    }
    /// The relative error of the mean, and the relative RMS per pixel.
    pub(super) fn errors(&self) -> (f64, f64) {
        let (g, w) = self.mean();
        let c = self.count.max(1) as f64;
        (
            (g - w) / w.max(1e-12),
            (self.diff2 / c).sqrt() / w.max(1e-12),
        )
    }
}

pub(super) fn lum(c: [f32; 3]) -> f64 {
    iblbake::bright::luminance(c)
}

/// Writes renders one above the other, `4x / (1 + 4x)` per channel then sRGB.
pub(super) fn save_png(
    w: usize,
    h: usize,
    images: &[&[[f32; 3]]],
    path: &Path,
) -> Result<(), String> {
    let mut out = image::RgbImage::new(w as u32, (images.len() * h) as u32);
    let tone = |v: f32| {
        let v = (v * 4.0 / (1.0 + v * 4.0)).clamp(0.0, 1.0);
        let s = if v <= 0.0031308 {
            12.92 * v
        } else {
            1.055 * v.powf(1.0 / 2.4) - 0.055
        };
        (255.0 * s).round() as u8
    };
    for (k, img) in images.iter().enumerate() {
        for y in 0..h {
            for x in 0..w {
                // Render targets are read bottom row first.
                let c = img[(h - 1 - y) * w + x];
                out.put_pixel(x as u32, (k * h + y) as u32, image::Rgb(c.map(tone)));
            }
        }
    }
    out.save(path)
        .map_err(|e| format!("{}: {e}", path.display()))
}

/// Writes `env` as a Radiance `.hdr`.
pub(super) fn write_hdr(env: &iblbake::Environment, path: &Path) -> Result<(), String> {
    let px: Vec<image::Rgb<f32>> = env.pixels.iter().map(|p| image::Rgb(*p)).collect();
    let f = std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
    image::codecs::hdr::HdrEncoder::new(std::io::BufWriter::new(f))
        .encode(&px, env.width, env.height)
        .map_err(|e| format!("{}: {e}", path.display()))
}

/// The median of `v`.
pub(super) fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(0.0)
}
