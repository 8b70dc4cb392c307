//! Per-channel image statistics with the definitions and layout of `oiiotool --stats`:
//! min, max, average and population standard deviation over the finite values, and counts
//! of NaN, Inf and finite values, accumulated in f64. For any `.hdr`/`.exr` input (as
//! decoded, before the bad-texel policy) and any KTX2 or EXR this crate writes.

use crate::encode::Precision;
use crate::error::{Error, Result};
use std::fmt::Write;
use std::path::Path;

/// Statistics of one channel.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ChannelStats {
    /// Channel name (R, G, B, A, ...).
    pub name: String,
    /// Smallest finite value.
    pub min: f64,
    /// Largest finite value.
    pub max: f64,
    /// Mean of the finite values.
    pub avg: f64,
    /// Population standard deviation of the finite values.
    pub stddev: f64,
    /// NaN values.
    pub nan: u64,
    /// Infinite values.
    pub inf: u64,
    /// Finite values.
    pub finite: u64,
}

/// Statistics of one image (a file, or one level / face of a KTX2 file).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ImageStats {
    /// What the image is: the file, and the level and face where it applies.
    pub label: String,
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// One entry per channel, in R, G, B, A order, then the rest by name.
    pub channels: Vec<ChannelStats>,
}

#[derive(Default, Clone)]
struct Acc {
    min: f64,
    max: f64,
    sum: f64,
    sum2: f64,
    nan: u64,
    inf: u64,
    finite: u64,
}

impl Acc {
    fn new() -> Self {
        Acc {
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            ..Default::default()
        }
    }
    fn add(&mut self, v: f32) {
        if v.is_nan() {
            self.nan += 1;
        } else if v.is_infinite() {
            self.inf += 1;
        } else {
            let v = v as f64;
            self.min = self.min.min(v);
            self.max = self.max.max(v);
            self.sum += v;
            self.sum2 += v * v;
            self.finite += 1;
        }
    }
    fn finish(&self, name: &str) -> ChannelStats {
        let n = self.finite.max(1) as f64;
        let avg = self.sum / n;
        ChannelStats {
            name: name.to_string(),
            min: if self.finite > 0 { self.min } else { 0.0 },
            max: if self.finite > 0 { self.max } else { 0.0 },
            avg,
            stddev: (self.sum2 / n - avg * avg).max(0.0).sqrt(),
            nan: self.nan,
            inf: self.inf,
            finite: self.finite,
        }
    }
}

/// Statistics of interleaved `values` with channels `names`.
pub fn of_values(
    label: &str,
    width: usize,
    height: usize,
    names: &[&str],
    values: &[f32],
) -> ImageStats {
    let n = names.len();
    let mut acc = vec![Acc::new(); n];
    for px in values.chunks_exact(n) {
        for (a, v) in acc.iter_mut().zip(px) {
            a.add(*v);
        }
    }
    ImageStats {
        label: label.to_string(),
        width,
        height,
        channels: acc.iter().zip(names).map(|(a, nm)| a.finish(nm)).collect(),
    }
}

fn channel_rank(name: &str) -> (usize, String) {
    let r = ["R", "G", "B", "A"]
        .iter()
        .position(|c| *c == name)
        .unwrap_or(4);
    (r, name.to_string())
}

fn exr_stats(path: &Path, bytes: &[u8]) -> crate::error::Result<Vec<ImageStats>> {
    use exr::prelude::*;
    let bad = |e: exr::error::Error| crate::error::Error::Decode {
        path: path.to_path_buf(),
        reason: format!("bad OpenEXR: {e}"),
    };
    let img = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_buffered(std::io::Cursor::new(bytes))
        .map_err(bad)?;
    let layer = img.layer_data;
    let (w, h) = (layer.size.width(), layer.size.height());
    let mut chans: Vec<(String, Vec<f32>)> = layer
        .channel_data
        .list
        .iter()
        .map(|c| {
            let v: Vec<f32> = match &c.sample_data {
                FlatSamples::F16(s) => s.iter().map(|x| x.to_f32()).collect(),
                FlatSamples::F32(s) => s.clone(),
                FlatSamples::U32(s) => s.iter().map(|x| *x as f32).collect(),
            };
            (c.name.to_string(), v)
        })
        .collect();
    chans.sort_by_key(|(n, _)| channel_rank(n));
    let names: Vec<&str> = chans.iter().map(|(n, _)| n.as_str()).collect();
    let mut inter = Vec::with_capacity(w * h * names.len());
    for i in 0..w * h {
        for (_, v) in &chans {
            inter.push(v[i]);
        }
    }
    Ok(vec![of_values(
        &path.display().to_string(),
        w,
        h,
        &names,
        &inter,
    )])
}

