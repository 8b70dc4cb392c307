//! Colour helpers shared by the input layer and the bright set, below both.

/// Rec. 709 luminance of linear RGB.
#[inline]
pub fn luminance(p: [f32; 3]) -> f64 {
    0.2126 * p[0] as f64 + 0.7152 * p[1] as f64 + 0.0722 * p[2] as f64
}
