//! The microfacet pieces: GGX `D`, both geometry terms, the Fresnel weight, and the
//! normaliser of the split-sum specular kernel. `alpha` is GGX alpha (roughness squared).

use std::f64::consts::PI;

/// Smallest alpha used anywhere GGX would otherwise divide by zero.
pub const ALPHA_MIN: f64 = 1e-4;

/// GGX normal distribution `D` for `cos(n, h) = nh`.
#[inline]
pub fn d_ggx(nh: f64, alpha: f64) -> f64 {
    let a2 = (alpha * alpha).max(ALPHA_MIN * ALPHA_MIN);
    // 1 - nh^2 (1 - a2), arranged so it cannot cancel to 0 when nh -> 1 and a2 -> 0.
    let nh2 = (nh * nh).min(1.0);
    let t = (1.0 - nh2) + nh2 * a2;
    a2 / (PI * t * t)
}

/// The split-sum specular kernel `D(h) * max(n.l, 0)` with `n = v`, as a function of `c = n.l`.
/// With `n = v`, `(n.h)^2 = (1 + c) / 2`.
#[inline]
pub fn specular_kernel(c: f32, alpha: f32) -> f32 {
    if c <= 0.0 {
        return 0.0;
    }
    let a2 = (alpha * alpha).max((ALPHA_MIN * ALPHA_MIN) as f32);
    let c = c.min(1.0);
    // 1 - (n.h)^2 (1 - a2) with (n.h)^2 = (1 + c) / 2, in a form that cannot cancel to 0.
    let t = 0.5 * (1.0 - c) + 0.5 * (1.0 + c) * a2;
    a2 / (std::f32::consts::PI * t * t) * c
}

/// [`specular_kernel`] without its branch (the same value, 0 where `c <= 0`), so loops over
/// it vectorise.
#[inline(always)]
pub fn specular_kernel_lane(c: f32, alpha: f32) -> f32 {
    let a2 = (alpha * alpha).max((ALPHA_MIN * ALPHA_MIN) as f32);
    let cc = c.min(1.0);
    let t = 0.5 * (1.0 - cc) + 0.5 * (1.0 + cc) * a2;
    let k = a2 / (std::f32::consts::PI * t * t) * cc;
    if c > 0.0 {
        k
    } else {
        0.0
    }
}

/// [`specular_kernel`] at `0 < c < 1` with its first and second derivatives in `c`.
#[inline(always)]
pub fn specular_kernel_taylor(c: f32, alpha: f32) -> [f32; 3] {
    let a2 = (alpha * alpha).max((ALPHA_MIN * ALPHA_MIN) as f32);
    let k = a2 / std::f32::consts::PI;
    // t = 1 - (n.h)^2 (1 - a2) falls along c at the rate b.
    let t = 0.5 * (1.0 - c) + 0.5 * (1.0 + c) * a2;
    let b = 0.5 * (1.0 - a2);
    let i1 = 1.0 / t;
    let i2 = i1 * i1;
    [
        k * i2 * c,
        k * i2 * (1.0 + 2.0 * b * c * i1),
        k * i2 * i1 * b * (4.0 + 6.0 * b * c * i1),
    ]
}

