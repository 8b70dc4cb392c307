//! A sub-cell splat, for a source finer than the cube (more pixels around its equator than
//! the cube's four side faces have texels).
//!
//! Every source pixel is split into sub-cells no wider than two thirds of the smallest cube
//! texel (bright-set pixels four times finer); each sub-cell's exact solid angle carries its
//! radiance to the texel its centre falls in. A texel holds the mean of the ordinary
//! sub-cells it received, scaled by the share of it the bright pixels do not cover, plus the
//! bright sub-cells' energy over its exact solid angle: a constant source comes back
//! exactly and a sun of a few pixels keeps its energy. Where every texel averages many
//! pixels this costs a few nanoseconds a pixel, where the exact strips would take a step
//! for every pixel row of every strip.

use super::Resampled;
use crate::bright::BrightSet;
use crate::cube::{self, FACES};
use crate::equirect;
use crate::input::Environment;
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::f64::consts::{FRAC_PI_4, PI};

/// Largest number of sub-cells a pixel is split into along one axis.
const MAX_SPLIT: usize = 256;

const MARGIN: f64 = 0.02;

/// Whether a source row with polar range `[t0, t1]` can touch `face`.
fn row_may_touch(face: usize, (t0, t1): (f64, f64)) -> bool {
    let top = 0.9553166181245093 + MARGIN; // acos(1/sqrt(3)): the face corners' polar angle
    match face {
        2 => t0 <= top,
        3 => t1 >= PI - top,
        _ => t1 >= FRAC_PI_4 - MARGIN && t0 <= 3.0 * FRAC_PI_4 + MARGIN,
    }
}

/// Whether a source column with azimuth range `[p0, p1]` can touch `face` (any column can
/// touch the top and bottom faces).
fn col_may_touch(face: usize, (p0, p1): (f64, f64)) -> bool {
    let centre = match face {
        0 => 0.0,
        1 => PI,
        4 => 0.5 * PI,
        5 => -0.5 * PI,
        _ => return true,
    };
    let mid = 0.5 * (p0 + p1);
    let diff = (mid - centre + PI).rem_euclid(2.0 * PI) - PI;
    diff.abs() <= FRAC_PI_4 + 0.5 * (p1 - p0) + MARGIN
}

/// `(cos, sin)` of every sub-column's azimuth for one split count, as two arrays.
struct SubColumns {
    cos: Vec<f32>,
    sin: Vec<f32>,
}

/// How the source is cut into sub-cells for a cube `n` wide.
struct Grid<'a> {
    env: &'a Environment,
    bright: &'a BrightSet,
    n: usize,
    split_v: usize,
    split_u: &'a [usize],
    phis: &'a BTreeMap<usize, SubColumns>,
}

impl Grid<'_> {
    /// Per texel of `face`: the ordinary sub-cells' RGB energy and weight in lanes 0..3 and 6
    /// (the bright ones, 3..5 and 7, are added afterwards).
    fn accumulate_face(&self, face: usize) -> Vec<[f64; 8]> {
        #[cfg(target_arch = "x86_64")]
        if crate::simd::avx2() {
            // SAFETY: the CPU has AVX2 (crate::simd::avx2 checked it).
            return unsafe { self.accumulate_face_avx2(face) };
        }
        self.accumulate_face_portable(face)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn accumulate_face_avx2(&self, face: usize) -> Vec<[f64; 8]> {
        self.accumulate_face_portable(face)
    }

    #[inline(always)]
    fn accumulate_face_portable(&self, face: usize) -> Vec<[f64; 8]> {
        let (env, n) = (self.env, self.n);
        let (w, h) = (env.width, env.height);
        let dtheta = PI / h as f64;
        // Written before it is read (a zeroed allocation would fault each page twice).
        let mut acc = Vec::with_capacity(n * n);
        acc.resize(n * n, [0.0f64; 8]);
        // Texel index of every sub-column of one sub-row (u32::MAX: another face).
        let mut texel = Vec::new();
        // The columns that can touch the face, as contiguous runs `[c0, c1)`.
        let mut runs: Vec<(usize, usize)> = Vec::new();
        for col in (0..w).filter(|&c| col_may_touch(face, equirect::col_phi(w, c))) {
            match runs.last_mut() {
                Some((_, c1)) if *c1 == col => *c1 += 1,
                _ => runs.push((col, col + 1)),
            }
        }
        for row in 0..h {
            let (t0, t1) = equirect::row_theta(h, row);
            if !row_may_touch(face, (t0, t1)) {
                continue;
            }
            let su = self.split_u[row];
            let table = &self.phis[&su];
            let dphi = 2.0 * PI / (w * su) as f64;
            let sv = self.split_v;
            // Each sub-row's centre (sin, cos) and its sub-cells' solid angle.
            let sub_rows: Vec<(f32, f32, f64)> = (0..sv)
                .map(|a| {
                    let ta = t0 + dtheta * a as f64 / sv as f64;
                    let tb = t0 + dtheta * (a + 1) as f64 / sv as f64;
                    let (st, ct) = (0.5 * (ta + tb)).sin_cos();
                    (st as f32, ct as f32, dphi * (ta.cos() - tb.cos()))
                })
                .collect();
            for &(c0, c1) in &runs {
                let (k0, k1) = (c0 * su, c1 * su);
                let len = k1 - k0;
                // Sub-row a's texels at texel[a * len..(a + 1) * len].
                texel.resize(sv * len, 0u32);
                let (cos, sin) = (&table.cos[k0..k1], &table.sin[k0..k1]);
                for (out, &(st, ct, _)) in texel.chunks_mut(len).zip(&sub_rows) {
                    for ((t, &cp), &sp) in out.iter_mut().zip(cos).zip(sin) {
                        let (f, sc, tc) = cube::dir_to_face_lanes(st * cp, ct, st * sp);
                        let k = cube::coord_to_texel_lanes(n, tc) * n as u32
                            + cube::coord_to_texel_lanes(n, sc);
                        *t = if f as usize == face { k } else { u32::MAX };
                    }
                }
                for col in c0..c1 {
                    let i = row * w + col;
                    if self.bright.mask[i] {
                        continue; // split finer below
                    }
                    // Consecutive sub-cells of one pixel in one texel are added as one.
                    let p = env.pixels[i];
                    let mut add = |k: u32, om: f64| {
                        if k != u32::MAX {
                            let t = &mut acc[k as usize];
                            for c in 0..3 {
                                t[c] += om * p[c] as f64;
                            }
                            t[6] += om;
                        }
                    };
                    let j0 = col * su - k0;
                    let (mut run, mut om) = (texel[j0], 0.0f64);
                    for (a, &(_, _, oa)) in sub_rows.iter().enumerate() {
                        for &k in &texel[a * len + j0..a * len + j0 + su] {
                            if k == run {
                                om += oa;
                            } else {
                                add(run, om);
                                (run, om) = (k, oa);
                            }
                        }
                    }
                    add(run, om);
                }
            }
        }
        acc
    }
}

