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

/// Normalisation constant of each basis function: `Y_i = K[i] * m_i` with the monomials
/// `m = (1, y, z, x, xy, yz, 3z^2 - 1, xz, x^2 - y^2)`.
pub const K: [f64; 9] = [C0, C1, C1, C1, C2, C2, C3, C2, C4];

/// The coefficients of `s -> f(world(s))` where `coeffs` are those of `f`: the same
/// function seen in another frame. `world` must be linear and orthogonal (a rotation or a
/// reflection), so the result is exact: a least-squares fit at 54 directions of a function
/// that lies in the span of the nine basis functions.
pub fn reoriented(coeffs: &[[f64; 3]; 9], world: impl Fn(DVec3) -> DVec3) -> [[f64; 3]; 9] {
    let mut ata = [[0.0f64; 9]; 9];
    let mut atb = [[0.0f64; 3]; 9];
    for face in 0..6 {
        for i in 0..9 {
            let d = crate::cube::texel_dir(face, 3, i % 3, i / 3)
                .as_dvec3()
                .normalize();
            let y = basis(d);
            let v = evaluate(coeffs, world(d));
            for a in 0..9 {
                for b in 0..9 {
                    ata[a][b] += y[a] * y[b];
                }
                for c in 0..3 {
                    atb[a][c] += y[a] * v[c];
                }
            }
        }
    }
    // Gaussian elimination with partial pivoting (the system is well conditioned).
    for col in 0..9 {
        let p = (col..9)
            .max_by(|&a, &b| ata[a][col].abs().total_cmp(&ata[b][col].abs()))
            .unwrap_or(col);
        ata.swap(col, p);
        atb.swap(col, p);
        for row in 0..9 {
            if row != col {
                let f = ata[row][col] / ata[col][col];
                for k in 0..9 {
                    ata[row][k] -= f * ata[col][k];
                }
                for c in 0..3 {
                    atb[row][c] -= f * atb[col][c];
                }
            }
        }
    }
    let mut out = [[0.0; 3]; 9];
    for i in 0..9 {
        for c in 0..3 {
            out[i][c] = atb[i][c] / ata[i][i];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reoriented_coefficients_evaluate_to_the_function_in_the_other_frame() {
        let mut c = [[0.0; 3]; 9];
        for (i, v) in c.iter_mut().enumerate() {
            *v = [0.3 + i as f64, -0.2 * i as f64, (i * i) as f64 * 0.1];
        }
        let world = |d: DVec3| DVec3::new(d.z, d.y, -d.x);
        let r = reoriented(&c, world);
        for d in [DVec3::new(0.3, 0.5, -0.8), DVec3::new(-0.9, 0.1, 0.2)] {
            let d = d.normalize();
            let (a, b) = (evaluate(&r, d), evaluate(&c, world(d)));
            for k in 0..3 {
                assert!((a[k] - b[k]).abs() < 1e-9, "{a:?} vs {b:?}");
            }
        }
    }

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
