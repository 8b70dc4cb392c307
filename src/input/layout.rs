//! Cube inputs and how an image's pixels are laid out: lat-long, crosses, strips.
//!
//! Crosses follow the layout `cmft` and `cmgen` read (docs/conventions.md, "Cube inputs"):
//! a horizontal cross (4:3) holds `+Y` above `-X +Z +X -Z` above `-Y`, every face in the
//! cube's own texel orientation (CONVENTIONS.md's table, as KTX2 and DDS store faces); a
//! vertical cross (3:4) holds `+Y` above `-X +Z +X` above `-Y` above `-Z`, the last turned by
//! 180 degrees. A strip is our own EXR layout, `N x 6N` with the faces top to bottom in face
//! order, or `6N x N` with them left to right. A cube input becomes the lat-long environment
//! the filters read by an area-weighted resample ([`cube_to_latlong`]); its skybox comes from
//! the cube itself (`Cube::resampled`).

use super::Environment;
use crate::colour::luminance;
use crate::cube::{self, Cube, Rgb};
use crate::equirect;
use rayon::prelude::*;

/// How the input image's pixels are laid out (`--input-layout`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum InputLayout {
    /// From the content and shape: 2:1 lat-long, 4:3 or 3:4 cross (with empty corner cells),
    /// 1:6 or 6:1 strip; six face files for a directory or a `{face}` pattern; KTX2 and DDS
    /// cubes as cubes.
    #[default]
    Auto,
    /// A lat-long image of any shape (a warning unless 2:1).
    Latlong,
    /// A horizontal (4:3) or vertical (3:4) cross, corner cells not checked.
    Cross,
    /// An `N x 6N` or `6N x N` strip.
    Strip,
}

/// A decoded image before its layout is read.
pub struct Image {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Row-major linear RGB.
    pub pixels: Vec<Rgb>,
}

/// What an image's layout made of it.
pub enum Laid {
    /// A lat-long environment.
    Latlong(Environment),
    /// A cube, with the layout's name.
    Cube(Cube, &'static str),
}

/// Face cells `(column, row, turned by 180 degrees)` of a cross, in face order (also how
/// `--layout cross` writes one).
pub fn cross_cells(vertical: bool) -> [(usize, usize, bool); 6] {
    // Both crosses hold +X, -X, +Y, -Y, +Z in the same cells; -Z is right of +X in the
    // horizontal one, below -Y and turned in the vertical one.
    let minus_z = if vertical {
        (1, 3, true)
    } else {
        (3, 1, false)
    };
    [
        (2, 1, false),
        (0, 1, false),
        (1, 0, false),
        (1, 2, false),
        (1, 1, false),
        minus_z,
    ]
}

/// The cube a cross holds (faces `n` wide).
fn from_cross(img: &Image, n: usize, vertical: bool) -> Cube {
    let cells = cross_cells(vertical);
    Cube::from_fn(n, |f, x, y| {
        let (cx, cy, turned) = cells[f];
        let (x, y) = if turned {
            (n - 1 - x, n - 1 - y)
        } else {
            (x, y)
        };
        img.pixels[(cy * n + y) * img.width + cx * n + x]
    })
}

/// Mean luminance of the cross's face cells and of its empty cells.
fn cross_means(img: &Image, n: usize, vertical: bool) -> (f64, f64) {
    let cells = cross_cells(vertical);
    let (cols, rows) = if vertical { (3, 4) } else { (4, 3) };
    let (mut face, mut empty, mut nf, mut ne) = (0.0, 0.0, 0usize, 0usize);
    for cy in 0..rows {
        for cx in 0..cols {
            let used = cells.iter().any(|c| c.0 == cx && c.1 == cy);
            let mut s = 0.0;
            for y in 0..n {
                for x in 0..n {
                    s += luminance(img.pixels[(cy * n + y) * img.width + cx * n + x]);
                }
            }
            if used {
                face += s;
                nf += n * n;
            } else {
                empty += s;
                ne += n * n;
            }
        }
    }
    (face / nf.max(1) as f64, empty / ne.max(1) as f64)
}

/// Reads `img`'s layout; `name` names the file in errors. `Err` is the one-line reason.
pub fn read(img: Image, layout: InputLayout) -> Result<Laid, String> {
    let (w, h) = (img.width, img.height);
    let cross = |vertical: bool| -> Result<usize, String> {
        let (a, b) = if vertical { (3, 4) } else { (4, 3) };
        if w % a != 0 || h % b != 0 || w / a != h / b || w == 0 {
            return Err(format!(
                "is {w}x{h}, not a {} cross ({a}:{b} with a whole number of pixels per face)",
                if vertical { "vertical" } else { "horizontal" }
            ));
        }
        Ok(w / a)
    };
    let strip = || -> Option<(usize, bool)> {
        if w > 0 && h == 6 * w {
            Some((w, true))
        } else if h > 0 && w == 6 * h {
            Some((h, false))
        } else {
            None
        }
    };
    let from_strip = |n: usize, vertical: bool| {
        Cube::from_fn(n, |f, x, y| {
            if vertical {
                img.pixels[(f * n + y) * w + x]
            } else {
                img.pixels[y * w + f * n + x]
            }
        })
    };
    match layout {
        InputLayout::Latlong => Ok(Laid::Latlong(Environment {
            width: w,
            height: h,
            pixels: img.pixels,
        })),
        InputLayout::Strip => match strip() {
            Some((n, v)) => Ok(Laid::Cube(from_strip(n, v), strip_name(v))),
            None => Err(format!("is {w}x{h}, not a strip (N x 6N or 6N x N)")),
        },
        InputLayout::Cross => {
            let vertical = 3 * h == 4 * w;
            let n = cross(vertical)?;
            Ok(Laid::Cube(
                from_cross(&img, n, vertical),
                cross_name(vertical),
            ))
        }
        InputLayout::Auto => {
            if w == 2 * h {
                return Ok(Laid::Latlong(Environment {
                    width: w,
                    height: h,
                    pixels: img.pixels,
                }));
            }
            if 3 * w == 4 * h || 3 * h == 4 * w {
                let vertical = 3 * h == 4 * w;
                let n = cross(vertical)?;
                let (face, empty) = cross_means(&img, n, vertical);
                // A cross's unused cells are black; 1 % of the faces' mean allows an LDR
                // file's compression noise.
                if empty > 0.01 * face {
                    return Err(format!(
                        "is {w}x{h} ({}) but its empty cross cells are not empty (mean luminance {empty:.3e} against the faces' {face:.3e}): neither a 2:1 lat-long nor a cross; pass --input-layout cross or latlong to say which it is",
                        if vertical { "3:4" } else { "4:3" }
                    ));
                }
                return Ok(Laid::Cube(
                    from_cross(&img, n, vertical),
                    cross_name(vertical),
                ));
            }
            if let Some((n, v)) = strip() {
                return Ok(Laid::Cube(from_strip(n, v), strip_name(v)));
            }
            // Any other shape: the lat-long mapping, with the warning validation gives.
            Ok(Laid::Latlong(Environment {
                width: w,
                height: h,
                pixels: img.pixels,
            }))
        }
    }
}

fn cross_name(vertical: bool) -> &'static str {
    if vertical {
        "vertical cross (3:4; cmft/cmgen face orientation, -Z turned 180 degrees)"
    } else {
        "horizontal cross (4:3; cmft/cmgen face orientation)"
    }
}

