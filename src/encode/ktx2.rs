//! KTX2 writing (the `ktx2` crate reads; its `Header`, `LevelIndex`, `Format` and DFD builder
//! are used here to write). Levels stored smallest first; without supercompression each is
//! aligned to the texel block size, with Zstandard (scheme 2, `zstd` feature) each level is
//! one zstd frame and the level index gives both lengths. `KTXorientation = rd` and
//! `KTXwriter` set.

use super::{encode_level, ImageData, Precision};
use crate::error::{Error, Result};
use ktx2::{Format, Header, Index, LevelIndex, SupercompressionScheme};
use rayon::prelude::*;

/// The VkFormat of `channels` (2 or 4) float channels at `precision`.
pub fn format(channels: usize, precision: Precision) -> Format {
    match (channels, precision.for_two_channels(), precision) {
        (2, Precision::Float32, _) => Format::R32G32_SFLOAT,
        (2, _, _) => Format::R16G16_SFLOAT,
        (_, _, Precision::Half) => Format::R16G16B16A16_SFLOAT,
        (_, _, Precision::Float32) => Format::R32G32B32A32_SFLOAT,
        (_, _, Precision::Rgb9e5) => Format::E5B9G9R9_UFLOAT_PACK32,
        (_, _, Precision::B10g11r11) => Format::B10G11R11_UFLOAT_PACK32,
        (_, _, Precision::Bc6h) => Format::BC6H_UFLOAT_BLOCK,
    }
}

/// The precision a VkFormat this crate writes was written at, and its channel count.
pub fn precision_of(format: Format) -> Option<(Precision, usize)> {
    Some(match format {
        Format::R16G16B16A16_SFLOAT => (Precision::Half, 4),
        Format::R16G16_SFLOAT => (Precision::Half, 2),
        Format::R32G32B32A32_SFLOAT => (Precision::Float32, 4),
        Format::R32G32_SFLOAT => (Precision::Float32, 2),
        Format::E5B9G9R9_UFLOAT_PACK32 => (Precision::Rgb9e5, 4),
        Format::B10G11R11_UFLOAT_PACK32 => (Precision::B10g11r11, 4),
        Format::BC6H_UFLOAT_BLOCK => (Precision::Bc6h, 4),
        _ => return None,
    })
}

/// The name of a VkFormat, as Vulkan spells it without the `VK_FORMAT_` prefix.
pub fn format_name(format: Option<Format>) -> String {
    match format {
        Some(f) => format!("{f:?}"),
        None => "UNDEFINED".into(),
    }
}

/// Bytes of one texel block of [`format`]`(channels, precision)` (16 for a 4x4 BC6H block).
pub fn block_bytes(channels: usize, precision: Precision) -> usize {
    match (channels, precision.for_two_channels(), precision) {
        (2, Precision::Float32, _) => 8,
        (2, _, _) => 4,
        (_, _, Precision::Half) => 8,
        (_, _, Precision::Float32) => 16,
        (_, _, Precision::Rgb9e5 | Precision::B10g11r11) => 4,
        (_, _, Precision::Bc6h) => 16,
    }
}

/// The `KTXwriter` value this crate writes.
pub fn writer_id() -> String {
    format!("iblbake {}", env!("CARGO_PKG_VERSION"))
}

fn key_value(key: &str, value: &[u8]) -> Vec<u8> {
    let len = (key.len() + 1 + value.len()) as u32;
    let mut out = len.to_le_bytes().to_vec();
    out.extend_from_slice(key.as_bytes());
    out.push(0);
    out.extend_from_slice(value);
    while !out.len().is_multiple_of(4) {
        out.push(0);
    }
    out
}

fn pad_to(out: &mut Vec<u8>, align: usize) {
    while !out.len().is_multiple_of(align) {
        out.push(0);
    }
}

/// Compresses one level as a zstd frame at `level`.
fn zstd_frame(bytes: &[u8], level: i32) -> Result<Vec<u8>> {
    #[cfg(feature = "zstd")]
    {
        zstd::bulk::compress(bytes, level).map_err(|e| Error::Option(format!("zstd: {e}")))
    }
    #[cfg(not(feature = "zstd"))]
    {
        let _ = (bytes, level);
        Err(zstd_missing())
    }
}

