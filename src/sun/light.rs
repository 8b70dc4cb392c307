//! What a sun description gives a surface, as an engine evaluates it: a uniform disc of
//! radiance `mean_radiance`, angular radius `rho`, centred on `direction`.
//!
//! - Irradiance (`∫ L max(n.l, 0) dl`) of a spherical cap of angular radius `rho` at angle
//!   `beta` from the normal: `pi L sin^2 rho cos beta` while the cap is wholly above the
//!   horizon (`beta <= pi/2 - rho`), else the clipped cap's closed form (Snyder 1996, "Area
//!   light sources for real-time graphics"), with `x = cot rho`, `y = -x cot beta`:
//!   `L [ (cos beta acos y - x sin beta sqrt(1 - y^2)) sin^2 rho + atan(sin beta sqrt(1 - y^2) / x) ]`,
//!   and 0 once `beta >= pi/2 + rho`.
//! - The GGX lobe of the specular chain (CONVENTIONS.md's `∫ L D(h) max(n.l,0) dl / ∫ D(h)
//!   max(n.l,0) dl` with `n = v = d`): [`Sun::specular_at`] integrates the disc with a polar
//!   quadrature; an engine can use the point form [`Sun::specular_point`],
//!   `L Omega D(h) max(d.s, 0) / N(alpha)` with `h = normalize(s + d)`, whose error against
//!   the disc is measured in tests/sun.rs.

use super::Sun;
use crate::brdf;
use glam::DVec3;
use std::f64::consts::PI;

/// Smallest angular radius a description carries (a sun of one tiny pixel).
pub const MIN_RADIUS: f64 = 1e-4;

/// `∫ max(n.l, 0) dl` over a cap of angular radius `rho` whose centre is at `cos_beta` from
/// the normal (unit radiance).
pub fn cap_cosine_integral(cos_beta: f64, rho: f64) -> f64 {
    let cos_beta = cos_beta.clamp(-1.0, 1.0);
    let s2 = rho.sin().powi(2);
    if cos_beta >= 0.0 && cos_beta * cos_beta >= s2 {
        return PI * s2 * cos_beta;
    }
    let beta = cos_beta.acos();
    if beta >= 0.5 * PI + rho {
        return 0.0;
    }
    let sin_beta = beta.sin();
    let x = 1.0 / rho.tan();
    let y = (-x * cos_beta / sin_beta).clamp(-1.0, 1.0);
    let q = sin_beta * (1.0 - y * y).sqrt();
    ((cos_beta * y.acos() - x * q) * s2 + (q / x).atan()).max(0.0)
}

/// A tangent frame `(t, b)` around unit `n`.
fn frame(n: DVec3) -> (DVec3, DVec3) {
    let a = if n.y.abs() < 0.9 { DVec3::Y } else { DVec3::X };
    let t = a.cross(n).normalize();
    (t, n.cross(t))
}

impl Sun {
    /// The irradiance `∫ L max(n.l, 0) dl` the sun gives a surface with unit normal `n`
    /// (divide by pi for the irradiance cube's units).
    pub fn irradiance_at(&self, n: DVec3) -> [f64; 3] {
        let rho = self.radius();
        let k = cap_cosine_integral(n.dot(self.dir()), rho) / (PI * rho.sin().powi(2));
        self.irradiance.map(|e| e * k)
    }

    /// The sun's term of specular level `d` at perceptual roughness `r`: the disc integrated
    /// against the split-sum kernel (16 rings x 32 azimuths), over the kernel's full norm.
    pub fn specular_at(&self, d: DVec3, r: f64) -> [f64; 3] {
        let alpha = (r * r).max(brdf::ALPHA_MIN);
        let (rho, s) = (self.radius(), self.dir());
        let (t, b) = frame(s);
        const RINGS: usize = 16;
        const AZ: usize = 32;
        let mut sum = 0.0;
        for i in 0..RINGS {
            // Equal-area rings in cos: each holds 1/RINGS of the cap.
            let c0 = 1.0 - (1.0 - rho.cos()) * i as f64 / RINGS as f64;
            let c1 = 1.0 - (1.0 - rho.cos()) * (i + 1) as f64 / RINGS as f64;
            let c = 0.5 * (c0 + c1);
            let sn = (1.0 - c * c).max(0.0).sqrt();
            for j in 0..AZ {
                let phi = 2.0 * PI * (j as f64 + 0.5) / AZ as f64;
                let l = c * s + sn * (phi.cos() * t + phi.sin() * b);
                sum += brdf::specular_kernel(d.dot(l) as f32, alpha as f32) as f64;
            }
        }
        let omega = 2.0 * PI * (1.0 - rho.cos());
        let k = sum * omega / (RINGS * AZ) as f64 / brdf::specular_kernel_norm(alpha);
        self.mean_radiance.map(|l| l * k)
    }

    /// The point form of [`Sun::specular_at`]: the kernel at the disc's centre times its
    /// solid angle.
    pub fn specular_point(&self, d: DVec3, r: f64) -> [f64; 3] {
        let alpha = (r * r).max(brdf::ALPHA_MIN);
        let kernel = brdf::specular_kernel(d.dot(self.dir()) as f32, alpha as f32) as f64;
        let k = kernel * self.solid_angle_sr / brdf::specular_kernel_norm(alpha);
        self.mean_radiance.map(|l| l * k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cap's cosine integral by brute force over a fine polar grid of the cap.
    fn brute(cos_beta: f64, rho: f64) -> f64 {
        let n = DVec3::new((1.0 - cos_beta * cos_beta).sqrt(), cos_beta, 0.0);
        let (t, b) = frame(DVec3::Y);
        let (rings, az) = (400, 800);
        let mut sum = 0.0;
        for i in 0..rings {
            let c = 1.0 - (1.0 - rho.cos()) * (i as f64 + 0.5) / rings as f64;
            let s = (1.0 - c * c).sqrt();
            for j in 0..az {
                let phi = 2.0 * PI * (j as f64 + 0.5) / az as f64;
                let l = c * DVec3::Y + s * (phi.cos() * t + phi.sin() * b);
                sum += n.dot(l).max(0.0);
            }
        }
        sum * 2.0 * PI * (1.0 - rho.cos()) / (rings * az) as f64
    }

    #[test]
    fn cap_cosine_matches_brute_force_across_the_horizon() {
        for rho_deg in [0.5f64, 3.0, 10.0] {
            let rho = rho_deg.to_radians();
            for beta_deg in [0.0f64, 45.0, 89.0, 89.9, 90.0, 90.2, 91.0, 95.0, 100.0] {
                let cb = beta_deg.to_radians().cos();
                let (a, b) = (cap_cosine_integral(cb, rho), brute(cb, rho));
                let scale = PI * rho.sin().powi(2);
                assert!(
                    (a - b).abs() <= 2e-4 * scale,
                    "rho {rho_deg} beta {beta_deg}: {a} vs {b}"
                );
            }
        }
    }
}
