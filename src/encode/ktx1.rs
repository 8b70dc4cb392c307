//! KTX 1.1 writing and reading, for engines that load KTX1 cubes (Filament's `Ktx1Reader`):
//! RGB texels as R11F_G11F_B10F (in cmgen's header form, which Filament's texture loader
//! takes), RGB16F or RGB32F; every level of the chain, faces in `+X, -X, +Y, -Y, +Z, -Z`
//! order; key/value pairs as NUL-terminated strings.

use super::Precision;
use crate::error::{Error, Result};

/// The 12-byte KTX1 file identifier.
pub const IDENTIFIER: [u8; 12] = [
    0xAB, b'K', b'T', b'X', b' ', b'1', b'1', 0xBB, b'\r', b'\n', 0x1A, b'\n',
];

/// GL enums of a KTX1 header: `(glType, glTypeSize, glFormat, glInternalFormat,
/// glBaseInternalFormat)` of RGB texels at `precision`.
pub fn gl_format(precision: Precision) -> Option<[u32; 5]> {
    const RGB: u32 = 0x1907;
    Some(match precision {
        // R11F_G11F_B10F as cmgen writes it: glType and glBaseInternalFormat the internal
        // format's enum, glTypeSize 1. Filament's web build aborts on the KTX1 specification's
        // form (glType UNSIGNED_INT_10F_11F_11F_REV, size 4, base RGB) when it makes the
        // texture ("combination of internal format=29 and {format=4, type=15} is not
        // supported"; `cargo xtask renders`), though its Ktx1Bundle parses either.
        Precision::B10g11r11 => [0x8C3A, 1, RGB, 0x8C3A, 0x8C3A],
        // HALF_FLOAT, RGB16F
        Precision::Half => [0x140B, 2, RGB, 0x881B, RGB],
        // FLOAT, RGB32F
        Precision::Float32 => [0x1406, 4, RGB, 0x8815, RGB],
        Precision::Rgb9e5 | Precision::Bc6h => return None,
    })
}

/// The precision of a KTX1 header's `glInternalFormat`, for the formats [`gl_format`] names.
pub fn precision_of(gl_internal_format: u32) -> Option<Precision> {
    Precision::ALL
        .into_iter()
        .find(|p| gl_format(*p).is_some_and(|f| f[3] == gl_internal_format))
}

fn push_u32(out: &mut Vec<u8>, v: u32) {
    out.extend_from_slice(&v.to_le_bytes());
}

/// Encodes a cube chain (`levels[k]` holds the six faces of level `k` as RGBA floats, alpha
/// ignored) as KTX1 at `precision` with the given key/value pairs; returns the bytes and how
/// many values were clamped.
pub fn encode_cube(
    size: usize,
    levels: &[Vec<f32>],
    precision: Precision,
    key_values: &[(&str, &str)],
) -> Result<(Vec<u8>, u64)> {
    let gl = gl_format(precision).ok_or_else(|| {
        Error::Option(format!(
            "KTX1 is written as b10g11r11, half or float32, not {}",
            precision.name()
        ))
    })?;
    let mut kvd = Vec::new();
    for (k, v) in key_values {
        let len = k.len() + 1 + v.len() + 1;
        push_u32(&mut kvd, len as u32);
        kvd.extend_from_slice(k.as_bytes());
        kvd.push(0);
        kvd.extend_from_slice(v.as_bytes());
        kvd.push(0);
        while kvd.len() % 4 != 0 {
            kvd.push(0);
        }
    }
    let mut out = IDENTIFIER.to_vec();
    push_u32(&mut out, 0x0403_0201);
    for v in gl {
        push_u32(&mut out, v);
    }
    for v in [size as u32, size as u32, 0, 0, 6, levels.len() as u32] {
        push_u32(&mut out, v);
    }
    push_u32(&mut out, kvd.len() as u32);
    out.extend(kvd);
    let mut clamped = 0;
    for (k, level) in levels.iter().enumerate() {
        let n = (size >> k).max(1);
        let rgb: Vec<f32> = level
            .chunks_exact(4)
            .flat_map(|t| [t[0], t[1], t[2]])
            .collect();
        let (bytes, c) = super::encode_level(precision, 3, (n, n, 6), &rgb)?;
        clamped += c;
        let face = bytes.len() / 6;
        // For a non-array cubemap, imageSize is the size of one face.
        push_u32(&mut out, face as u32);
        for f in 0..6 {
            out.extend_from_slice(&bytes[f * face..(f + 1) * face]);
            while !out.len().is_multiple_of(4) {
                out.push(0);
            }
        }
    }
    Ok((out, clamped))
}

/// A KTX1 file as read back.
#[derive(Clone, Debug)]
pub struct Ktx1 {
    /// `glType, glTypeSize, glFormat, glInternalFormat, glBaseInternalFormat`.
    pub gl: [u32; 5],
    /// Width of level 0.
    pub width: u32,
    /// Height of level 0.
    pub height: u32,
    /// Faces (6 for a cubemap).
    pub faces: u32,
    /// Key/value pairs, values without their trailing NUL.
    pub key_values: Vec<(String, Vec<u8>)>,
    /// Per level, per face, the bytes.
    pub levels: Vec<Vec<Vec<u8>>>,
}

