//! Describes a KTX2, KTX1, EXR or Babylon `.env` file (what `iblbake info` prints), read
//! through the `ktx2`, `exr` and `image` crates rather than this crate's writers.

use crate::error::{Error, Result};
use std::fmt::Write;
use std::path::Path;

/// A human-readable description of the file at `path`.
pub fn describe(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|source| Error::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let bad = |reason: String| Error::Decode {
        path: path.to_path_buf(),
        reason,
    };
    let mut s = String::new();
    if bytes.starts_with(&[0xAB, b'K', b'T', b'X', b' ', b'2', b'0']) {
        let r = crate::encode::ktx2::reader(&bytes).map_err(bad)?;
        crate::encode::ktx2::check(&bytes).map_err(bad)?;
        let h = r.header();
        let _ = writeln!(s, "{}: KTX2", path.display());
        let _ = writeln!(
            s,
            "  format      {}",
            crate::encode::ktx2::format_name(h.format)
        );
        let _ = writeln!(s, "  size        {} x {}", h.pixel_width, h.pixel_height);
        let _ = writeln!(s, "  faces       {}", h.face_count);
        let _ = writeln!(s, "  levels      {}", h.level_count);
        let sc = match h.supercompression_scheme {
            None => "none".to_string(),
            Some(x) => format!("{x:?}"),
        };
        let _ = writeln!(s, "  supercompression {sc}");
        for (k, l) in r.levels().enumerate() {
            let w = (h.pixel_width >> k).max(1);
            let _ = if h.supercompression_scheme.is_some() {
                writeln!(
                    s,
                    "    level {k}: {w} px, {} bytes ({} inflated)",
                    l.data.len(),
                    l.uncompressed_byte_length
                )
            } else {
                writeln!(s, "    level {k}: {w} px, {} bytes", l.data.len())
            };
        }
        for (k, v) in r.key_value_data() {
            let v = String::from_utf8_lossy(v);
            let _ = writeln!(s, "  {k:<11} {}", v.trim_end_matches('\0'));
        }
    } else if bytes.starts_with(&crate::encode::ktx1::IDENTIFIER) {
        let k = crate::encode::ktx1::read(&bytes).map_err(|e| bad(format!("bad KTX1: {e}")))?;
        k.check().map_err(|e| bad(format!("bad KTX1: {e}")))?;
        let format = match crate::encode::ktx1::precision_of(k.gl[3]) {
            Some(crate::Precision::B10g11r11) => "R11F_G11F_B10F".to_string(),
            Some(crate::Precision::Half) => "RGB16F".to_string(),
            Some(crate::Precision::Float32) => "RGB32F".to_string(),
            _ => format!("glInternalFormat {:#06x}", k.gl[3]),
        };
        let _ = writeln!(s, "{}: KTX1", path.display());
        let _ = writeln!(
            s,
            "  format      {format} (glType {:#06x}, glFormat {:#06x})",
            k.gl[0], k.gl[2]
        );
        let _ = writeln!(s, "  size        {} x {}", k.width, k.height);
        let _ = writeln!(s, "  faces       {}", k.faces);
        let _ = writeln!(s, "  levels      {}", k.levels.len());
        for (i, l) in k.levels.iter().enumerate() {
            let w = (k.width >> i).max(1);
            let bytes: usize = l.iter().map(Vec::len).sum();
            let _ = writeln!(s, "    level {i}: {w} px, {bytes} bytes");
        }
        for (key, v) in &k.key_values {
            let v = String::from_utf8_lossy(v);
            let v = v.trim_end().replace('\n', " | ");
            let _ = writeln!(s, "  {key:<11} {v}");
        }
    } else if bytes.starts_with(&[0x76, 0x2f, 0x31, 0x01]) {
        let meta = exr::meta::MetaData::read_from_buffered(std::io::Cursor::new(&bytes), false)
            .map_err(|e| bad(format!("bad OpenEXR: {e}")))?;
        let _ = writeln!(
            s,
            "{}: OpenEXR, {} part(s)",
            path.display(),
            meta.headers.len()
        );
        for h in meta.headers.iter() {
            let ch: Vec<String> = h
                .channels
                .list
                .iter()
                .map(|c| format!("{}:{:?}", c.name, c.sample_type))
                .collect();
            let _ = writeln!(
                s,
                "  {} x {}, {:?}, channels {}",
                h.layer_size.width(),
                h.layer_size.height(),
                h.compression,
                ch.join(" ")
            );
        }
    } else if bytes.starts_with(&crate::encode::ENV_MAGIC) {
        describe_env(&bytes, path, &mut s).map_err(bad)?;
    } else {
        return Err(bad("not a KTX2, KTX1, OpenEXR or Babylon .env file".into()));
    }
    Ok(s)
}

#[cfg(not(feature = "ldr"))]
fn describe_env(_: &[u8], _: &Path, _: &mut String) -> std::result::Result<(), String> {
    Err("a Babylon .env has PNG faces, which needs the `ldr` feature".into())
}

/// A `.env`'s manifest and chain; every face is decoded, so a damaged image is an error.
#[cfg(feature = "ldr")]
fn describe_env(bytes: &[u8], path: &Path, s: &mut String) -> std::result::Result<(), String> {
    let (env, chain) = crate::encode::env::decode_chain(bytes)?;
    let m = &env.manifest;
    let _ = writeln!(
        s,
        "{}: Babylon .env, version {}",
        path.display(),
        m["version"]
    );
    let _ = writeln!(
        s,
        "  image type  {}",
        m["imageType"].as_str().unwrap_or("?")
    );
    let _ = writeln!(s, "  size        {} x {}", env.width, env.width);
    let _ = writeln!(s, "  levels      {}", env.levels.len());
    let scale = &m["specular"]["lodGenerationScale"];
    let _ = writeln!(s, "  lodGenerationScale {scale}");
    let (mut clamped, mut peak) = (0usize, 0f32);
    for (k, (faces, cube)) in env.levels.iter().zip(&chain).enumerate() {
        for t in &cube.data {
            let max = t[0].max(t[1]).max(t[2]);
            peak = peak.max(max);
            clamped += usize::from(max >= 254.0);
        }
        let bytes: usize = faces.iter().map(Vec::len).sum();
        let _ = writeln!(s, "    level {k}: {} px, {bytes} bytes", cube.size);
    }
    let _ = writeln!(s, "  peak        {peak} ({clamped} texels at RGBD's 255)");
    for key in crate::encode::env::POLYNOMIAL_KEYS {
        let _ = writeln!(s, "  polynomial {key:<3} {}", m["irradiance"][key]);
    }
    Ok(())
}
