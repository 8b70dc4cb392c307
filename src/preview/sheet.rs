//! The contact sheet: a title, every level of every cube chain as a lat-long strip with its
//! roughness written under it, and a grid of spheres (roughness 0..1 across; rows: a white
//! dielectric from the irradiance cube, the same from SH9, gold, a white metal, and cloth when
//! the bake has sheen), tone mapped and encoded as PNG. Labels use the public-domain 8x8
//! glyphs of `font8x8`; no system font is read. The bytes depend only on the products.
//!
//! With the source environment, three more pairs of rows: the dielectric, gold and white metal
//! by brute force ([`super::reference`]), and the split sum's difference from them in false
//! colour (per pixel, luminance) with the relative error of each sphere's mean printed under it: the bake's error and the split
//! sum's own approximation together.
//!
//! Tone mapping (written on the sheet): linear radiance times `0.18 / mean luminance` of the
//! skybox, then Reinhard `x / (1 + x)` per channel, then the sRGB transfer function.

use super::read::Products;
use super::shade::{Diffuse, Material, Shader};
use crate::cube::SeamlessChain;
use crate::equirect;
use glam::Vec3;
use rayon::prelude::*;

/// Width and height of a level's lat-long strip.
pub const STRIP: (usize, usize) = (128, 64);
/// Sphere diameter and grid cell, in pixels.
pub const SPHERE: usize = 56;
/// Grid cell side.
pub const CELL: usize = 64;
/// Columns of the sphere grid: roughness `0, 0.1, ..., 1`.
pub const COLUMNS: usize = 11;
/// Width of the row labels.
pub const LABEL_W: usize = 136;
/// Margin around everything.
pub const MARGIN: usize = 8;
/// Height of one line of text.
pub const LINE: usize = 12;

/// A rendered sheet: RGB8 pixels and where each part was drawn.
#[derive(Clone)]
pub struct Sheet {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Row-major sRGB bytes, 3 per pixel.
    pub rgb: Vec<u8>,
    /// Every label drawn: `(x, y, text)`, the top-left of its first glyph.
    pub labels: Vec<(usize, usize, String)>,
    /// The sphere grid's rows: `(name, y of the row's top)`.
    pub rows: Vec<(String, usize)>,
    /// Top-left of the grid's first sphere cell.
    pub grid_origin: (usize, usize),
    /// The exposure applied before the tone curve.
    pub exposure: f32,
    /// Per reference material: the relative error of the split-sum sphere's mean luminance
    /// against the brute-force one's, for each roughness column.
    pub differences: Vec<(String, Vec<f64>)>,
    /// Top of the brute-force rows, and the height of one reference-and-difference pair
    /// (`None` without a source).
    pub reference_rows: Option<(usize, usize)>,
    /// The numbers of every brute-force sphere (what `iblbake preview --json` writes).
    pub spheres: Vec<SphereNumbers>,
}

/// One brute-force sphere of the sheet against its split-sum twin, both supersampled
/// [`supersample`]`(r)` sub-pixels a side.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SphereNumbers {
    /// The material's row name.
    pub material: String,
    /// Perceptual roughness.
    pub r: f64,
    /// Mean luminance of the split-sum sphere.
    pub split_sum_mean: f64,
    /// Mean luminance of the brute-force sphere.
    pub brute_force_mean: f64,
    /// RMS over the sphere's pixels of the luminance difference, over the brute-force mean.
    pub rel_rms_per_pixel: f64,
    /// `(split sum - brute force) / brute force` of the sphere's mean luminance.
    pub rel_error_of_mean: f64,
}