/// Reads a little-endian KTX1 file; a truncated or inconsistent one is an error.
pub fn read(bytes: &[u8]) -> std::result::Result<Ktx1, String> {
    if !bytes.starts_with(&IDENTIFIER) {
        return Err("not a KTX1 file".into());
    }
    let word = |i: usize| -> std::result::Result<u32, String> {
        bytes
            .get(i..i + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .ok_or_else(|| "truncated KTX1 header".to_string())
    };
    if word(12)? != 0x0403_0201 {
        return Err("big-endian KTX1 is not read".into());
    }
    let h: Vec<u32> = (0..13)
        .map(|i| word(16 + 4 * i))
        .collect::<std::result::Result<_, _>>()?;
    let (width, height, faces, levels_n, kvd_len) = (h[5], h[6], h[9], h[10].max(1), h[11]);
    if faces != 1 && faces != 6 {
        return Err(format!("numberOfFaces {faces} is neither 1 nor 6"));
    }
    let mut at = 64usize;
    let kvd_end = at
        .checked_add(kvd_len as usize)
        .filter(|e| *e <= bytes.len())
        .ok_or("key/value data runs past the end")?;
    let mut key_values = Vec::new();
    while at + 4 <= kvd_end {
        let len = word(at)? as usize;
        let entry = bytes
            .get(at + 4..at + 4 + len)
            .filter(|_| at + 4 + len <= kvd_end)
            .ok_or("a key/value entry runs past its block")?;
        let nul = entry.iter().position(|b| *b == 0).unwrap_or(entry.len());
        let key = String::from_utf8_lossy(&entry[..nul]).into_owned();
        let mut value = entry.get(nul + 1..).unwrap_or(&[]).to_vec();
        if value.last() == Some(&0) {
            value.pop();
        }
        key_values.push((key, value));
        at += 4 + len.div_ceil(4) * 4;
    }
    at = kvd_end;
    let mut levels = Vec::new();
    for _ in 0..levels_n.min(32) {
        let size = word(at)? as usize;
        at += 4;
        let mut face_bytes = Vec::new();
        for _ in 0..faces {
            let data = bytes
                .get(at..at + size)
                .ok_or("a level's image data runs past the end")?;
            face_bytes.push(data.to_vec());
            at += size.div_ceil(4) * 4;
        }
        levels.push(face_bytes);
    }
    Ok(Ktx1 {
        gl: [h[0], h[1], h[2], h[3], h[4]],
        width,
        height,
        faces,
        key_values,
        levels,
    })
}

impl Ktx1 {
    /// The value of `key`, as text.
    pub fn value(&self, key: &str) -> Option<String> {
        self.key_values
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| String::from_utf8_lossy(v).into_owned())
    }

    /// Checks that every face of every level holds the bytes its size takes (formats iblbake
    /// reads; others pass unchecked).
    pub fn check(&self) -> std::result::Result<(), String> {
        let Some(precision) = precision_of(self.gl[3]) else {
            return Ok(());
        };
        for (k, faces) in self.levels.iter().enumerate() {
            let n = (self.width as usize >> k.min(63)).max(1);
            let m = (self.height.max(1) as usize >> k.min(63)).max(1);
            let expected = super::level_bytes(precision, 3, (n, m, 1));
            for f in faces {
                if expected != Some(f.len() as u64) {
                    return Err(format!(
                        "level {k} holds {} bytes a face; a {n}x{m} face takes {}",
                        f.len(),
                        expected.map_or("more than 2^64".into(), |e| e.to_string())
                    ));
                }
            }
        }
        Ok(())
    }

    /// The texels of level `k`, all faces, as RGB floats.
    pub fn level_rgb(&self, k: usize) -> std::result::Result<Vec<f32>, String> {
        let precision = precision_of(self.gl[3])
            .ok_or_else(|| format!("unsupported glInternalFormat {:#x}", self.gl[3]))?;
        let n = (self.width as usize >> k).max(1);
        let mut out = Vec::new();
        for face in self.levels.get(k).ok_or("no such level")? {
            let v =
                super::decode_level(precision, 3, (n, n, 1), face).map_err(|e| e.to_string())?;
            match precision {
                // The packed format decodes to RGBA.
                Precision::B10g11r11 => {
                    out.extend(v.chunks_exact(4).flat_map(|t| [t[0], t[1], t[2]]))
                }
                _ => out.extend(v),
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_face_count_other_than_1_or_6_is_refused() {
        let level = vec![1.0f32; 6 * 4 * 4 * 4];
        let (bytes, _) = encode_cube(4, &[level], Precision::Half, &[]).unwrap();
        let back = read(&bytes).unwrap();
        assert_eq!(
            (back.faces, back.levels.len(), back.levels[0].len()),
            (6, 1, 6)
        );
        // numberOfFaces is the header's tenth word (offset 16 + 4 * 9).
        for faces in [0u32, 2, 3, 5, 7] {
            let mut b = bytes.clone();
            b[52..56].copy_from_slice(&faces.to_le_bytes());
            let e = read(&b).map(|_| ()).unwrap_err();
            assert!(
                e.contains(&format!("numberOfFaces {faces}")),
                "{faces}: {e}"
            );
        }
    }
}