/// What [`ktx2_stats`] reports for each level.
#[derive(Clone, Copy, PartialEq)]
enum Split {
    /// Level 0 only, all faces as one image.
    First,
    /// Every level, all faces of a level as one image.
    Levels,
    /// Every level and every face separately.
    Faces,
}

fn ktx2_stats(path: &Path, bytes: &[u8], split: Split) -> Result<Vec<ImageStats>> {
    let bad = |r: String| Error::Decode {
        path: path.to_path_buf(),
        reason: r,
    };
    let r = crate::encode::ktx2::reader(bytes).map_err(bad)?;
    let h = r.header();
    let faces = h.face_count.max(1) as usize;
    // Every format this crate writes, inflated when supercompressed; the RGB-only packed and
    // block formats decode to RGBA with alpha 1 and are reported as RGB.
    let wanted = if split == Split::First { 1 } else { usize::MAX };
    let (precision, channels, levels) =
        crate::encode::ktx2::decode_levels(bytes, wanted).map_err(bad)?;
    let rgb_only = !matches!(precision, Precision::Half | Precision::Float32);
    let names: Vec<&str> = match (channels, rgb_only) {
        (2, _) => vec!["R", "G"],
        (_, true) => vec!["R", "G", "B"],
        _ => vec!["R", "G", "B", "A"],
    };
    let mut out = Vec::new();
    for (k, values) in levels.into_iter().enumerate() {
        let (w, hh) = (
            (h.pixel_width as usize >> k).max(1),
            (h.pixel_height.max(1) as usize >> k).max(1),
        );
        let values: Vec<f32> = if rgb_only {
            values
                .chunks_exact(4)
                .flat_map(|t| [t[0], t[1], t[2]])
                .collect()
        } else {
            values
        };
        let label = path.display().to_string();
        if split == Split::Faces && faces > 1 {
            let per = values.len() / faces;
            for f in 0..faces {
                out.push(of_values(
                    &format!("{label} level {k} face {f}"),
                    w,
                    hh,
                    &names,
                    &values[f * per..(f + 1) * per],
                ));
            }
        } else {
            // All faces of a level as one N x 6N image, as the EXR of the level holds them.
            out.push(of_values(
                &format!("{label} level {k}"),
                w,
                hh * faces,
                &names,
                &values,
            ));
        }
        if split == Split::First {
            break;
        }
    }
    Ok(out)
}

/// Statistics of a KTX1 cube this crate wrote (Filament's files): level 0, or every level
/// and face.
fn ktx1_stats(path: &Path, bytes: &[u8], all_levels: bool) -> Result<Vec<ImageStats>> {
    let bad = |r: String| Error::Decode {
        path: path.to_path_buf(),
        reason: r,
    };
    let k = crate::encode::ktx1::read(bytes).map_err(|e| bad(format!("bad KTX1: {e}")))?;
    let label = path.display().to_string();
    let faces = k.faces as usize;
    let mut out = Vec::new();
    for level in 0..if all_levels { k.levels.len() } else { 1 } {
        let values = k.level_rgb(level).map_err(bad)?;
        let n = (k.width as usize >> level).max(1);
        push_cube_level(&mut out, &label, level, n, faces, &values, all_levels);
    }
    Ok(out)
}

/// One RGB cube level's statistics, `faces` faces of `n x n`: each face apart (labelled by
/// level and face) when `each_face`, else all of them as one `N x faces N` image.
fn push_cube_level(
    out: &mut Vec<ImageStats>,
    label: &str,
    level: usize,
    n: usize,
    faces: usize,
    values: &[f32],
    each_face: bool,
) {
    if each_face {
        let per = values.len() / faces.max(1);
        for (f, face) in values.chunks(per.max(1)).enumerate() {
            out.push(of_values(
                &format!("{label} level {level} face {f}"),
                n,
                n,
                &["R", "G", "B"],
                face,
            ));
        }
    } else {
        out.push(of_values(label, n, n * faces, &["R", "G", "B"], values));
    }
}