/// The error of a build without the `zstd` feature.
pub fn zstd_missing() -> Error {
    Error::Option("--zstd needs iblbake built with the `zstd` feature".into())
}

/// Decompresses one zstd frame of `expected` bytes.
pub fn zstd_inflate(bytes: &[u8], expected: usize) -> std::result::Result<Vec<u8>, String> {
    #[cfg(feature = "zstd")]
    {
        zstd::bulk::decompress(bytes, expected).map_err(|e| e.to_string())
    }
    #[cfg(not(feature = "zstd"))]
    {
        let _ = (bytes, expected);
        Err("this build has no zstd (the `zstd` feature)".into())
    }
}

/// What precedes a KTX2 file's level data, and where each level goes.
struct Layout {
    /// Header, level index, DFD and key/value data, padded to the first level.
    prefix: Vec<u8>,
    /// Per level (finest first): its offset in the file.
    offsets: Vec<usize>,
    /// The file's length.
    total: usize,
}

/// Lays out a KTX2 file of `fmt` (`width x height`, `faces`) whose levels (finest first)
/// take `lengths` bytes (stored, uncompressed), supercompressed by zstd when `zstd`.
fn layout(
    fmt: Format,
    (width, height, faces): (usize, usize, usize),
    lengths: &[(usize, usize)],
    zstd: bool,
    align: usize,
) -> Result<Layout> {
    let (basic, type_size) = ktx2::dfd::Basic::from_format(fmt)
        .map_err(|e| Error::Option(format!("no KTX2 descriptor for {fmt:?}: {e:?}")))?;
    let dfd_block = ktx2::dfd::Block::Basic(basic).to_vec();
    let mut dfd = ((dfd_block.len() + 4) as u32).to_le_bytes().to_vec();
    dfd.extend_from_slice(&dfd_block);

    let mut orientation = b"rd".to_vec();
    orientation.push(0);
    let mut writer = writer_id().into_bytes();
    writer.push(0);
    // Keys sorted by their bytes, as the spec asks.
    let mut kvd = key_value("KTXorientation", &orientation);
    kvd.extend(key_value("KTXwriter", &writer));

    let levels = lengths.len();
    let dfd_offset = Header::LENGTH + levels * LevelIndex::LENGTH;
    let kvd_offset = dfd_offset + dfd.len();
    let data_start = (kvd_offset + kvd.len()).div_ceil(align) * align;
    // Level payloads, smallest level first in the file.
    let mut index = vec![
        LevelIndex {
            byte_offset: 0,
            byte_length: 0,
            uncompressed_byte_length: 0,
        };
        levels
    ];
    let mut offsets = vec![0; levels];
    let mut end = data_start;
    for k in (0..levels).rev() {
        let start = end.div_ceil(align) * align;
        end = start + lengths[k].0;
        offsets[k] = start;
        index[k] = LevelIndex {
            byte_offset: start as u64,
            byte_length: lengths[k].0 as u64,
            uncompressed_byte_length: lengths[k].1 as u64,
        };
    }
    let header = Header {
        format: Some(fmt),
        type_size,
        pixel_width: width as u32,
        pixel_height: height as u32,
        pixel_depth: 0,
        layer_count: 0,
        face_count: faces as u32,
        level_count: levels as u32,
        supercompression_scheme: zstd.then_some(SupercompressionScheme::Zstandard),
        index: Index {
            dfd_byte_offset: dfd_offset as u32,
            dfd_byte_length: dfd.len() as u32,
            kvd_byte_offset: kvd_offset as u32,
            kvd_byte_length: kvd.len() as u32,
            sgd_byte_offset: 0,
            sgd_byte_length: 0,
        },
    };
    let mut prefix = header.as_bytes().to_vec();
    for l in &index {
        prefix.extend_from_slice(&l.as_bytes());
    }
    prefix.extend_from_slice(&dfd);
    prefix.extend_from_slice(&kvd);
    pad_to(&mut prefix, align);
    debug_assert_eq!(prefix.len(), data_start);
    Ok(Layout {
        prefix,
        offsets,
        total: end,
    })
}

