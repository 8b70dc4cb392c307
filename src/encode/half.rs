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
    use ::half::slice::HalfFloatSliceExt;
    // Nothing to clamp (a NaN fails the comparison too): the slice conversion, eight lanes
    // at a time where the CPU has F16C, rounds as `f16::from_f32` does.
    if values.iter().all(|v| v.abs() <= HALF_MAX) {
        const BLOCK: usize = 1024;
        let start = out.len();
        out.resize(start + 2 * values.len(), 0);
        let mut halves = [f16::ZERO; BLOCK];
        for (dst, block) in out[start..].chunks_mut(2 * BLOCK).zip(values.chunks(BLOCK)) {
            let h = &mut halves[..block.len()];
            h.convert_from_f32_slice(block);
            for (d, h) in dst.chunks_exact_mut(2).zip(h.iter()) {
                d.copy_from_slice(&h.to_le_bytes());
            }
        }
        return 0;
    }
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
    fn the_slice_conversion_rounds_as_the_value_by_value_one() {
        // Values in range (the fast path), with ties, subnormals and the largest half.
        let values: Vec<f32> = (0..20_000)
            .map(|i| (i as f32 - 10_000.0) * 0.000_123_4 * (1.0 + (i % 7) as f32))
            .chain([65504.0, -65504.0, 1e-7, 6.1e-5, 1.0 + 1.0 / 2048.0])
            .collect();
        let mut fast = Vec::new();
        assert_eq!(extend_half(&mut fast, &values), 0);
        let slow: Vec<u8> = values
            .iter()
            .flat_map(|&v| to_half(v).0.to_le_bytes())
            .collect();
        assert_eq!(fast, slow);
    }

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
