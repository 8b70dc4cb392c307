//! Babylon.js (9.x): what its `.env` reader and PBR shader read, in a default (left-handed)
//! scene.
//! - File: `<name>.env` ([`crate::encode::env`]): the specular chain from the face width down
//!   to 1 px as RGBD PNG faces, and the irradiance as Babylon's spherical polynomial. The
//!   other cube products are KTX2 in the same frame; the sheen chain is refused (Babylon's
//!   sheen reads the specular `.env`).
//! - Roughness: the PBR shader reads `lod = log2(N alphaG) s + o` (`getLodFromAlphaG`, with
//!   `alphaG = r^2 + 0.0005` (`convertRoughnessToAverageSlope`), `s` the manifest's
//!   `lodGenerationScale`, `o = 0`), so level `k` holds the roughness whose lod is `k`:
//!   `r_k = sqrt(2^(k/s) / N - 0.0005)` up to 1, and level 0 the mirror. `s = 0.8`, the scale
//!   Babylon's own `.env` files carry (its reader's value when the manifest has none).
//! - Orientation: as Babylon's own route shows the same HDRI (`HDRCubeTexture`, prefiltered
//!   at load), so that swapping it for this file turns nothing: at its lookup `s` (the
//!   reflected direction in its left-handed world; no flip unless `invertZ` or a right-handed
//!   scene) it shows `L(s.z, s.y, s.x)`, the panorama's centre straight ahead (+Z) of its
//!   default camera. The file holds `C(s) = L(s.z, s.y, s.x)`. glTF content (which Babylon's
//!   loader places at `(-x, y, z)`) then sees the world turned 90 degrees about +Y, as with
//!   Babylon's own route. `cargo xtask renders` proves both in Babylon itself.
//! - Diffuse: the manifest's polynomial `x y z xx yy zz yz zx xy`, chosen so that what
//!   Babylon's default PBR path makes of it (harmonics, [`evaluate`]) is `E / pi` in the lookup
//!   frame at the normal.

use super::Request;
use super::{Container, CubeFile};
use crate::encode::Precision;
use crate::error::{Error, Result};
use crate::products::sh9::Sh9;
use glam::{DVec3, Vec3};

/// bake.json's statement of the orientation.
pub const ORIENTATION: &str = "C(s) = L(s.z, s.y, s.x): as Babylon's own HDRCubeTexture shows the HDRI in a left-handed scene (panorama centre on +Z)";

/// bake.json's statement of the roughness mapping.
pub const ROUGHNESS_MAPPING: &str = "babylon: r_k = min(sqrt(2^(k / 0.8) / N - 0.0005), 1), r_0 = 0: the inverse of lod = 0.8 log2(N (r^2 + 0.0005)), N the face width";

/// The manifest's `lodGenerationScale`.
pub const LOD_GENERATION_SCALE: f64 = 0.8;

/// What Babylon's shader adds to `r^2` before taking the lod (`MINIMUMVARIANCE`).
pub const MINIMUM_VARIANCE: f64 = 0.0005;

/// The chain ends at 1 px, as Babylon's reader requires.
pub const SMALLEST_LEVEL: usize = 1;

/// The KTX2 files beside the `.env` (skybox, irradiance, LUT) in half floats.
pub const DEFAULT_ENCODING: (Precision, Option<i32>) = (Precision::Half, None);

/// The world direction Babylon shows at lookup `s`.
pub fn world_dir(s: Vec3) -> Vec3 {
    Vec3::new(s.z, s.y, s.x)
}

/// Where Babylon shows world direction `w` ([`world_dir`] is its own inverse).
pub fn engine_dir(w: DVec3) -> DVec3 {
    DVec3::new(w.z, w.y, w.x)
}

/// Babylon's lod of perceptual roughness `r` on a chain whose finest face is `n` px wide.
pub fn lod(r: f64, n: usize) -> f64 {
    ((n as f64) * (r * r + MINIMUM_VARIANCE)).log2() * LOD_GENERATION_SCALE
}

