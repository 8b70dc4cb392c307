//! What every engine's render check shares: decoding the page's float images, per-sphere
//! sums, PNGs of the renders, and the source as an `.hdr`.

use base64::Engine as _;
use rayon::prelude::*;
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

/// Pixels per sphere cell of both pages.
pub(super) const CELL: usize = 64;
/// Spheres a row: roughness `0, 0.1, .., 1`.
pub(super) const COLUMNS: usize = 11;
/// Sphere centres' spacing in world units (the pages' `SPACING`).
pub(super) const SPACING: f32 = 2.5;

/// The grid both pages lay out: `rows` x [`COLUMNS`] unit spheres centred at
/// `(col SPACING, -row SPACING, 0)`, [`CELL`] pixels a cell, seen by an orthographic camera
/// centred on the grid (render targets are read bottom row first, so y grows upwards).
#[derive(Clone, Copy)]
pub(super) struct Grid {
    pub(super) rows: usize,
}

impl Grid {
    /// The sphere (row, column) whose cell holds world point `(x, y)`.
    pub(super) fn sphere_of(&self, x: f32, y: f32) -> Option<(usize, usize)> {
        let col = (x / SPACING).round();
        let row = (-y / SPACING).round();
        ((0.0..COLUMNS as f32).contains(&col) && (0.0..self.rows as f32).contains(&row))
            .then_some((row as usize, col as usize))
    }

    /// Where pixel `(0, 0)`'s corner lies in the world (x, y) in a `w x h` image, and a
    /// pixel's width in world units.
    pub(super) fn origin(&self, w: usize, h: usize) -> (f32, f32, f32) {
        let px = SPACING / CELL as f32;
        let (cx, cy) = (
            (COLUMNS - 1) as f32 * SPACING / 2.0,
            -((self.rows - 1) as f32) * SPACING / 2.0,
        );
        (cx - w as f32 * px / 2.0, cy - h as f32 * px / 2.0, px)
    }

    /// Per sphere: the mean luminance over its cell of a `w x h` image (a supersampled render
    /// box-averaged back).
    pub(super) fn cell_means(&self, w: usize, h: usize, img: &[[f32; 4]]) -> Vec<f64> {
        let mut out = vec![0.0; self.rows * COLUMNS];
        let (x0, y0, px) = self.origin(w, h);
        for (i, c) in img.iter().enumerate() {
            let (x, y) = ((i % w) as f32 + 0.5, (i / w) as f32 + 0.5);
            if let Some((row, col)) = self.sphere_of(x0 + x * px, y0 + y * px) {
                out[row * COLUMNS + col] += lum([c[0], c[1], c[2]]);
            }
        }
        out
    }

    /// Per sphere: the mean over its cell of a `w x h` image of `ss x ss` sub-pixels a pixel,
    /// each sub-pixel on the analytic sphere given to `at(row, col, (dx, dy), part, parts)` as
    /// its offset from the sphere's centre (`dx^2 + dy^2 < 1`; 0 off the sphere) with its
    /// share of a quadrature.
    pub(super) fn supersampled_means(
        &self,
        (w, h): (usize, usize),
        ss: usize,
        at: impl Fn(usize, usize, (f32, f32), usize, usize) -> f64 + Sync,
    ) -> Vec<f64> {
        let (x0, y0, px) = self.origin(w, h);
        let subs = ss * ss;
        let sums: Vec<(usize, f64)> = (0..w * h * subs)
            .into_par_iter()
            .filter_map(|q| {
                let (i, s) = (q / subs, q % subs);
                let (x, y) = ((i % w) as f32, (i / w) as f32);
                let wx = x0 + (x + ((s % ss) as f32 + 0.5) / ss as f32) * px;
                let wy = y0 + (y + ((s / ss) as f32 + 0.5) / ss as f32) * px;
                let (row, col) = self.sphere_of(wx, wy)?;
                let (dx, dy) = (wx - col as f32 * SPACING, wy + row as f32 * SPACING);
                if dx * dx + dy * dy >= 1.0 {
                    return Some((row * COLUMNS + col, 0.0));
                }
                Some((row * COLUMNS + col, at(row, col, (dx, dy), s, subs)))
            })
            .collect();
        let mut out = vec![0.0; self.rows * COLUMNS];
        for (k, v) in sums {
            out[k] += v / subs as f64;
        }
        out
    }
}

/// What a render page hands back in `#out`: its size, its eye, and its float images.
pub(super) struct Page {
    pub(super) width: usize,
    pub(super) height: usize,
    pub(super) eye: glam::Vec3,
    json: serde_json::Value,
}

impl Page {
    /// The page `#out` in Chromium's dumped DOM; an error names `engine`'s render of `tag`
    /// and ends with the end of what the page wrote (its error and the console's last lines).
    pub(super) fn read(dom: &[u8], engine: &str, tag: &str) -> Result<Page, String> {
        let dom = String::from_utf8_lossy(dom);
        let text = dom
            .split("<pre id=\"out\">")
            .nth(1)
            .and_then(|s| s.split("</pre>").next())
            .ok_or("the render page wrote no #out")?;
        if !text.starts_with('{') {
            let tail: Vec<char> = text.chars().rev().take(1500).collect();
            return Err(format!(
                "{engine}'s render of {tag} failed: {}",
                tail.into_iter().rev().collect::<String>()
            ));
        }
        let json: serde_json::Value = serde_json::from_str(text).map_err(|e| e.to_string())?;
        let e = |k: usize| json["eye"][k].as_f64().unwrap_or(0.0) as f32;
        Ok(Page {
            width: json["width"].as_u64().unwrap_or(0) as usize,
            height: json["height"].as_u64().unwrap_or(0) as usize,
            eye: glam::Vec3::new(e(0), e(1), e(2)),
            json,
        })
    }

    /// The image `name`, `width x height` RGBA floats, or an error naming what is wrong.
    pub(super) fn image(&self, name: &str) -> Result<Vec<[f32; 4]>, String> {
        let img = floats(&self.json["images"][name])?;
        if self.width * self.height == 0 || img.len() != self.width * self.height {
            return Err(format!("the page's image {name} has the wrong size"));
        }
        Ok(img)
    }
}
