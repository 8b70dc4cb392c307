//! The split-sum BRDF LUT (second half): `A` (scale of F0, red) and `B` (bias, green) over
//! `n.v` (columns) and perceptual roughness (rows), by GGX importance sampling in f64; and,
//! when the sheen chain is baked, a third channel (blue): the Charlie sheen albedo
//! `E(n.v, r) = ∫ D_charlie V_charlie n.l dl` (glTF `KHR_materials_sheen`, `F = 1`, white
//! sheen colour) that scales the base layer under the sheen.

use crate::brdf;
use crate::sampling;
use rayon::prelude::*;

/// Which geometry term the LUT integrates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum GeometryTerm {
    /// Height-correlated Smith GGX (Heitz 2014), as glTF and Filament use.
    #[default]
    SmithGgxCorrelated,
    /// Separable Schlick-GGX, `k = alpha / 2` (Karis 2013).
    SchlickGgx,
}

impl GeometryTerm {
    /// The name CONVENTIONS.md and bake.json use.
    pub fn name(self) -> &'static str {
        match self {
            GeometryTerm::SmithGgxCorrelated => "smith-ggx-correlated",
            GeometryTerm::SchlickGgx => "schlick-ggx",
        }
    }
}

/// A baked LUT: `width x height` texels of `(A, B)`, row 0 first.
#[derive(Clone, Debug, PartialEq)]
pub struct Lut {
    /// Texels along `n.v`.
    pub width: usize,
    /// Texels along roughness.
    pub height: usize,
    /// `(A, B)` per texel, row-major.
    pub data: Vec<[f32; 2]>,
    /// The Charlie sheen albedo per texel (the third channel), when asked for.
    pub sheen: Option<Vec<f32>>,
}

/// How bake.json names the third channel.
pub const SHEEN_CHANNEL: &str = "charlie-sheen-albedo: E(n.v, r) = ∫ D_charlie(h) V_sheen(v, l) n.l dl, Estevez & Kulla 2017 D, V_sheen = the KHR_materials_sheen visibility fit clamped to [0, 1] as the glTF Sample Viewer evaluates it (its lut_sheen_E), alpha = r^2, F = 1";

/// The Charlie sheen albedo at one `n.v` and sheen roughness, with `samples` Hammersley
/// half vectors drawn from `D_charlie(h) n.h` (`sin θh = u^(1/(2 + 1/alpha))`); each sample
/// weighs `f n.l / pdf(l) = v.h / ((1 + Λ(v) + Λ(l)) n.v n.h)`.
pub fn integrate_sheen(nv: f64, roughness: f64, samples: u32) -> f64 {
    let nv = nv.clamp(1e-6, 1.0);
    let alpha = brdf::charlie_alpha(roughness);
    let p = 2.0 + 1.0 / alpha;
    let v = [(1.0 - nv * nv).max(0.0).sqrt(), 0.0, nv];
    let mut sum = 0.0;
    for i in 0..samples {
        let (u0, u1) = sampling::hammersley(i, samples);
        let sin = (u0.max(1e-300).ln() / p).exp();
        let cos = (1.0 - sin * sin).max(0.0).sqrt();
        let phi = 2.0 * std::f64::consts::PI * u1;
        let h = [sin * phi.cos(), sin * phi.sin(), cos];
        let vh = v[0] * h[0] + v[2] * h[2];
        let nl = 2.0 * vh * h[2] - v[2];
        if nl <= 0.0 || vh <= 0.0 || cos <= 0.0 {
            continue;
        }
        // f = D V; pdf(l) = D n.h / (4 v.h); f n.l / pdf = 4 V n.l v.h / n.h.
        sum += 4.0 * brdf::v_sheen(nv, nl, alpha) * nl * vh / cos;
    }
    sum / samples as f64
}

/// `(A, B)` at one `n.v` and perceptual roughness, with `samples` Hammersley samples of
/// GGX visible normals: each sample's weight `(f_s / F) n.l / pdf` is `G2 / G1(v)`, which
/// stays in `[0, 1]`, so the estimate is stable at grazing angles and `A + B <= 1`.
pub fn integrate(nv: f64, roughness: f64, samples: u32, g: GeometryTerm) -> [f64; 2] {
    let nv = nv.clamp(1e-6, 1.0);
    let alpha = (roughness * roughness).max(brdf::ALPHA_MIN);
    let v = [(1.0 - nv * nv).max(0.0).sqrt(), 0.0, nv];
    let g1v = brdf::g1_smith(nv, alpha);
    let (mut a, mut b) = (0.0, 0.0);
    for i in 0..samples {
        let h = sampling::ggx_visible_normal(v, sampling::hammersley(i, samples), alpha);
        let vh = v[0] * h[0] + v[1] * h[1] + v[2] * h[2];
        let nl = 2.0 * vh * h[2] - v[2];
        if nl <= 0.0 || vh <= 0.0 {
            continue;
        }
        // f_s n.l / pdf(l) with pdf(l) = G1(v) D / (4 n.v): the D and 4 n.v cancel.
        let g2 = match g {
            GeometryTerm::SmithGgxCorrelated => {
                4.0 * nv * nl * brdf::v_smith_correlated(nv, nl, alpha)
            }
            GeometryTerm::SchlickGgx => brdf::g_schlick(nv, nl, alpha),
        };
        let w = g2 / g1v;
        let fc = brdf::fresnel_weight(vh);
        a += (1.0 - fc) * w;
        b += fc * w;
    }
    [a / samples as f64, b / samples as f64]
}

/// Bakes the whole LUT without the sheen channel (rows in parallel; the result does not
/// depend on the thread count).
pub fn bake(width: usize, height: usize, samples: u32, g: GeometryTerm) -> Lut {
    let data = (0..width * height)
        .into_par_iter()
        .map(|i| {
            let nv = ((i % width) as f64 + 0.5) / width as f64;
            let r = ((i / width) as f64 + 0.5) / height as f64;
            integrate(nv, r, samples, g).map(|x| x as f32)
        })
        .collect();
    Lut {
        width,
        height,
        data,
        sheen: None,
    }
}

/// The sheen channel of a `width x height` LUT, `samples` per texel.
pub fn sheen_albedo(width: usize, height: usize, samples: u32) -> Vec<f32> {
    (0..width * height)
        .into_par_iter()
        .map(|i| {
            let nv = ((i % width) as f64 + 0.5) / width as f64;
            let r = ((i / width) as f64 + 0.5) / height as f64;
            integrate_sheen(nv, r, samples) as f32
        })
        .collect()
}
