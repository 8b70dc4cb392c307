//! Loading and validating the environment, and the bad-texel policy: negative values are
//! clamped to 0 and counted; NaN/Inf are refused (first pixel named) unless
//! [`NonFinitePolicy::Replace`] is chosen, which replaces them with 0 and counts them.
//! Files are told apart by content (EXR, Radiance HDR, PNG, JPEG, KTX2, DDS), layouts by
//! shape; every cube input becomes the lat-long [`Environment`] the pipeline reads.
//!
//! - this file: decoding, validation and the [`Environment`] itself;
//! - [`layout`]: lat-long, crosses and strips, and cubes to lat-long;
//! - [`faces`]: six face files (a directory or a `{face}` pattern);
//! - [`containers`]: KTX2 and DDS cubes;
//! - [`ldr`]: PNG and JPEG (sRGB) inputs;
//! - [`rotate`]: the yaw about +Y applied before anything else (`--rotate`).

pub mod containers;
pub mod faces;
pub mod layout;
pub mod ldr;
pub mod rotate;

pub use layout::InputLayout;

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
    /// Set when the image is not 2:1, or is LDR.
    pub warning: Option<String>,
    /// The layout read: lat-long, a cross, a strip, six faces, a KTX2 or DDS cube.
    pub layout: String,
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
    /// The cube itself, when the input was one (a cross, strip, six faces, a KTX2 or DDS
    /// cube): the skybox is resampled from its texels, not from the lat-long.
    pub cube: Option<crate::cube::Cube>,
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
                        } else if *v > crate::limits::MAX_INPUT_VALUE {
                            return (neg, bad, Some((ci * CHUNK + j, c, *v)));
                        }
                    }
                }
                (neg, bad, None)
            })
            .collect();
        for (neg, bad, first) in chunks {
            if let Some((i, channel, value)) = first.filter(|f| f.2.is_finite()) {
                return Err(decode_err(
                    path,
                    format!(
                        "value {value:e} at pixel (col {}, row {}), channel {channel}, is above {:e}, the most iblbake integrates without overflow; scale the input down (--exposure -N)",
                        i % self.width,
                        i / self.width,
                        crate::limits::MAX_INPUT_VALUE
                    ),
                ));
            }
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
    // Decoded as f32 RGB, with the decoder's own buffer beside it (the EXR path peaks at 1.4x).
    crate::limits::check_memory(
        &format!("a {w}x{h} image"),
        crate::limits::product(&[w, h, 12 * 3 / 2]),
    )
    .map_err(|r| decode_err(path, r))?;
    Ok(())
}

