//! Property tests over random directions, roughness and n.v.

use iblbake::brdf::{d_ggx, fresnel_weight, v_smith_correlated};
use iblbake::encode::half::to_half;
use iblbake::encode::packed::{pack_rgb9e5, unpack_rgb9e5, RGB9E5_MAX};
use iblbake::sampling::*;
use proptest::prelude::*;

fn unit(theta: f64, phi: f64) -> [f64; 3] {
    [
        theta.sin() * phi.cos(),
        theta.sin() * phi.sin(),
        theta.cos(),
    ]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The full specular microfacet BRDF with the correlated Smith term (F0 = 0.04).
fn brdf(l: [f64; 3], v: [f64; 3], alpha: f64) -> f64 {
    let h = [l[0] + v[0], l[1] + v[1], l[2] + v[2]];
    let len = dot(h, h).sqrt();
    let h = [h[0] / len, h[1] / len, h[2] / len];
    let f = 0.04 + 0.96 * fresnel_weight(dot(v, h));
    d_ggx(h[2], alpha) * v_smith_correlated(v[2], l[2], alpha) * f
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn ggx_d_integrates_to_one_when_projected(r in 0.1f64..1.0) {
        // ∫ D(h) n.h dω = 2π ∫ D(θ) cos θ sin θ dθ, midpoint on a grid dense near θ = 0.
        let alpha = r * r;
        let n = 200_000;
        let mut s = 0.0;
        for i in 0..n {
            let t = (i as f64 + 0.5) / n as f64;
            let theta = t * t * std::f64::consts::FRAC_PI_2;
            let dtheta = 2.0 * t / n as f64 * std::f64::consts::FRAC_PI_2;
            s += d_ggx(theta.cos(), alpha) * theta.cos() * theta.sin() * dtheta;
        }
        let total = 2.0 * std::f64::consts::PI * s;
        prop_assert!((total - 1.0).abs() < 1e-3, "alpha {}: {}", alpha, total);
    }

    #[test]
    fn specular_brdf_is_reciprocal(t1 in 0.01f64..1.5, p1 in 0.0f64..std::f64::consts::TAU, t2 in 0.01f64..1.5,
                                   p2 in 0.0f64..std::f64::consts::TAU, r in 0.05f64..1.0) {
        let (l, v) = (unit(t1, p1), unit(t2, p2));
        let (a, b) = (brdf(l, v, r * r), brdf(v, l, r * r));
        prop_assert!((a - b).abs() <= 1e-9 * a.abs().max(1e-12), "{} vs {}", a, b);
    }

    #[test]
    fn ggx_samples_are_unit_upper_hemisphere_with_positive_finite_pdf(
        u1 in 0.0f64..1.0, u2 in 0.0f64..1.0, r in 0.0f64..1.0) {
        let alpha = r * r;
        let h = ggx_half_vector((u1, u2), alpha);
        prop_assert!((dot(h, h) - 1.0).abs() < 1e-9 && h[2] >= 0.0);
        let pdf = ggx_half_vector_pdf(h[2], alpha);
        prop_assert!(pdf.is_finite() && pdf > 0.0, "pdf {}", pdf);
    }

    #[test]
    fn visible_normals_face_the_viewer_with_positive_finite_pdf(
        u1 in 0.0f64..1.0, u2 in 0.0f64..1.0, r in 0.01f64..1.0, nv in 0.001f64..1.0) {
        let alpha = r * r;
        let v = [(1.0 - nv * nv).sqrt(), 0.0, nv];
        let h = ggx_visible_normal(v, (u1, u2), alpha);
        prop_assert!((dot(h, h) - 1.0).abs() < 1e-9 && h[2] >= 0.0);
        let vh = dot(v, h);
        prop_assert!(vh >= -1e-9, "v.h {}", vh);
        if vh > 1e-6 {
            let pdf = ggx_visible_normal_pdf(nv, h[2], vh, alpha);
            prop_assert!(pdf.is_finite() && pdf > 0.0, "pdf {}", pdf);
        }
    }

    #[test]
    fn half_encoding_never_makes_nan_or_inf_and_round_trips(v in any::<f32>()) {
        let (h, _) = to_half(v);
        let back = h.to_f32();
        prop_assert!(back.is_finite());
        if v.is_finite() && v.abs() <= 65504.0 {
            // Half keeps 11 significant bits; below 2^-14 it is subnormal with step 2^-24.
            prop_assert!((back - v).abs() <= v.abs() * 2f32.powi(-11) + 2f32.powi(-25), "{} -> {}", v, back);
        }
    }

    #[test]
    fn rgb9e5_never_makes_nan_or_inf_and_round_trips(r in any::<f32>(), g in 0.0f32..70000.0, b in 0.0f32..1.0) {
        let (w, _) = pack_rgb9e5([r, g, b]);
        let back = unpack_rgb9e5(w);
        prop_assert!(back.iter().all(|x| x.is_finite() && *x >= 0.0));
        let clamp = |x: f32| if x.is_nan() { 0.0 } else { x.clamp(0.0, RGB9E5_MAX) };
        let want = [clamp(r), clamp(g), clamp(b)];
        let maxc = want.iter().cloned().fold(0.0f32, f32::max);
        for c in 0..3 {
            // Nine mantissa bits relative to the largest channel (plus the format's floor).
            prop_assert!((back[c] - want[c]).abs() <= maxc * 2f32.powi(-9) + 2f32.powi(-24),
                "{:?} -> {:?}", want, back);
        }
    }
}