/// Sub-pixels a side of each brute-force sphere pixel, and of its split-sum twin, at
/// roughness `r`: enough that between neighbouring sub-pixels at the sphere's centre the
/// mirror direction moves at most half the lobe's width `alpha = r^2` (it moves
/// `4 / (SPHERE ss)` radians), so a sun's or a lamp's highlight is resolved, not hit or missed
/// by sub-pixel centres: 4 from r = 0.2 up, 16 at r = 0.1 and below (a mirror's highlight is
/// never resolved; 16 is the cap).
pub fn supersample(r: f32) -> usize {
    let alpha = (r * r).max(1e-6);
    let need = (8.0 / (SPHERE as f32 * alpha)).ceil() as usize;
    need.clamp(4, 16).next_power_of_two()
}

/// The unit normal at sub-pixel `(sx, sy)` of `ss x ss` in sphere pixel `(x, y)` of a
/// `d x d` square (`None` outside the disc).
pub fn sub_pixel_normal(
    x: usize,
    y: usize,
    sx: usize,
    sy: usize,
    ss: usize,
    d: usize,
) -> Option<Vec3> {
    let s = ss as f32;
    let u = 2.0 * (x as f32 + (sx as f32 + 0.5) / s) / d as f32 - 1.0;
    let v = 1.0 - 2.0 * (y as f32 + (sy as f32 + 0.5) / s) / d as f32;
    let r2 = u * u + v * v;
    (r2 < 1.0).then(|| Vec3::new(u, v, (1.0 - r2).sqrt()))
}

struct Canvas {
    w: usize,
    h: usize,
    px: Vec<[u8; 3]>,
    labels: Vec<(usize, usize, String)>,
}

const BACKGROUND: [u8; 3] = [24, 24, 28];
const INK: [u8; 3] = [230, 230, 230];

impl Canvas {
    fn text(&mut self, x: usize, y: usize, s: &str) {
        self.labels.push((x, y, s.to_string()));
        for (i, ch) in s.chars().enumerate() {
            // ASCII glyphs; anything else draws as a blank cell.
            let glyph = font8x8::legacy::BASIC_LEGACY
                .get(ch as usize)
                .copied()
                .unwrap_or([0; 8]);
            for (gy, row) in glyph.iter().enumerate() {
                for gx in 0..8 {
                    if row >> gx & 1 == 1 {
                        let (px, py) = (x + i * 8 + gx, y + gy);
                        if px < self.w && py < self.h {
                            self.px[py * self.w + px] = INK;
                        }
                    }
                }
            }
        }
    }

    fn put(&mut self, x: usize, y: usize, c: [u8; 3]) {
        if x < self.w && y < self.h {
            self.px[y * self.w + x] = c;
        }
    }
}

fn srgb(v: f32) -> u8 {
    let v = v.clamp(0.0, 1.0);
    let s = if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5) as u8
}

/// Linear radiance to sRGB bytes under `exposure` and the Reinhard curve.
pub fn tone(c: Vec3, exposure: f32) -> [u8; 3] {
    let t = |x: f32| {
        let x = (x * exposure).max(0.0);
        x / (1.0 + x)
    };
    [srgb(t(c.x)), srgb(t(c.y)), srgb(t(c.z))]
}

/// False colour of a relative difference: dark blue 0, blue 2.5 %, red 5 %, yellow 10 %,
/// white from 20 %.
pub fn false_colour(e: f64) -> [u8; 3] {
    const STOPS: [(f64, [f64; 3]); 5] = [
        (0.0, [0.0, 0.0, 48.0]),
        (0.025, [0.0, 80.0, 255.0]),
        (0.05, [255.0, 0.0, 0.0]),
        (0.1, [255.0, 255.0, 0.0]),
        (0.2, [255.0, 255.0, 255.0]),
    ];
    let e = e.max(0.0);
    for w in STOPS.windows(2) {
        let ((a, ca), (b, cb)) = (w[0], w[1]);
        if e <= b {
            let t = (e - a) / (b - a);
            return std::array::from_fn(|i| (ca[i] + (cb[i] - ca[i]) * t).round() as u8);
        }
    }
    [255, 255, 255]
}

