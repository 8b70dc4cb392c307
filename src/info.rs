//! Describes a KTX2 or EXR file (what `iblbake info` prints), read through the `ktx2` and
//! `exr` crates rather than this crate's writers.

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
        let r = ktx2::Reader::new(&bytes).map_err(|e| bad(format!("bad KTX2: {e:?}")))?;
        let h = r.header();
        let _ = writeln!(s, "{}: KTX2", path.display());
        let _ = writeln!(s, "  format      {:?}", h.format);
        let _ = writeln!(s, "  size        {} x {}", h.pixel_width, h.pixel_height);
        let _ = writeln!(s, "  faces       {}", h.face_count);
        let _ = writeln!(s, "  levels      {}", h.level_count);
        for (k, l) in r.levels().enumerate() {
            let w = (h.pixel_width >> k).max(1);
            let _ = writeln!(s, "    level {k}: {w} px, {} bytes", l.data.len());
        }
        for (k, v) in r.key_value_data() {
            let v = String::from_utf8_lossy(v);
            let _ = writeln!(s, "  {k:<11} {}", v.trim_end_matches('\0'));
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
    } else {
        return Err(bad("not a KTX2 or OpenEXR file".into()));
    }
    Ok(s)
}
