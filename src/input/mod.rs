//! Loading and validating the lat-long environment (.hdr, .exr), and the bad-texel policy:
//! negative values are clamped to 0 and counted; NaN/Inf are refused (first pixel named)
//! unless [`NonFinitePolicy::Replace`] is chosen, which replaces them with 0 and counts them.
//!
//! - this file: decoding, validation and the [`Environment`] itself;
//! - [`rotate`]: the yaw about +Y applied before anything else (`--rotate`).

pub mod rotate;

use crate::cube::Rgb;
use crate::equirect;
use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// Largest accepted image, in pixels (refused before any allocation).
pub const MAX_PIXELS: u64 = 1 << 28;

/// What to do with NaN or infinite input texels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum NonFinitePolicy {
    /// Fail with an error naming the first bad pixel.
    #[default]
    Refuse,
    /// Replace the channel with 0 and count it.
    Replace,
}

/// A lat-long environment in linear RGB, row 0 at the zenith.
#[derive(Clone, Debug)]
pub struct Environment {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `width * height` pixels, row-major.
    pub pixels: Vec<Rgb>,
}

/// What the loader found and changed in the input.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct InputReport {
    /// Channel values below 0 that were clamped to 0.
    pub clamped_negative: u64,
    /// NaN or infinite channel values replaced with 0.
    pub replaced_nonfinite: u64,
    /// Set when the image is not 2:1.
    pub warning: Option<String>,
}

/// The source file's bytes together with the decoded, validated environment.
#[derive(Debug)]
pub struct Loaded {
    /// The validated environment.
    pub env: Environment,
    /// What validation changed.
    pub report: InputReport,
    /// BLAKE3 of the file's bytes, hex (the bytes themselves are dropped once decoded).
    pub blake3: String,
}

impl Environment {
    /// Builds an environment by evaluating `f(direction)` at every pixel centre.
    pub fn from_fn(width: usize, height: usize, f: impl Fn(glam::DVec3) -> Rgb) -> Self {
        let pixels = (0..width * height)
            .map(|i| f(equirect::pixel_dir(width, height, i % width, i / width)))
            .collect();
        Environment {
            width,
            height,
            pixels,
        }
    }

    /// Solid-angle-weighted mean radiance (f64 sums; rows in parallel, added in row order).
    pub fn mean(&self) -> [f64; 3] {
        use rayon::prelude::*;
        let rows: Vec<[f64; 3]> = self
            .pixels
            .par_chunks(self.width)
            .enumerate()
            .map(|(row, px)| {
                let w = equirect::pixel_solid_angle(self.width, self.height, row);
                let mut acc = [0.0f64; 3];
                for p in px {
                    for c in 0..3 {
                        acc[c] += p[c] as f64;
                    }
                }
                acc.map(|a| a * w)
            })
            .collect();
        let mut acc = [0.0f64; 3];
        for r in rows {
            for c in 0..3 {
                acc[c] += r[c];
            }
        }
        acc.map(|a| a / (4.0 * std::f64::consts::PI))
    }

    /// Per-channel minimum and maximum.
    pub fn range(&self) -> ([f32; 3], [f32; 3]) {
        use rayon::prelude::*;
        let fold = |(lo, hi): ([f32; 3], [f32; 3]), p: &[f32; 3]| {
            (
                std::array::from_fn(|c| lo[c].min(p[c])),
                std::array::from_fn(|c| hi[c].max(p[c])),
            )
        };
        let start = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
        self.pixels
            .par_chunks(1 << 16)
            .map(|chunk| chunk.iter().fold(start, fold))
            .collect::<Vec<_>>()
            .into_iter()
            .fold(start, |a, (lo, hi)| fold(fold(a, &lo), &hi))
    }