/// The sphere grid's materials, by row name.
pub fn materials(p: &Products) -> Vec<(&'static str, Material, Diffuse)> {
    let white = Material {
        base: [0.8, 0.8, 0.8],
        metallic: 0.0,
        sheen: [0.0; 3],
    };
    let mut rows = vec![("dielectric", white, Diffuse::Cube)];
    if p.sh9.is_some() {
        rows.push(("dielectric, SH9", white, Diffuse::Sh9));
    }
    let metal = |base| Material {
        base,
        metallic: 1.0,
        sheen: [0.0; 3],
    };
    rows.push(("gold", metal([1.0, 0.766, 0.336]), Diffuse::Cube));
    rows.push(("white metal", metal([0.95, 0.95, 0.95]), Diffuse::Cube));
    if p.sheen.is_some() {
        rows.push((
            "cloth (sheen)",
            Material {
                base: [0.2, 0.05, 0.05],
                metallic: 0.0,
                sheen: [0.9, 0.9, 0.9],
            },
            Diffuse::Cube,
        ));
    }
    rows
}

/// The unit normal of sphere pixel `(x, y)` in a `d x d` square (`None` outside the disc);
/// the camera looks along -Z, so the visible hemisphere faces +Z.
pub fn sphere_normal(x: usize, y: usize, d: usize) -> Option<Vec3> {
    let u = 2.0 * (x as f32 + 0.5) / d as f32 - 1.0;
    let v = 1.0 - 2.0 * (y as f32 + 0.5) / d as f32;
    let r2 = u * u + v * v;
    (r2 < 1.0).then(|| Vec3::new(u, v, (1.0 - r2).sqrt()))
}

/// One row of the sphere grid, split-sum shaded and tone mapped: `COLUMNS` spheres of
/// `SPHERE x SPHERE` pixels (column-major by sphere, row-major inside), background outside.
pub fn sphere_row(shader: &Shader, m: &Material, from: Diffuse, exposure: f32) -> Vec<[u8; 3]> {
    (0..COLUMNS * SPHERE * SPHERE)
        .into_par_iter()
        .map(|j| {
            let (col, k) = (j / (SPHERE * SPHERE), j % (SPHERE * SPHERE));
            let r = col as f32 / (COLUMNS - 1) as f32;
            match sphere_normal(k % SPHERE, k / SPHERE, SPHERE) {
                Some(n) => tone(shader.shade(n, Vec3::Z, m, r, from), exposure),
                None => BACKGROUND,
            }
        })
        .collect()
}

/// The exposure the sheet and the viewer apply: `0.18 /` the skybox's mean luminance.
pub fn exposure_of(p: &Products) -> f32 {
    let mean = p.skybox.first().map_or(1.0, |c| {
        crate::bright::luminance(c.mean().map(|v| v as f32))
    });
    (0.18 / mean.max(1e-12)) as f32
}

