//! Exact overlaps, for a source no finer than the cube around its equator.
//!
//! Each texel takes the mean of the source over its area: every pixel's radiance weighted by
//! the solid angle it shares with the texel. The overlaps are measured in thin strips of
//! azimuth: along a strip's middle meridian the texel and pixel-row boundaries it crosses
//! are found in closed form (a texel edge is a great circle, a pixel row a circle of
//! latitude), and each piece between two crossings has the exact solid angle
//! `dphi (cos theta_a - cos theta_b)` of its strip. A strip lies in one pixel column; on the
//! side faces it is also cut at the texel columns' meridians, so only the texel rows' curves
//! are taken where they cross its middle. Strips are at most half a texel and half a pixel
//! wide, thinner near a polar face's axes (where texel edges run almost along them) and in
//! columns that hold a bright pixel in the rows the face reaches. The cost is one step per
//! crossing. A texel divides by the solid angle it gathered, so a constant comes back
//! exactly.

use super::Resampled;
use crate::bright::BrightSet;
use crate::cube::{self, FACES};
use crate::equirect;
use crate::input::Environment;
use std::f64::consts::{FRAC_PI_4, PI};

/// Strips per texel width: a strip is at most half a texel (and half a pixel) wide.
const STRIPS_PER_TEXEL: f64 = 2.0;

/// Within this angle (radians) of a polar face's axes, where the texel edges near the
/// centre run almost along the strips, strips are thinner in proportion.
const AXIS_ANGLE: f64 = 0.1;

/// Strips are this many times thinner in a source column holding a bright pixel, so a
/// sun's energy is shared among its texels as exactly as a dim pixel's.
const BRIGHT_STRIPS: f64 = 8.0;

/// Per pixel-row boundary `j` (polar angle `theta_j = j pi / h`): `cos`, `tan` and `cot`.
struct RowBounds {
    cos: Vec<f64>,
    tan: Vec<f64>,
    cot: Vec<f64>,
}

impl RowBounds {
    fn new(h: usize) -> Self {
        let theta = |j: usize| PI * j as f64 / h as f64;
        let (mut cos, mut tan, mut cot) = (vec![], vec![], vec![]);
        for j in 0..=h {
            let (s, c) = theta(j).sin_cos();
            cos.push(if j == 0 {
                1.0
            } else if j == h {
                -1.0
            } else {
                c
            });
            // Boundaries at or past the equator are never reached by a polar face's walk.
            tan.push(if 2 * j < h { s / c } else { f64::INFINITY });
            cot.push(if j == 0 {
                f64::INFINITY
            } else if j == h {
                f64::NEG_INFINITY
            } else {
                c / s
            });
        }
        RowBounds { cos, tan, cot }
    }
}

/// `(texel, radiance x solid angle)` of bright pixels' pieces.
type BrightPieces = Vec<(usize, [f64; 3])>;

/// A face's gathered source: per texel `[dim rgb, solid angle]`, and the bright pixels'
/// pieces apart (few: they are the texels where the skybox differs from the dim cube).
struct Gather<'a> {
    env: &'a Environment,
    bright: &'a BrightSet,
    /// Per source column: whether it holds a bright pixel in the face's rows (its strips are
    /// thinner).
    bright_cols: &'a [bool],
    acc: Vec<[f64; 4]>,
    /// `(texel, radiance x solid angle)` of each piece of a bright pixel, in walk order.
    bright_pieces: BrightPieces,
}

/// Pieces of one texel summed apart, added to the texel once when the walk leaves it.
struct Run {
    k: usize,
    sum: [f64; 4],
}

impl Run {
    /// Adds the run to its texel.
    #[inline(always)]
    fn flush(&self, g: &mut Gather) {
        let t = &mut g.acc[self.k];
        for c in 0..4 {
            t[c] += self.sum[c];
        }
    }

    /// Adds pixel `i`'s radiance over solid angle `omega` to texel `k`.
    #[inline(always)]
    fn add(&mut self, g: &mut Gather, k: usize, i: usize, omega: f64) {
        if k != self.k {
            self.flush(g);
            self.sum = [0.0; 4];
            self.k = k;
        }
        let p = g.env.pixels[i];
        let e = [0, 1, 2].map(|c| omega * p[c] as f64);
        if g.bright.mask[i] {
            g.bright_pieces.push((k, e));
        } else {
            for c in 0..3 {
                self.sum[c] += e[c];
            }
        }
        self.sum[3] += omega;
    }
}

/// First texel along a walk from a face's centre in direction sign `a` (`n` texels).
fn centre_cell(n: usize, a: f64) -> i64 {
    if n % 2 == 1 || a >= 0.0 {
        (n / 2) as i64
    } else {
        (n / 2) as i64 - 1
    }
}

/// `r` (distance from the face's centre in face coordinates) at which a walk in direction
/// component `a` leaves cell `x` of `n`.
#[inline(always)]
fn cell_exit(n: usize, x: i64, a: f64) -> f64 {
    if a > 0.0 {
        (2.0 * (x + 1) as f64 / n as f64 - 1.0) / a
    } else if a < 0.0 {
        (2.0 * x as f64 / n as f64 - 1.0) / a
    } else {
        f64::INFINITY
    }
}