fn strip_name(vertical: bool) -> &'static str {
    if vertical {
        "strip N x 6N (faces top to bottom in face order)"
    } else {
        "strip 6N x N (faces left to right in face order)"
    }
}

/// Sub-cells per lat-long pixel side in [`cube_to_latlong`].
pub const SUBCELLS: usize = 4;
/// Sub-cells per side where a pixel straddles texels of very different radiance.
pub const FINE_SUBCELLS: usize = 32;

/// Calls `f(texel index, sub-cell solid angle)` for the `m x m` sub-cells of lat-long pixel
/// `(col, row)` of `w x h` (exact solid angles), each at the texel its centre falls in.
fn for_subcells(
    n: usize,
    w: usize,
    h: usize,
    col: usize,
    row: usize,
    m: usize,
    mut f: impl FnMut(usize, f64),
) {
    let (t0, t1) = equirect::row_theta(h, row);
    let (p0, p1) = equirect::col_phi(w, col);
    for a in 0..m {
        let ta = t0 + (t1 - t0) * a as f64 / m as f64;
        let tb = t0 + (t1 - t0) * (a + 1) as f64 / m as f64;
        let om = (ta.cos() - tb.cos()) * (p1 - p0) / m as f64;
        for b in 0..m {
            let phi = p0 + (p1 - p0) * (b as f64 + 0.5) / m as f64;
            let d = equirect::dir(0.5 * (ta + tb), phi).as_vec3();
            f(cube::dir_to_index(n, d), om);
        }
    }
}

/// The lat-long environment `4N x 2N` of a cube `N` wide, area-weighted and energy-exact.
///
/// Each pixel is split into `SUBCELLS x SUBCELLS` sub-cells of exact solid angle (or
/// `FINE_SUBCELLS x FINE_SUBCELLS` where the texels it reads differ by more than 2x: the edge
/// of a lamp or the sun), each reading the texel its centre falls in. The sub-cells that
/// land in a texel cover nearly, not exactly, its solid angle; each texel's contribution is
/// scaled by its exact solid angle over that coverage, so every texel hands the lat-long
/// exactly its own energy (`L_t Omega_t`) and the two integrate to the same total.
pub fn cube_to_latlong(c: &Cube) -> Environment {
    let n = c.size;
    let (w, h) = (4 * n, 2 * n);
    let mean = luminance(c.mean().map(|v| v as f32));
    // Sub-cells per side for every pixel: fine where the texels it reads differ.
    let m: Vec<usize> = (0..w * h)
        .into_par_iter()
        .map(|i| {
            let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
            for_subcells(n, w, h, i % w, i / w, SUBCELLS, |t, _| {
                let l = luminance(c.data[t]);
                lo = lo.min(l);
                hi = hi.max(l);
            });
            if hi > 2.0 * lo + 0.01 * mean {
                FINE_SUBCELLS
            } else {
                SUBCELLS
            }
        })
        .collect();
    // Each texel's coverage by sub-cells, summed in pixel order.
    let mut coverage = vec![0.0f64; 6 * n * n];
    for i in 0..w * h {
        for_subcells(n, w, h, i % w, i / w, m[i], |t, om| coverage[t] += om);
    }
    let omega = cube::face_solid_angles(n);
    let scale: Vec<f64> = coverage
        .iter()
        .enumerate()
        .map(|(t, &cov)| {
            let exact = omega[t % (n * n)];
            if cov > 0.0 {
                exact / cov
            } else {
                0.0
            }
        })
        .collect();
    let pixels: Vec<Rgb> = (0..w * h)
        .into_par_iter()
        .map(|i| {
            let (mut acc, mut wsum) = ([0.0f64; 3], 0.0f64);
            for_subcells(n, w, h, i % w, i / w, m[i], |t, om| {
                let p = c.data[t];
                for k in 0..3 {
                    acc[k] += p[k] as f64 * om * scale[t];
                }
                wsum += om;
            });
            acc.map(|v| (v / wsum) as f32)
        })
        .collect();
    Environment {
        width: w,
        height: h,
        pixels,
    }
}
