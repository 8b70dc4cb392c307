//! Half-float packing that never writes Inf or NaN: overflow clamps to 65504 and is counted.

use ::half::f16;

/// Largest finite half float.
pub const HALF_MAX: f32 = 65504.0;

/// Converts `v` to half, clamping to `[-65504, 65504]`; returns the value and whether it clamped.
/// NaN becomes 0 (and counts as clamped).
#[inline]
pub fn to_half(v: f32) -> (f16, bool) {
    if v.is_nan() {
        (f16::ZERO, true)
    } else if v.abs() > HALF_MAX {
        (f16::from_f32(HALF_MAX.copysign(v)), true)
    } else {
        (f16::from_f32(v), false)
    }
}

/// Appends `values` as little-endian halves to `out`; returns how many were clamped.
pub fn extend_half(out: &mut Vec<u8>, values: &[f32]) -> u64 {
    let mut clamped = 0;
    for &v in values {
        let (h, c) = to_half(v);
        clamped += c as u64;
        out.extend_from_slice(&h.to_le_bytes());
    }
    clamped
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overflow_clamps_to_half_max_instead_of_infinity() {
        for v in [65519.0f32, 1e6, f32::INFINITY] {
            let (h, c) = to_half(v);
            assert!(c && h.to_f32() == HALF_MAX);
        }
        let (h, c) = to_half(1.5);
        assert!(!c && h.to_f32() == 1.5);
    }
}
