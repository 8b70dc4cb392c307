//! Encoders: products to KTX2 and EXR bytes (in memory; the bake writes them atomically).

pub mod code;
pub mod exr;
pub mod half;
pub mod ktx2;
pub mod packed;

/// Storage precision of an output's texels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Precision {
    /// IEEE half float (KTX2 default; values above 65504 are clamped and counted).
    #[default]
    Half,
    /// IEEE single float.
    Float,
    /// Shared-exponent RGB9E5 for cube products (4 bytes a texel, no alpha, no negatives;
    /// above 65408 clamped and counted). Two-channel images (the LUT) fall back to half.
    Rgb9e5,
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

/// Flattens cube levels to RGBA floats (alpha 1), as KTX2's RGBA formats store them.
pub fn cube_levels_rgba(levels: &[crate::cube::Cube]) -> Vec<Vec<f32>> {
    levels
        .iter()
        .map(|c| {
            c.data
                .iter()
                .flat_map(|p| [p[0], p[1], p[2], 1.0])
                .collect()
        })
        .collect()
}
