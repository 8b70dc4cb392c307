//! The reference bake: brute-force quadrature over every source pixel with exact solid
//! angles, accumulated in f64. It shares no sampling code with the fast path (no point sets,
//! no importance sampling, no mip lookups, no bright set): it is the ground truth the fast
//! bake approximates. Slow by design: every output texel sums every source pixel.

use crate::cube::{self, Cube};
use crate::equirect;
use crate::input::Environment;
use crate::products::lut::{GeometryTerm, Lut};
use crate::sh;
use glam::DVec3;
use rayon::prelude::*;
use std::f64::consts::PI;

/// The source as f64 cells: direction, solid angle, radiance, and its row/column.
pub struct Cells {
    width: usize,
    height: usize,
    dirs: Vec<DVec3>,
    omega: Vec<f64>,
    radiance: Vec<DVec3>,
}

impl Cells {
    /// Prepares `env` for reference integrals.
    pub fn new(env: &Environment) -> Self {
        let (w, h) = (env.width, env.height);
        let mut dirs = Vec::with_capacity(w * h);
        let mut omega = Vec::with_capacity(w * h);
        for row in 0..h {
            let om = equirect::pixel_solid_angle(w, h, row);
            for col in 0..w {
                dirs.push(equirect::pixel_dir(w, h, col, row));
                omega.push(om);
            }
        }
        Cells {
            width: w,
            height: h,
            dirs,
            omega,
            radiance: env
                .pixels
                .iter()
                .map(|p| DVec3::from_array(p.map(f64::from)))
                .collect(),
        }
    }

    /// `Σ L K dω / Σ K dω` over every pixel, where `kernel` is a function of `d . l`;
    /// pixels whose `d . l` satisfies `refine` are integrated over `split x split` sub-cells.
    fn convolve(
        &self,
        d: DVec3,
        kernel: impl Fn(f64) -> f64,
        refine: impl Fn(f64) -> bool,
        split: usize,
    ) -> DVec3 {
        let (mut num, mut den) = (DVec3::ZERO, 0.0f64);
        for i in 0..self.dirs.len() {
            let c = d.dot(self.dirs[i]);
            let k = if split > 1 && refine(c) {
                let (t0, t1) = equirect::row_theta(self.height, i / self.width);
                let (p0, p1) = equirect::col_phi(self.width, i % self.width);
                let mut s = 0.0;
                for a in 0..split {
                    let ta = t0 + (t1 - t0) * a as f64 / split as f64;
                    let tb = t0 + (t1 - t0) * (a + 1) as f64 / split as f64;
                    for b in 0..split {
                        let ph = p0 + (p1 - p0) * (b as f64 + 0.5) / split as f64;
                        let om = (p1 - p0) / split as f64 * (ta.cos() - tb.cos());
                        s += kernel(d.dot(equirect::dir(0.5 * (ta + tb), ph))) * om;
                    }
                }
                s
            } else {
                kernel(c) * self.omega[i]
            };
            if k != 0.0 {
                num += self.radiance[i] * k;
                den += k;
            }
        }
        if den > 0.0 {
            num / den
        } else {
            DVec3::ZERO
        }
    }

    /// The specular integral at `d` for perceptual roughness `r`.
    pub fn specular_at(&self, d: DVec3, r: f64) -> DVec3 {
        let pixel = PI / self.height as f64;
        let alpha = (r * r).max(1e-4);
        let split = ((32.0 * pixel / alpha).ceil() as usize).clamp(1, 8);
        self.specular_refined(d, r, split, 6.0 * alpha + 4.0 * pixel)
    }

    /// [`Cells::specular_at`] refined twice as far and at least twice as finely: `16 x 16`
    /// sub-cells a pixel within `12 alpha + 8` pixels of `d` (what its own convergence is
    /// measured against).
    pub fn specular_at_finer(&self, d: DVec3, r: f64) -> DVec3 {
        let pixel = PI / self.height as f64;
        let alpha = (r * r).max(1e-4);
        self.specular_refined(d, r, 16, 12.0 * alpha + 8.0 * pixel)
    }

    /// The specular integral with pixels within `radius` of `d` split into `split x split`.
    fn specular_refined(&self, d: DVec3, r: f64, split: usize, radius: f64) -> DVec3 {
        let a2 = (r * r).powi(2).max(1e-8);
        let kernel = move |c: f64| {
            if c <= 0.0 {
                return 0.0;
            }
            let t = 0.5 * (1.0 - c) + 0.5 * (1.0 + c) * a2;
            a2 / (PI * t * t) * c
        };
        let cos_refine = radius.min(PI).cos();
        self.convolve(d, kernel, move |c| c > cos_refine, split)
    }