/// Reads, decodes and validates an environment (the content and shape decide, not the name).
pub fn load(path: &Path, policy: NonFinitePolicy) -> Result<Loaded> {
    let blake3 = hash_input(path)?;
    load_hashed(path, policy, InputLayout::Auto, blake3)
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

/// The files the input `path` names: itself, or six face files (none that do not resolve).
pub fn input_files(path: &Path) -> Vec<PathBuf> {
    if faces::is_faces(path) {
        faces::resolve(path).map(Vec::from).unwrap_or_default()
    } else {
        vec![path.to_path_buf()]
    }
}

/// BLAKE3 of the input `path` names: the file's, or for six face files the BLAKE3 of their
/// six hashes in face order.
pub fn hash_input(path: &Path) -> Result<String> {
    if !faces::is_faces(path) {
        return hash_file(path);
    }
    let files = faces::resolve(path).map_err(|r| decode_err(path, r))?;
    let mut h = blake3::Hasher::new();
    for f in &files {
        h.update(hash_file(f)?.as_bytes());
    }
    Ok(h.finalize().to_hex().to_string())
}

/// [`load`] of an input whose BLAKE3 is already known, read with `layout`: decoded from a
/// stream, so the file's bytes and the decoded pixels are never in memory together (KTX2 and
/// DDS cubes are read whole).
pub fn load_hashed(
    path: &Path,
    policy: NonFinitePolicy,
    layout: InputLayout,
    blake3: String,
) -> Result<Loaded> {
    let (mut env, what, ldr, cube) = if faces::is_faces(path) {
        if layout != InputLayout::Auto {
            return Err(decode_err(
                path,
                "names six face files; --input-layout applies to one image",
            ));
        }
        load_faces(path)?
    } else {
        if path.is_dir() {
            return Err(decode_err(path, "is a directory, not an image"));
        }
        let file = std::fs::File::open(path).map_err(|e| read_err(path, e))?;
        let decoded = guarded(path, || {
            decode_unguarded(path, std::io::BufReader::new(file))
        })?;
        lay_out(path, decoded, layout)?
    };
    let mut report = env.validate(path, policy)?;
    let cube = cube.map(|c| clean_cube(path, c)).transpose()?;
    if what != "lat-long" {
        // The lat-long was made from a cube: its shape is right by construction.
        report.warning = None;
    }
    if ldr {
        report.warning = Some(ldr::warning(path));
    }
    report.layout = if what == "lat-long" {
        format!("lat-long {}x{}", env.width, env.height)
    } else {
        format!(
            "{what}, resampled to a {}x{} lat-long (area-weighted, {}x{} sub-cells a pixel)",
            env.width,
            env.height,
            layout::SUBCELLS,
            layout::SUBCELLS
        )
    };
    env.pixels.shrink_to_fit();
    Ok(Loaded {
        env,
        report,
        blake3,
        cube,
    })
}

/// A cube input after its lat-long passed the bad-texel policy: the texels that reached it
/// replaced as validation does (non-finite and negative values by 0), and a value above
/// [`crate::limits::MAX_INPUT_VALUE`] refused.
fn clean_cube(path: &Path, mut c: crate::cube::Cube) -> Result<crate::cube::Cube> {
    let limit = crate::limits::MAX_INPUT_VALUE;
    for (i, p) in c.data.iter_mut().enumerate() {
        for v in p.iter_mut() {
            if !v.is_finite() || *v < 0.0 {
                *v = 0.0;
            } else if *v > limit {
                let n = c.size;
                return Err(decode_err(
                    path,
                    format!(
                        "value {v:e} at face {} texel (col {}, row {}) is above {limit:e}, the most iblbake integrates without overflow; scale the input down (--exposure -N)",
                        i / (n * n),
                        i % n,
                        (i / n) % n
                    ),
                ));
            }
        }
    }
    Ok(c)
}

/// A decoded file before its layout is read.
enum Decoded {
    /// An image; `true` when it is LDR (sRGB-decoded).
    Image(layout::Image, bool),
    /// A cube container, with what it was.
    Cube(crate::cube::Cube, String),
}

/// What a loader made of a file: the lat-long, what layout it came from, whether it is LDR,
/// and the cube when it was one.
type LaidOut = (Environment, String, bool, Option<crate::cube::Cube>);

/// The environment, what layout it came from, whether it is LDR, and the cube if it was one.
fn lay_out(path: &Path, decoded: Decoded, layout: InputLayout) -> Result<LaidOut> {
    match decoded {
        Decoded::Image(img, ldr) => {
            match layout::read(img, layout).map_err(|r| decode_err(path, r))? {
                layout::Laid::Latlong(env) => Ok((env, "lat-long".into(), ldr, None)),
                layout::Laid::Cube(c, name) => Ok((
                    layout::cube_to_latlong(&c),
                    format!("{name}, {}-px faces", c.size),
                    ldr,
                    Some(c),
                )),
            }
        }
        Decoded::Cube(c, what) => {
            if layout != InputLayout::Auto {
                return Err(decode_err(
                    path,
                    format!("is a {what}; --input-layout applies to a flat image"),
                ));
            }
            Ok((layout::cube_to_latlong(&c), what, false, Some(c)))
        }
    }
}

/// Six face files: each decoded, square and of one size.
fn load_faces(path: &Path) -> Result<LaidOut> {
    let files = faces::resolve(path).map_err(|r| decode_err(path, r))?;
    let mut faces: Vec<layout::Image> = Vec::with_capacity(6);
    let mut ldr = false;
    for f in &files {
        let file = std::fs::File::open(f).map_err(|e| read_err(f, e))?;
        match guarded(f, || decode_unguarded(f, std::io::BufReader::new(file)))? {
            Decoded::Image(img, l) => {
                ldr |= l;
                if img.width != img.height {
                    return Err(decode_err(
                        f,
                        format!("face is {}x{}, not square", img.width, img.height),
                    ));
                }
                if let Some(first) = faces.first() {
                    if img.width != first.width {
                        return Err(decode_err(
                            f,
                            format!(
                                "face is {0}x{0} but {1} is {2}x{2}: the six faces must be one size",
                                img.width,
                                files[0].display(),
                                first.width
                            ),
                        ));
                    }
                }
                faces.push(img);
            }
            Decoded::Cube(_, what) => {
                return Err(decode_err(f, format!("is a {what}, not one face image")))
            }
        }
    }
    let n = faces[0].width;
    let cube = crate::cube::Cube::from_fn(n, |f, x, y| faces[f].pixels[y * n + x]);
    Ok((
        layout::cube_to_latlong(&cube),
        format!("six face files ({}, ...), {n}-px faces", files[0].display()),
        ldr,
        Some(cube),
    ))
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
        cube: None,
    })
}

