//! Encoders: products to KTX2, KTX1, EXR and Babylon `.env` bytes (in memory; the bake
//! writes them atomically), with the texel formats each can hold and their decoders beside
//! them.

#[cfg(feature = "bc6h")]
pub mod bc6h;
pub mod code;
#[cfg(feature = "ldr")]
pub mod env;
pub mod exr;
pub mod half;
pub mod ktx1;
pub mod ktx2;
pub mod packed;

use crate::error::{Error, Result};

/// The magic bytes that open a Babylon `.env` file (here, not in [`env`], so that readers
/// recognise one even without the `ldr` feature that decodes it).
pub const ENV_MAGIC: [u8; 8] = [0x86, 0x16, 0x87, 0x96, 0xf6, 0xd6, 0x96, 0x36];

/// Storage precision of an output's texels (KTX2 and KTX1; EXR is always 32-bit float).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Precision {
    /// IEEE half float (values above 65504 are clamped and counted).
    #[default]
    Half,
    /// IEEE single float.
    #[serde(alias = "float")]
    Float32,
    /// Shared-exponent RGB9E5 (4 bytes a texel, no alpha, no negatives; above 65408 clamped).
    Rgb9e5,
    /// Packed B10G11R11 unsigned floats (4 bytes a texel; above 65024 (R, G) / 64512 (B)
    /// clamped).
    B10g11r11,
    /// BC6H unsigned-float blocks (1 byte a texel; above 65504 clamped; needs the `bc6h`
    /// feature).
    Bc6h,
}

impl Precision {
    /// Every precision, in the order the docs list them.
    pub const ALL: [Precision; 5] = [
        Precision::Half,
        Precision::Float32,
        Precision::Rgb9e5,
        Precision::B10g11r11,
        Precision::Bc6h,
    ];

    /// The name the CLI and bake.json use.
    pub fn name(self) -> &'static str {
        match self {
            Precision::Half => "half",
            Precision::Float32 => "float32",
            Precision::Rgb9e5 => "rgb9e5",
            Precision::B10g11r11 => "b10g11r11",
            Precision::Bc6h => "bc6h",
        }
    }

    /// The largest value each of R, G and B can hold.
    pub fn max_rgb(self) -> [f32; 3] {
        match self {
            Precision::Half | Precision::Bc6h => [half::HALF_MAX; 3],
            Precision::Float32 => [f32::MAX; 3],
            Precision::Rgb9e5 => [packed::RGB9E5_MAX; 3],
            Precision::B10g11r11 => [packed::UF11_MAX, packed::UF11_MAX, packed::UF10_MAX],
        }
    }

    /// The precision a two-channel image (the LUT) is stored at: float32 stays, every other
    /// precision falls back to half (the packed and block formats hold RGB only).
    pub fn for_two_channels(self) -> Precision {
        match self {
            Precision::Float32 => Precision::Float32,
            _ => Precision::Half,
        }
    }

    /// Whether this build can write the precision (BC6H needs the `bc6h` feature).
    pub fn available(self) -> Result<()> {
        if self == Precision::Bc6h && !cfg!(feature = "bc6h") {
            return Err(Error::Option(
                "--precision bc6h needs iblbake built with the `bc6h` feature".into(),
            ));
        }
        Ok(())
    }
}

/// Texel data of one image product, finest level first: each level is
/// `faces * height * width * channels` floats, faces in CONVENTIONS order.
pub struct ImageData<'a> {
    /// Width of level 0.
    pub width: usize,
    /// Height of level 0.
    pub height: usize,
    /// 6 for a cubemap, 1 for a 2D image.
    pub faces: usize,
    /// Channels per texel as stored in `levels`.
    pub channels: usize,
    /// The levels, finest first.
    pub levels: &'a [Vec<f32>],
}

impl ImageData<'_> {
    /// Width and height of level `k`.
    pub fn level_size(&self, k: usize) -> (usize, usize) {
        ((self.width >> k).max(1), (self.height >> k).max(1))
    }
}

/// Flattens cube levels to RGBA floats (alpha 1), as KTX2's RGBA formats store them.
pub fn cube_levels_rgba(levels: &[crate::cube::Cube]) -> Vec<Vec<f32>> {
    use rayon::prelude::*;
    levels.par_iter().map(|c| rgba(&c.data)).collect()
}

/// RGB texels as RGBA floats (alpha 1).
pub fn rgba(texels: &[crate::cube::Rgb]) -> Vec<f32> {
    texels
        .iter()
        .flat_map(|p| [p[0], p[1], p[2], 1.0])
        .collect()
}

