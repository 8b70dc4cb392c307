//! RGB9E5 (`E5B9G9R9_UFLOAT_PACK32`): three 9-bit mantissas sharing a 5-bit exponent, the
//! packing of EXT_texture_shared_exponent. Never produces NaN/Inf: out-of-range values clamp
//! to the largest representable 65408 (counted) and negatives and NaN to 0.

const MANTISSA_BITS: i32 = 9;
const BIAS: i32 = 15;
const MAX_EXP: i32 = 31;

/// Largest value RGB9E5 represents: `511/512 * 2^16`.
pub const RGB9E5_MAX: f32 = 65408.0;

/// Packs linear RGB; returns the word and whether any channel was clamped.
pub fn pack_rgb9e5(rgb: [f32; 3]) -> (u32, bool) {
    let mut clamped = false;
    let c = rgb.map(|v| {
        if v.is_nan() || v > RGB9E5_MAX {
            clamped = true;
            if v.is_nan() {
                0.0
            } else {
                RGB9E5_MAX as f64
            }
        } else {
            (v as f64).max(0.0)
        }
    });
    let maxc = c[0].max(c[1]).max(c[2]);
    let floor_log2 = if maxc > 0.0 {
        maxc.log2().floor() as i32
    } else {
        -BIAS - 1
    };
    let mut exp = floor_log2.max(-BIAS - 1) + 1 + BIAS;
    let scale = |e: i32| 2f64.powi(e - BIAS - MANTISSA_BITS);
    let max_m = (maxc / scale(exp) + 0.5).floor() as i32;
    if max_m == 1 << MANTISSA_BITS {
        exp += 1;
    }
    let exp = exp.clamp(0, MAX_EXP);
    let m = c.map(|v| ((v / scale(exp) + 0.5).floor() as u32).min(511));
    (
        m[0] | (m[1] << 9) | (m[2] << 18) | ((exp as u32) << 27),
        clamped,
    )
}

/// Unpacks an RGB9E5 word.
pub fn unpack_rgb9e5(w: u32) -> [f32; 3] {
    let exp = (w >> 27) as i32;
    let scale = 2f64.powi(exp - BIAS - MANTISSA_BITS);
    [w & 511, (w >> 9) & 511, (w >> 18) & 511].map(|m| (m as f64 * scale) as f32)
}

/// Appends RGBA floats (alpha ignored) as little-endian RGB9E5 words; returns the clamp count.
pub fn extend_rgb9e5(out: &mut Vec<u8>, rgba: &[f32]) -> u64 {
    let mut clamped = 0;
    for t in rgba.chunks_exact(4) {
        let (w, c) = pack_rgb9e5([t[0], t[1], t[2]]);
        clamped += c as u64;
        out.extend_from_slice(&w.to_le_bytes());
    }
    clamped
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rgb9e5_represents_simple_values_exactly() {
        for v in [[0.0, 0.0, 0.0], [1.0, 0.5, 0.25], [65408.0, 0.0, 1024.0]] {
            assert_eq!(unpack_rgb9e5(pack_rgb9e5(v).0), v);
        }
    }
}
