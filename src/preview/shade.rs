//! Split-sum shading of one sphere point from the baked products, the way a glTF renderer
//! does it (metallic-roughness, image lighting only):
//!
//! - `F0 = mix(0.04, base, metallic)`, `c_diff = base (1 - metallic)`;
//! - specular `= prefiltered(R, r) (F0 A + B)` with `(A, B) = LUT(n.v, r)` (bilinear) and the
//!   chain looked up trilinearly at the fractional level whose roughness is `r`;
//! - diffuse `= c_diff irradiance(n)` (the irradiance product is `E / pi`), from the cube
//!   (bilinear, seamless) or from SH9;
//! - sheen (cloth) `= sheen_colour charlie(R, r_s) E(n.v, r_s)`, over the base scaled by
//!   `1 - max(sheen_colour) E`, as the glTF Sample Viewer layers it.

use super::read::Products;
use crate::cube::SeamlessChain;
use glam::Vec3;

pub use super::material::{Diffuse, Material};

/// The products prepared for lookups.
pub struct Shader<'a> {
    p: &'a Products,
    filament: bool,
    babylon: bool,
    specular: Option<(SeamlessChain, &'a [f32])>,
    sheen: Option<(SeamlessChain, &'a [f32])>,
    irradiance: Option<SeamlessChain>,
}

/// The fractional level of a chain whose levels have roughness `levels` (rising) at `r`.
fn level_of(levels: &[f32], r: f32) -> f32 {
    if levels.len() < 2 || r <= levels[0] {
        return 0.0;
    }
    for k in 1..levels.len() {
        if r <= levels[k] {
            let (a, b) = (levels[k - 1], levels[k]);
            return (k - 1) as f32 + if b > a { (r - a) / (b - a) } else { 0.0 };
        }
    }
    (levels.len() - 1) as f32
}

/// Bilinear lookup of a `w x h` table at `(u, v)` in `[0, 1]` (texel centres at `(i + 0.5)/w`).
fn bilinear<const N: usize>(
    w: usize,
    h: usize,
    at: impl Fn(usize) -> [f32; N],
    u: f32,
    v: f32,
) -> [f32; N] {
    let x = (u * w as f32 - 0.5).clamp(0.0, (w - 1) as f32);
    let y = (v * h as f32 - 0.5).clamp(0.0, (h - 1) as f32);
    let (x0, y0) = (x as usize, y as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (tx, ty) = (x - x0 as f32, y - y0 as f32);
    let (a, b, c, d) = (
        at(y0 * w + x0),
        at(y0 * w + x1),
        at(y1 * w + x0),
        at(y1 * w + x1),
    );
    std::array::from_fn(|i| {
        (a[i] * (1.0 - tx) + b[i] * tx) * (1.0 - ty) + (c[i] * (1.0 - tx) + d[i] * tx) * ty
    })
}

impl<'a> Shader<'a> {
    /// Prepares `p`'s chains for seamless lookups.
    pub fn new(p: &'a Products) -> Self {
        Shader {
            p,
            filament: p.profile == crate::Profile::Filament,
            babylon: p.profile == crate::Profile::Babylon,
            specular: p
                .specular
                .as_ref()
                .map(|(c, r)| (SeamlessChain::new(c), r.as_slice())),
            sheen: p
                .sheen
                .as_ref()
                .map(|(c, r)| (SeamlessChain::new(c), r.as_slice())),
            irradiance: p
                .irradiance
                .as_ref()
                .map(|c| SeamlessChain::new(std::slice::from_ref(c))),
        }
    }

    /// The chain level an engine reads at roughness `r`: Filament's `(n - 1) r (2 - r)`,
    /// Babylon's `0.8 log2(N (r^2 + 0.0005))`, else the fractional level whose roughness is `r`.
    fn lod(&self, levels: &[f32], r: f32) -> f32 {
        if self.filament {
            (levels.len().max(1) - 1) as f32 * r * (2.0 - r)
        } else if self.babylon {
            let n = 1usize << levels.len().saturating_sub(1);
            (crate::profile::babylon::lod(r as f64, n) as f32).max(0.0)
        } else {
            level_of(levels, r)
        }
    }

    /// `(A, B)` and the sheen albedo at `(n.v, r)`.
    fn lut(&self, nv: f32, r: f32) -> ([f32; 2], f32) {
        match &self.p.lut {
            Some(l) => {
                let ab = bilinear(l.width, l.height, |i| l.data[i], nv, r);
                let e = l
                    .sheen
                    .as_ref()
                    .map_or(0.0, |s| bilinear(l.width, l.height, |i| [s[i]], nv, r)[0]);
                (ab, e)
            }
            None => ([1.0, 0.0], 0.0),
        }
    }

    /// The irradiance product (`E / pi`) at unit normal `n`.
    pub fn irradiance(&self, n: Vec3, from: Diffuse) -> Vec3 {
        match (from, &self.irradiance, &self.p.sh9) {
            (Diffuse::Sh9, _, Some(sh)) => {
                let e = crate::sh::evaluate(sh, n.as_dvec3());
                Vec3::new(e[0] as f32, e[1] as f32, e[2] as f32)
            }
            (_, Some(c), _) => c.sample(n, 0.0),
            _ => Vec3::ZERO,
        }
    }

    /// The outgoing radiance towards `v` of a point with unit normal `n`, material `m`,
    /// perceptual roughness `r` (also the sheen roughness).
    pub fn shade(&self, n: Vec3, v: Vec3, m: &Material, r: f32, from: Diffuse) -> Vec3 {
        let nv = n.dot(v).clamp(1e-4, 1.0);
        let refl = (2.0 * n.dot(v) * n - v).normalize();
        let base = Vec3::from_array(m.base);
        let f0 = Vec3::splat(0.04).lerp(base, m.metallic);
        let c_diff = base * (1.0 - m.metallic);
        let ([a, b], e_sheen) = self.lut(nv, r);
        let prefiltered = match &self.specular {
            Some((chain, levels)) => chain.sample(refl, self.lod(levels, r)),
            None => Vec3::ZERO,
        };
        let mut out = prefiltered * (f0 * a + Vec3::splat(b)) + c_diff * self.irradiance(n, from);
        let sheen = Vec3::from_array(m.sheen);
        if sheen.max_element() > 0.0 {
            if let Some((chain, levels)) = &self.sheen {
                let charlie = chain.sample(refl, level_of(levels, r));
                out = out * (1.0 - sheen.max_element() * e_sheen) + sheen * charlie * e_sheen;
            }
        }
        out
    }
}