    /// The sheen (Charlie) integral `∫ L D_charlie n.l / ∫ D_charlie n.l` at `d` for sheen
    /// roughness `r`, with `n = v = d`.
    pub fn sheen_at(&self, d: DVec3, r: f64) -> DVec3 {
        let alpha = crate::brdf::charlie_alpha(r);
        // D_charlie ∝ (sin²θh)^(1/2α) with sin²θh = (1 - c)/2; divided by its value at c = 0
        // so that small alphas do not underflow (the ratio cancels the constant).
        let kernel = move |c: f64| {
            if c <= 0.0 {
                return 0.0;
            }
            // c can round a hair above 1 for a pixel at d itself.
            let half_angle = (0.5 * (1.0 + c.min(1.0))).sqrt().acos();
            c * (half_angle.sin().powi(2) / 0.5).powf(0.5 / alpha)
        };
        let pixel = PI / self.height as f64;
        let width = 2.0 * alpha;
        let split = ((32.0 * pixel / width).ceil() as usize).clamp(1, 8);
        let hi = 12.0 * width + 4.0 * pixel;
        self.convolve(d, kernel, move |c| c > -2.0 * pixel && c < hi, split)
    }

    /// The irradiance `(1/pi) ∫ L max(d.l, 0) dl` at `d`.
    pub fn irradiance_at(&self, d: DVec3) -> DVec3 {
        let mut acc = DVec3::ZERO;
        for i in 0..self.dirs.len() {
            let c = d.dot(self.dirs[i]);
            if c > 0.0 {
                acc += self.radiance[i] * (c * self.omega[i]);
            }
        }
        acc / PI
    }

    /// SH9 radiance coefficients by midpoint quadrature over every pixel.
    pub fn sh9(&self) -> [[f64; 3]; 9] {
        let mut out = [[0.0; 3]; 9];
        for i in 0..self.dirs.len() {
            let y = sh::basis(self.dirs[i]);
            for (k, yk) in y.iter().enumerate() {
                for c in 0..3 {
                    out[k][c] += yk * self.radiance[i][c] * self.omega[i];
                }
            }
        }
        out
    }
}

/// A whole cube of `f(direction)` at every texel centre, in parallel.
pub fn cube_of(size: usize, f: impl Fn(DVec3) -> DVec3 + Sync) -> Cube {
    let data = (0..6 * size * size)
        .into_par_iter()
        .map(|i| {
            let (face, k) = (i / (size * size), i % (size * size));
            f(cube::texel_dir(face, size, k % size, k / size).as_dvec3())
                .as_vec3()
                .to_array()
        })
        .collect();
    Cube { size, data }
}