/// The roughness of level `k` of a chain of `levels` that ends at 1 px: the `r` whose
/// [`lod`] is `k` (0 at level 0; 1 where that would pass 1).
pub fn roughness(k: usize, levels: usize) -> f32 {
    if k == 0 || levels <= 1 {
        return 0.0;
    }
    let n = 2f64.powi(levels as i32 - 1);
    let alpha = (2f64.powf(k as f64 / LOD_GENERATION_SCALE) / n).min(1.0 + MINIMUM_VARIANCE);
    (alpha - MINIMUM_VARIANCE).max(0.0).sqrt().min(1.0) as f32
}

/// What Babylon's reader and shader can take: a power-of-two chain to 1 px, KTX2 beside it,
/// no sheen chain, no scene plan.
pub fn check(req: &Request) -> Result<()> {
    let bad = |m: String| Err(Error::Option(m));
    if !cfg!(feature = "ldr") {
        return bad("--profile babylon writes PNG faces, which needs the `ldr` feature".into());
    }
    if req.format != crate::OutputFormat::Ktx2 || req.latlong {
        return bad(
            "--profile babylon writes a .env (and KTX2 beside it): drop --format exr/both and --latlong"
                .into(),
        );
    }
    if req.products.contains(crate::Products::SHEEN) {
        return bad(
            "--profile babylon writes no sheen chain (Babylon's sheen reads the specular .env): drop sheen from --products"
                .into(),
        );
    }
    if req.scene_plan {
        return bad(
            "--profile babylon does not take --scene (its chain's roughness per level is fixed by Babylon's lod)"
                .into(),
        );
    }
    if req.products.contains(crate::Products::SPECULAR) {
        let n = req.chain_size;
        if !n.is_power_of_two() {
            return bad(format!(
                "--profile babylon needs a power-of-two specular size (Babylon's .env reader refuses others), not {n}"
            ));
        }
        let levels = n.ilog2() as usize + 1;
        if req.specular_levels != 0 && req.specular_levels != levels {
            return bad(format!(
                "--profile babylon needs the chain down to 1 px ({levels} levels for {n} px), not --levels {}",
                req.specular_levels
            ));
        }
    }
    Ok(())
}

/// Babylon's file of a cube product: the specular chain as `<name>.env` (with the
/// polynomial), the others as `<name>_<product>.ktx2`.
pub fn cube_file(product: &str, name: &str, sh: Option<&Sh9>) -> CubeFile {
    match product {
        "specular" => CubeFile {
            name: format!("{name}.env"),
            container: Container::Env,
            first_level_only: false,
            key_values: Vec::new(),
            polynomial: sh.map(polynomial),
        },
        other => CubeFile {
            name: format!("{name}_{other}.ktx2"),
            container: Container::Ktx2,
            first_level_only: false,
            key_values: Vec::new(),
            polynomial: None,
        },
    }
}

/// The constants of Babylon's `SphericalHarmonics.FromPolynomial` (its polynomial's band-0,
/// band-1 and band-2 factors), which every PBR material applies to the `.env` polynomial
/// before the shader evaluates it as harmonics.
const FROM_POLYNOMIAL: [f64; 6] = [0.376127, 0.376126, 0.977204, 1.16538, 1.34567, 0.672834];

/// The `.env` polynomial (`x y z xx yy zz yz zx xy`, RGB each) under which Babylon's shader
/// shows `E / pi` in the lookup frame. Babylon's default PBR path does not evaluate the
/// polynomial as written: it turns it into harmonics (`FromPolynomial`, then
/// `preScaleForRendering`) and evaluates those (`computeEnvironmentIrradiance` under
/// `SPHERICAL_HARMONICS`), so this inverts that map exactly; [`evaluate`] is the map itself.
pub fn polynomial(sh: &Sh9) -> [[f64; 3]; 9] {
    let c = crate::sh::reoriented(&sh.irradiance, engine_dir);
    let [a0, a1, b1, b2, c0, c1] = FROM_POLYNOMIAL;
    let pi = std::f64::consts::PI;
    let mut p = [[0.0; 3]; 9];
    for ch in 0..3 {
        let k = |i: usize| c[i][ch] / pi;
        // Band 0 and the (3 z^2 - 1) term fix xx + yy (= t) and zz; x^2 - y^2 fixes xx - yy.
        let det = a0 * c0 + a1 * c1;
        let t = (k(0) * c0 - a1 * k(6)) / det;
        let zz = (a0 * k(6) + c1 * k(0)) / det;
        let d = k(8) / b2;
        let v = [
            k(3) / b1,
            k(1) / b1,
            k(2) / b1,
            0.5 * (t + d),
            0.5 * (t - d),
            zz,
            k(5) / b2,
            k(7) / b2,
            k(4) / b2,
        ];
        for (pi, vi) in p.iter_mut().zip(v) {
            pi[ch] = vi;
        }
    }
    p
}

