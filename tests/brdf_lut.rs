//! The split-sum LUT against known values and limits.

use iblbake::products::lut::{bake, integrate};
use iblbake::GeometryTerm::{SchlickGgx, SmithGgxCorrelated};

const N: u32 = 512; // the default samples per texel

#[test]
fn smooth_limit_is_schlick_fresnel_of_n_dot_v() {
    for nv in [0.1, 0.3, 0.5, 0.8, 1.0] {
        let [a, b] = integrate(nv, 0.01, N, SmithGgxCorrelated);
        let f = (1.0f64 - nv).powi(5);
        assert!((a - (1.0 - f)).abs() < 2e-3, "nv {nv}: A {a}");
        assert!((b - f).abs() < 2e-3, "nv {nv}: B {b}");
    }
}

#[test]
fn correlated_smith_matches_published_values() {
    let [a, b] = integrate(0.5, 0.5, N, SmithGgxCorrelated);
    assert!(
        (a - 0.8349).abs() < 2e-3 && (b - 0.0223).abs() < 2e-3,
        "({a}, {b})"
    );
    let [a, _] = integrate(1.0, 1.0, N, SmithGgxCorrelated);
    assert!((a - 0.3068).abs() < 2e-3, "A(1, 1) = {a}");
}

#[test]
fn schlick_ggx_matches_published_values() {
    let [a, b] = integrate(0.5, 0.5, N, SchlickGgx);
    assert!(
        (a - 0.7285).abs() < 2e-3 && (b - 0.0185).abs() < 2e-3,
        "({a}, {b})"
    );
}

#[test]
fn lut_texels_sit_at_their_documented_axes() {
    // Column i: n.v = (i + 0.5) / W; row j: r = (j + 0.5) / H.
    let lut = bake(8, 4, N, SmithGgxCorrelated);
    for j in 0..4 {
        for i in 0..8 {
            let want = integrate(
                (i as f64 + 0.5) / 8.0,
                (j as f64 + 0.5) / 4.0,
                N,
                SmithGgxCorrelated,
            );
            let got = lut.data[j * 8 + i];
            assert!(
                (got[0] as f64 - want[0]).abs() < 1e-6 && (got[1] as f64 - want[1]).abs() < 1e-6
            );
        }
    }
}

#[test]
fn lut_is_finite_bounded_and_energy_conserving() {
    let lut = bake(64, 64, N, SmithGgxCorrelated);
    for t in &lut.data {
        assert!(t[0].is_finite() && t[1].is_finite());
        assert!(
            t[0] >= 0.0 && t[1] >= 0.0 && t[0] + t[1] <= 1.0 + 1e-3,
            "{t:?}"
        );
    }
}

/// Texels of a 128x128 LUT spread over it, its four corners among them.
fn spread_texels() -> Vec<(f64, f64)> {
    let c = |i: usize| (i as f64 + 0.5) / 128.0;
    (0..40)
        .map(|i| (c(i * 37 % 128), c(i * 91 % 128)))
        .chain([
            (c(0), c(0)),
            (c(0), c(127)),
            (c(127), c(0)),
            (c(127), c(127)),
        ])
        .collect()
}

#[test]
fn quadrature_lut_is_within_1e_minus_4_of_the_reference_on_every_texel_tried() {
    use iblbake::products::lut::{Quadrature, QUADRATURE_NODES};
    let q = Quadrature::new(QUADRATURE_NODES.0, QUADRATURE_NODES.1);
    let mut worst = 0.0f64;
    for g in [SmithGgxCorrelated, SchlickGgx] {
        for (nv, r) in spread_texels() {
            // A fine reference grid: at 384 cells the reference itself is ~8e-5 off at
            // grazing n.v and r near 1.
            let want = iblbake::reference::lut_texel(nv, r, g, 768);
            let got = q.integrate(nv, r, g);
            for c in 0..2 {
                let e = (got[c] as f32 as f64 - want[c]).abs();
                assert!(e <= 1e-4, "{g:?} n.v {nv} r {r}: {got:?} vs {want:?}");
                worst = worst.max(e);
            }
        }
    }
    eprintln!("quadrature vs reference: worst {worst:.2e}");
}

