//! Packed 32-bit HDR texels, each rounded to the nearest representable value:
//! RGB9E5 (`E5B9G9R9_UFLOAT_PACK32`): three 9-bit mantissas sharing a 5-bit exponent, the
//! packing of EXT_texture_shared_exponent; and B10G11R11 (`B10G11R11_UFLOAT_PACK32`,
//! GL's R11F_G11F_B10F): unsigned 11-bit floats for R and G (5-bit exponent, 6-bit
//! mantissa) and a 10-bit one for B (5-bit mantissa), R in the low bits. Neither ever
//! produces NaN/Inf: out-of-range values clamp to the largest representable (counted) and
//! negatives and NaN to 0.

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

/// Largest value of an unsigned 11-bit float (R and G of B10G11R11): `(2 - 2^-6) * 2^15`.
pub const UF11_MAX: f32 = 65024.0;
/// Largest value of an unsigned 10-bit float (B of B10G11R11): `(2 - 2^-5) * 2^15`.
pub const UF10_MAX: f32 = 64512.0;

/// Rounds `v` to the nearest unsigned float with a 5-bit exponent (bias 15) and `mbits`
/// mantissa bits (ties to even); returns the code and whether `v` was out of range.
fn pack_small_float(v: f32, mbits: u32) -> (u32, bool) {
    let max = (2.0 - 2f64.powi(-(mbits as i32))) * 32768.0;
    if v.is_nan() {
        return (0, true);
    }
    if v <= 0.0 {
        return (0, v < 0.0);
    }
    let x = v as f64;
    let max_code = (30 << mbits) | ((1 << mbits) - 1);
    if x > max {
        return (max_code, true);
    }
    // Below 2^-14 the format is denormal: steps of 2^(-14 - mbits). Above, the step of
    // exponent e is 2^(e - mbits), and a mantissa that rounds up to 2^(mbits+1) carries into
    // the exponent through the sum below.
    let e = if x < 2f64.powi(-14) {
        -14
    } else {
        ((v.to_bits() >> 23) & 0xff) as i32 - 127
    };
    let m = (x / 2f64.powi(e - mbits as i32)).round_ties_even() as u32;
    let code = if e == -14 && m < (1 << mbits) {
        m
    } else {
        (((e + 15) as u32) << mbits) + m - (1 << mbits)
    };
    (code.min(max_code), false)
}

fn unpack_small_float(code: u32, mbits: u32) -> f32 {
    let e = (code >> mbits) as i32;
    let m = (code & ((1 << mbits) - 1)) as f64;
    let scale = 2f64.powi(-(mbits as i32));
    (if e == 0 {
        m * scale * 2f64.powi(-14)
    } else {
        (1.0 + m * scale) * 2f64.powi(e - 15)
    }) as f32
}

/// Packs linear RGB as B10G11R11 (R in bits 0..11, G in 11..22, B in 22..32); returns the
/// word and whether any channel was clamped.
pub fn pack_b10g11r11(rgb: [f32; 3]) -> (u32, bool) {
    let (r, cr) = pack_small_float(rgb[0], 6);
    let (g, cg) = pack_small_float(rgb[1], 6);
    let (b, cb) = pack_small_float(rgb[2], 5);
    (r | (g << 11) | (b << 22), cr || cg || cb)
}

/// Unpacks a B10G11R11 word.
pub fn unpack_b10g11r11(w: u32) -> [f32; 3] {
    [
        unpack_small_float(w & 0x7ff, 6),
        unpack_small_float((w >> 11) & 0x7ff, 6),
        unpack_small_float(w >> 22, 5),
    ]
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

    #[test]
    fn b10g11r11_represents_simple_values_exactly_and_clamps_above_its_range() {
        for v in [[0.0, 0.0, 0.0], [1.0, 0.5, 0.25], [65024.0, 3.0, 64512.0]] {
            assert_eq!(unpack_b10g11r11(pack_b10g11r11(v).0), v);
        }
        let (w, clamped) = pack_b10g11r11([1e6, 1.0, 1e6]);
        assert!(clamped);
        assert_eq!(unpack_b10g11r11(w), [65024.0, 1.0, 64512.0]);
        // The smallest denormal of the 11-bit float is 2^-20.
        assert_eq!(
            unpack_b10g11r11(pack_b10g11r11([2f32.powi(-20), 0.0, 0.0]).0)[0],
            2f32.powi(-20)
        );
    }

    #[test]
    fn b10g11r11_rounds_to_nearest_with_ties_to_even() {
        // 11-bit floats between 1 and 2 step by 1/64; 1 + 1/128 is a tie, 1 + 1.01/128 is not.
        assert_eq!(
            unpack_b10g11r11(pack_b10g11r11([1.0 + 1.0 / 128.0, 0.0, 0.0]).0)[0],
            1.0
        );
        assert_eq!(
            unpack_b10g11r11(pack_b10g11r11([1.0 + 1.01 / 128.0, 0.0, 0.0]).0)[0],
            1.0 + 1.0 / 64.0
        );
        // A mantissa rounding up carries into the exponent: just below 2 becomes 2.
        assert_eq!(
            unpack_b10g11r11(pack_b10g11r11([1.999, 0.0, 0.0]).0)[0],
            2.0
        );
        // The denormal / normal boundary carries too.
        let just_below = 2f32.powi(-14) * (1.0 - 1.0 / 256.0);
        assert_eq!(
            unpack_b10g11r11(pack_b10g11r11([just_below, 0.0, 0.0]).0)[0],
            2f32.powi(-14)
        );
    }
}