/// A Babylon `.env`'s texels as Babylon decodes them (RGBD), like a KTX1 cube.
#[cfg(feature = "ldr")]
fn env_stats(path: &Path, bytes: &[u8], all_levels: bool) -> Result<Vec<ImageStats>> {
    let (_, chain) = crate::encode::env::decode_chain(bytes).map_err(|reason| Error::Decode {
        path: path.to_path_buf(),
        reason,
    })?;
    let label = path.display().to_string();
    let mut out = Vec::new();
    for (level, cube) in chain
        .iter()
        .enumerate()
        .take(if all_levels { usize::MAX } else { 1 })
    {
        let values: Vec<f32> = cube.data.iter().flatten().copied().collect();
        push_cube_level(&mut out, &label, level, cube.size, 6, &values, all_levels);
    }
    Ok(out)
}

#[cfg(not(feature = "ldr"))]
fn env_stats(path: &Path, _: &[u8], _: bool) -> Result<Vec<ImageStats>> {
    Err(Error::Decode {
        path: path.to_path_buf(),
        reason: "a Babylon .env has PNG faces, which needs the `ldr` feature".into(),
    })
}

/// Statistics of the file at `path` (level 0 only unless `all_levels`; then every level and
/// every cube face separately).
pub fn of_file(path: &Path, all_levels: bool) -> Result<Vec<ImageStats>> {
    let bytes = std::fs::read(path).map_err(|source| Error::Read {
        path: path.to_path_buf(),
        source,
    })?;
    if bytes.starts_with(&[0xAB, b'K', b'T', b'X', b' ', b'2', b'0']) {
        ktx2_stats(
            path,
            &bytes,
            if all_levels {
                Split::Faces
            } else {
                Split::First
            },
        )
    } else if bytes.starts_with(&[0x76, 0x2f, 0x31, 0x01]) {
        exr_stats(path, &bytes)
    } else if bytes.starts_with(&crate::encode::ktx1::IDENTIFIER) {
        ktx1_stats(path, &bytes, all_levels)
    } else if bytes.starts_with(&crate::encode::ENV_MAGIC) {
        env_stats(path, &bytes, all_levels)
    } else {
        let env = crate::input::decode(path, &bytes)?;
        let flat: Vec<f32> = env.pixels.iter().flatten().copied().collect();
        Ok(vec![of_values(
            &path.display().to_string(),
            env.width,
            env.height,
            &["R", "G", "B"],
            &flat,
        )])
    }
}

/// Statistics of every level of a KTX2 file (all faces of a level as one `N x 6N` image, as
/// the level's EXR holds them); for any other file, the same as [`of_file`].
pub fn of_file_levels(path: &Path) -> Result<Vec<ImageStats>> {
    let bytes = std::fs::read(path).map_err(|source| Error::Read {
        path: path.to_path_buf(),
        source,
    })?;
    if bytes.starts_with(&[0xAB, b'K', b'T', b'X', b' ', b'2', b'0']) {
        ktx2_stats(path, &bytes, Split::Levels)
    } else {
        of_file(path, false)
    }
}

/// The statistics as `oiiotool --stats` lays them out.
pub fn format_like_oiiotool(s: &ImageStats) -> String {
    let mut out = String::new();
    let row = |f: &dyn Fn(&ChannelStats) -> String| {
        s.channels.iter().map(f).collect::<Vec<_>>().join(" ")
    };
    let _ = writeln!(
        out,
        "{:<20} : {:>5} x {:>5}, {} channel",
        s.label,
        s.width,
        s.height,
        s.channels.len()
    );
    let _ = writeln!(
        out,
        "    Stats Min: {} (float)",
        row(&|c| format!("{:.6}", c.min))
    );
    let _ = writeln!(
        out,
        "    Stats Max: {} (float)",
        row(&|c| format!("{:.6}", c.max))
    );
    let _ = writeln!(
        out,
        "    Stats Avg: {} (float)",
        row(&|c| format!("{:.6}", c.avg))
    );
    let _ = writeln!(
        out,
        "    Stats StdDev: {} (float)",
        row(&|c| format!("{:.6}", c.stddev))
    );
    let _ = writeln!(out, "    Stats NanCount: {} ", row(&|c| c.nan.to_string()));
    let _ = writeln!(out, "    Stats InfCount: {} ", row(&|c| c.inf.to_string()));
    let _ = writeln!(
        out,
        "    Stats FiniteCount: {} ",
        row(&|c| c.finite.to_string())
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_use_population_stddev_over_finite_values() {
        let s = of_values("t", 5, 1, &["R"], &[1.0, 2.0, 3.0, f32::NAN, f32::INFINITY]);
        let c = &s.channels[0];
        assert_eq!((c.min, c.max, c.avg), (1.0, 3.0, 2.0));
        assert!((c.stddev - (2.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!((c.nan, c.inf, c.finite), (1, 1, 3));
    }
}
