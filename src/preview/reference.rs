//! The spheres by brute force from the source environment: the full BRDF integrated over
//! incoming light, not the split sum, sharing nothing with the baked products.
//!
//! `f = c_diff / pi + D V F` (GGX `D`, height-correlated Smith `V`, Schlick `F`), the model
//! [`super::shade`] approximates. Pixels brighter than 30x the mean luminance (a sun, a lamp)
//! are point lights of their exact solid angle (for the specular lobe only where it is wider
//! than four pixels; narrower lobes read them from the image); the rest of the image is
//! looked up bilinearly.
//! Specular: a deterministic quadrature in the half vector, 24 rings at midpoints of GGX's
//! `D cos(theta_h)` distribution by 32 azimuths, each weighted `V F (n.l) 4 (v.h) / (n.h)`.
//! Diffuse: 24 x 48 cosine-distributed directions. The source is first box-filtered to at
//! most 1024 pixels wide.

use super::material::Material;
use crate::bright::luminance;
use crate::equirect;
use crate::input::Environment;
use glam::Vec3;
use std::f32::consts::PI;

/// The source environment prepared for the brute-force spheres.
pub struct Source {
    width: usize,
    height: usize,
    /// The image.
    full: Vec<[f32; 3]>,
    /// The image without its bright pixels.
    dim: Vec<[f32; 3]>,
    /// Bright pixels: direction, radiance times solid angle.
    points: Vec<(Vec3, Vec3)>,
}

const RINGS: usize = 24;
const AZIMUTHS: usize = 32;
const DIFFUSE: (usize, usize) = (24, 48);
/// The most parts [`Source::diffuse_part`] splits its directions into (a power of two that
/// divides them).
pub const DIFFUSE_PARTS_MAX: usize = 128;
/// The most parts [`Source::specular_terms_part`] splits its directions into (a power of
/// two that divides them).
pub const SPECULAR_PARTS_MAX: usize = 256;

impl Source {
    /// Prepares `env` (box-filtered by whole factors to at most 1024 pixels wide).
    pub fn new(env: &Environment) -> Self {
        let mut k = 1;
        while env.width / k > 1024
            && env.width.is_multiple_of(2 * k)
            && env.height.is_multiple_of(2 * k)
        {
            k *= 2;
        }
        let (w, h) = (env.width / k, env.height / k);
        // Each coarse pixel is the solid-angle-weighted mean of its k x k fine pixels.
        let mut img = vec![[0.0f32; 3]; w * h];
        for (i, p) in img.iter_mut().enumerate() {
            let (x, y) = (i % w, i / w);
            let (mut acc, mut wsum) = ([0.0f64; 3], 0.0f64);
            for fy in y * k..(y + 1) * k {
                let om = equirect::pixel_solid_angle(env.width, env.height, fy);
                for fx in x * k..(x + 1) * k {
                    let q = env.pixels[fy * env.width + fx];
                    for c in 0..3 {
                        acc[c] += q[c] as f64 * om;
                    }
                    wsum += om;
                }
            }
            *p = acc.map(|v| (v / wsum) as f32);
        }
        let coarse = Environment {
            width: w,
            height: h,
            pixels: img,
        };
        let mean = luminance(coarse.mean().map(|v| v as f32));
        let full = coarse.pixels;
        let mut img = full.clone();
        let mut points = Vec::new();
        for (i, p) in img.iter_mut().enumerate() {
            if luminance(*p) > 30.0 * mean {
                let om = equirect::pixel_solid_angle(w, h, i / w) as f32;
                let d = equirect::pixel_dir(w, h, i % w, i / w).as_vec3();
                points.push((d, Vec3::from_array(*p) * om));
                *p = [0.0; 3];
            }
        }
        Source {
            width: w,
            height: h,
            full,
            dim: img,
            points,
        }
    }

    /// Bilinear lookup of `img` at direction `d` (u wraps, v clamps).
    fn lookup(&self, img: &[[f32; 3]], d: Vec3) -> Vec3 {
        // CONVENTIONS.md's mapping in f32 (the lookup is the brute force's inner loop).
        let u = 0.5 + d.z.atan2(d.x) / (2.0 * PI);
        let v = d.y.clamp(-1.0, 1.0).acos() / PI;
        let x = u * self.width as f32 - 0.5;
        let y = (v * self.height as f32 - 0.5).clamp(0.0, (self.height - 1) as f32);
        let (x0, y0) = (x.floor(), y.floor());
        let (tx, ty) = (x - x0, y - y0);
        let col = |c: f32| (c as i64).rem_euclid(self.width as i64) as usize;
        let (c0, c1) = (col(x0), col(x0 + 1.0));
        let (r0, r1) = (y0 as usize, (y0 as usize + 1).min(self.height - 1));
        let at = |c: usize, r: usize| Vec3::from_array(img[r * self.width + c]);
        (at(c0, r0) * (1.0 - tx) + at(c1, r0) * tx) * (1.0 - ty)
            + (at(c0, r1) * (1.0 - tx) + at(c1, r1) * tx) * ty
    }

    /// The specular integral split by Fresnel: `(S1, S2)` with the material's specular
    /// radiance `F0 S1 + (1 - F0) S2` (Schlick's `F = F0 + (1 - F0)(1 - v.h)^5`), for unit
    /// normal `n`, view `v` and perceptual roughness `r`.
    pub fn specular_terms(&self, n: Vec3, v: Vec3, r: f32) -> (Vec3, Vec3) {
        self.specular_terms_part(n, v, r, 0, 1)
    }

