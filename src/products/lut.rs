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

/// Smallest GGX alpha a LUT texel is integrated at. A texel row's roughness is never 0
/// (`r = (j + 0.5) / H`), and at r = 1/256 (alpha 1.5e-5) clamping alpha to
/// [`brdf::ALPHA_MIN`] (1e-4, r = 0.01) cost A + B 3.4e-4 at grazing n.v: that row is
/// integrated at its own alpha, down to this floor (r = 3e-4, below any row of a LUT up to
/// 1024 px high).
pub const LUT_ALPHA_MIN: f64 = 1e-7;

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
    let alpha = (roughness * roughness).max(LUT_ALPHA_MIN);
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

/// A deterministic quadrature for the split-sum integrals: Gauss-Legendre in the GGX
/// half-vector CDF coordinate `xi = tan^2 θh / (alpha^2 + tan^2 θh)` (where `D n.h dω_h` is
/// uniform) times the azimuth, with the `n.l > 0` boundary handled exactly. For
/// `θh < π/4 - θv/2` every azimuth reflects `v` above the horizon; between that and
/// `π/4 + θv/2` the valid azimuths are `|φ| < acos(c*(θh))`, `c* = (cos θv / (2 cos θh) -
/// cos θv cos θh) / (sin θv sin θh)`; beyond, none. The middle band is mapped through a
/// smoothstep so the square-root onsets at both ends do not slow Gauss-Legendre down.
#[derive(Clone, Debug)]
pub struct Quadrature {
    full: Vec<(f64, f64)>,
    band: Vec<(f64, f64)>,
    /// The all-azimuth part's azimuth nodes in chunks of [`LANES`]: `cos φ` and weight
    /// (padding: weight 0).
    azimuth_full: Vec<([f32; LANES], [f32; LANES])>,
    /// The band's azimuth nodes as the fraction `g(t) = 1 - (1 - t)^3` of `φ*` and the
    /// weight `w_t g'(t) / π`, in chunks.
    azimuth_band: Vec<([f32; LANES], [f32; LANES])>,
    /// Azimuth nodes a polar node has (before padding).
    azimuths: usize,
}

/// Azimuth nodes evaluated together.
const LANES: usize = 8;

/// `f(node)` for each of `nodes` in chunks of [`LANES`], padded with `(0, 0)`.
fn chunked(
    nodes: &[(f64, f64)],
    f: impl Fn((f64, f64)) -> (f64, f64),
) -> Vec<([f32; LANES], [f32; LANES])> {
    nodes
        .chunks(LANES)
        .map(|c| {
            let (mut a, mut b) = ([0f32; LANES], [0f32; LANES]);
            for (j, &n) in c.iter().enumerate() {
                let (x, w) = f(n);
                (a[j], b[j]) = (x as f32, w as f32);
            }
            (a, b)
        })
        .collect()
}

/// `cos x` for `x` in `[0, π]`, lane by lane, as `sin(π/2 - x)` by its Taylor series to the
/// 13th power (error below 1e-7): the band's azimuths change with every texel, and this
/// keeps libm out of the LUT's inner loop.
#[inline(always)]
fn cos_0_pi(x: [f32; LANES]) -> [f32; LANES] {
    x.map(|x| {
        let y = std::f32::consts::FRAC_PI_2 - x;
        let y2 = y * y;
        let mut p = 1.0 / 6_227_020_800.0;
        for k in [39_916_800.0, 362_880.0, 5040.0, 120.0, 6.0, 1.0] {
            p = 1.0 / k - y2 * p;
        }
        y * p
    })
}

impl Quadrature {
    /// Rules of `polar` nodes in the half-vector angle and `azimuth` nodes in φ, for both the
    /// all-azimuths part and the band.
    pub fn new(polar: usize, azimuth: usize) -> Self {
        let polar = crate::quadrature::gauss_legendre(polar.max(1));
        let azimuth = crate::quadrature::gauss_legendre(azimuth.max(1));
        Quadrature {
            full: polar.clone(),
            band: polar,
            azimuth_full: chunked(&azimuth, |(p, w)| ((p * std::f64::consts::PI).cos(), w)),
            azimuth_band: chunked(&azimuth, |(t, w)| {
                let u = 1.0 - t;
                (1.0 - u * u * u, w * 3.0 * u * u / std::f64::consts::PI)
            }),
            azimuths: azimuth.len(),
        }
    }

