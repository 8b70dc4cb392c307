//! The SH9 basis of CONVENTIONS.md (three.js order and constants, no Condon-Shortley phase)
//! and its exact integral over a lat-long pixel.

use glam::DVec3;

/// `1 / (2 sqrt(pi))`.
pub const C0: f64 = 0.282_094_791_773_878_14;
/// `sqrt(3 / (4 pi))`.
pub const C1: f64 = 0.488_602_511_902_919_9;
/// `sqrt(15 / (4 pi))`.
pub const C2: f64 = 1.092_548_430_592_079_2;
/// `sqrt(5 / (16 pi))`.
pub const C3: f64 = 0.315_391_565_252_520_05;
/// `sqrt(15 / (16 pi))`.
pub const C4: f64 = 0.546_274_215_296_039_6;

/// Band-`l` factor turning radiance coefficients into irradiance ones (`A_l / pi`).
pub const IRRADIANCE_BAND: [f64; 3] = [1.0, 2.0 / 3.0, 0.25];

/// Band of coefficient `i`.
pub const fn band(i: usize) -> usize {
    match i {
        0 => 0,
        1..=3 => 1,
        _ => 2,
    }
}

/// The nine basis functions at unit direction `d`.
pub fn basis(d: DVec3) -> [f64; 9] {
    let (x, y, z) = (d.x, d.y, d.z);
    [
        C0,
        C1 * y,
        C1 * z,
        C1 * x,
        C2 * x * y,
        C2 * y * z,
        C3 * (3.0 * z * z - 1.0),
        C2 * x * z,
        C4 * (x * x - y * y),
    ]
}

/// Polar factors of a lat-long cell `theta in [t0, t1]`: `∫ f(theta) sin(theta) dtheta` for
/// `f = 1, sin, cos, sin cos, sin^2, cos^2`.
pub fn polar_factors((t0, t1): (f64, f64)) -> [f64; 6] {
    let th = |f: fn(f64) -> f64| f(t1) - f(t0);
    [
        th(|t| -t.cos()),
        th(|t| 0.5 * t - 0.25 * (2.0 * t).sin()),
        th(|t| 0.5 * t.sin().powi(2)),
        th(|t| t.sin().powi(3) / 3.0),
        th(|t| -t.cos() + t.cos().powi(3) / 3.0),
        th(|t| -t.cos().powi(3) / 3.0),
    ]
}

/// Azimuthal factors of a cell `phi in [p0, p1]`: `∫ g(phi) dphi` for
/// `g = 1, cos, sin, cos^2, sin^2, sin cos`.
pub fn azimuth_factors((p0, p1): (f64, f64)) -> [f64; 6] {
    let ph = |f: fn(f64) -> f64| f(p1) - f(p0);
    [
        p1 - p0,
        ph(f64::sin),
        ph(|p| -p.cos()),
        ph(|p| 0.5 * p + 0.25 * (2.0 * p).sin()),
        ph(|p| 0.5 * p - 0.25 * (2.0 * p).sin()),
        ph(|p| 0.5 * p.sin().powi(2)),
    ]
}

/// `∫ Y_i dω` over a lat-long cell, exactly, from its polar and azimuthal factors.
#[inline]
pub fn cell_integrals(t: &[f64; 6], p: &[f64; 6]) -> [f64; 9] {
    let [t_one, t_s2, t_cs, t_s2c, t_s3, t_c2s] = *t;
    let [p_one, p_c, p_s, p_c2, p_s2, p_sc] = *p;
    [
        C0 * t_one * p_one,
        C1 * t_cs * p_one,
        C1 * t_s2 * p_s,
        C1 * t_s2 * p_c,
        C2 * t_s2c * p_c,
        C2 * t_s2c * p_s,
        C3 * (3.0 * t_s3 * p_s2 - t_one * p_one),
        C2 * t_s3 * p_sc,
        C4 * (t_s3 * p_c2 - t_c2s * p_one),
    ]
}

/// `Σ coeffs_i Y_i(d)` for RGB coefficients.
pub fn evaluate(coeffs: &[[f64; 3]; 9], d: DVec3) -> [f64; 3] {
    let y = basis(d);
    let mut out = [0.0; 3];
    for (ci, yi) in coeffs.iter().zip(y) {
        for c in 0..3 {
            out[c] += ci[c] * yi;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cell_integrals_match_fine_midpoint_quadrature() {
        let (t, p) = ((0.3, 0.9), (-1.0, 0.4));
        let exact = cell_integrals(&polar_factors(t), &azimuth_factors(p));
        let n = 400;
        let mut num = [0.0; 9];
        for a in 0..n {
            let th = t.0 + (t.1 - t.0) * (a as f64 + 0.5) / n as f64;
            for b in 0..n {
                let ph = p.0 + (p.1 - p.0) * (b as f64 + 0.5) / n as f64;
                let d = DVec3::new(th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin());
                let w = th.sin() * (t.1 - t.0) * (p.1 - p.0) / (n * n) as f64;
                for (k, y) in basis(d).iter().enumerate() {
                    num[k] += y * w;
                }
            }
        }
        for k in 0..9 {
            assert!(
                (num[k] - exact[k]).abs() < 1e-5,
                "Y{k}: {} vs {}",
                num[k],
                exact[k]
            );
        }
    }
}
