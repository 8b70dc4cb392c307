//! Test helpers, including a brute-force reference that shares no code with the library's
//! sampling path: its own lat-long and cube mappings (written from CONVENTIONS.md), its own
//! GGX, and plain quadrature over every source pixel in f64.
#![allow(dead_code)]

use std::f64::consts::PI;

pub type V3 = [f64; 3];

pub fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub fn normalize(a: V3) -> V3 {
    let l = dot(a, a).sqrt();
    [a[0] / l, a[1] / l, a[2] / l]
}

/// Direction of lat-long point (theta, phi), per CONVENTIONS.
pub fn ll_dir(theta: f64, phi: f64) -> V3 {
    [
        theta.sin() * phi.cos(),
        theta.cos(),
        theta.sin() * phi.sin(),
    ]
}

/// Cube texel direction, per the CONVENTIONS table.
pub fn cube_dir(face: usize, n: usize, col: usize, row: usize) -> V3 {
    let sc = 2.0 * (col as f64 + 0.5) / n as f64 - 1.0;
    let tc = 2.0 * (row as f64 + 0.5) / n as f64 - 1.0;
    cube_point(face, sc, tc)
}

/// Unit direction of face coordinates `(sc, tc)` in `[-1, 1]`, per the CONVENTIONS table.
pub fn cube_point(face: usize, sc: f64, tc: f64) -> V3 {
    normalize(match face {
        0 => [1.0, -tc, -sc],
        1 => [-1.0, -tc, sc],
        2 => [sc, 1.0, tc],
        3 => [sc, -1.0, -tc],
        4 => [sc, -tc, 1.0],
        _ => [-sc, -tc, -1.0],
    })
}

/// A lat-long image the reference integrates over.
pub struct Source {
    pub w: usize,
    pub h: usize,
    pub px: Vec<[f32; 3]>,
    /// Per pixel: (direction, solid angle).
    cells: Vec<(V3, f64)>,
}

impl Source {
    pub fn new(w: usize, h: usize, px: Vec<[f32; 3]>) -> Self {
        let mut cells = Vec::with_capacity(w * h);
        for row in 0..h {
            let (t0, t1) = (PI * row as f64 / h as f64, PI * (row + 1) as f64 / h as f64);
            let omega = 2.0 * PI / w as f64 * (t0.cos() - t1.cos());
            for col in 0..w {
                let phi = 2.0 * PI * ((col as f64 + 0.5) / w as f64 - 0.5);
                cells.push((ll_dir(PI * (row as f64 + 0.5) / h as f64, phi), omega));
            }
        }
        Source { w, h, px, cells }
    }

    pub fn from_env(env: &iblbake::Environment) -> Self {
        Source::new(env.width, env.height, env.pixels.clone())
    }

    /// Solid-angle-weighted mean.
    pub fn mean(&self) -> V3 {
        let mut acc = [0.0; 3];
        for (p, (_, om)) in self.px.iter().zip(&self.cells) {
            for c in 0..3 {
                acc[c] += p[c] as f64 * om;
            }
        }
        acc.map(|a| a / (4.0 * PI))
    }

    /// Direction of the brightest pixel (by luminance).
    pub fn brightest_dir(&self) -> V3 {
        let lum = |p: &[f32; 3]| 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
        let (i, _) = self
            .px
            .iter()
            .enumerate()
            .max_by(|a, b| lum(a.1).total_cmp(&lum(b.1)))
            .unwrap();
        self.cells[i].0
    }

    /// `Σ L K(d.l) dω / Σ K(d.l) dω` over every pixel; pixels within `refine_angle` of `d`
    /// are split into `split x split` sub-cells.
    pub fn convolve(
        &self,
        d: V3,
        kernel: impl Fn(f64) -> f64,
        refine_angle: f64,
        split: usize,
    ) -> V3 {
        let cos_refine = refine_angle.min(PI).cos();
        let (mut num, mut den) = ([0.0f64; 3], 0.0f64);
        for row in 0..self.h {
            let (t0, t1) = (
                PI * row as f64 / self.h as f64,
                PI * (row + 1) as f64 / self.h as f64,
            );
            for col in 0..self.w {
                let i = row * self.w + col;
                let (dir, om) = self.cells[i];
                let c = dot(d, dir);
                let k = if c > cos_refine && split > 1 {
                    let (p0, p1) = (
                        2.0 * PI * (col as f64 / self.w as f64 - 0.5),
                        2.0 * PI * ((col + 1) as f64 / self.w as f64 - 0.5),
                    );
                    let mut s = 0.0;
                    for a in 0..split {
                        let ta = t0 + (t1 - t0) * a as f64 / split as f64;
                        let tb = t0 + (t1 - t0) * (a + 1) as f64 / split as f64;
                        for b in 0..split {
                            let ph = p0 + (p1 - p0) * (b as f64 + 0.5) / split as f64;
                            let o = (p1 - p0) / split as f64 * (ta.cos() - tb.cos());
                            s += kernel(dot(d, ll_dir(0.5 * (ta + tb), ph))) * o;
                        }
                    }
                    s
                } else {
                    kernel(c) * om
                };
                if k != 0.0 {
                    for ch in 0..3 {
                        num[ch] += self.px[i][ch] as f64 * k;
                    }
                    den += k;
                }
            }
        }
        num.map(|x| x / den)
    }