/// One LUT texel by deterministic tensor quadrature in half-vector space (a stretched GGX-CDF
/// polar coordinate times azimuth, `grid x 2 grid` midpoint cells), in f64. Cells that straddle
/// the visibility boundary (`v.h = 0` or `n.l = 0`) are split into 16 x 16 sub-cells, so the
/// cut does not limit the convergence.
pub fn lut_texel(nv: f64, roughness: f64, g: GeometryTerm, grid: usize) -> [f64; 2] {
    let nv = nv.clamp(1e-6, 1.0);
    let a2 = (roughness * roughness)
        .max(crate::products::lut::LUT_ALPHA_MIN)
        .powi(2);
    let alpha = a2.sqrt();
    let v = DVec3::new((1.0 - nv * nv).max(0.0).sqrt(), 0.0, nv);
    let lambda = |c: f64| {
        let c2 = (c * c).max(1e-300);
        0.5 * (-1.0 + (1.0 + a2 * (1.0 - c2) / c2).sqrt())
    };
    // The polar coordinate is s with u = 1 - (1 - s)^2 (du = 2 (1 - s) ds), which smooths
    // the CDF's square-root behaviour at grazing half vectors.
    let half_vector = |s: f64, phi: f64| {
        let u = 1.0 - (1.0 - s) * (1.0 - s);
        let cos2 = (1.0 - u) / (1.0 + (a2 - 1.0) * u);
        let (ct, st) = (cos2.sqrt(), (1.0 - cos2).max(0.0).sqrt());
        DVec3::new(st * phi.cos(), st * phi.sin(), ct)
    };
    let valid = |h: DVec3| {
        let vh = v.dot(h);
        vh > 0.0 && 2.0 * vh * h.z - nv > 0.0
    };
    // (f_s / F) n.l / pdf over the (u, phi / 2pi) unit square, pdf = D n.h / (4 v.h).
    let weight = |h: DVec3| -> [f64; 2] {
        let vh = v.dot(h);
        let nl = 2.0 * vh * h.z - nv;
        if vh <= 0.0 || nl <= 0.0 {
            return [0.0, 0.0];
        }
        let g2 = match g {
            GeometryTerm::SmithGgxCorrelated => 1.0 / (1.0 + lambda(nv) + lambda(nl)),
            GeometryTerm::SchlickGgx => {
                let k = alpha / 2.0;
                let g1 = |x: f64| x / (x * (1.0 - k) + k);
                g1(nv) * g1(nl)
            }
        };
        let w = g2 * vh / (nv * h.z);
        let fc = (1.0 - vh).powi(5);
        [(1.0 - fc) * w, fc * w]
    };
    let nphi = 2 * grid;
    let (du, dp) = (1.0 / grid as f64, 2.0 * PI / nphi as f64);
    let (mut a, mut b) = (0.0, 0.0);
    for i in 0..grid {
        for j in 0..nphi {
            let (u0, p0) = (i as f64 * du, j as f64 * dp);
            let corners = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)]
                .map(|(x, y)| valid(half_vector((u0 + x * du).min(1.0 - 1e-12), p0 + y * dp)));
            let all = corners.iter().all(|&c| c);
            let none = corners.iter().all(|&c| !c);
            let split = if all || none { 1 } else { 16 };
            if none && split == 1 && !valid(half_vector(u0 + 0.5 * du, p0 + 0.5 * dp)) {
                continue;
            }
            let s2 = (split * split) as f64;
            for si in 0..split {
                for sj in 0..split {
                    let u = u0 + (si as f64 + 0.5) * du / split as f64;
                    let phi = p0 + (sj as f64 + 0.5) * dp / split as f64;
                    let [wa, wb] = weight(half_vector(u, phi));
                    let jac = 2.0 * (1.0 - u);
                    a += jac * wa / s2;
                    b += jac * wb / s2;
                }
            }
        }
    }
    let cells = (grid * nphi) as f64;
    [a / cells, b / cells]
}

/// The reference LUT at `width x height` texel centres.
pub fn lut(width: usize, height: usize, g: GeometryTerm, grid: usize) -> Lut {
    let data = (0..width * height)
        .into_par_iter()
        .map(|i| {
            let nv = ((i % width) as f64 + 0.5) / width as f64;
            let r = ((i / width) as f64 + 0.5) / height as f64;
            lut_texel(nv, r, g, grid).map(|x| x as f32)
        })
        .collect();
    Lut {
        width,
        height,
        data,
        sheen: None,
    }
}

/// The reference Charlie sheen albedo at one texel: a `grid x grid` midpoint rule over the
/// half vector's CDF coordinates `(sin^(2 + 1/alpha) θh, φ / 2π)`, where the measure
/// `D n.h dω_h` is uniform, so the Charlie spike needs no grid of its own.
pub fn sheen_texel(nv: f64, roughness: f64, grid: usize) -> f64 {
    let alpha = crate::brdf::charlie_alpha(roughness);
    let p = 2.0 + 1.0 / alpha;
    let v = DVec3::new((1.0 - nv * nv).max(0.0).sqrt(), 0.0, nv);
    let mut sum = 0.0;
    for a in 0..grid {
        let u = (a as f64 + 0.5) / grid as f64;
        let sin = (u.ln() / p).exp();
        let cos = (1.0 - sin * sin).max(0.0).sqrt();
        for b in 0..grid {
            let phi = 2.0 * PI * (b as f64 + 0.5) / grid as f64;
            let h = DVec3::new(sin * phi.cos(), sin * phi.sin(), cos);
            let l = 2.0 * v.dot(h) * h - v;
            if l.z <= 0.0 || v.dot(h) <= 0.0 {
                continue;
            }
            sum += 4.0 * crate::brdf::v_sheen(nv, l.z, alpha) * l.z * v.dot(h) / cos;
        }
    }
    sum / (grid * grid) as f64
}

/// The reference sheen channel at `width x height` texel centres.
pub fn sheen_albedo(width: usize, height: usize, grid: usize) -> Vec<f32> {
    (0..width * height)
        .into_par_iter()
        .map(|i| {
            let nv = ((i % width) as f64 + 0.5) / width as f64;
            let r = ((i / width) as f64 + 0.5) / height as f64;
            sheen_texel(nv, r, grid) as f32
        })
        .collect()
}
