//! BC6H_UFLOAT blocks through Intel's ISPC texture compressor (`intel_tex_2`, prebuilt
//! kernels), and their decoding through `bcdec_rs`. Faces narrower than a block are padded
//! by repeating their last row and column, as GPUs expect of 1- and 2-px levels.

use super::half::to_half;

/// Appends the BC6H blocks of one `w x h` face of `channels` floats (RGB read, alpha
/// ignored); returns how many values were clamped to `[0, 65504]`.
pub fn extend_blocks(
    out: &mut Vec<u8>,
    values: &[f32],
    channels: usize,
    w: usize,
    h: usize,
) -> u64 {
    let (bw, bh) = (w.div_ceil(4) * 4, h.div_ceil(4) * 4);
    let mut clamped = 0;
    let mut rgba = Vec::with_capacity(bw * bh * 8);
    for y in 0..bh {
        for x in 0..bw {
            let t = &values[(y.min(h - 1) * w + x.min(w - 1)) * channels..];
            for c in 0..3 {
                let v = t[c];
                let (hv, c) = to_half(v.max(0.0));
                // A padding texel repeats one already counted.
                clamped += ((c || v < 0.0) && x < w && y < h) as u64;
                rgba.extend_from_slice(&hv.to_le_bytes());
            }
            rgba.extend_from_slice(&::half::f16::ONE.to_le_bytes());
        }
    }
    let surface = intel_tex_2::RgbaSurface {
        data: &rgba,
        width: bw as u32,
        height: bh as u32,
        stride: (bw * 8) as u32,
    };
    out.extend(intel_tex_2::bc6h::compress_blocks(
        &intel_tex_2::bc6h::basic_settings(),
        &surface,
    ));
    clamped
}

/// Decodes the BC6H_UFLOAT blocks of `faces` faces of `w x h` texels to RGBA floats (alpha 1).
pub fn decode_blocks(bytes: &[u8], w: usize, h: usize, faces: usize) -> Vec<f32> {
    let (bx, by) = (w.div_ceil(4), h.div_ceil(4));
    let mut out = vec![1.0f32; faces * w * h * 4];
    let mut block = [0.0f32; 48];
    for f in 0..faces {
        for j in 0..by {
            for i in 0..bx {
                let k = (f * by + j) * bx + i;
                // decode_level refuses a short level before it comes here.
                let Some(src) = bytes.get(k * 16..k * 16 + 16) else {
                    return out;
                };
                bcdec_rs::bc6h_float(src, &mut block, 12, false);
                for y in 0..4 {
                    for x in 0..4 {
                        let (px, py) = (i * 4 + x, j * 4 + y);
                        if px < w && py < h {
                            let o = ((f * h + py) * w + px) * 4;
                            out[o..o + 3]
                                .copy_from_slice(&block[y * 12 + x * 3..y * 12 + x * 3 + 3]);
                        }
                    }
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clamped_values_are_counted_once_each_padding_included() {
        // A 4x4 face (no padding) with one negative and one above the half range.
        let mut v = vec![1.0f32; 4 * 4 * 3];
        v[5 * 3] = -1.0;
        v[9 * 3 + 2] = 1e5;
        assert_eq!(extend_blocks(&mut Vec::new(), &v, 3, 4, 4), 2);
        // A 2x2 face padded to a block: its last texel is repeated 9 times, counted once.
        let mut v = vec![1.0f32; 2 * 2 * 3];
        v[3 * 3 + 1] = -2.0;
        assert_eq!(extend_blocks(&mut Vec::new(), &v, 3, 2, 2), 1);
        let mut out = Vec::new();
        assert_eq!(extend_blocks(&mut out, &[1.0; 12], 3, 2, 2), 0);
        assert_eq!(out.len(), 16, "one block");
    }

    #[test]
    fn blocks_decode_to_the_texels_they_were_encoded_from_in_place() {
        // Faces of 8x6 (a partial block row) whose every 4x4 block is one colour, distinct
        // across blocks and faces: a constant block is two equal endpoints, kept to at least
        // 10 bits of mantissa (2^-10 relative), so each texel comes back within 0.2 % of its
        // own block's colour, and in its own place.
        let (w, h, faces) = (8, 6, 2);
        let colour = |f: usize, x: usize, y: usize| {
            let b = (f * 2 + y / 4) * 2 + x / 4;
            [
                0.5 + b as f32,
                2.0 + 0.25 * b as f32,
                8.0 / (1.0 + b as f32),
            ]
        };
        let mut out = Vec::new();
        for f in 0..faces {
            let v: Vec<f32> = (0..w * h).flat_map(|i| colour(f, i % w, i / w)).collect();
            extend_blocks(&mut out, &v, 3, w, h);
        }
        let back = decode_blocks(&out, w, h, faces);
        for f in 0..faces {
            for y in 0..h {
                for x in 0..w {
                    let (want, o) = (colour(f, x, y), ((f * h + y) * w + x) * 4);
                    for c in 0..3 {
                        let got = back[o + c];
                        assert!(
                            (got - want[c]).abs() <= 2e-3 * want[c],
                            "face {f} ({x}, {y}) channel {c}: {got} vs {}",
                            want[c]
                        );
                    }
                    assert_eq!(back[o + 3], 1.0);
                }
            }
        }
    }
}
