//! Babylon.js `.env` files (version 2; `Misc/environmentTextureTools` in Babylon's sources):
//! 8 magic bytes, a JSON manifest ended by a NUL, then one PNG a face, level-major, six faces
//! a level, from the finest level down to 1 px. Each face is RGBD as Babylon's `toRGBD` and
//! `fromRGBD` shaders define it: `D = floor(max(255 / max(r, g, b), 1)) / 255` in alpha and
//! `(c D)^(1/2.2)` in the colour channels, decoded as `rgb^2.2 / D`, so values up to 255 are
//! kept and larger ones are clamped (and counted). Each image holds its face bottom row
//! first: Babylon uploads the images flipped (`invertY`), so a face stored top row first
//! shows upside down (a render in Babylon shows it; `cargo xtask renders`).
//!
//! This is the container only; how an engine profile orients the faces and which roughness
//! each level holds is the profile's business.

use crate::cube::Cube;
use crate::error::{Error, Result};
use image::ImageEncoder as _;

/// The magic bytes that open a `.env` file.
pub use super::ENV_MAGIC as MAGIC;

/// The manifest's keys of the spherical polynomial's nine RGB coefficients, in order.
pub const POLYNOMIAL_KEYS: [&str; 9] = ["x", "y", "z", "xx", "yy", "zz", "yz", "zx", "xy"];

/// Babylon's gamma for RGBD's colour channels.
const GAMMA: f32 = 2.2;

/// One texel as RGBD bytes, and whether it was clamped (a channel above 255, or negative).
pub fn to_rgbd(c: [f32; 3]) -> ([u8; 4], bool) {
    let max = c[0].max(c[1]).max(c[2]).max(1e-7);
    // A whole-number divisor in 1..=255, exactly what an 8-bit alpha holds.
    let d = (255.0 / max).max(1.0).floor().min(255.0);
    let mut out = [0u8; 4];
    let mut clamped = max > 255.0;
    for k in 0..3 {
        clamped |= c[k] < 0.0;
        let v = (c[k].max(0.0) * d / 255.0).powf(1.0 / GAMMA).min(1.0);
        out[k] = (v * 255.0).round() as u8;
    }
    out[3] = d as u8;
    (out, clamped)
}

/// One RGBD texel back to linear radiance (Babylon's `fromRGBD`).
pub fn from_rgbd(p: [u8; 4]) -> [f32; 3] {
    let d = p[3].max(1) as f32 / 255.0;
    [0, 1, 2].map(|k| (p[k] as f32 / 255.0).powf(GAMMA) / d)
}

/// Writes a cube chain (finest first, down to 1 px, power-of-two faces) and the irradiance as
/// Babylon's spherical polynomial (`x y z xx yy zz yz zx xy`, RGB each) into `.env` bytes with
/// the given `lodGenerationScale`; returns the bytes and how many texels were clamped.
pub fn encode(
    chain: &[Cube],
    polynomial: &[[f64; 3]; 9],
    lod_generation_scale: f64,
) -> Result<(Vec<u8>, u64)> {
    let width = chain.first().map_or(0, |c| c.size);
    if !width.is_power_of_two() {
        return Err(Error::Option(format!(
            ".env needs a power-of-two face width, not {width}"
        )));
    }
    let levels = width.trailing_zeros() as usize + 1;
    if chain.len() != levels || chain.iter().enumerate().any(|(k, c)| c.size != width >> k) {
        return Err(Error::Option(format!(
            ".env needs every level from {width} px down to 1 px ({levels} levels), not {}",
            chain.len()
        )));
    }
    let mut clamped = 0u64;
    let mut images = Vec::with_capacity(6 * levels);
    for cube in chain {
        let n = cube.size;
        for face in 0..6 {
            let mut rgba = Vec::with_capacity(n * n * 4);
            // Bottom row first: Babylon uploads each image flipped (`invertY`).
            for row in cube.data[face * n * n..(face + 1) * n * n]
                .chunks(n.max(1))
                .rev()
            {
                for t in row {
                    let (p, c) = to_rgbd(*t);
                    clamped += c as u64;
                    rgba.extend_from_slice(&p);
                }
            }
            let mut png = Vec::new();
            image::codecs::png::PngEncoder::new(&mut png)
                .write_image(&rgba, n as u32, n as u32, image::ExtendedColorType::Rgba8)
                .map_err(|e| Error::Encode {
                    path: "environment.env".into(),
                    reason: e.to_string(),
                })?;
            images.push(png);
        }
    }
    let irradiance: serde_json::Map<String, serde_json::Value> = POLYNOMIAL_KEYS
        .iter()
        .zip(polynomial)
        .map(|(k, v)| (k.to_string(), serde_json::json!(v)))
        .collect();
    let mut position = 0usize;
    let mipmaps: Vec<serde_json::Value> = images
        .iter()
        .map(|p| {
            let m = serde_json::json!({ "length": p.len(), "position": position });
            position += p.len();
            m
        })
        .collect();
    let manifest = serde_json::json!({
        "version": 2,
        "width": width,
        "imageType": "image/png",
        "irradiance": irradiance,
        "specular": { "mipmaps": mipmaps, "lodGenerationScale": lod_generation_scale },
    });
    let text = manifest.to_string();
    let mut out = Vec::with_capacity(MAGIC.len() + text.len() + 1 + position);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(text.as_bytes());
    out.push(0);
    for p in &images {
        out.extend_from_slice(p);
    }
    Ok((out, clamped))
}

