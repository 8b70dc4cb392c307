//! KTX2 writing (the `ktx2` crate reads; its `Header`, `LevelIndex`, `Format` and DFD builder
//! are used here to write). Uncompressed, no supercompression; levels stored smallest first,
//! each aligned to the texel size; `KTXorientation = rd` and `KTXwriter` set.

use super::{half::extend_half, packed::extend_rgb9e5, ImageData, Precision};
use ktx2::{Format, Header, Index, LevelIndex};

/// The VkFormat of `channels` (2 or 4) float channels at `precision`.
pub fn format(channels: usize, precision: Precision) -> Format {
    match (channels, precision) {
        (2, Precision::Float) => Format::R32G32_SFLOAT,
        (2, _) => Format::R16G16_SFLOAT,
        (_, Precision::Half) => Format::R16G16B16A16_SFLOAT,
        (_, Precision::Float) => Format::R32G32B32A32_SFLOAT,
        (_, Precision::Rgb9e5) => Format::E5B9G9R9_UFLOAT_PACK32,
    }
}

/// Bytes per texel of [`format`]`(channels, precision)`.
pub fn texel_bytes(channels: usize, precision: Precision) -> usize {
    match (channels, precision) {
        (2, Precision::Float) => 8,
        (2, _) => 4,
        (_, Precision::Half) => 8,
        (_, Precision::Float) => 16,
        (_, Precision::Rgb9e5) => 4,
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
    while out.len() % 4 != 0 {
        out.push(0);
    }
    out
}

fn pad_to(out: &mut Vec<u8>, align: usize) {
    while out.len() % align != 0 {
        out.push(0);
    }
}

/// Encodes `image` (channels 2 or 4) as a KTX2 file; returns the bytes and how many values
/// were clamped to the half range.
pub fn encode(image: &ImageData, precision: Precision) -> (Vec<u8>, u64) {
    let fmt = format(image.channels, precision);
    let (basic, type_size) =
        ktx2::dfd::Basic::from_format(fmt).expect("float RGBA/RG formats have a DFD");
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

    let levels = image.levels.len();
    let dfd_offset = Header::LENGTH + levels * LevelIndex::LENGTH;
    let kvd_offset = dfd_offset + dfd.len();
    let align = texel_bytes(image.channels, precision).max(4);
    let packed = precision == Precision::Rgb9e5 && image.channels == 4;

    // Level payloads, smallest level first in the file.
    let mut body = Vec::new();
    let data_start = {
        let mut s = kvd_offset + kvd.len();
        while s % align != 0 {
            s += 1;
        }
        s
    };
    let mut index = vec![
        LevelIndex {
            byte_offset: 0,
            byte_length: 0,
            uncompressed_byte_length: 0,
        };
        levels
    ];
    let mut clamped = 0;
    for k in (0..levels).rev() {
        pad_to(&mut body, align);
        let start = body.len();
        let values = &image.levels[k];
        if packed {
            clamped += extend_rgb9e5(&mut body, values);
        } else if precision == Precision::Float {
            for v in values {
                body.extend_from_slice(&v.to_le_bytes());
            }
        } else {
            clamped += extend_half(&mut body, values);
        }
        let len = (body.len() - start) as u64;
        index[k] = LevelIndex {
            byte_offset: (data_start + start) as u64,
            byte_length: len,
            uncompressed_byte_length: len,
        };
    }

    let header = Header {
        format: Some(fmt),
        type_size,
        pixel_width: image.width as u32,
        pixel_height: image.height as u32,
        pixel_depth: 0,
        layer_count: 0,
        face_count: image.faces as u32,
        level_count: levels as u32,
        supercompression_scheme: None,
        index: Index {
            dfd_byte_offset: dfd_offset as u32,
            dfd_byte_length: dfd.len() as u32,
            kvd_byte_offset: kvd_offset as u32,
            kvd_byte_length: kvd.len() as u32,
            sgd_byte_offset: 0,
            sgd_byte_length: 0,
        },
    };
    let mut out = header.as_bytes().to_vec();
    for l in &index {
        out.extend_from_slice(&l.as_bytes());
    }
    out.extend_from_slice(&dfd);
    out.extend_from_slice(&kvd);
    pad_to(&mut out, align);
    debug_assert_eq!(out.len(), data_start);
    out.extend_from_slice(&body);
    (out, clamped)
}