    /// Integrand evaluations per texel.
    pub fn evaluations(&self) -> usize {
        (self.full.len() + self.band.len()) * self.azimuths
    }

    /// `(A, B)` at one `n.v` and perceptual roughness.
    pub fn integrate(&self, nv: f64, roughness: f64, g: GeometryTerm) -> [f64; 2] {
        #[cfg(target_arch = "x86_64")]
        if crate::simd::avx2() {
            // SAFETY: the CPU has AVX2 (crate::simd::avx2 checked it).
            return unsafe { self.integrate_avx2(nv, roughness, g) };
        }
        self.integrate_portable(nv, roughness, g)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn integrate_avx2(&self, nv: f64, roughness: f64, g: GeometryTerm) -> [f64; 2] {
        self.integrate_portable(nv, roughness, g)
    }

    /// The half-vector angles and azimuth ranges in f64; the integrand at each angle's
    /// azimuth nodes in f32 lanes ([`Texel::lanes`]). Both builds do the same IEEE
    /// operations in the same order (no fused multiply-add), so they give the same bits.
    #[inline(always)]
    fn integrate_portable(&self, nv: f64, roughness: f64, g: GeometryTerm) -> [f64; 2] {
        use std::f64::consts::FRAC_PI_4;
        let nv = nv.clamp(1e-6, 1.0);
        let alpha = (roughness * roughness).max(LUT_ALPHA_MIN);
        let a2 = alpha * alpha;
        let sv = (1.0 - nv * nv).max(0.0).sqrt();
        let theta_v = sv.atan2(nv);
        let xi_of = |t: f64| {
            let (s, c) = t.sin_cos();
            s * s / (a2 * c * c + s * s)
        };
        let (xi1, xi2) = (
            xi_of(FRAC_PI_4 - 0.5 * theta_v),
            xi_of(FRAC_PI_4 + 0.5 * theta_v),
        );
        let texel = Texel::new(nv, sv, alpha, g);
        let half_angle = |xi: f64| {
            // cos^2 θh from xi: tan^2 = a2 xi / (1 - xi).
            let cos2 = (1.0 - xi) / (1.0 - xi + a2 * xi);
            (cos2.sqrt(), (1.0 - cos2).max(0.0).sqrt())
        };
        let mut acc = Acc::default();
        // Every azimuth valid: the mean over φ in [0, π] (the integrand is even in φ).
        // Towards xi1 the reflection at φ = π reaches the horizon and G2 falls to 0 over a
        // range of n.l about alpha: nodes graded towards xi1 (xi = xi1 (1 - (1 - x)^3)).
        for &(x, wx) in &self.full {
            let u = 1.0 - x;
            let (xi, dxi) = (xi1 * (1.0 - u * u * u), xi1 * 3.0 * u * u);
            let (ch, sh) = half_angle(xi);
            // n.l = 2 v.h n.h - n.v <= 2 n.h - n.v: no azimuth of a flatter half vector
            // reflects above the horizon (and its scale could leave f32's range).
            if 2.0 * ch <= nv {
                continue;
            }
            let w = (wx * dxi * texel.scale(ch)) as f32;
            for (cos_phi, wp) in &self.azimuth_full {
                texel.lanes(&mut acc, (ch as f32, sh as f32), cos_phi, wp.map(|x| x * w));
            }
        }
        // The band: xi = xi1 + (xi2 - xi1) (3 s^2 - 2 s^3), φ in [0, φ*].
        if xi2 > xi1 {
            for &(s, ws) in &self.band {
                // Smoothstep for the square-root onset at xi1, then a fourth power towards
                // xi2, where at grazing n.v the weight peaks over 1 - xi ~ n.v^2.
                let step = s * s * (3.0 - 2.0 * s);
                let xi = xi1 + (xi2 - xi1) * (1.0 - (1.0 - step).powi(4));
                let dxi = (xi2 - xi1) * 4.0 * (1.0 - step).powi(3) * 6.0 * s * (1.0 - s);
                let (ch, sh) = half_angle(xi);
                if 2.0 * ch <= nv {
                    continue;
                }
                let c_star = if sv * sh > 0.0 {
                    (nv / (2.0 * ch) - nv * ch) / (sv * sh)
                } else {
                    -1.0
                };
                let phi_max = c_star.clamp(-1.0, 1.0).acos();
                let w = (ws * dxi * phi_max * texel.scale(ch)) as f32;
                // n.l falls to 0 at φ*, and G2 with it over a range of n.l about n.v: nodes
                // graded towards φ* (φ = φ* (1 - (1 - t)^3)) resolve that at grazing n.v.
                for (frac, wp) in &self.azimuth_band {
                    let cos_phi = cos_0_pi(frac.map(|f| f * phi_max as f32));
                    texel.lanes(
                        &mut acc,
                        (ch as f32, sh as f32),
                        &cos_phi,
                        wp.map(|x| x * w),
                    );
                }
            }
        }
        // Both integrals lie in [0, 1]; f32 sums can leave A ~1e-8 above 1 at n.v = 1, r = 0.
        acc.total().map(|x| x.clamp(0.0, 1.0))
    }
}

/// Per-lane f32 sums of `(1 - Fc)` and `Fc` parts over a texel's nodes.
#[derive(Default)]
struct Acc {
    a: [f32; LANES],
    b: [f32; LANES],
}

impl Acc {
    /// The lanes' sums added pairwise, in f64.
    fn total(&self) -> [f64; 2] {
        let sum = |v: &[f32; LANES]| {
            let v = v.map(|x| x as f64);
            ((v[0] + v[1]) + (v[2] + v[3])) + ((v[4] + v[5]) + (v[6] + v[7]))
        };
        [sum(&self.a), sum(&self.b)]
    }
}

/// What the integrand keeps for one LUT texel, in f32.
struct Texel {
    nv: f32,
    sv: f32,
    a2: f32,
    /// Smith's view term `sqrt(n.v^2 (1 - a2) + a2)` (as `v_smith_correlated` computes it).
    view: f32,
    /// Schlick-GGX's `k`, or `None` for the height-correlated Smith term.
    schlick_k: Option<f32>,
}

impl Texel {
    fn new(nv: f64, sv: f64, alpha: f64, g: GeometryTerm) -> Self {
        let a2 = alpha * alpha;
        Texel {
            nv: nv as f32,
            sv: sv as f32,
            a2: a2 as f32,
            view: (nv * nv * (1.0 - a2) + a2).sqrt() as f32,
            schlick_k: match g {
                GeometryTerm::SmithGgxCorrelated => None,
                GeometryTerm::SchlickGgx => Some((alpha / 2.0) as f32),
            },
        }
    }