/// Encodes one level (`faces` images of `w x h` texels of `channels` floats) at `precision`:
/// the bytes as a GPU reads them, and how many values were clamped. Channels 4 are RGBA
/// (alpha dropped by the RGB formats), 3 are RGB (half and float32 only), 2 are RG.
pub fn encode_level(
    precision: Precision,
    channels: usize,
    (w, h, faces): (usize, usize, usize),
    values: &[f32],
) -> Result<(Vec<u8>, u64)> {
    let mut out = Vec::with_capacity(values.len() * 2);
    let clamped = match precision {
        Precision::Half => half::extend_half(&mut out, values),
        Precision::Float32 => {
            for v in values {
                out.extend_from_slice(&v.to_le_bytes());
            }
            0
        }
        Precision::Rgb9e5 | Precision::B10g11r11 => {
            let mut c = 0;
            for t in values.chunks_exact(channels) {
                let rgb = [t[0], t[1], t[2]];
                let (word, clamped) = if precision == Precision::Rgb9e5 {
                    packed::pack_rgb9e5(rgb)
                } else {
                    packed::pack_b10g11r11(rgb)
                };
                c += clamped as u64;
                out.extend_from_slice(&word.to_le_bytes());
            }
            c
        }
        Precision::Bc6h => {
            #[cfg(feature = "bc6h")]
            {
                let per = w * h * channels;
                let mut c = 0;
                for f in 0..faces {
                    c += bc6h::extend_blocks(
                        &mut out,
                        &values[f * per..(f + 1) * per],
                        channels,
                        w,
                        h,
                    );
                }
                c
            }
            #[cfg(not(feature = "bc6h"))]
            {
                let _ = (w, h, faces);
                return Precision::Bc6h.available().map(|_| (out, 0));
            }
        }
    };
    Ok((out, clamped))
}

/// The bytes one level of `precision` takes: `w x h` texels on `faces` faces of `channels`
/// channels (block formats in 4x4 blocks of 16 bytes); `None` past `u64`.
pub fn level_bytes(
    precision: Precision,
    channels: usize,
    (w, h, faces): (usize, usize, usize),
) -> Option<u64> {
    let (w, h, faces, c) = (w as u64, h as u64, faces as u64, channels as u64);
    let p = crate::limits::product;
    match precision {
        Precision::Half => p(&[w, h, faces, c, 2]),
        Precision::Float32 => p(&[w, h, faces, c, 4]),
        Precision::Rgb9e5 | Precision::B10g11r11 => p(&[w, h, faces, 4]),
        Precision::Bc6h => p(&[w.div_ceil(4), h.div_ceil(4), faces, 16]),
    }
}

/// Decodes one level's bytes of `format` back to floats (4 channels for the RGB-only packed
/// and block formats, alpha 1); the inverse of [`encode_level`], for `info`, `stats` and
/// tests. Bytes of another length than the level's size takes are refused, and so is a
/// level whose floats would exceed the memory budget.
pub fn decode_level(
    precision: Precision,
    channels: usize,
    (w, h, faces): (usize, usize, usize),
    bytes: &[u8],
) -> std::result::Result<Vec<f32>, String> {
    let expected = level_bytes(precision, channels, (w, h, faces));
    if expected != Some(bytes.len() as u64) {
        return Err(format!(
            "a {w}x{h} level of {faces} face(s) in {} takes {} bytes; the file holds {}",
            precision.name(),
            expected.map_or("more than 2^64".to_string(), |e| e.to_string()),
            bytes.len()
        ));
    }
    let out_channels = match precision {
        Precision::Half | Precision::Float32 => channels as u64,
        _ => 4,
    };
    crate::limits::check_memory(
        "the decoded level",
        crate::limits::product(&[w as u64, h as u64, faces as u64, out_channels, 4]),
    )?;
    let words = || {
        bytes
            .chunks_exact(4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    };
    let rgba = |rgb: [f32; 3]| [rgb[0], rgb[1], rgb[2], 1.0];
    Ok(match precision {
        Precision::Half => bytes
            .chunks_exact(2)
            .map(|c| ::half::f16::from_le_bytes([c[0], c[1]]).to_f32())
            .collect(),
        Precision::Float32 => bytes
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect(),
        Precision::Rgb9e5 => words()
            .flat_map(|w| rgba(packed::unpack_rgb9e5(w)))
            .collect(),
        Precision::B10g11r11 => words()
            .flat_map(|w| rgba(packed::unpack_b10g11r11(w)))
            .collect(),
        Precision::Bc6h => {
            #[cfg(feature = "bc6h")]
            {
                let _ = channels;
                bc6h::decode_blocks(bytes, w, h, faces)
            }
            #[cfg(not(feature = "bc6h"))]
            {
                let _ = (channels, w, h, faces);
                return Precision::Bc6h
                    .available()
                    .map(|_| Vec::new())
                    .map_err(|e| e.to_string());
            }
        }
    })
}
