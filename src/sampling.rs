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

/// A two-dimensional low-discrepancy point set.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum Sequence {
    /// Hammersley: `((i + 0.5) / n, radical_inverse_2(i))`.
    #[default]
    Hammersley,
    /// The first two dimensions of Sobol' (`radical_inverse_2(i)`, Sobol' dimension 2).
    Sobol,
}

/// Point `i` of the `n`-point Sobol' (0,2)-sequence prefix in `[0, 1)^2`.
#[inline]
pub fn sobol2(i: u32) -> (f64, f64) {
    // Dimension 2: direction numbers v_k = v_{k-1} ^ (v_{k-1} >> 1), v_0 = 2^31.
    let (mut v, mut x, mut k) = (1u32 << 31, 0u32, i);
    while k != 0 {
        if k & 1 == 1 {
            x ^= v;
        }
        v ^= v >> 1;
        k >>= 1;
    }
    (
        i.reverse_bits() as f64 / 4_294_967_296.0,
        x as f64 / 4_294_967_296.0,
    )
}

impl Sequence {
    /// Point `i` of `n`, randomised by `shift` in `[0, 1)^2`: a digital shift (XOR of the
    /// binary digits, which keeps Sobol' nets nets) for Sobol', a toroidal
    /// (Cranley-Patterson) shift for Hammersley.
    #[inline]
    pub fn point(self, i: u32, n: u32, shift: (f64, f64)) -> (f64, f64) {
        match self {
            Sequence::Hammersley if shift == (0.0, 0.0) => hammersley(i, n),
            Sequence::Hammersley => {
                let (a, b) = hammersley(i, n);
                ((a + shift.0).fract(), (b + shift.1).fract())
            }
            Sequence::Sobol => {
                let bits = |x: f64| (x * 4_294_967_296.0) as u32;
                let (a, b) = sobol2(i);
                let s = 1.0 / 4_294_967_296.0;
                (
                    ((bits(a) ^ bits(shift.0)) as f64 + 0.5) * s,
                    ((bits(b) ^ bits(shift.1)) as f64 + 0.5) * s,
                )
            }
        }
    }
}

/// A deterministic pseudo-random shift in `[0, 1)^2` for `key` (SplitMix64).
pub fn shift_for(key: u64) -> (f64, f64) {
    let mut z = key.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut next = || {
        z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut x = z;
        x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((x ^ (x >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    (next(), next())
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

/// GGX visible normal for view `v` (local frame, z = normal) and `u` in `[0, 1)^2`
/// (Heitz 2018): half vectors distributed as `G1(v) max(v.h, 0) D(h) / n.v`.
#[inline]
pub fn ggx_visible_normal(v: [f64; 3], u: (f64, f64), alpha: f64) -> [f64; 3] {
    let alpha = alpha.max(crate::brdf::ALPHA_MIN);
    let norm3 = |a: [f64; 3]| {
        let l = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        [a[0] / l, a[1] / l, a[2] / l]
    };
    let vh = norm3([alpha * v[0], alpha * v[1], v[2]]);
    let lensq = vh[0] * vh[0] + vh[1] * vh[1];
    let t1 = if lensq > 0.0 {
        let inv = 1.0 / lensq.sqrt();
        [-vh[1] * inv, vh[0] * inv, 0.0]
    } else {
        [1.0, 0.0, 0.0]
    };
    let t2 = [
        vh[1] * t1[2] - vh[2] * t1[1],
        vh[2] * t1[0] - vh[0] * t1[2],
        vh[0] * t1[1] - vh[1] * t1[0],
    ];
    let r = u.0.sqrt();
    let (sp, cp) = (2.0 * PI * u.1).sin_cos();
    let p1 = r * cp;
    let s = 0.5 * (1.0 + vh[2]);
    let p2 = (1.0 - s) * (1.0 - p1 * p1).max(0.0).sqrt() + s * r * sp;
    let p3 = (1.0 - p1 * p1 - p2 * p2).max(0.0).sqrt();
    let nh = [
        p1 * t1[0] + p2 * t2[0] + p3 * vh[0],
        p1 * t1[1] + p2 * t2[1] + p3 * vh[1],
        p1 * t1[2] + p2 * t2[2] + p3 * vh[2],
    ];
    norm3([alpha * nh[0], alpha * nh[1], nh[2].max(1e-12)])
}

/// Density (per solid angle of `h`) of [`ggx_visible_normal`].
#[inline]
pub fn ggx_visible_normal_pdf(nv: f64, nh: f64, vh: f64, alpha: f64) -> f64 {
    crate::brdf::g1_smith(nv, alpha) * vh.max(0.0) * crate::brdf::d_ggx(nh, alpha) / nv
}

/// Reflected direction `l` (local frame, `n = v = z`) distributed for the Charlie kernel with
/// exponent `m` (see [`crate::brdf::charlie_kernel`]): `1 - n.l = u0^(1/(m+1))`, uniform azimuth.
/// Only directions above the horizon are drawn, since `n = v` reflects the rest below it.
#[inline]
pub fn charlie_reflected(u: (f64, f64), m: f64) -> [f64; 3] {
    // 1 - c = u0^(1/(m+1)), written so that c keeps its digits when m is large.
    let c = -((u.0.max(1e-300)).ln() / (m + 1.0)).exp_m1();
    let s = (1.0 - c * c).max(0.0).sqrt();
    let phi = 2.0 * std::f64::consts::PI * u.1;
    [s * phi.cos(), s * phi.sin(), c]
}

/// Density (per solid angle of `l`) of [`charlie_reflected`] at `c = n.l`:
/// `(m + 1) (1 - c)^m / 2π`.
#[inline]
pub fn charlie_reflected_pdf(c: f64, m: f64) -> f64 {
    (m + 1.0) * (m * (-c).ln_1p()).exp() / (2.0 * std::f64::consts::PI)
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
    fn sobol_points_are_stratified_in_both_dimensions() {
        // A (0,2)-sequence: any 2^k prefix puts one point in each 1/2^k column and row.
        let n = 64;
        let (mut cols, mut rows) = (vec![0; n], vec![0; n]);
        for i in 0..n as u32 {
            let (a, b) = sobol2(i);
            cols[(a * n as f64) as usize] += 1;
            rows[(b * n as f64) as usize] += 1;
        }
        assert!(cols.iter().chain(&rows).all(|&c| c == 1));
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