    /// Applies the bad-texel policy in place; `path` names the file in errors.
    pub fn validate(&mut self, path: &Path, policy: NonFinitePolicy) -> Result<InputReport> {
        use rayon::prelude::*;
        let mut report = InputReport::default();
        const CHUNK: usize = 1 << 16;
        // Per chunk: negatives clamped, non-finite values replaced, and (when refused) the
        // first non-finite value met; chunks run in parallel and are read in order.
        /// Negatives clamped, non-finite replaced, the first non-finite `(index, channel, value)`.
        type Counts = (u64, u64, Option<(usize, usize, f32)>);
        let chunks: Vec<Counts> = self
            .pixels
            .par_chunks_mut(CHUNK)
            .enumerate()
            .map(|(ci, chunk)| {
                let (mut neg, mut bad) = (0u64, 0u64);
                for (j, p) in chunk.iter_mut().enumerate() {
                    for (c, v) in p.iter_mut().enumerate() {
                        if !v.is_finite() {
                            if policy == NonFinitePolicy::Refuse {
                                return (neg, bad, Some((ci * CHUNK + j, c, *v)));
                            }
                            *v = 0.0;
                            bad += 1;
                        } else if *v < 0.0 {
                            *v = 0.0;
                            neg += 1;
                        }
                    }
                }
                (neg, bad, None)
            })
            .collect();
        for (neg, bad, first) in chunks {
            if let Some((i, channel, value)) = first {
                return Err(Error::NonFinite {
                    path: path.to_path_buf(),
                    col: i % self.width,
                    row: i / self.width,
                    channel,
                    value,
                });
            }
            report.clamped_negative += neg;
            report.replaced_nonfinite += bad;
        }
        if self.width != 2 * self.height {
            report.warning = Some(format!(
                "{}: image is {}x{}, not 2:1; it is read as a full lat-long sphere all the same",
                path.display(),
                self.width,
                self.height
            ));
        }
        Ok(report)
    }
}

fn decode_err(path: &Path, reason: impl std::fmt::Display) -> Error {
    Error::Decode {
        path: path.to_path_buf(),
        reason: reason.to_string(),
    }
}

fn check_size(path: &Path, w: u64, h: u64) -> Result<()> {
    if w == 0 || h == 0 {
        return Err(decode_err(path, format!("image has zero size ({w}x{h})")));
    }
    if w.saturating_mul(h) > MAX_PIXELS {
        return Err(decode_err(
            path,
            format!("image is {w}x{h}, more than the {MAX_PIXELS} pixels accepted"),
        ));
    }
    Ok(())
}

/// Reads, decodes and validates an `.hdr` or `.exr` environment (the content decides, not the name).
pub fn load(path: &Path, policy: NonFinitePolicy) -> Result<Loaded> {
    let blake3 = hash_file(path)?;
    load_hashed(path, policy, blake3)
}

fn read_err(path: &Path, source: std::io::Error) -> Error {
    Error::Read {
        path: PathBuf::from(path),
        source,
    }
}

/// BLAKE3 of the file at `path`, hex, read in a stream (never the whole file in memory).
pub fn hash_file(path: &Path) -> Result<String> {
    if path.is_dir() {
        return Err(decode_err(path, "is a directory, not an image"));
    }
    let file = std::fs::File::open(path).map_err(|e| read_err(path, e))?;
    let mut h = blake3::Hasher::new();
    std::io::copy(&mut std::io::BufReader::new(file), &mut h).map_err(|e| read_err(path, e))?;
    Ok(h.finalize().to_hex().to_string())
}

/// [`load`] of a file whose BLAKE3 is already known: decoded from a stream, so the file's
/// bytes and the decoded pixels are never in memory together.
pub fn load_hashed(path: &Path, policy: NonFinitePolicy, blake3: String) -> Result<Loaded> {
    if path.is_dir() {
        return Err(decode_err(path, "is a directory, not an image"));
    }
    let file = std::fs::File::open(path).map_err(|e| read_err(path, e))?;
    let mut env = guarded(path, || {
        decode_unguarded(path, std::io::BufReader::new(file))
    })?;
    let report = env.validate(path, policy)?;
    Ok(Loaded {
        env,
        report,
        blake3,
    })
}

/// Decodes and validates bytes already read from `path`.
pub fn from_bytes(path: &Path, bytes: Vec<u8>, policy: NonFinitePolicy) -> Result<Loaded> {
    let mut env = decode(path, &bytes)?;
    let blake3 = blake3::hash(&bytes).to_hex().to_string();
    drop(bytes);
    let report = env.validate(path, policy)?;
    Ok(Loaded {
        env,
        report,
        blake3,
    })
}