    /// The factor of `(f_s / F) n.l / pdf` that depends on the half-vector angle alone,
    /// which [`Texel::lanes`] leaves to the nodes' weights: `2 / n.h` for the correlated Smith
    /// term (its `G2 = 2 n.v n.l / (n.l view + gl)`, the `n.v` cancelling), `1 / (n.v n.h)`
    /// for Schlick-GGX. In f64, as a grazing texel's `n.v n.h` is below f32's range.
    fn scale(&self, ch: f64) -> f64 {
        match self.schlick_k {
            None => 2.0 / ch,
            Some(_) => 1.0 / (self.nv as f64 * ch),
        }
    }

    /// Adds `w (f_s / F) n.l / pdf` over the node's scale, split by Fresnel into
    /// `(1 - Fc, Fc)`, at the half vector `(cos θh, sin θh)` and each lane's `cos φ`; lanes
    /// with `v.h <= 0` or `n.l <= 0` add nothing.
    #[inline(always)]
    fn lanes(&self, acc: &mut Acc, (ch, sh): (f32, f32), cos_phi: &[f32; LANES], w: [f32; LANES]) {
        let (nv, a2) = (self.nv, self.a2);
        let (sv_sh, nv_ch) = (self.sv * sh, nv * ch);
        for j in 0..LANES {
            let vh = sv_sh * cos_phi[j] + nv_ch;
            let nl = 2.0 * vh * ch - nv;
            // Times the node's scale (see `scale`), (f_s / F) n.l / pdf = G2 v.h / (n.v n.h).
            let weight = match self.schlick_k {
                None => {
                    let gl = nv * (nl * nl * (1.0 - a2) + a2).sqrt();
                    nl * vh / (nl * self.view + gl)
                }
                Some(k) => nv / (nv * (1.0 - k) + k) * (nl / (nl * (1.0 - k) + k)) * vh,
            };
            let m = (1.0 - vh).clamp(0.0, 1.0);
            let m2 = m * m;
            let fc = m2 * m2 * m;
            // A select, not a multiplication by 0: outside the valid range `weight` may be
            // infinite (its denominator can vanish for n.l < 0). An invalid lane then adds
            // +0 to sums that are never -0, which leaves them as they are.
            let valid = vh > 0.0 && nl > 0.0;
            let weight = if valid { weight } else { 0.0 };
            acc.a[j] += w[j] * (1.0 - fc) * weight;
            acc.b[j] += w[j] * fc * weight;
        }
    }
}

/// A `width x height` LUT (no sheen channel) whose texel at `(n.v, r)` is `f(n.v, r)`, at the
/// texel centres CONVENTIONS.md gives (in parallel; the result does not depend on the thread
/// count).
fn lut_of(width: usize, height: usize, f: impl Fn(f64, f64) -> [f64; 2] + Sync) -> Lut {
    let data = (0..width * height)
        .into_par_iter()
        .map(|i| {
            let nv = ((i % width) as f64 + 0.5) / width as f64;
            let r = ((i / width) as f64 + 0.5) / height as f64;
            f(nv, r).map(|x| x as f32)
        })
        .collect();
    Lut {
        width,
        height,
        data,
        sheen: None,
    }
}

/// Bakes the whole LUT without the sheen channel by the sampled estimator, `samples` per
/// texel.
pub fn bake(width: usize, height: usize, samples: u32, g: GeometryTerm) -> Lut {
    lut_of(width, height, |nv, r| integrate(nv, r, samples, g))
}

/// Gauss-Legendre nodes of the default LUT quadrature: in the half-vector angle and in the
/// azimuth, for each of its two parts (320 integrand evaluations a texel). Over every texel
/// of a 128x128 LUT they stay within 3e-5 of a 64 x 48 rule.
pub const QUADRATURE_NODES: (usize, usize) = (20, 8);

/// How bake.json names the default LUT method.
pub const QUADRATURE_METHOD: &str = "deterministic quadrature: 20-point Gauss-Legendre in the GGX half-vector CDF coordinate (all azimuths below θh = π/4 - θv/2, nodes graded towards it; then the band up to π/4 + θv/2 through a smoothstep and a 4th power) times 8-point Gauss-Legendre in the valid azimuth range (exact n.l > 0 boundary); nodes placed in f64, the integrand summed in f32 lanes";

/// Bakes the whole LUT without the sheen channel by the deterministic [`Quadrature`].
pub fn bake_quadrature(width: usize, height: usize, g: GeometryTerm) -> Lut {
    let q = Quadrature::new(QUADRATURE_NODES.0, QUADRATURE_NODES.1);
    lut_of(width, height, |nv, r| q.integrate(nv, r, g))
}

/// Samples per texel of the sheen channel when the LUT itself is not sampled.
pub const SHEEN_SAMPLES: u32 = 512;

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quadrature_builds_give_the_same_bits() {
        let q = Quadrature::new(QUADRATURE_NODES.0, QUADRATURE_NODES.1);
        for g in [GeometryTerm::SmithGgxCorrelated, GeometryTerm::SchlickGgx] {
            for (nv, r) in [
                (1e-6, 0.0),
                (0.013, 0.2),
                (0.37, 0.55),
                (0.9, 1.0),
                (1.0, 0.07),
            ] {
                let a = q.integrate(nv, r, g).map(f64::to_bits);
                let b = q.integrate_portable(nv, r, g).map(f64::to_bits);
                assert_eq!(a, b, "{g:?} n.v {nv} r {r}");
            }
        }
    }
}