/// Renders the contact sheet of `p`.
pub fn render(p: &Products) -> Sheet {
    let shader = Shader::new(p);
    let mean = p.skybox.first().map_or(1.0, |c| {
        crate::bright::luminance(c.mean().map(|v| v as f32))
    });
    let exposure = (0.18 / mean.max(1e-12)) as f32;
    // The strips: skybox level 0, every specular level, every sheen level.
    let mut strips: Vec<(String, SeamlessChain, usize)> = Vec::new();
    if !p.skybox.is_empty() {
        strips.push(("skybox".into(), SeamlessChain::new(&p.skybox[..1]), 0));
    }
    for (name, chain) in [("r", &p.specular), ("sheen r", &p.sheen)] {
        if let Some((c, levels)) = chain {
            for (k, r) in levels.iter().enumerate() {
                strips.push((
                    format!("{name} {r:.2}"),
                    SeamlessChain::new(std::slice::from_ref(&c[k])),
                    0,
                ));
            }
        }
    }
    let rows = materials(p);
    // The brute-force rows: the materials an engine shades without sheen, from the cube.
    let refs: Vec<(&'static str, Material)> = if p.reference.is_some() {
        rows.iter()
            .filter(|(n, _, from)| *from == Diffuse::Cube && !n.starts_with("cloth"))
            .map(|(n, m, _)| (*n, *m))
            .collect()
    } else {
        Vec::new()
    };
    let grid_w = LABEL_W + COLUMNS * CELL;
    let per_row = ((grid_w - MARGIN) / (STRIP.0 + MARGIN)).max(1);
    let strip_rows = strips.len().div_ceil(per_row);
    let width = 2 * MARGIN + grid_w;
    let strips_top = MARGIN + 2 * LINE;
    let grid_top = strips_top + strip_rows * (STRIP.1 + LINE + MARGIN) + LINE;
    let ref_top = grid_top + rows.len() * CELL + LINE;
    let height = ref_top + refs.len() * (2 * CELL + LINE) + 4 * LINE + MARGIN;
    let mut cv = Canvas {
        w: width,
        h: height,
        px: vec![BACKGROUND; width * height],
        labels: Vec::new(),
    };
    cv.text(MARGIN, MARGIN, &format!("iblbake preview: {}", p.title));
    for (i, (label, chain, _)) in strips.iter().enumerate() {
        let (x0, y0) = (
            MARGIN + (i % per_row) * (STRIP.0 + MARGIN),
            strips_top + (i / per_row) * (STRIP.1 + LINE + MARGIN),
        );
        let px: Vec<[u8; 3]> = (0..STRIP.0 * STRIP.1)
            .into_par_iter()
            .map(|j| {
                let d = equirect::pixel_dir(STRIP.0, STRIP.1, j % STRIP.0, j / STRIP.0).as_vec3();
                tone(chain.sample(d, 0.0), exposure)
            })
            .collect();
        for (j, c) in px.into_iter().enumerate() {
            cv.put(x0 + j % STRIP.0, y0 + j / STRIP.0, c);
        }
        cv.text(x0, y0 + STRIP.1 + 2, label);
    }
    cv.text(
        LABEL_W + MARGIN,
        grid_top - LINE,
        "roughness 0 .. 1 in steps of 0.1",
    );
    let mut row_tops = Vec::new();
    let pad = (CELL - SPHERE) / 2;
    for (ri, (name, m, from)) in rows.iter().enumerate() {
        let top = grid_top + ri * CELL;
        row_tops.push((name.to_string(), top));
        cv.text(MARGIN, top + CELL / 2 - 4, name);
        let cells = sphere_row(&shader, m, *from, exposure);
        for (j, c) in cells.into_iter().enumerate() {
            let (col, k) = (j / (SPHERE * SPHERE), j % (SPHERE * SPHERE));
            cv.put(
                MARGIN + LABEL_W + col * CELL + pad + k % SPHERE,
                top + pad + k / SPHERE,
                c,
            );
        }
    }
    // Reference rows, each followed by its difference row with the numbers under it.
    let mut differences = Vec::new();
    let mut spheres = Vec::new();
    if let Some(src) = &p.reference {
        cv.text(
            LABEL_W + MARGIN,
            ref_top - LINE,
            "brute force (full BRDF) and |split sum - brute force| / brute force, 16x16 samples a pixel at r <= 0.1, 4x4 beyond",
        );
        // Every sphere pixel is supersampled, `supersample(r)` sub-pixels a side, in the split
        // sum and the brute force alike, so the numbers measure the bake and the split sum,
        // not which pixel centres hit a sun's mirror image. Material-independent parts, once
        // per sub-pixel: the Lambert term and the two Fresnel halves of the specular integral.
        let mats: Vec<(Vec3, Vec3, f32, Material)> = refs
            .iter()
            .map(|(_, m)| {
                let base = Vec3::from_array(m.base);
                (
                    base,
                    Vec3::splat(0.04).lerp(base, m.metallic),
                    m.metallic,
                    *m,
                )
            })
            .collect();
        // Per material and pixel: the brute force and the split sum summed over its covered
        // sub-pixels, and how many there are.
        let px: Vec<Vec<(Vec3, Vec3, usize)>> = (0..COLUMNS * SPHERE * SPHERE)
            .into_par_iter()
            .map(|j| {
                let (col, k) = (j / (SPHERE * SPHERE), j % (SPHERE * SPHERE));
                let r = col as f32 / (COLUMNS - 1) as f32;
                let ss = supersample(r);
                let subs = ss * ss;
                let mut acc = vec![(Vec3::ZERO, Vec3::ZERO, 0); mats.len()];
                for q in 0..subs {
                    let Some(n) =
                        sub_pixel_normal(k % SPHERE, k / SPHERE, q % ss, q / ss, ss, SPHERE)
                    else {
                        continue;
                    };
                    // Each sub-pixel takes its own share of the quadratures.
                    let sparts = subs.min(super::reference::SPECULAR_PARTS_MAX);
                    let (s1, s2) = src.specular_terms_part(n, Vec3::Z, r, q % sparts, sparts);
                    let dparts = subs.min(super::reference::DIFFUSE_PARTS_MAX);
                    let lambert = src.diffuse_part(n, q % dparts, dparts);
                    for (a, (base, f0, metallic, m)) in acc.iter_mut().zip(&mats) {
                        a.0 +=
                            *f0 * s1 + (Vec3::ONE - *f0) * s2 + *base * (1.0 - metallic) * lambert;
                        a.1 += shader.shade(n, Vec3::Z, m, r, Diffuse::Cube);
                        a.2 += 1;
                    }
                }
                acc
            })
            .collect();
        let lum = |c: Vec3| 0.2126 * c.x as f64 + 0.7152 * c.y as f64 + 0.0722 * c.z as f64;
        for (ri, (name, _)) in refs.iter().enumerate() {
            let top = ref_top + ri * (2 * CELL + LINE);
            cv.text(MARGIN, top + CELL / 2 - 4, &format!("ref. {name}"));
            cv.text(MARGIN, top + CELL + CELL / 2 - 4, &format!("diff. {name}"));
            let px: Vec<(Vec3, Vec3, usize)> = px.iter().map(|a| a[ri]).collect();
            let mut errs = Vec::new();
            for col in 0..COLUMNS {
                let cell = &px[col * SPHERE * SPHERE..(col + 1) * SPHERE * SPHERE];
                let (mut got, mut sum, mut diff2, mut count) = (0.0, 0.0, 0.0, 0usize);
                for (k, (reference, split, c)) in cell.iter().enumerate() {
                    if *c == 0 {
                        continue;
                    }
                    let (reference, split) = (*reference / *c as f32, *split / *c as f32);
                    let (a, b) = (lum(reference), lum(split));
                    got += b * *c as f64;
                    sum += a * *c as f64;
                    diff2 += (b - a) * (b - a) * *c as f64;
                    count += c;
                    if sphere_normal(k % SPHERE, k / SPHERE, SPHERE).is_some() {
                        let (x, y) = (
                            MARGIN + LABEL_W + col * CELL + pad + k % SPHERE,
                            top + pad + k / SPHERE,
                        );
                        cv.put(x, y, tone(reference, exposure));
                        cv.put(x, y + CELL, false_colour((b - a).abs() / a.max(1e-12)));
                    }
                }
                // The relative error of the sphere's mean luminance: what the sphere reflects
                // in all.
                let e = (got - sum).abs() / sum.max(1e-12);
                let n = count.max(1) as f64;
                spheres.push(SphereNumbers {
                    material: name.to_string(),
                    r: col as f64 / (COLUMNS - 1) as f64,
                    split_sum_mean: got / n,
                    brute_force_mean: sum / n,
                    rel_rms_per_pixel: (diff2 / n).sqrt() / (sum / n).max(1e-12),
                    rel_error_of_mean: (got - sum) / sum.max(1e-12),
                });
                cv.text(
                    MARGIN + LABEL_W + col * CELL + 4,
                    top + 2 * CELL + 1,
                    &format!("{:.1}%", 100.0 * e),
                );
                errs.push(e);
            }
            differences.push((name.to_string(), errs));
        }
    } else if let Some(why) = &p.no_reference {
        cv.text(MARGIN, ref_top, &format!("no brute-force rows: {why}"));
    }
    cv.text(
        MARGIN,
        height - MARGIN - 3 * LINE,
        "diff. colours per pixel: blue 2.5 %, red 5 %, yellow 10 %, white >= 20 %; numbers: sphere mean",
    );
    cv.text(
        MARGIN,
        height - MARGIN - 2 * LINE,
        &format!(
            "tone map: x {exposure:.3} (0.18 / mean luminance {mean:.3}), Reinhard x/(1+x), sRGB"
        ),
    );
    cv.text(
        MARGIN,
        height - MARGIN - LINE,
        "split sum: LUT, chain trilinear at level(r), irradiance cube or SH9; view along -Z",
    );
    Sheet {
        width,
        height,
        rgb: cv.px.into_iter().flatten().collect(),
        labels: cv.labels,
        rows: row_tops,
        grid_origin: (MARGIN + LABEL_W, grid_top),
        exposure,
        reference_rows: p
            .reference
            .is_some()
            .then_some((ref_top - LINE, 2 * CELL + LINE)),
        differences,
        spheres,
    }
}