/// The polar face `face` (2: +Y, 3: -Y) of a cube `n` wide.
fn gather_polar(g: &mut Gather, rows: &RowBounds, n: usize, face: usize) {
    let (w, h) = (g.env.width, g.env.height);
    let dphi = 2.0 * PI / w as f64;
    // The face's corners lie sqrt(2) from its centre.
    let base = (std::f64::consts::SQRT_2 * dphi * n as f64 / 2.0) * STRIPS_PER_TEXEL;
    for col in 0..w {
        let phi0 = equirect::col_phi(w, col).0;
        // Angle from the column's centre to the nearest face axis, along which texel edges
        // run nearly radially: strips there are thinner.
        let mid = phi0 + 0.5 * dphi;
        let beta = ((mid + 0.25 * PI).rem_euclid(0.5 * PI) - 0.25 * PI).abs();
        let bm = if g.bright_cols[col] {
            BRIGHT_STRIPS
        } else {
            1.0
        };
        let strips = (bm * base * (AXIS_ANGLE / beta).max(1.0))
            .ceil()
            .clamp(1.0, 256.0) as usize;
        let d = dphi / strips as f64;
        for s in 0..strips {
            let phi = phi0 + d * (s as f64 + 0.5);
            let (sp, cp) = phi.sin_cos();
            // Along the meridian the face coordinates are tan(theta) (cos phi, sin phi) on +Y
            // and tan(pi - theta) (cos phi, -sin phi) on -Y: a ray from the face's centre.
            let (a, b) = if face == 2 { (cp, sp) } else { (cp, -sp) };
            let (mut x, mut y) = (centre_cell(n, a), centre_cell(n, b));
            let (mut rx, mut ry) = (cell_exit(n, x, a), cell_exit(n, y, b));
            let (drx, dry) = (2.0 / n as f64 / a.abs(), 2.0 / n as f64 / b.abs());
            let (sx, sy) = (if a >= 0.0 { 1 } else { -1 }, if b >= 0.0 { 1 } else { -1 });
            // m: pixel rows from the pole; zeta: |cos theta| where the current piece starts.
            let (mut m, mut zeta) = (0usize, 1.0f64);
            let mut run = Run {
                k: (y as usize) * n + x as usize,
                sum: [0.0; 4],
            };
            loop {
                let rr = rows.tan[m + 1];
                let r = rx.min(ry).min(rr);
                let z1 = if r == rr {
                    rows.cos[m + 1]
                } else {
                    1.0 / (1.0 + r * r).sqrt()
                };
                let row = if face == 2 { m } else { h - 1 - m };
                run.add(
                    g,
                    (y as usize) * n + x as usize,
                    row * w + col,
                    d * (zeta - z1),
                );
                zeta = z1;
                if rr == r {
                    m += 1;
                }
                if rx == r {
                    x += sx;
                    if x < 0 || x >= n as i64 {
                        break;
                    }
                    rx += drx;
                }
                if ry == r {
                    y += sy;
                    if y < 0 || y >= n as i64 {
                        break;
                    }
                    ry += dry;
                }
            }
            run.flush(g);
        }
    }
}

