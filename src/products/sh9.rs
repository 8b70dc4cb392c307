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
}

/// Projects `env` onto the SH9 basis.
pub fn project(env: &Environment) -> Sh9 {
    let (w, h) = (env.width, env.height);
    let cols: Vec<[f64; 6]> = (0..w)
        .map(|c| sh::azimuth_factors(equirect::col_phi(w, c)))
        .collect();
    let mut radiance = [[0.0f64; 3]; 9];
    for row in 0..h {
        let t = sh::polar_factors(equirect::row_theta(h, row));
        for (col, p) in cols.iter().enumerate() {
            let y = sh::cell_integrals(&t, p);
            let px = env.pixels[row * w + col];
            for (k, yk) in y.iter().enumerate() {
                for c in 0..3 {
                    radiance[k][c] += yk * px[c] as f64;
                }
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
    }
}