impl Sheet {
    /// The sheet cut to its title line and the first `pairs` reference-and-difference row
    /// pairs (the whole sheet when it has no brute-force rows).
    pub fn reference_excerpt(&self, pairs: usize) -> Sheet {
        let Some((top, pair)) = self.reference_rows else {
            return self.clone();
        };
        let title = MARGIN + LINE + 4;
        let end = (top + LINE + pairs * pair).min(self.height);
        let row = |y: usize| &self.rgb[3 * y * self.width..3 * (y + 1) * self.width];
        let rgb: Vec<u8> = (0..title).chain(top..end).flat_map(row).copied().collect();
        Sheet {
            width: self.width,
            height: rgb.len() / (3 * self.width),
            rgb,
            labels: Vec::new(),
            rows: Vec::new(),
            grid_origin: (0, 0),
            exposure: self.exposure,
            differences: self.differences.iter().take(pairs).cloned().collect(),
            spheres: self
                .spheres
                .iter()
                .filter(|n| {
                    self.differences
                        .iter()
                        .take(pairs)
                        .any(|d| d.0 == n.material)
                })
                .cloned()
                .collect(),
            reference_rows: None,
        }
    }

    /// Sheets of one width stacked top to bottom.
    pub fn stack(sheets: &[Sheet]) -> Sheet {
        let width = sheets.first().map_or(0, |s| s.width);
        let rgb: Vec<u8> = sheets.iter().flat_map(|s| s.rgb.iter().copied()).collect();
        Sheet {
            width,
            height: sheets.iter().map(|s| s.height).sum(),
            rgb,
            labels: Vec::new(),
            rows: Vec::new(),
            grid_origin: (0, 0),
            exposure: sheets.first().map_or(1.0, |s| s.exposure),
            differences: sheets.iter().flat_map(|s| s.differences.clone()).collect(),
            spheres: sheets.iter().flat_map(|s| s.spheres.clone()).collect(),
            reference_rows: None,
        }
    }

    /// The sheet as PNG bytes.
    pub fn png(&self) -> crate::error::Result<Vec<u8>> {
        let mut out = Vec::new();
        image::codecs::png::PngEncoder::new(&mut out)
            .write_image(
                &self.rgb,
                self.width as u32,
                self.height as u32,
                image::ExtendedColorType::Rgb8,
            )
            .map_err(|e| crate::error::Error::Encode {
                path: "sheet.png".into(),
                reason: e.to_string(),
            })?;
        Ok(out)
    }
}

use image::ImageEncoder as _;
