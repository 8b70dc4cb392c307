//! Cube containers read as inputs: KTX2 (level 0 of any format iblbake writes, zstd too) and
//! DDS (`ddsfile`; float, packed and BC6H formats), so a baked skybox can be baked again.
//! Faces are read as stored, in CONVENTIONS.md's texel orientation (the GPU lookup's), which
//! is how KTX2 and DDS lay out cube faces; a file written for an engine profile that
//! reorients its cube (bevy, filament) is read the way a plain lookup sees it.

use crate::cube::Cube;
use crate::encode::{self, Precision};

/// The cube from decoded floats of `channels` channels (RGBA for packed formats), 6 faces
/// of `n x n`.
pub fn cube_of(n: usize, channels: usize, floats: &[f32]) -> Result<Cube, String> {
    if floats.len() < 6 * n * n * channels || channels < 3 {
        return Err("holds fewer texels than six RGB faces".into());
    }
    Ok(Cube::from_fn(n, |f, x, y| {
        let i = ((f * n + y) * n + x) * channels;
        [floats[i], floats[i + 1], floats[i + 2]]
    }))
}

/// The `max_levels` finest levels of a KTX2 cube (any format iblbake writes, zstd too).
pub fn ktx2_cube_levels(bytes: &[u8], max_levels: usize) -> Result<Vec<Cube>, String> {
    let r = encode::ktx2::reader(bytes)?;
    let h = r.header();
    if h.face_count != 6 || h.pixel_width != h.pixel_height.max(1) || h.layer_count > 1 {
        return Err(format!(
            "is a KTX2 of {} face(s), {}x{}, {} layer(s): a cube (6 square faces, one layer) is needed",
            h.face_count, h.pixel_width, h.pixel_height, h.layer_count
        ));
    }
    let (precision, channels, levels) = encode::ktx2::decode_levels(bytes, max_levels)?;
    let ch = match precision {
        Precision::Half | Precision::Float32 => channels,
        _ => 4,
    };
    if levels.is_empty() {
        return Err("the KTX2 holds no level".into());
    }
    let n0 = h.pixel_width as usize;
    levels
        .iter()
        .enumerate()
        .map(|(k, v)| cube_of((n0 >> k).max(1), ch, v))
        .collect()
}

/// Every level of a KTX1 cube as iblbake writes one (R11F_G11F_B10F, RGB16F or RGB32F), in
/// the file's frame.
pub fn ktx1_cube_levels(bytes: &[u8]) -> Result<Vec<Cube>, String> {
    let k = encode::ktx1::read(bytes)?;
    if k.faces != 6 || k.levels.is_empty() {
        return Err("is not a cube as iblbake writes one".into());
    }
    (0..k.levels.len())
        .map(|l| cube_of((k.width as usize >> l).max(1), 3, &k.level_rgb(l)?))
        .collect()
}

/// Level 0 of a KTX2 cube.
pub fn ktx2_cube(bytes: &[u8]) -> Result<(Cube, String), String> {
    let cube = ktx2_cube_levels(bytes, 1)?.remove(0);
    let n = cube.size;
    let format = encode::ktx2::reader(bytes)?.header().format;
    Ok((
        cube,
        format!(
            "KTX2 cube, level 0 of {}, {n}-px faces",
            encode::ktx2::format_name(format)
        ),
    ))
}

/// Level 0 of a DDS cube.
#[cfg(feature = "dds")]
pub fn dds_cube(bytes: &[u8]) -> Result<(Cube, String), String> {
    use ddsfile::{Caps2, DxgiFormat};
    let dds =
        ddsfile::Dds::read(std::io::Cursor::new(bytes)).map_err(|e| format!("bad DDS: {e}"))?;
    let cube_flag = dds.header.caps2.contains(Caps2::CUBEMAP)
        || dds
            .header10
            .as_ref()
            .is_some_and(|h| h.misc_flag.contains(ddsfile::MiscFlag::TEXTURECUBE));
    let (w, h) = (dds.get_width() as usize, dds.get_height() as usize);
    if !cube_flag || w != h || w == 0 {
        return Err(format!(
            "is a DDS {w}x{h} texture{}: a cube map is needed",
            if cube_flag {
                ""
            } else {
                " without the cube-map flag"
            }
        ));
    }
    let format = dds.get_dxgi_format().or_else(|| {
        dds.get_d3d_format().and_then(|f| match f {
            ddsfile::D3DFormat::A16B16G16R16F => Some(DxgiFormat::R16G16B16A16_Float),
            ddsfile::D3DFormat::A32B32G32R32F => Some(DxgiFormat::R32G32B32A32_Float),
            _ => None,
        })
    });
    let (precision, channels) = match format {
        Some(DxgiFormat::R16G16B16A16_Float) => (Precision::Half, 4),
        Some(DxgiFormat::R32G32B32A32_Float) => (Precision::Float32, 4),
        Some(DxgiFormat::R32G32B32_Float) => (Precision::Float32, 3),
        Some(DxgiFormat::R9G9B9E5_SharedExp) => (Precision::Rgb9e5, 4),
        Some(DxgiFormat::R11G11B10_Float) => (Precision::B10g11r11, 4),
        Some(DxgiFormat::BC6H_UF16) => (Precision::Bc6h, 4),
        other => {
            return Err(format!(
                "DDS format {other:?} is not read (RGBA16F, RGBA32F, RGB32F, RGB9E5, R11G11B10F or BC6H_UF16)"
            ))
        }
    };
    let stored = match format {
        Some(DxgiFormat::R32G32B32_Float) => 3,
        _ => channels,
    };
    let face_bytes = encode::level_bytes(precision, stored, (w, h, 1))
        .and_then(|b| usize::try_from(b).ok())
        .ok_or("the DDS faces' size overflows")?;
    // Each face holds its whole mip chain before the next face starts.
    let stride = dds
        .get_array_stride()
        .map_err(|e| format!("bad DDS: {e}"))? as usize;
    let needed = stride
        .checked_mul(5)
        .and_then(|s| s.checked_add(face_bytes))
        .ok_or("the DDS faces' size overflows")?;
    if needed > dds.data.len() {
        return Err(format!(
            "DDS data ends before its six faces ({needed} bytes promised, {} held)",
            dds.data.len()
        ));
    }
    crate::limits::check_memory(
        "the DDS cube",
        crate::limits::product(&[6, w as u64, h as u64, 16]),
    )?;
    let mut floats = Vec::with_capacity(6 * w * h * 4);
    for f in 0..6 {
        let face = dds
            .data
            .get(f * stride..f * stride + face_bytes)
            .ok_or("DDS data ends before its six faces")?;
        let v =
            encode::decode_level(precision, stored, (w, h, 1), face).map_err(|e| e.to_string())?;
        floats.extend(v);
    }
    let cube = cube_of(w, channels, &floats)?;
    Ok((
        cube,
        format!(
            "DDS cube, level 0 of {format:?}, {w}-px faces",
            format = format.expect("matched")
        ),
    ))
}

/// Without the `dds` feature, DDS input is refused.
#[cfg(not(feature = "dds"))]
pub fn dds_cube(_bytes: &[u8]) -> Result<(Cube, String), String> {
    Err("is a DDS file; this build of iblbake has no `dds` feature to read it".into())
}