/// Resamples `env` onto a cube with faces `size` wide.
pub(super) fn resample(env: &Environment, bright: &BrightSet, size: usize) -> Resampled {
    let (w, h, n) = (env.width, env.height, size);
    // Sub-cells at most two thirds of the narrowest texel (at a face corner, ~(2/n)/3 rad):
    // every texel already averages several pixels.
    let target = 2.0 / (3.0 * n as f64) / 1.5;
    let dtheta = PI / h as f64;
    let split_v = ((dtheta / target).ceil() as usize).clamp(1, MAX_SPLIT);
    let split_u: Vec<usize> = (0..h)
        .map(|row| {
            let (t0, t1) = equirect::row_theta(h, row);
            let widest = if t0 < 0.5 * PI && t1 > 0.5 * PI {
                1.0
            } else {
                t0.sin().max(t1.sin())
            };
            ((2.0 * PI / w as f64 * widest / target).ceil() as usize).clamp(1, MAX_SPLIT)
        })
        .collect();
    // (cos, sin) of every sub-column azimuth, for each split count in use.
    let mut phis: BTreeMap<usize, SubColumns> = BTreeMap::new();
    for &s in &split_u {
        phis.entry(s).or_insert_with(|| {
            let (cos, sin) = (0..w * s)
                .map(|k| {
                    let phi = 2.0 * PI * ((k as f64 + 0.5) / (w * s) as f64 - 0.5);
                    let (sp, cp) = phi.sin_cos();
                    (cp as f32, sp as f32)
                })
                .unzip();
            SubColumns { cos, sin }
        });
    }
    let grid = Grid {
        env,
        bright,
        n,
        split_v,
        split_u: &split_u,
        phis: &phis,
    };
    let faces: Vec<Vec<[f64; 8]>> = (0..FACES)
        .into_par_iter()
        .map(|face| grid.accumulate_face(face))
        .collect();

    // The bright pixels, each split four times finer (they are few), so the texels a sun
    // covers receive close to their exact solid angle.
    let mut faces = faces;
    let mut fine = (4 * split_v).min(64);
    // A bright set of many pixels (a window, an overexposed sky) is split less finely.
    while fine > split_v && bright.pixels.len() * fine * fine > 1 << 24 {
        fine -= 1;
    }
    for (b, p) in bright.pixels.iter().enumerate() {
        let cells = bright.subcells_of(b, w, h, fine);
        for (sub, om) in cells {
            let (f, sc, tc) = cube::dir_to_face(sub);
            let t = &mut faces[f][cube::coord_to_texel(n, tc) * n + cube::coord_to_texel(n, sc)];
            for c in 0..3 {
                t[3 + c] += om as f64 * p.radiance[c] as f64;
            }
            t[7] += om as f64;
        }
    }

    let face_omega = cube::face_solid_angles(n);
    super::finish(env, bright, n, |face, k| {
        let t = &faces[face][k];
        // The bright sub-cells are fine, so their weight measures the share f of the texel
        // the bright pixels cover; the dim sub-cells give the mean radiance of the rest.
        // Texel = (1 - f) dim mean + bright energy / exact solid angle: exact for a
        // constant source, exact in the bright set's energy, and never above the brightest
        // pixel it holds. (A texel no sub-cell reached takes the pixel under its centre.)
        (t[6] + t[7] > 0.0).then(|| {
            let omega = face_omega[k].max(t[7]);
            let f = t[7] / omega;
            let dim_mean = |c: usize| if t[6] > 0.0 { t[c] / t[6] } else { 0.0 };
            (
                [0, 1, 2].map(|c| ((1.0 - f) * dim_mean(c) + t[3 + c] / omega) as f32),
                [0, 1, 2].map(|c| ((1.0 - f) * dim_mean(c)) as f32),
            )
        })
    })
}