/// Level alignment: the texel block size (at least 4), or none for supercompressed levels
/// (the spec's mipPadding is then 0 bytes).
fn level_align(channels: usize, precision: Precision, zstd: Option<i32>) -> usize {
    if zstd.is_some() {
        1
    } else {
        block_bytes(channels, precision).max(4)
    }
}

/// Encodes `image` (channels 2 or 4) as a KTX2 file, each level zstd-compressed at `zstd`
/// when given; returns the bytes and how many values were clamped to the format's range.
pub fn encode(
    image: &ImageData,
    precision: Precision,
    zstd: Option<i32>,
) -> Result<(Vec<u8>, u64)> {
    precision.available()?;
    let precision = if image.channels == 2 {
        precision.for_two_channels()
    } else {
        precision
    };
    let fmt = format(image.channels, precision);
    let levels = image.levels.len();
    // Every level encoded (and supercompressed) at once, then laid out in order.
    let encoded: Vec<Result<(Vec<u8>, u64, usize)>> = (0..levels)
        .into_par_iter()
        .map(|k| {
            let (w, h) = image.level_size(k);
            let (raw, c) = encode_level(
                precision,
                image.channels,
                (w, h, image.faces),
                &image.levels[k],
            )?;
            let raw_len = raw.len();
            let bytes = match zstd {
                Some(level) => zstd_frame(&raw, level)?,
                None => raw,
            };
            Ok((bytes, c, raw_len))
        })
        .collect();
    let encoded = encoded.into_iter().collect::<Result<Vec<_>>>()?;
    let lengths: Vec<(usize, usize)> = encoded.iter().map(|e| (e.0.len(), e.2)).collect();
    let l = layout(
        fmt,
        (image.width, image.height, image.faces),
        &lengths,
        zstd.is_some(),
        level_align(image.channels, precision, zstd),
    )?;
    let mut out = l.prefix;
    out.reserve(l.total - out.len());
    for k in (0..levels).rev() {
        out.resize(l.offsets[k], 0);
        out.extend_from_slice(&encoded[k].0);
    }
    debug_assert_eq!(out.len(), l.total);
    Ok((out, encoded.iter().map(|e| e.1).sum()))
}

/// Texels of a cube level encoded at once by [`encode_cube_chain`].
const TEXEL_BLOCK: usize = 4096;

/// Encodes a cube chain (finest first) as a KTX2 cubemap at `precision`, each level
/// zstd-compressed at `zstd` when given; returns the bytes and the clamp count.
pub fn encode_cube_chain(
    chain: &[crate::cube::Cube],
    precision: Precision,
    zstd: Option<i32>,
) -> Result<(Vec<u8>, u64)> {
    if zstd.is_some() || precision == Precision::Bc6h {
        let data = super::cube_levels_rgba(chain);
        return encode(
            &ImageData {
                width: chain[0].size,
                height: chain[0].size,
                faces: 6,
                channels: 4,
                levels: &data,
            },
            precision,
            zstd,
        );
    }
    // Texel by texel formats, uncompressed: every level's size is known, so the file is
    // laid out first and each block of texels is encoded straight into its place.
    let bytes_per_texel = block_bytes(4, precision);
    let lengths: Vec<(usize, usize)> = chain
        .iter()
        .map(|c| {
            (
                c.data.len() * bytes_per_texel,
                c.data.len() * bytes_per_texel,
            )
        })
        .collect();
    let size = chain[0].size;
    let l = layout(
        format(4, precision),
        (size, size, 6),
        &lengths,
        false,
        level_align(4, precision, None),
    )?;
    let mut out = l.prefix;
    out.resize(l.total, 0);
    // Each level's bytes, cut into blocks of whole texels, paired with their texels.
    let mut jobs: Vec<(&mut [u8], &[[f32; 3]])> = Vec::new();
    let mut rest = &mut out[..];
    let mut taken = 0;
    for k in (0..chain.len()).rev() {
        let (_, tail) = rest.split_at_mut(l.offsets[k] - taken);
        let (level, tail) = tail.split_at_mut(lengths[k].0);
        taken = l.offsets[k] + lengths[k].0;
        rest = tail;
        jobs.extend(
            level
                .chunks_mut(TEXEL_BLOCK * bytes_per_texel)
                .zip(chain[k].data.chunks(TEXEL_BLOCK)),
        );
    }
    let clamped: Vec<Result<u64>> = jobs
        .into_par_iter()
        .map(|(dst, texels)| {
            let rgba = super::rgba(texels);
            let (bytes, c) = encode_level(precision, 4, (texels.len(), 1, 1), &rgba)?;
            dst.copy_from_slice(&bytes);
            Ok(c)
        })
        .collect();
    let clamped = clamped.into_iter().sum::<Result<u64>>()?;
    Ok((out, clamped))
}