/// What Babylon's shader computes from a `.env` polynomial at lookup-frame direction `n`:
/// `FromPolynomial`, `preScaleForRendering` (whose signs cancel `FromPolynomial`'s), and the
/// harmonics' sum.
pub fn evaluate(p: &[[f64; 3]; 9], n: DVec3) -> [f64; 3] {
    let [a0, a1, b1, b2, c0, c1] = FROM_POLYNOMIAL;
    let k = crate::sh::K;
    let (x, y, z) = (n.x, n.y, n.z);
    let mut out = [0.0; 3];
    for (ch, o) in out.iter_mut().enumerate() {
        let q = |i: usize| p[i][ch];
        let (px, py, pz, xx, yy, zz, yz, zx, xy) =
            (q(0), q(1), q(2), q(3), q(4), q(5), q(6), q(7), q(8));
        *o = std::f64::consts::PI
            * (k[0] * (a0 * (xx + yy) + a1 * zz)
                + b1 * k[1] * (px * x + py * y + pz * z)
                + b2 * k[4] * (xy * x * y + yz * y * z + zx * z * x)
                + k[6] * (c0 * zz - c1 * (xx + yy)) * (3.0 * z * z - 1.0)
                + b2 * k[8] * (xx - yy) * (x * x - y * y));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_level_holds_the_roughness_babylons_lod_reads_it_at() {
        for size in [16usize, 256, 1024] {
            let levels = size.ilog2() as usize + 1;
            assert_eq!(roughness(0, levels), 0.0);
            for k in 1..levels {
                let r = roughness(k, levels) as f64;
                if r < 1.0 {
                    assert!(
                        (lod(r, size) - k as f64).abs() < 1e-4,
                        "{size} px, level {k}"
                    );
                } else {
                    assert!(lod(1.0, size) <= k as f64 + 1e-4, "{size} px, level {k}");
                }
                assert!(r > roughness(k - 1, levels) as f64 || r == 1.0);
            }
        }
    }

    #[test]
    fn the_polynomial_is_the_irradiance_seen_through_the_babylon_lookup() {
        let mut irradiance = [[0.0; 3]; 9];
        for (i, c) in irradiance.iter_mut().enumerate() {
            *c = [0.5 + i as f64 * 0.1, -0.2 * i as f64, (i as f64).sin()];
        }
        let sh = Sh9 {
            radiance: irradiance,
            irradiance,
            irradiance_min: [0.0; 3],
            windowed: crate::products::sh9::window(&irradiance),
        };
        let p = polynomial(&sh);
        for i in 0..40 {
            let t = i as f64 * 0.7;
            let s = DVec3::new(
                t.cos() * (0.3 * t).sin(),
                (0.3 * t).cos(),
                t.sin() * (0.3 * t).sin(),
            )
            .normalize();
            // The shader's lookup direction s shows the world's direction (s.z, s.y, s.x).
            let want = crate::sh::evaluate(&irradiance, DVec3::new(s.z, s.y, s.x));
            let got = evaluate(&p, s);
            for c in 0..3 {
                assert!(
                    (got[c] - want[c]).abs() < 1e-9,
                    "{s:?} {c}: {got:?} vs {want:?}"
                );
            }
        }
    }
}
