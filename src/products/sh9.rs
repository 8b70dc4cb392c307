//! SH9 coefficients of the environment: radiance `L_i = ∫ L Y_i` projected exactly over
//! every source pixel (each pixel is constant over its cell), and irradiance `E_i = a_l L_i`.

use crate::equirect;
use crate::input::Environment;
use crate::sh;

/// Radiance and irradiance SH9 coefficients, RGB, in CONVENTIONS order.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Sh9 {
    /// `L_i = ∫ L(w) Y_i(w) dw`.
    pub radiance: [[f64; 3]; 9],
    /// `E_i = a_l L_i`: `Σ E_i Y_i(d)` approximates the irradiance product at `d`.
    pub irradiance: [[f64; 3]; 9],
    /// Smallest value of the unwindowed irradiance reconstruction over the sphere, per channel
    /// (negative where SH9 rings below zero).
    pub irradiance_min: [f64; 3],
    /// The windowed irradiance set, whose reconstruction is non-negative everywhere.
    pub windowed: Windowed,
}

/// Irradiance coefficients damped band by band, `w_l = exp(-gamma l (l + 1))`, with the
/// smallest `gamma` (found by bisection) for which the reconstruction is non-negative.
/// Band 0 is untouched, so the mean irradiance is unchanged.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Windowed {
    /// The window's formula.
    pub window: &'static str,
    /// The strength chosen.
    pub gamma: f64,
    /// `w_0, w_1, w_2`.
    pub band_factors: [f64; 3],
    /// `w_l E_i`.
    pub irradiance: [[f64; 3]; 9],
    /// Smallest value of the windowed reconstruction over the sphere, per channel.
    pub irradiance_min: [f64; 3],
}

/// Directions the reconstruction's minimum is searched over: a 256 x 128 lat-long grid.
fn search_directions() -> Vec<glam::DVec3> {
    let (w, h) = (256, 128);
    (0..w * h)
        .map(|i| equirect::pixel_dir(w, h, i % w, i / w))
        .collect()
}

/// Per-channel minimum of `Σ c_i Y_i(d)` over `dirs`.
pub fn reconstruction_min(coeffs: &[[f64; 3]; 9], dirs: &[glam::DVec3]) -> [f64; 3] {
    let mut m = [f64::INFINITY; 3];
    for d in dirs {
        let v = sh::evaluate(coeffs, *d);
        for c in 0..3 {
            m[c] = m[c].min(v[c]);
        }
    }
    m
}

/// The window's factor for each band, `exp(-gamma l (l + 1))`.
fn band_factors(gamma: f64) -> [f64; 3] {
    [0.0f64, 2.0, 6.0].map(|ll1| (-gamma * ll1).exp())
}

fn apply_window(coeffs: &[[f64; 3]; 9], gamma: f64) -> ([f64; 3], [[f64; 3]; 9]) {
    let w = band_factors(gamma);
    let mut out = *coeffs;
    for (i, c) in out.iter_mut().enumerate() {
        for v in c.iter_mut() {
            *v *= w[sh::band(i)];
        }
    }
    (w, out)
}

/// The windowed irradiance set for `irradiance` (see [`Windowed`]).
pub fn window(irradiance: &[[f64; 3]; 9]) -> Windowed {
    let dirs = search_directions();
    // Keep a margin above zero on the grid so the minimum between grid points stays >= 0.
    let floor = 1e-3 * irradiance[0].iter().cloned().fold(0.0, f64::max).max(0.0) * sh::C0;
    // Each direction's reconstruction split by band, so a window is three products a channel.
    let by_band: Vec<[[f64; 3]; 3]> = dirs
        .iter()
        .map(|&d| {
            let mut b = [[0.0f64; 3]; 3];
            for (k, y) in sh::basis(d).into_iter().enumerate() {
                for c in 0..3 {
                    b[sh::band(k)][c] += irradiance[k][c] * y;
                }
            }
            b
        })
        .collect();
    let ok = |g: f64| {
        let w = band_factors(g);
        by_band
            .iter()
            .all(|b| (0..3).all(|c| w[0] * b[0][c] + w[1] * b[1][c] + w[2] * b[2][c] >= floor))
    };
    let gamma = if ok(0.0) {
        0.0
    } else {
        let (mut lo, mut hi) = (0.0, 1.0);
        while !ok(hi) && hi < 1e6 {
            lo = hi;
            hi *= 2.0;
        }
        for _ in 0..40 {
            let mid = 0.5 * (lo + hi);
            if ok(mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        hi
    };
    let (band_factors, coeffs) = apply_window(irradiance, gamma);
    Windowed {
        window: "w_l = exp(-gamma l (l + 1)), smallest gamma with a non-negative reconstruction",
        gamma,
        band_factors,
        irradiance_min: reconstruction_min(&coeffs, &dirs),
        irradiance: coeffs,
    }
}

/// Projects `env` onto the SH9 basis.
pub fn project(env: &Environment) -> Sh9 {
    let (w, h) = (env.width, env.height);
    let cols: Vec<[f64; 6]> = (0..w)
        .map(|c| sh::azimuth_factors(equirect::col_phi(w, c)))
        .collect();
    // The cell integrals are products of a row's polar factors and a column's azimuth
    // factors, so a row sums its pixels against the six azimuth factors first. Rows are
    // summed in parallel, then added in row order.
    use rayon::prelude::*;
    let rows: Vec<[[f64; 3]; 9]> = (0..h)
        .into_par_iter()
        .map(|row| {
            let mut s = [[0.0f64; 6]; 3];
            for (p, px) in cols.iter().zip(&env.pixels[row * w..(row + 1) * w]) {
                for c in 0..3 {
                    let v = px[c] as f64;
                    for j in 0..6 {
                        s[c][j] += p[j] * v;
                    }
                }
            }
            let t = sh::polar_factors(equirect::row_theta(h, row));
            let y = s.map(|sc| sh::cell_integrals(&t, &sc));
            std::array::from_fn(|k| [y[0][k], y[1][k], y[2][k]])
        })
        .collect();
    let mut radiance = [[0.0f64; 3]; 9];
    for r in &rows {
        for k in 0..9 {
            for c in 0..3 {
                radiance[k][c] += r[k][c];
            }
        }
    }
    let mut irradiance = radiance;
    for (k, e) in irradiance.iter_mut().enumerate() {
        for v in e.iter_mut() {
            *v *= sh::IRRADIANCE_BAND[sh::band(k)];
        }
    }
    Sh9 {
        radiance,
        irradiance,
        irradiance_min: reconstruction_min(&irradiance, &search_directions()),
        windowed: window(&irradiance),
    }
}
