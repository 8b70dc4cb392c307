//! Low-discrepancy sequences and the warps the bakers use, each beside its pdf.

use std::f64::consts::PI;

/// Point `i` of the `n`-point Hammersley set in `[0, 1)^2`.
#[inline]
pub fn hammersley(i: u32, n: u32) -> (f64, f64) {
    (
        (i as f64 + 0.5) / n as f64,
        i.reverse_bits() as f64 / 4_294_967_296.0,
    )
}

/// GGX-distributed half vector in the local frame (z = normal) for `u` in `[0, 1)^2`.
#[inline]
pub fn ggx_half_vector(u: (f64, f64), alpha: f64) -> [f64; 3] {
    let a2 = (alpha * alpha).max(crate::brdf::ALPHA_MIN * crate::brdf::ALPHA_MIN);
    let cos2 = ((1.0 - u.0) / (1.0 + (a2 - 1.0) * u.0)).clamp(0.0, 1.0);
    let (cos_t, sin_t) = (cos2.sqrt(), (1.0 - cos2).sqrt());
    let (sp, cp) = (2.0 * PI * u.1).sin_cos();
    [sin_t * cp, sin_t * sp, cos_t]
}

/// Density (per solid angle of `h`) of [`ggx_half_vector`]: `D(h) n.h`.
#[inline]
pub fn ggx_half_vector_pdf(nh: f64, alpha: f64) -> f64 {
    crate::brdf::d_ggx(nh, alpha) * nh
}

/// Density (per solid angle of `l`) of `l = reflect(-v, h)` with `h` from [`ggx_half_vector`].
#[inline]
pub fn ggx_reflected_pdf(nh: f64, vh: f64, alpha: f64) -> f64 {
    ggx_half_vector_pdf(nh, alpha) / (4.0 * vh.max(1e-12))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hammersley_points_stay_in_the_unit_square() {
        for i in 0..1024 {
            let (a, b) = hammersley(i, 1024);
            assert!((0.0..1.0).contains(&a) && (0.0..1.0).contains(&b));
        }
    }

    #[test]
    fn ggx_half_vectors_are_unit_and_in_the_upper_hemisphere() {
        for alpha in [1e-4, 0.04, 0.5, 1.0] {
            for i in 0..256 {
                let h = ggx_half_vector(hammersley(i, 256), alpha);
                let len = (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt();
                assert!((len - 1.0).abs() < 1e-9 && h[2] >= 0.0);
                assert!(ggx_half_vector_pdf(h[2], alpha).is_finite());
            }
        }
    }
}