    /// [`Source::specular_terms`] from the `part`-th of `parts` interleaved subsets of its
    /// directions (`parts` divides 768, its 24 rings times 32 azimuths; up to 32 parts take
    /// whole azimuths): the mean of the `parts` estimates is the whole quadrature, so a pixel
    /// supersampled `parts` times costs what one sample does.
    pub fn specular_terms_part(
        &self,
        n: Vec3,
        v: Vec3,
        r: f32,
        part: usize,
        parts: usize,
    ) -> (Vec3, Vec3) {
        let alpha = (r * r).max(1e-4);
        let a2 = alpha * alpha;
        let nv = n.dot(v).max(1e-4);
        let (t, b) = frame(n);
        let vis = |nl: f32| {
            let gv = nl * (nv * nv * (1.0 - a2) + a2).sqrt();
            let gl = nv * (nl * nl * (1.0 - a2) + a2).sqrt();
            0.5 / (gv + gl)
        };
        // A lobe narrower than a few pixels reads the bright pixels from the image (a point
        // light would miss a mirror's reflection of the sun); wider lobes take them as points.
        let points_in_lobe = alpha > 4.0 * PI / self.height as f32;
        let img = if points_in_lobe {
            &self.dim
        } else {
            &self.full
        };
        let (mut s1, mut s2) = (Vec3::ZERO, Vec3::ZERO);
        let azimuths: [(f32, f32); AZIMUTHS] =
            std::array::from_fn(|j| (2.0 * PI * (j as f32 + 0.5) / AZIMUTHS as f32).sin_cos());
        for i in 0..RINGS {
            // Midpoints of the CDF of D(h) cos(theta_h): cos^2 = (1 - u) / (1 + (a2 - 1) u).
            let u = (i as f32 + 0.5) / RINGS as f32;
            let c2 = (1.0 - u) / (1.0 + (a2 - 1.0) * u);
            let (ch, sh) = (c2.sqrt(), (1.0 - c2).max(0.0).sqrt());
            let first = (part % parts + parts - (i * AZIMUTHS) % parts) % parts;
            for &(sp, cp) in azimuths.iter().skip(first).step_by(parts) {
                let h = (t * (sh * cp) + b * (sh * sp) + n * ch).normalize();
                let vh = v.dot(h);
                let l = 2.0 * vh * h - v;
                let nl = n.dot(l);
                if nl <= 0.0 || vh <= 0.0 {
                    continue;
                }
                // f (n.l) / pdf(l) with pdf(l) = D (n.h) / (4 v.h): V F (n.l) 4 (v.h) / (n.h).
                let x = self.lookup(img, l) * (vis(nl) * nl * 4.0 * vh / ch.max(1e-6));
                s1 += x;
                s2 += x * (1.0 - vh).max(0.0).powi(5);
            }
        }
        let k = parts as f32 / (RINGS * AZIMUTHS) as f32;
        (s1, s2) = (s1 * k, s2 * k);
        if points_in_lobe {
            for (l, e) in &self.points {
                let nl = n.dot(*l);
                if nl <= 0.0 {
                    continue;
                }
                let h = (*l + v).normalize();
                let (nh, vh) = (n.dot(h).max(0.0), v.dot(h).max(0.0));
                let q = nh * nh * (a2 - 1.0) + 1.0;
                let x = *e * (a2 / (PI * q * q) * vis(nl) * nl);
                s1 += x;
                s2 += x * (1.0 - vh).max(0.0).powi(5);
            }
        }
        (s1, s2)
    }

    /// `(1/pi) ∫ L max(n.l, 0) dl` at unit normal `n`: the Lambert term per unit albedo.
    pub fn diffuse(&self, n: Vec3) -> Vec3 {
        self.diffuse_part(n, 0, 1)
    }

    /// [`Source::diffuse`] from the `part`-th of `parts` interleaved subsets of its directions
    /// (`parts` divides 1152, its 24 rings times 48 azimuths, and is at most
    /// [`DIFFUSE_PARTS_MAX`]), as [`Source::specular_terms_part`].
    pub fn diffuse_part(&self, n: Vec3, part: usize, parts: usize) -> Vec3 {
        let (t, b) = frame(n);
        let mut diff = Vec3::ZERO;
        for i in 0..DIFFUSE.0 {
            let s = ((i as f32 + 0.5) / DIFFUSE.0 as f32).sqrt();
            let c = (1.0 - s * s).sqrt();
            let first = (part % parts + parts - (i * DIFFUSE.1) % parts) % parts;
            for j in (first..DIFFUSE.1).step_by(parts) {
                let phi = 2.0 * PI * (j as f32 + 0.5) / DIFFUSE.1 as f32;
                diff += self.lookup(&self.dim, t * (s * phi.cos()) + b * (s * phi.sin()) + n * c);
            }
        }
        // Cosine-distributed directions estimate (1/pi) ∫ L (n.l) dl by their mean.
        diff *= parts as f32 / (DIFFUSE.0 * DIFFUSE.1) as f32;
        for (l, e) in &self.points {
            diff += *e * (n.dot(*l).max(0.0) / PI);
        }
        diff
    }

    /// The outgoing radiance towards `v` of a point with unit normal `n`, material `m` and
    /// perceptual roughness `r`, by brute force.
    pub fn shade(&self, n: Vec3, v: Vec3, m: &Material, r: f32) -> Vec3 {
        let base = Vec3::from_array(m.base);
        let f0 = Vec3::splat(0.04).lerp(base, m.metallic);
        let (s1, s2) = self.specular_terms(n, v, r);
        f0 * s1 + (Vec3::ONE - f0) * s2 + base * (1.0 - m.metallic) * self.diffuse(n)
    }
}

/// A tangent frame `(t, b)` around unit `n`.
fn frame(n: Vec3) -> (Vec3, Vec3) {
    let a = if n.y.abs() < 0.9 { Vec3::Y } else { Vec3::X };
    let t = a.cross(n).normalize();
    (t, n.cross(t))
}