    /// Reference specular value at `d` for perceptual roughness `r`.
    pub fn specular(&self, d: V3, r: f64) -> V3 {
        self.specular_split(d, r, 1)
    }

    /// [`Source::specular`] refined `finer` times further: sub-cells `finer` times smaller
    /// and the refined region `finer` times wider. The tests' own rule, not the library's:
    /// sub-cells at most `alpha / 32` across (at most 32 a side) in every pixel within
    /// `8 alpha + 2 pixels` of the lobe's axis; beyond that one sample a pixel. (Halved,
    /// `alpha / 8` moved sunrise near the sun by 3.8e-4 at r = 0.1 and `alpha / 16` by
    /// 1.5e-4 at r = 0.2, so neither was kept.)
    pub fn specular_split(&self, d: V3, r: f64, finer: usize) -> V3 {
        let a2 = (r * r).powi(2);
        let kernel = move |c: f64| {
            if c <= 0.0 {
                return 0.0;
            }
            let nh2 = 0.5 * (1.0 + c);
            let t = nh2 * (a2 - 1.0) + 1.0;
            a2 / (PI * t * t) * c
        };
        let pixel = PI / self.h as f64;
        let alpha = (r * r).max(1e-4);
        let split = ((32.0 * pixel / alpha).ceil() as usize).clamp(1, 32) * finer;
        self.convolve(d, kernel, (8.0 * alpha + 2.0 * pixel) * finer as f64, split)
    }

    /// Reference sheen value at `d` for sheen roughness `r >= 0.3` (Charlie D of the half
    /// vector, `alpha = r^2`; the lobe is wide there, so no sub-cells).
    pub fn sheen(&self, d: V3, r: f64) -> V3 {
        let inv = 1.0 / (r * r);
        let kernel = move |c: f64| {
            if c <= 0.0 {
                return 0.0;
            }
            let nh = (0.5 * (1.0 + c.min(1.0))).sqrt();
            (2.0 + inv) * (1.0 - nh * nh).max(0.0).powf(0.5 * inv) / (2.0 * PI) * c
        };
        self.convolve(d, kernel, 0.0, 1)
    }

    /// Reference irradiance `(1/pi) ∫ L max(d.l, 0)` at `d`.
    pub fn irradiance(&self, d: V3) -> V3 {
        let mut acc = [0.0; 3];
        for (p, (dir, om)) in self.px.iter().zip(&self.cells) {
            let c = dot(d, *dir);
            if c > 0.0 {
                for ch in 0..3 {
                    acc[ch] += p[ch] as f64 * c * om;
                }
            }
        }
        acc.map(|a| a / PI)
    }
}

/// Deterministic pseudo-random texel picks: `(face, col, row)`.
pub fn pick_texels(n: usize, count: usize, seed: u64) -> Vec<(usize, usize, usize)> {
    let total = 6 * n * n;
    if total <= count {
        return (0..total)
            .map(|i| (i / (n * n), i % n, (i / n) % n))
            .collect();
    }
    let mut s = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut out = Vec::with_capacity(count);
    let mut seen = std::collections::HashSet::new();
    while out.len() < count {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let i = ((s >> 33) as usize) % total;
        if seen.insert(i) {
            out.push((i / (n * n), i % n, (i / n) % n));
        }
    }
    out
}

/// Relative RMSE (over texels and channels, divided by the mean reference) and the
/// relative error of the texel nearest `sun` (left out of the RMSE).
pub struct LevelError {
    pub rel_rmse: f64,
    pub sun_rel: f64,
}