/// Decodes image bytes (no validation) with the layout found from its shape; `path` names
/// the file in errors. A decoder that panics on damaged data is caught and reported as a
/// decode error.
pub fn decode(path: &Path, bytes: &[u8]) -> Result<Environment> {
    let decoded = guarded(path, || decode_unguarded(path, std::io::Cursor::new(bytes)))?;
    Ok(lay_out(path, decoded, InputLayout::Auto)?.0)
}

/// Runs a decoder, turning a panic on damaged data into a decode error.
fn guarded<T>(path: &Path, f: impl FnOnce() -> Result<T>) -> Result<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).unwrap_or_else(|_| {
        Err(decode_err(
            path,
            "damaged image data (the decoder gave up on it)",
        ))
    })
}

fn decode_unguarded<R: std::io::BufRead + std::io::Seek>(path: &Path, mut r: R) -> Result<Decoded> {
    let head = r.fill_buf().map_err(|e| read_err(path, e))?;
    if head.is_empty() {
        return Err(decode_err(path, "file is empty"));
    }
    let image = |env: Environment| {
        Decoded::Image(
            layout::Image {
                width: env.width,
                height: env.height,
                pixels: env.pixels,
            },
            false,
        )
    };
    // A signature split across buffer refills cannot happen: the buffer holds >= 12 bytes
    // whenever the file does (BufReader's capacity), and a shorter file matches none.
    let whole = |mut r: R| -> Result<Vec<u8>> {
        let mut v = Vec::new();
        r.read_to_end(&mut v).map_err(|e| read_err(path, e))?;
        Ok(v)
    };
    if head.starts_with(&[0x76, 0x2f, 0x31, 0x01]) {
        decode_exr(path, r).map(image)
    } else if head.starts_with(b"#?") {
        decode_hdr(path, r).map(image)
    } else if head.starts_with(b"\x89PNG") || head.starts_with(&[0xFF, 0xD8, 0xFF]) {
        let bytes = whole(r)?;
        let (width, height, pixels) = ldr::decode(&bytes).map_err(|e| decode_err(path, e))?;
        check_size(path, width as u64, height as u64)?;
        Ok(Decoded::Image(
            layout::Image {
                width,
                height,
                pixels,
            },
            true,
        ))
    } else if head.starts_with(&[0xAB, b'K', b'T', b'X', b' ', b'2', b'0', 0xBB]) {
        let bytes = whole(r)?;
        let (c, what) = containers::ktx2_cube(&bytes).map_err(|e| decode_err(path, e))?;
        Ok(Decoded::Cube(c, what))
    } else if head.starts_with(b"DDS ") {
        let bytes = whole(r)?;
        let (c, what) = containers::dds_cube(&bytes).map_err(|e| decode_err(path, e))?;
        Ok(Decoded::Cube(c, what))
    } else {
        Err(decode_err(
            path,
            "not an image iblbake reads (OpenEXR, Radiance .hdr, PNG, JPEG, KTX2 or DDS; unknown signature)",
        ))
    }
}

fn decode_hdr<R: std::io::BufRead>(path: &Path, r: R) -> Result<Environment> {
    use image::ImageDecoder;
    let decoder = image::codecs::hdr::HdrDecoder::new(r)
        .map_err(|e| decode_err(path, format!("bad Radiance header: {e}")))?;
    let (w, h) = decoder.dimensions();
    check_size(path, w as u64, h as u64)?;
    // The decoder writes RGB f32 scanline by scanline into the environment's own pixels,
    // so the file peaks at the decoded image and one scanline.
    let mut pixels = vec![[0.0f32; 3]; w as usize * h as usize];
    let bytes: &mut [u8] = bytemuck::cast_slice_mut(&mut pixels);
    if decoder.color_type() != image::ColorType::Rgb32F
        || decoder.total_bytes() != bytes.len() as u64
    {
        return Err(decode_err(
            path,
            "Radiance decoder gave an unexpected pixel layout",
        ));
    }
    decoder
        .read_image(bytes)
        .map_err(|e| decode_err(path, format!("bad Radiance data: {e}")))?;
    Ok(Environment {
        width: w as usize,
        height: h as usize,
        pixels,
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
