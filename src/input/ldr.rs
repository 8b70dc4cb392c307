//! 8- and 16-bit PNG and JPEG inputs: sRGB-decoded to linear, with the warning that an LDR sky
//! holds no sun energy (its brightest value is 1, before `--exposure`).

use crate::cube::Rgb;

/// The sRGB transfer function's inverse (IEC 61966-2-1) of a value in `[0, 1]`.
pub fn srgb_to_linear(v: f32) -> f32 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

/// Decodes PNG or JPEG bytes to linear RGB: `(width, height, pixels)`.
#[cfg(feature = "ldr")]
pub fn decode(bytes: &[u8]) -> Result<(usize, usize, Vec<Rgb>), String> {
    if bytes.starts_with(&[0xFF, 0xD8]) && !jpeg_is_complete(bytes) {
        return Err("the JPEG ends before its image data does (no end-of-image marker after its last scan): truncated".into());
    }
    if bytes.starts_with(b"\x89PNG") && !bytes.windows(8).any(|w| w == b"IEND\xAE\x42\x60\x82") {
        return Err("the PNG ends before its IEND chunk: truncated".into());
    }
    let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| format!("bad PNG/JPEG data: {e}"))?;
    let mut limits = image::Limits::default();
    limits.max_alloc = Some(crate::limits::max_memory());
    reader.limits(limits);
    let img = reader
        .decode()
        .map_err(|e| format!("bad PNG/JPEG data: {e}"))?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    let pixels = match img.color().bytes_per_pixel() / img.color().channel_count() {
        1 => {
            let lut: Vec<f32> = (0..=255)
                .map(|i| srgb_to_linear(i as f32 / 255.0))
                .collect();
            img.to_rgb8()
                .pixels()
                .map(|p| [lut[p[0] as usize], lut[p[1] as usize], lut[p[2] as usize]])
                .collect()
        }
        // to_rgb32f maps 16 bits to [0, 1] without decoding sRGB.
        _ => img
            .to_rgb32f()
            .pixels()
            .map(|p| p.0.map(srgb_to_linear))
            .collect(),
    };
    Ok((w, h, pixels))
}

/// Whether a JPEG's last scan (`SOS`, FF DA) is followed by its end-of-image marker (FF D9):
/// in entropy-coded data FF is only followed by 00 or a restart marker, so a file cut inside
/// its image data lacks it. A decoder would fill what is missing with grey.
#[cfg(feature = "ldr")]
fn jpeg_is_complete(b: &[u8]) -> bool {
    let sos = b.windows(2).rposition(|w| w == [0xFF, 0xDA]);
    sos.is_some_and(|i| b[i..].windows(2).any(|w| w == [0xFF, 0xD9]))
}

/// Without the `ldr` feature, PNG and JPEG input is refused.
#[cfg(not(feature = "ldr"))]
pub fn decode(_bytes: &[u8]) -> Result<(usize, usize, Vec<Rgb>), String> {
    Err("is a PNG/JPEG file; this build of iblbake has no `ldr` feature to read it".into())
}

/// The warning an LDR input gets.
pub fn warning(path: &std::path::Path) -> String {
    format!(
        "{}: an LDR (8/16-bit sRGB) sky holds no sun energy (its brightest value is 1 before --exposure): lighting from it is flat; bake an HDR source where the sun matters",
        path.display()
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_decoding_hits_its_published_points() {
        assert_eq!(srgb_to_linear(0.0), 0.0);
        assert!((srgb_to_linear(1.0) - 1.0).abs() < 1e-6);
        // sRGB 0.5 is 0.214 linear; the linear segment ends at 0.04045 -> 0.003131.
        assert!((srgb_to_linear(0.5) - 0.214_041).abs() < 1e-5);
        assert!((srgb_to_linear(0.04045) - 0.003_130_8).abs() < 1e-6);
    }
}