/// `∫ D(h) max(n.l, 0) dl` over the sphere for `n = v` (4 at alpha 0, 1 at alpha 1).
///
/// Substituting the GGX CDF `cos²θh = (1-u)/(1+(α²-1)u)` makes it `4 ∫ (2cos²θh - 1)⁺ du`,
/// a smooth integral evaluated with composite Simpson in f64.
pub fn specular_kernel_norm(alpha: f64) -> f64 {
    let a2 = (alpha * alpha).max(ALPHA_MIN * ALPHA_MIN);
    let b = a2 - 1.0;
    let upper = 1.0 / (1.0 + a2); // where n.l reaches 0
    let f = |u: f64| 2.0 * (1.0 - u) / (1.0 + b * u) - 1.0;
    let n = 1 << 16;
    let h = upper / n as f64;
    let mut s = f(0.0) + f(upper).max(0.0);
    for i in 1..n {
        s += f(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    4.0 * s * h / 3.0
}

/// Height-correlated Smith visibility `G2 / (4 n.v n.l)` (Heitz 2014).
#[inline]
pub fn v_smith_correlated(nv: f64, nl: f64, alpha: f64) -> f64 {
    let a2 = (alpha * alpha).max(ALPHA_MIN * ALPHA_MIN);
    let gv = nl * (nv * nv * (1.0 - a2) + a2).sqrt();
    let gl = nv * (nl * nl * (1.0 - a2) + a2).sqrt();
    0.5 / (gv + gl)
}

/// Smith masking `G1` of GGX for a direction at `cos = c` from the normal.
#[inline]
pub fn g1_smith(c: f64, alpha: f64) -> f64 {
    let a2 = (alpha * alpha).max(ALPHA_MIN * ALPHA_MIN);
    let c2 = (c * c).max(1e-300);
    let lambda = 0.5 * (-1.0 + (1.0 + a2 * (1.0 - c2) / c2).sqrt());
    1.0 / (1.0 + lambda)
}

/// Separable Schlick-GGX geometry term `G1(v) G1(l)` with `k = alpha / 2` (Karis 2013).
#[inline]
pub fn g_schlick(nv: f64, nl: f64, alpha: f64) -> f64 {
    let k = alpha.max(ALPHA_MIN) / 2.0;
    let g1 = |x: f64| x / (x * (1.0 - k) + k);
    g1(nv) * g1(nl)
}

/// Schlick's Fresnel weight `(1 - v.h)^5`.
#[inline]
pub fn fresnel_weight(vh: f64) -> f64 {
    (1.0 - vh).clamp(0.0, 1.0).powi(5)
}

/// Smallest sheen alpha used (sheen roughness 0.01); below it the Charlie lobe is a ring
/// thinner than any cube texel.
pub const CHARLIE_ALPHA_MIN: f64 = 1e-4;

/// Sheen alpha for sheen roughness `r`: `r^2`, as the glTF Sample Viewer and Filament use.
#[inline]
pub fn charlie_alpha(r: f64) -> f64 {
    (r * r).max(CHARLIE_ALPHA_MIN)
}

/// The exponent `m = 1 / (2 alpha)` of the Charlie kernel with `n = v` (see [`charlie_kernel`]).
#[inline]
pub fn charlie_exponent(alpha: f64) -> f64 {
    0.5 / alpha.max(CHARLIE_ALPHA_MIN)
}

/// Charlie sheen distribution (Estevez & Kulla 2017) for `cos(n, h) = nh`:
/// `(2 + 1/alpha) sin(θh)^(1/alpha) / 2π`.
#[inline]
pub fn d_charlie(nh: f64, alpha: f64) -> f64 {
    let inv = 1.0 / alpha.max(CHARLIE_ALPHA_MIN);
    let sin2 = (1.0 - nh * nh).max(0.0);
    (2.0 + inv) * sin2.powf(0.5 * inv) / (2.0 * PI)
}

/// The split-sum Charlie kernel `D(h) max(n.l, 0)` with `n = v`, divided by its integral
/// over the sphere, as a function of `c = n.l`.
///
/// With `n = v`, `sin²θh = (1 - c) / 2`, so the kernel is `c (1 - c)^m` up to a constant
/// (`m = 1 / (2 alpha)`), whose integral `2π / ((m + 1)(m + 2))` is a Beta function: exact,
/// and free of the underflow of `sin^(1/alpha)` at small alpha.
#[inline]
pub fn charlie_kernel(c: f32, m: f32) -> f32 {
    if c <= 0.0 {
        return 0.0;
    }
    let c = c.min(1.0);
    c * (m * (-c).ln_1p()).exp() * (m + 1.0) * (m + 2.0) / (2.0 * std::f32::consts::PI)
}

/// Λ of the Charlie visibility (the fit of Estevez & Kulla 2017 that glTF's
/// `KHR_materials_sheen` gives) for a direction at `cos = c` from the normal.
fn lambda_charlie(c: f64, alpha: f64) -> f64 {
    let l = |x: f64| {
        let t = (1.0 - alpha) * (1.0 - alpha);
        let mix = |a: f64, b: f64| a + (b - a) * t;
        let (a, b, cc, d, e) = (
            mix(21.5473, 25.3245),
            mix(3.82987, 3.32435),
            mix(0.19823, 0.16801),
            mix(-1.97760, -1.27393),
            mix(-4.32054, -4.85967),
        );
        a / (1.0 + b * x.powf(cc)) + d * x + e
    };
    if c.abs() < 0.5 {
        l(c).exp()
    } else {
        (2.0 * l(0.5) - l(1.0 - c)).exp()
    }
}

/// Charlie sheen visibility `1 / ((1 + Λ(n.v) + Λ(n.l)) 4 n.v n.l)` (glTF `KHR_materials_sheen`).
#[inline]
pub fn v_charlie(nv: f64, nl: f64, alpha: f64) -> f64 {
    let alpha = alpha.max(CHARLIE_ALPHA_MIN);
    1.0 / ((1.0 + lambda_charlie(nv, alpha) + lambda_charlie(nl, alpha)) * 4.0 * nv * nl)
}

/// The sheen visibility as the glTF Sample Viewer evaluates it (`V_Sheen`): [`v_charlie`]
/// clamped to `[0, 1]` (CONVENTIONS.md's third LUT channel).
#[inline]
pub fn v_sheen(nv: f64, nl: f64, alpha: f64) -> f64 {
    v_charlie(nv, nl, alpha).clamp(0.0, 1.0)
}

/// A prefiltering lobe: which distribution a chain convolves the environment with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Lobe {
    /// GGX (the specular chain).
    Ggx,
    /// Charlie (the sheen chain).
    Charlie,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_kernels_taylor_terms_match_central_differences_of_d_ggx() {
        // The kernel from D itself: D(n.h) n.l with (n.h)^2 = (1 + c) / 2.
        let kernel = |c: f64, a: f64| d_ggx(((1.0 + c) / 2.0).sqrt(), a) * c;
        for alpha in [0.04f32, 0.16, 0.36, 1.0] {
            let a = alpha as f64;
            for c in [0.05f32, 0.3, 0.7, 0.9, 0.98] {
                let [k0, k1, k2] = specular_kernel_taylor(c, alpha);
                let (x, h) = (c as f64, 1e-4);
                let want = [
                    kernel(x, a),
                    (kernel(x + h, a) - kernel(x - h, a)) / (2.0 * h),
                    (kernel(x + h, a) - 2.0 * kernel(x, a) + kernel(x - h, a)) / (h * h),
                ];
                for (got, want) in [k0, k1, k2].into_iter().zip(want) {
                    assert!(
                        (got as f64 - want).abs() <= 1e-3 * want.abs() + 1e-6,
                        "alpha {alpha}, c {c}: {got} vs {want}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_branch_free_specular_kernel_gives_the_same_bits() {
        for alpha in [0.0f32, 1e-5, 0.04, 0.2, 1.0] {
            for i in -20..=1020 {
                let c = i as f32 / 1000.0;
                assert_eq!(
                    specular_kernel_lane(c, alpha).to_bits(),
                    specular_kernel(c, alpha).to_bits(),
                    "c {c} alpha {alpha}"
                );
            }
        }
    }

    #[test]
    fn charlie_kernel_integrates_to_one_and_matches_d_charlie() {
        for r in [0.05f64, 0.3, 0.7, 1.0] {
            let alpha = charlie_alpha(r);
            let m = charlie_exponent(alpha) as f32;
            let n = 1_000_000;
            let (mut s, mut direct) = (0.0f64, 0.0f64);
            for i in 0..n {
                let c = (i as f64 + 0.5) / n as f64;
                s += charlie_kernel(c as f32, m) as f64;
                direct += d_charlie(((1.0 + c) / 2.0).sqrt(), alpha) * c;
            }
            let (s, direct) = (2.0 * PI * s / n as f64, 2.0 * PI * direct / n as f64);
            assert!((s - 1.0).abs() < 2e-3, "r {r}: integral {s}");
            // Same shape: the ratio of the two at one point equals the ratio of integrals.
            let c = 0.3f64;
            let k = charlie_kernel(c as f32, m) as f64;
            let d = d_charlie(((1.0 + c) / 2.0).sqrt(), alpha) * c / direct;
            assert!((k - d).abs() / d < 2e-3, "r {r}: {k} vs {d}");
        }
    }

    #[test]
    fn kernel_norm_is_one_for_a_lambert_like_lobe_and_four_for_a_mirror() {
        assert!((specular_kernel_norm(1.0) - 1.0).abs() < 1e-9);
        assert!((specular_kernel_norm(1e-4) - 4.0).abs() < 1e-3);
    }

    #[test]
    fn kernel_norm_matches_a_direct_quadrature_over_n_dot_l() {
        // ∫ K dl = 2π ∫_0^1 K(c) dc, integrated on a fine grid independent of the substitution.
        for alpha in [0.04, 0.16, 0.36, 0.64] {
            let n = 2_000_000;
            let mut s = 0.0;
            for i in 0..n {
                let c = (i as f64 + 0.5) / n as f64;
                let nh = ((1.0 + c) / 2.0).sqrt();
                s += d_ggx(nh, alpha) * c;
            }
            let direct = 2.0 * PI * s / n as f64;
            let w = specular_kernel_norm(alpha);
            assert!(
                (direct - w).abs() / w < 1e-4,
                "alpha {alpha}: {direct} vs {w}"
            );
        }
    }
}