pub fn compare(
    cube: &iblbake::cube::Cube,
    src: &Source,
    picks: &[(usize, usize, usize)],
    reference: impl Fn(V3) -> V3 + Sync,
) -> LevelError {
    use rayon::prelude::*;
    let n = cube.size;
    let sun = src.brightest_dir();
    // The texel nearest the sun: searched over the whole level.
    let mut best = (0, 0, 0, -2.0);
    for f in 0..6 {
        for r in 0..n {
            for c in 0..n {
                let k = dot(cube_dir(f, n, c, r), sun);
                if k > best.3 {
                    best = (f, c, r, k);
                }
            }
        }
    }
    let sun_t = (best.0, best.1, best.2);
    let rows: Vec<(V3, V3)> = picks
        .par_iter()
        .filter(|t| **t != sun_t)
        .map(|&(f, c, r)| {
            let got = cube.texel(f, c, r);
            (
                reference(cube_dir(f, n, c, r)),
                [got[0] as f64, got[1] as f64, got[2] as f64],
            )
        })
        .collect();
    let (mut se, mut sum, mut k) = (0.0, 0.0, 0.0);
    for (r, g) in &rows {
        for ch in 0..3 {
            se += (g[ch] - r[ch]).powi(2);
            sum += r[ch];
            k += 1.0;
        }
    }
    let rel_rmse = (se / k).sqrt() / (sum / k);
    let r = reference(cube_dir(sun_t.0, n, sun_t.1, sun_t.2));
    let g = cube.texel(sun_t.0, sun_t.1, sun_t.2);
    let lum = |v: [f64; 3]| 0.2126 * v[0] + 0.7152 * v[1] + 0.0722 * v[2];
    let sun_rel = (lum([g[0] as f64, g[1] as f64, g[2] as f64]) - lum(r)).abs() / lum(r);
    LevelError { rel_rmse, sun_rel }
}

pub fn fixture(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(name)
}

pub fn load_fixture(name: &str) -> iblbake::Environment {
    iblbake::input::load(&fixture(name), iblbake::NonFinitePolicy::Refuse)
        .expect("fixture loads")
        .env
}

/// Where tests record what they could not run; `cargo xtask test` prints it in its summary.
pub const SKIP_LOG: &str = concat!(env!("CARGO_TARGET_TMPDIR"), "/skipped.log");

/// Records that `test` could not run here, and why: one line in [`SKIP_LOG`] and on stderr.
/// Under `CI` (set, as CI sets it) nothing may be skipped, so this fails the test instead.
pub fn skip(test: &str, why: &str) {
    assert!(
        std::env::var_os("CI").is_none(),
        "{test} cannot be skipped under CI: {why}"
    );
    let line = format!("{test}: {why}\n");
    eprint!("skipped: {line}");
    use std::io::Write;
    if let Ok(mut f) = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(SKIP_LOG)
    {
        let _ = f.write_all(line.as_bytes());
    }
}

/// The texel of a cube `n` wide that direction `d` falls in, by the tests' own inverse of
/// CONVENTIONS.md's face table (the major axis, then the face coordinates).
pub fn cube_texel(n: usize, d: V3) -> (usize, usize, usize) {
    let [x, y, z] = d;
    let (ax, ay, az) = (x.abs(), y.abs(), z.abs());
    let (face, sc, tc) = if ax >= ay && ax >= az {
        if x > 0.0 {
            (0, -z / ax, -y / ax)
        } else {
            (1, z / ax, -y / ax)
        }
    } else if ay >= az {
        if y > 0.0 {
            (2, x / ay, z / ay)
        } else {
            (3, x / ay, -z / ay)
        }
    } else if z > 0.0 {
        (4, x / az, -y / az)
    } else {
        (5, -x / az, -y / az)
    };
    let t = |c: f64| (((c + 1.0) * 0.5 * n as f64) as usize).min(n - 1);
    (face, t(sc), t(tc))
}

/// The tests' own solid angle of texel `(col, row)` of a face `n` wide: the area element
/// `atan(xy / sqrt(1 + x^2 + y^2))` between its corners.
pub fn texel_omega(n: usize, col: usize, row: usize) -> f64 {
    let c = |i: usize| 2.0 * i as f64 / n as f64 - 1.0;
    let a = |x: f64, y: f64| (x * y).atan2((1.0 + x * x + y * y).sqrt());
    let (x0, x1, y0, y1) = (c(col), c(col + 1), c(row), c(row + 1));
    (a(x1, y1) - a(x0, y1) - a(x1, y0) + a(x0, y0)).abs()
}