/// A `.env` file read back: its manifest, face width, and each level's six PNG images.
#[derive(Debug)]
pub struct EnvFile {
    /// The JSON manifest.
    pub manifest: serde_json::Value,
    /// Face width of the finest level.
    pub width: usize,
    /// `levels[k][face]`: the PNG bytes of each face of level `k`.
    pub levels: Vec<Vec<Vec<u8>>>,
}

/// Reads a `.env` file's manifest and images, refusing what Babylon's reader would refuse (a
/// chain that does not reach 1 px, an image outside the file).
pub fn read(bytes: &[u8]) -> std::result::Result<EnvFile, String> {
    let rest = bytes
        .strip_prefix(&MAGIC)
        .ok_or("not a Babylon .env file (no magic bytes)")?;
    let nul = rest
        .iter()
        .position(|b| *b == 0)
        .ok_or("the .env manifest has no NUL terminator")?;
    let manifest: serde_json::Value = serde_json::from_slice(&rest[..nul])
        .map_err(|e| format!("the .env manifest is not JSON: {e}"))?;
    let payload = &rest[nul + 1..];
    if manifest["version"].as_u64() != Some(2) {
        return Err(format!(
            "a .env of version {} is not read (only 2)",
            manifest["version"]
        ));
    }
    let width = manifest["width"]
        .as_u64()
        .filter(|w| w.is_power_of_two() && *w <= 1 << 16)
        .ok_or("the .env width is not a power of two up to 65536")? as usize;
    let levels = width.trailing_zeros() as usize + 1;
    let mips = manifest["specular"]["mipmaps"]
        .as_array()
        .ok_or("the .env manifest has no specular.mipmaps")?;
    if mips.len() != 6 * levels {
        return Err(format!(
            "a .env {width} px wide holds {} images; Babylon reads exactly {}",
            mips.len(),
            6 * levels
        ));
    }
    let mut out = Vec::with_capacity(levels);
    for level in mips.chunks(6) {
        let mut faces = Vec::with_capacity(6);
        for m in level {
            let (Some(pos), Some(len)) = (m["position"].as_u64(), m["length"].as_u64()) else {
                return Err("a .env image has no position or length".into());
            };
            let img = usize::try_from(pos)
                .ok()
                .zip(usize::try_from(len).ok())
                .and_then(|(p, l)| payload.get(p..p.checked_add(l)?))
                .ok_or("a .env image lies outside the file")?;
            faces.push(img.to_vec());
        }
        out.push(faces);
    }
    Ok(EnvFile {
        manifest,
        width,
        levels: out,
    })
}

/// The manifest's spherical polynomial (`None` when a coefficient is missing).
pub fn polynomial(manifest: &serde_json::Value) -> Option<[[f64; 3]; 9]> {
    let mut p = [[0.0; 3]; 9];
    for (pi, key) in p.iter_mut().zip(POLYNOMIAL_KEYS) {
        for (c, v) in pi.iter_mut().enumerate() {
            *v = manifest["irradiance"][key][c].as_f64()?;
        }
    }
    Some(p)
}