/// The texels of every level of a KTX2 file this crate wrote (inflated if supercompressed),
/// finest first, as floats; with the precision and channel count they were stored at.
pub fn decode(bytes: &[u8]) -> std::result::Result<(Precision, usize, Vec<Vec<f32>>), String> {
    decode_levels(bytes, usize::MAX)
}

/// Opens a KTX2 file with the `ktx2` crate, after checking what that reader (0.5) would
/// panic on: a data format descriptor outside the file, or a basic block whose texel block
/// dimension byte is 255 (it adds 1 to it unchecked).
pub fn reader(bytes: &[u8]) -> std::result::Result<ktx2::Reader<&[u8]>, String> {
    let word = |at: usize| -> Option<u32> {
        Some(u32::from_le_bytes(
            bytes.get(at..at.checked_add(4)?)?.try_into().ok()?,
        ))
    };
    if bytes.len() >= 80 {
        let (offset, length) = (
            word(48).unwrap_or(0) as usize,
            word(52).unwrap_or(0) as usize,
        );
        if length > 0 {
            let end = offset
                .checked_add(length)
                .filter(|&e| e <= bytes.len() && length >= 4)
                .ok_or("bad KTX2: its data format descriptor lies outside the file")?;
            let mut at = offset + 4;
            while at + 8 <= end {
                let (head, size) = (word(at).unwrap_or(0), word(at + 4).unwrap_or(0) >> 16);
                if head == 0 && at + 16 <= end && bytes[at + 12..at + 16].contains(&255) {
                    return Err(
                        "bad KTX2: a texel block dimension of 256 in its data format descriptor"
                            .into(),
                    );
                }
                if size < 8 {
                    break;
                }
                at += size as usize;
            }
        }
    }
    std::panic::catch_unwind(|| ktx2::Reader::new(bytes))
        .map_err(|_| "bad KTX2: the reader failed on its header".to_string())?
        .map_err(|e| format!("bad KTX2: {e:?}"))
}

/// A level's `(width, height, faces x layers)` and its byte size.
type LevelSize = ((usize, usize, usize), u64);

/// Each level's `(width, height, faces x layers)` and byte size, checked against what the
/// level index declares (its uncompressed length where supercompressed, else its length),
/// before anything is inflated or decoded.
fn level_sizes(
    r: &ktx2::Reader<&[u8]>,
    precision: Precision,
    channels: usize,
) -> std::result::Result<Vec<LevelSize>, String> {
    let h = r.header();
    let faces = h.face_count.max(1) as usize;
    let layers = h.layer_count.max(1) as usize * h.pixel_depth.max(1) as usize;
    let mut out = Vec::new();
    for (k, level) in r.levels().enumerate() {
        let size = (
            (h.pixel_width as usize >> k.min(63)).max(1),
            (h.pixel_height.max(1) as usize >> k.min(63)).max(1),
            faces * layers,
        );
        let expected = super::level_bytes(precision, channels, size)
            .ok_or_else(|| format!("level {k}'s size overflows"))?;
        let declared = match h.supercompression_scheme {
            None => level.data.len() as u64,
            Some(_) => level.uncompressed_byte_length,
        };
        if declared != expected {
            return Err(format!(
                "level {k} declares {declared} bytes; a {}x{} level of {} face(s) of {} takes {expected}",
                size.0,
                size.1,
                size.2,
                precision.name()
            ));
        }
        out.push((size, expected));
    }
    Ok(out)
}