/// The side face `face` (0: +X, 1: -X, 4: +Z, 5: -Z) of a cube `n` wide.
fn gather_side(g: &mut Gather, rows: &RowBounds, n: usize, face: usize) {
    let (w, h) = (g.env.width, g.env.height);
    let centre = match face {
        0 => 0.0,
        1 => PI,
        4 => 0.5 * PI,
        _ => -0.5 * PI,
    };
    // Azimuth relative to the face's centre, in (-pi, pi].
    let rel = |phi: f64| (phi - centre + PI).rem_euclid(2.0 * PI) - PI;
    // Cuts in relative azimuth: the texel columns' meridians (sc = -tan phi'), then every
    // pixel column boundary inside the face, in increasing order.
    let mut cuts: Vec<f64> = (0..=n)
        .map(|k| -(2.0 * k as f64 / n as f64 - 1.0).atan())
        .collect();
    cuts[0] = FRAC_PI_4;
    cuts[n] = -FRAC_PI_4;
    cuts.extend(
        (0..w)
            .map(|c| rel(equirect::col_phi(w, c).0))
            .filter(|p| p.abs() < FRAC_PI_4),
    );
    cuts.sort_by(f64::total_cmp);
    cuts.dedup();
    let limit = 2.0 / n as f64 / STRIPS_PER_TEXEL;
    let strip_width = limit.min(2.0 * PI / w as f64 / STRIPS_PER_TEXEL);
    let band = PI / h as f64;
    for pair in cuts.windows(2) {
        let (p0, p1) = (pair[0], pair[1]);
        if p1 <= p0 {
            continue;
        }
        let mid = 0.5 * (p0 + p1);
        let u = ((centre + mid) / (2.0 * PI) + 0.5).rem_euclid(1.0);
        let col = ((u * w as f64) as usize).min(w - 1);
        let x = cube::coord_to_texel(n, -(mid.tan()) as f32);
        let bm = if g.bright_cols[col] {
            BRIGHT_STRIPS
        } else {
            1.0
        };
        let strips = (bm * (p1 - p0) / strip_width).ceil().max(1.0) as usize;
        let d = (p1 - p0) / strips as f64;
        for s in 0..strips {
            let c = (p0 + d * (s as f64 + 0.5)).cos();
            let inv_c = 1.0 / c;
            // tc = -cot(theta) / cos(phi'): -1 on the face's top edge, 1 on its bottom.
            let z_at = |tc: f64| -tc * c / (1.0 + tc * tc * c * c).sqrt();
            let top = 1.0f64.atan2(c);
            let mut j = ((top / band) as usize).min(h - 1);
            while j < h && -rows.cot[j + 1] * inv_c <= -1.0 {
                j += 1;
            }
            while j > 0 && -rows.cot[j] * inv_c > -1.0 {
                j -= 1;
            }
            let (mut y, mut z) = (0usize, z_at(-1.0));
            let mut run = Run {
                k: x,
                sum: [0.0; 4],
            };
            loop {
                let ty = 2.0 * (y + 1) as f64 / n as f64 - 1.0;
                let tr = -rows.cot[j + 1] * inv_c;
                let t = ty.min(tr);
                let z1 = if t == tr { rows.cos[j + 1] } else { z_at(t) };
                run.add(g, y * n + x, j * w + col, d * (z - z1));
                z = z1;
                if tr == t {
                    j += 1;
                }
                if ty == t {
                    y += 1;
                    if y == n {
                        break;
                    }
                }
            }
            run.flush(g);
        }
    }
}

/// Resamples `env` onto a cube with faces `size` wide.
pub(super) fn resample(env: &Environment, bright: &BrightSet, size: usize) -> Resampled {
    let (w, h, n) = (env.width, env.height, size);
    let rows = RowBounds::new(h);
    // Per face, the columns holding a bright pixel in the rows the face reaches (a row
    // more on either side): a polar face lies within atan(sqrt 2) of its pole, a side face
    // within 45 degrees of the equator.
    let polar_rows = (h as f64 * 2f64.sqrt().atan() / PI).ceil() as usize + 1;
    let bright_cols: Vec<Vec<bool>> = (0..FACES)
        .map(|face| {
            let reaches = |row: usize| match face {
                2 => row < polar_rows,
                3 => row + polar_rows >= h,
                _ => row + 1 >= h / 4 && row <= h - h / 4,
            };
            let mut cols = vec![false; w];
            for p in bright.pixels.iter().filter(|p| reaches(p.row)) {
                cols[p.col] = true;
            }
            cols
        })
        .collect();
    // Each face's gather is finished as soon as it is walked, so its accumulators (four f64
    // a texel) go back to this pool for the next face instead of six staying alive.
    let pool = std::sync::Mutex::new(Vec::<Vec<[f64; 4]>>::new());
    super::by_face(n, |face, faces| {
        // Written through before the walk: `vec![0.0; _]` would map the zero page, and
        // the walk's first add to each page would then fault again to copy it (with a
        // TLB flush on every core).
        let mut acc = pool
            .lock()
            .map(|mut p| p.pop())
            .ok()
            .flatten()
            .unwrap_or_default();
        acc.clear();
        acc.resize(n * n, [0.0f64; 4]);
        let mut g = Gather {
            env,
            bright,
            bright_cols: &bright_cols[face],
            acc,
            bright_pieces: Vec::new(),
        };
        if face == 2 || face == 3 {
            gather_polar(&mut g, &rows, n, face);
        } else {
            gather_side(&mut g, &rows, n, face);
        }
        // Per texel, its bright pieces summed in walk order.
        g.bright_pieces.sort_by_key(|&(k, _)| k);
        let mut summed = BrightPieces::new();
        for (k, e) in g.bright_pieces {
            match summed.last_mut() {
                Some((last, s)) if *last == k => (0..3).for_each(|c| s[c] += e[c]),
                _ => summed.push((k, e)),
            }
        }
        // The gathered radiance over the solid angle gathered, so a constant comes back
        // exactly (a texel no piece reached, not met in practice, takes the pixel under
        // its centre). Texels come in order, as do their bright pieces.
        let acc = &g.acc;
        let mut pieces = summed.iter().peekable();
        super::finish_face(env, bright, (n, face), faces, |k| {
            let t = &acc[k];
            let bright = match pieces.next_if(|&&(j, _)| j == k) {
                Some(&(_, e)) => e,
                None => [0.0; 3],
            };
            (t[3] > 0.0).then(|| {
                (
                    [0, 1, 2].map(|c| ((t[c] + bright[c]) / t[3]) as f32),
                    [0, 1, 2].map(|c| (t[c] / t[3]) as f32),
                )
            })
        });
        if let Ok(mut p) = pool.lock() {
            p.push(g.acc);
        }
    })
}