/// Decodes one RGBD PNG face of `n x n` texels to linear radiance, rows top to bottom.
pub fn decode_face(png: &[u8], n: usize) -> std::result::Result<Vec<[f32; 3]>, String> {
    let img = image::load_from_memory_with_format(png, image::ImageFormat::Png)
        .map_err(|e| format!("a .env face is not a PNG: {e}"))?
        .into_rgba8();
    if (img.width() as usize, img.height() as usize) != (n, n) {
        return Err(format!(
            "a .env face is {}x{} where its level is {n} px",
            img.width(),
            img.height()
        ));
    }
    let rows: Vec<[f32; 3]> = img.pixels().map(|p| from_rgbd(p.0)).collect();
    // The image holds the face bottom row first (see [`encode`]).
    Ok(rows.chunks(n.max(1)).rev().flatten().copied().collect())
}

/// A `.env`'s chain decoded to cubes (finest first, in the file's frame, as Babylon decodes
/// RGBD), beside the file itself.
pub fn decode_chain(bytes: &[u8]) -> std::result::Result<(EnvFile, Vec<Cube>), String> {
    let file = read(bytes)?;
    let mut chain = Vec::with_capacity(file.levels.len());
    for (k, faces) in file.levels.iter().enumerate() {
        let n = file.width >> k;
        let mut data = Vec::with_capacity(6 * n * n);
        for (f, png) in faces.iter().enumerate() {
            data.extend(decode_face(png, n).map_err(|e| format!("level {k}, face {f}: {e}"))?);
        }
        chain.push(Cube { size: n, data });
    }
    Ok((file, chain))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rgbd_keeps_values_up_to_255_within_its_8_bit_step() {
        // The step of an 8-bit channel at value v (gamma 2.2 after scaling by D): the
        // derivative of (x / 255)^2.2 / D at half a code, relative to v.
        for v in [1e-3f32, 0.02, 0.18, 0.5, 1.0, 3.7, 20.0, 100.0, 254.0] {
            for c in [[v, v, v], [v, 0.5 * v, 0.25 * v]] {
                let (p, clamped) = to_rgbd(c);
                assert!(!clamped, "{c:?}");
                let back = from_rgbd(p);
                let d = p[3] as f32 / 255.0;
                for k in 0..3 {
                    let code = (c[k] * d).powf(1.0 / GAMMA) * 255.0;
                    let step = GAMMA * (code / 255.0).powf(GAMMA - 1.0) / 255.0 / d;
                    assert!(
                        (back[k] - c[k]).abs() <= 0.5 * step + 1e-7,
                        "{c:?} channel {k}: {} (step {step})",
                        back[k]
                    );
                }
            }
        }
        let (p, clamped) = to_rgbd([300.0, 1.0, 0.0]);
        assert!(clamped && p[3] == 1 && p[0] == 255, "{p:?}");
    }

    #[test]
    fn a_chain_to_1_px_round_trips_through_the_container() {
        let chain =
            Cube::from_fn(8, |f, x, y| [0.1 + f as f32, 0.5 * x as f32, y as f32]).mip_chain();
        let poly = [[0.25f64, 0.5, 1.0]; 9];
        let (bytes, clamped) = encode(&chain, &poly, 1.0).unwrap();
        assert_eq!(clamped, 0);
        let env = read(&bytes).unwrap();
        assert_eq!((env.width, env.levels.len()), (8, 4));
        assert_eq!(env.manifest["irradiance"]["zx"][2], 1.0);
        assert_eq!(env.manifest["specular"]["lodGenerationScale"], 1.0);
        for (k, cube) in chain.iter().enumerate() {
            let n = cube.size;
            for f in 0..6 {
                let texels = decode_face(&env.levels[k][f], n).unwrap();
                for (a, b) in texels.iter().zip(&cube.data[f * n * n..(f + 1) * n * n]) {
                    let (p, _) = to_rgbd(*b);
                    assert_eq!(*a, from_rgbd(p), "level {k} face {f}");
                }
            }
        }
        // A chain that stops short of 1 px, or a width that is no power of two, is refused.
        assert!(encode(&chain[..3], &poly, 1.0).is_err());
        let odd = Cube::from_fn(6, |_, _, _| [1.0; 3]).mip_chain();
        assert!(encode(&odd, &poly, 1.0).is_err());
        let mut cut = bytes.clone();
        cut.truncate(bytes.len() - 1);
        assert!(read(&cut).unwrap_err().contains("outside"));
    }
}