#[test]
fn quadrature_lut_matches_published_values_and_conserves_energy() {
    let lut = iblbake::products::lut::bake_quadrature(64, 64, SmithGgxCorrelated);
    for t in &lut.data {
        assert!(
            t[0] >= 0.0 && t[1] >= 0.0 && t[0] + t[1] <= 1.0 + 1e-6,
            "{t:?}"
        );
    }
    let q = iblbake::products::lut::Quadrature::new(20, 8);
    let [a, b] = q.integrate(0.5, 0.5, SmithGgxCorrelated);
    assert!(
        (a - 0.8349).abs() < 1e-4 && (b - 0.0223).abs() < 1e-4,
        "({a}, {b})"
    );
}

/// `(A, B)` by a dense midpoint rule of its own: the half-vector angle on a log scale from
/// 1e-12 rad (a near-mirror's lobe is a few alpha wide) to pi/2, the azimuth uniform on
/// [0, pi] (the integrand is even in it), height-correlated Smith, in f64.
fn dense_lut_texel(nv: f64, alpha: f64, cells: usize) -> [f64; 2] {
    use std::f64::consts::{FRAC_PI_2, PI};
    let a2 = alpha * alpha;
    let sv = (1.0 - nv * nv).sqrt();
    let lambda = |c: f64| 0.5 * (-1.0 + (1.0 + a2 * (1.0 - c * c) / (c * c)).sqrt());
    let (t0, t1) = ((1e-12f64).ln(), FRAC_PI_2.ln());
    let mut acc = [0.0f64; 2];
    for i in 0..cells {
        let th = (t0 + (t1 - t0) * (i as f64 + 0.5) / cells as f64).exp();
        let dth = th * (t1 - t0) / cells as f64;
        let (sh, ch) = th.sin_cos();
        let d = a2 / (PI * (ch * ch * (a2 - 1.0) + 1.0).powi(2));
        for j in 0..cells {
            let phi = PI * (j as f64 + 0.5) / cells as f64;
            let vh = sv * sh * phi.cos() + nv * ch;
            let nl = 2.0 * vh * ch - nv;
            if vh <= 0.0 || nl <= 0.0 {
                continue;
            }
            // ∫ D G2 (v.h) / n.v dω_h, dω_h = sin θ dθ dφ over φ in [0, 2 pi].
            let w =
                d / (1.0 + lambda(nv) + lambda(nl)) * vh / nv * sh * dth * 2.0 * PI / cells as f64;
            let fc = (1.0 - vh).powi(5);
            acc[0] += (1.0 - fc) * w;
            acc[1] += fc * w;
        }
    }
    acc
}

/// A 128-px LUT's corner texel (n.v = r = 1/256, alpha = 1.5e-5) is integrated at its own
/// alpha: both the quadrature and the tests' reference once clamped alpha to 1e-4 (r = 0.01)
/// and lost 3.4e-4 of A + B there.
#[test]
fn the_luts_grazing_near_mirror_texels_match_a_dense_integration_at_their_own_alpha() {
    use iblbake::products::lut::{Quadrature, QUADRATURE_NODES};
    let q = Quadrature::new(QUADRATURE_NODES.0, QUADRATURE_NODES.1);
    for (nv, r) in [
        (1.0 / 256.0, 1.0 / 256.0),
        (3.0 / 256.0, 1.0 / 256.0),
        (1.0 / 256.0, 3.0 / 256.0),
    ] {
        let want = dense_lut_texel(nv, r * r, 4000);
        let got = q.integrate(nv, r, SmithGgxCorrelated);
        let reference = iblbake::reference::lut_texel(nv, r, SmithGgxCorrelated, 768);
        for c in 0..2 {
            assert!(
                (got[c] - want[c]).abs() <= 2e-5,
                "n.v {nv} r {r}: {got:?} vs dense {want:?}"
            );
            assert!(
                (reference[c] - want[c]).abs() <= 2e-5,
                "n.v {nv} r {r}: reference {reference:?} vs dense {want:?}"
            );
        }
    }
    // A near-mirror reflects all but the sliver its lobe loses below the horizon.
    let corner = q.integrate(1.0 / 256.0, 1.0 / 256.0, SmithGgxCorrelated);
    assert!(corner[0] + corner[1] > 1.0 - 2e-5, "{corner:?}");
}