/// Decodes image bytes (no validation); `path` names the file in errors. A decoder that
/// panics on damaged data is caught and reported as a decode error.
pub fn decode(path: &Path, bytes: &[u8]) -> Result<Environment> {
    guarded(path, || decode_unguarded(path, std::io::Cursor::new(bytes)))
}

/// Runs a decoder, turning a panic on damaged data into a decode error.
fn guarded(path: &Path, f: impl FnOnce() -> Result<Environment>) -> Result<Environment> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).unwrap_or_else(|_| {
        Err(decode_err(
            path,
            "damaged image data (the decoder gave up on it)",
        ))
    })
}

fn decode_unguarded<R: std::io::BufRead + std::io::Seek>(
    path: &Path,
    mut r: R,
) -> Result<Environment> {
    let head = r.fill_buf().map_err(|e| read_err(path, e))?;
    if head.is_empty() {
        return Err(decode_err(path, "file is empty"));
    }
    // A signature split across buffer refills cannot happen: the buffer holds >= 4 bytes
    // whenever the file does (BufReader's capacity), and a shorter file matches neither.
    if head.starts_with(&[0x76, 0x2f, 0x31, 0x01]) {
        decode_exr(path, r)
    } else if head.starts_with(b"#?") {
        decode_hdr(path, r)
    } else {
        Err(decode_err(
            path,
            "not a Radiance .hdr or OpenEXR .exr file (unknown signature)",
        ))
    }
}

fn decode_hdr<R: std::io::BufRead>(path: &Path, r: R) -> Result<Environment> {
    use image::ImageDecoder;
    let decoder = image::codecs::hdr::HdrDecoder::new(r)
        .map_err(|e| decode_err(path, format!("bad Radiance header: {e}")))?;
    let (w, h) = decoder.dimensions();
    check_size(path, w as u64, h as u64)?;
    let img = image::DynamicImage::from_decoder(decoder)
        .map_err(|e| decode_err(path, format!("bad Radiance data: {e}")))?
        .into_rgb32f();
    Ok(Environment {
        width: w as usize,
        height: h as usize,
        pixels: img.pixels().map(|p| p.0).collect(),
    })
}

fn decode_exr<R: std::io::BufRead + std::io::Seek>(path: &Path, mut r: R) -> Result<Environment> {
    use exr::prelude::*;
    // Check the header's claimed size before anything is allocated for pixels.
    let start = r.stream_position().map_err(|e| read_err(path, e))?;
    let meta = exr::meta::MetaData::read_from_buffered(&mut r, false)
        .map_err(|e| decode_err(path, format!("bad OpenEXR header: {e}")))?;
    let header = meta
        .headers
        .first()
        .ok_or_else(|| decode_err(path, "OpenEXR file has no image part"))?;
    let size = header.layer_size;
    check_size(path, size.width() as u64, size.height() as u64)?;
    let names: Vec<String> = header
        .channels
        .list
        .iter()
        .map(|c| c.name.to_string())
        .collect();
    for need in ["R", "G", "B"] {
        if !names.iter().any(|n| n == need) {
            return Err(decode_err(
                path,
                format!(
                    "OpenEXR image has no {need} channel (channels: {}); an RGB image is needed",
                    names.join(", ")
                ),
            ));
        }
    }
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .rgb_channels(
            |res: Vec2<usize>, _| Environment {
                width: res.width(),
                height: res.height(),
                pixels: vec![[0.0; 3]; res.width() * res.height()],
            },
            |env: &mut Environment, pos: Vec2<usize>, (r, g, b): (f32, f32, f32)| {
                env.pixels[pos.y() * env.width + pos.x()] = [r, g, b];
            },
        )
        .first_valid_layer()
        .all_attributes()
        .from_buffered({
            r.seek(std::io::SeekFrom::Start(start))
                .map_err(|e| read_err(path, e))?;
            r
        })
        .map_err(|e| decode_err(path, format!("bad OpenEXR data: {e}")))?;
    Ok(image.layer_data.channel_data.pixels)
}