/// Checks that every level of a KTX2 file in a format iblbake reads holds the bytes its
/// header promises (other formats pass unchecked).
pub fn check(bytes: &[u8]) -> std::result::Result<(), String> {
    let r = reader(bytes)?;
    match r.header().format.and_then(precision_of) {
        Some((precision, channels)) => level_sizes(&r, precision, channels).map(|_| ()),
        None => Ok(()),
    }
}

/// [`decode`] of the `max_levels` finest levels only.
pub fn decode_levels(
    bytes: &[u8],
    max_levels: usize,
) -> std::result::Result<(Precision, usize, Vec<Vec<f32>>), String> {
    let r = reader(bytes)?;
    let h = r.header();
    let (precision, channels) = h
        .format
        .and_then(precision_of)
        .ok_or_else(|| format!("unsupported KTX2 format {}", format_name(h.format)))?;
    let mut out = Vec::new();
    for (k, (level, (size, expected))) in r
        .levels()
        .zip(level_sizes(&r, precision, channels)?)
        .enumerate()
        .take(max_levels)
    {
        let raw = match h.supercompression_scheme {
            None => std::borrow::Cow::Borrowed(level.data),
            Some(SupercompressionScheme::Zstandard) => {
                crate::limits::check_memory(&format!("level {k}"), Some(expected))?;
                std::borrow::Cow::Owned(zstd_inflate(level.data, expected as usize)?)
            }
            Some(s) => return Err(format!("unsupported supercompression {s:?}")),
        };
        out.push(
            super::decode_level(precision, channels, size, &raw)
                .map_err(|e| format!("level {k}: {e}"))?,
        );
    }
    Ok((precision, channels, out))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cube::Cube;

    #[test]
    fn a_texel_block_dimension_of_256_is_named_before_the_reader_sees_it() {
        let chain = Cube::from_fn(4, |_, _, _| [1.0, 2.0, 3.0]).mip_chain();
        let (bytes, _) = encode_cube_chain(&chain, Precision::Half, None).unwrap();
        assert!(reader(&bytes).is_ok());
        // The basic descriptor block starts after dfdTotalSize; its fourth word holds the
        // texel block dimensions (each stored minus 1).
        let dfd = u32::from_le_bytes(bytes[48..52].try_into().unwrap()) as usize;
        for k in 0..4 {
            let mut b = bytes.clone();
            b[dfd + 4 + 12 + k] = 255;
            let e = reader(&b).map(|_| ()).unwrap_err();
            assert!(e.contains("texel block dimension of 256"), "byte {k}: {e}");
        }
    }

    #[test]
    fn cube_chains_laid_out_in_place_match_the_general_encoder_byte_for_byte() {
        // Values that clamp in every packed format, negatives, and a level smaller than a block.
        let chain = Cube::from_fn(8, |f, x, y| {
            let v = (f * 64 + y * 8 + x) as f32;
            [v * 0.37 - 3.0, if x == 3 { 1e5 } else { v }, 0.001 * v]
        })
        .mip_chain();
        for precision in [
            Precision::Half,
            Precision::Float32,
            Precision::Rgb9e5,
            Precision::B10g11r11,
        ] {
            let direct = encode_cube_chain(&chain, precision, None).unwrap();
            let data = crate::encode::cube_levels_rgba(&chain);
            let general = encode(
                &ImageData {
                    width: 8,
                    height: 8,
                    faces: 6,
                    channels: 4,
                    levels: &data,
                },
                precision,
                None,
            )
            .unwrap();
            assert!(
                precision == Precision::Float32 || direct.1 > 0,
                "{precision:?}: some values clamp"
            );
            assert_eq!(direct, general, "{precision:?}");
        }
    }
}
