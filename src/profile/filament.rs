//! Filament: a drop-in for `cmgen --deploy=DIR -f ktx` (tools/cmgen/src/cmgen.cpp).
//! - Files: `<name>_ibl.ktx` (the specular chain, 256 px down to 16 px) and
//!   `<name>_skybox.ktx` (level 0 only), KTX1 R11F_G11F_B10F, and `sh.txt`; `<name>` is the
//!   output directory's name, as cmgen takes it from `--deploy`.
//! - Roughness: level `i` of `n` at `pr = 1 - sqrt(1 - i/(n-1))`, the inverse of the
//!   shader's `lod = (n-1) pr (2 - pr)` (cmgen's `lodToPerceptualRoughness`).
//! - Orientation: cmgen maps the panorama with `u = atan2(x, z)` and then mirrors x (its
//!   default; `--no-mirror` skips it); with its standard cube-face table that makes
//!   `C(s) = L(s.z, s.y, -s.x)` under our convention, a rotation about +Y.
//! - SH: 9 coefficients of the irradiance divided by pi, in the cube's frame, pre-scaled so the
//!   shader evaluates `c0 + c1 y + c2 z + c3 x + c4 xy + c5 yz + c6 (3z^2 - 1) + c7 xz +
//!   c8 (x^2 - y^2)` (CubemapSH::preprocessSHForShader), written to `sh.txt` and to the
//!   `<name>_ibl.ktx` key `sh` as cmgen writes them. Ours are the exact projection (not
//!   windowed; Filament clamps the sum at 0).

use super::Request;
use super::{Container, CubeFile, ExtraFile};
use crate::encode::Precision;
use crate::error::{Error, Result};
use crate::products::sh9::Sh9;
use glam::{DVec3, Vec3};
use std::fmt::Write;

/// bake.json's statement of the orientation.
pub const ORIENTATION: &str =
    "C(s) = L(s.z, s.y, -s.x): cmgen's default output (panorama centre on +Z, mirrored)";

/// bake.json's statement of the roughness mapping.
pub const ROUGHNESS_MAPPING: &str =
    "filament: r_k = 1 - sqrt(1 - k / (levels - 1)), the inverse of lod = (levels - 1) r (2 - r)";

/// Face width of the chain's smallest level (cmgen's default minimum LOD size).
pub const SMALLEST_LEVEL: usize = 16;

/// R11F_G11F_B10F, as cmgen writes; KTX1 has no supercompression.
pub const DEFAULT_ENCODING: (Precision, Option<i32>) = (Precision::B10g11r11, None);

/// The world direction Filament shows at lookup `s`.
pub fn world_dir(s: Vec3) -> Vec3 {
    Vec3::new(s.z, s.y, -s.x)
}

/// Where Filament shows world direction `w`: its shaders look the cube up with their own world
/// direction `r`, which [`world_dir`] maps to `(r.z, r.y, -r.x)`; so `r = (-w.z, w.y, w.x)`.
pub fn engine_dir(w: glam::DVec3) -> glam::DVec3 {
    glam::DVec3::new(-w.z, w.y, w.x)
}

/// Filament's roughness of level `k` of `levels`.
pub fn roughness(k: usize, levels: usize) -> f32 {
    if levels <= 1 {
        return 0.0;
    }
    let lod = k as f64 / (levels - 1) as f64;
    (1.0 - (1.0 - lod).max(0.0).sqrt()) as f32
}

/// KTX1 in a format Filament's reader takes, no zstd, no chain level below 16 px.
pub fn check(req: &Request) -> Result<()> {
    let bad = |m: String| Err(Error::Option(m));
    if req.format != crate::OutputFormat::Ktx2 || req.latlong {
        return bad(
            "--profile filament writes KTX1 only, as cmgen: drop --format exr/both and --latlong"
                .into(),
        );
    }
    if crate::encode::ktx1::gl_format(req.precision).is_none() {
        return bad(format!(
            "--profile filament writes KTX1 R11F_G11F_B10F (b10g11r11), RGB16F (half) or RGB32F (float32), not {}",
            req.precision.name()
        ));
    }
    if req.zstd.is_some() {
        return bad(
            "--profile filament writes KTX1, which has no supercompression: drop --zstd".into(),
        );
    }
    if req.scene_plan {
        return bad(
            "--profile filament does not take --scene (scene plans shape linear-roughness chains)"
                .into(),
        );
    }
    for (name, smallest) in [
        ("specular", req.smallest_specular),
        ("sheen", req.smallest_sheen),
    ] {
        if let Some(last) = smallest.filter(|&size| size < SMALLEST_LEVEL) {
            return bad(format!(
                "--profile filament needs every {name} level at least {SMALLEST_LEVEL} px (its shader's lod curve is fit to a 16-px smallest level); this chain ends at {} px: raise --size or lower --levels",
                last
            ));
        }
    }
    Ok(())
}

/// Filament's file of a cube product.
pub fn cube_file(product: &str, name: &str, sh: Option<&Sh9>) -> CubeFile {
    let (file, first_level_only) = match product {
        "specular" => (format!("{name}_ibl.ktx"), false),
        "skybox" => (format!("{name}_skybox.ktx"), true),
        other => (format!("{name}_{other}.ktx"), false),
    };
    let key_values = match (product, sh) {
        ("specular", Some(sh)) => vec![("sh", ktx_sh(&prescaled(sh)))],
        _ => Vec::new(),
    };
    CubeFile {
        name: file,
        container: Container::Ktx1,
        first_level_only,
        key_values,
        polynomial: None,
    }
}

/// Filament's pre-scaled SH: the polynomial coefficients of `E/pi` in the cube's frame.
pub fn prescaled(sh: &Sh9) -> [[f64; 3]; 9] {
    let file = crate::sh::reoriented(&sh.irradiance, |s: DVec3| DVec3::new(s.z, s.y, -s.x));
    let mut out = file;
    for (o, k) in out.iter_mut().zip(crate::sh::K) {
        for c in o.iter_mut() {
            *c *= k;
        }
    }
    out
}

/// What Filament's shader computes from pre-scaled coefficients at `n` (clamped at 0).
pub fn evaluate_prescaled(c: &[[f64; 3]; 9], n: DVec3) -> [f64; 3] {
    let (x, y, z) = (n.x, n.y, n.z);
    let m = [
        1.0,
        y,
        z,
        x,
        x * y,
        y * z,
        3.0 * z * z - 1.0,
        x * z,
        x * x - y * y,
    ];
    let mut out = [0.0; 3];
    for (ci, mi) in c.iter().zip(m) {
        for k in 0..3 {
            out[k] += ci[k] * mi;
        }
    }
    out.map(|v| v.max(0.0))
}

/// The coefficients' names, in order, as cmgen writes them.
const NAMES: [&str; 9] = [
    "L00", "L1-1", "L10", "L11", "L2-2", "L2-1", "L20", "L21", "L22",
];

/// The `sh` key's value: nine lines `r g b`.
fn ktx_sh(c: &[[f64; 3]; 9]) -> String {
    let mut s = String::new();
    for v in c {
        let _ = writeln!(s, "{} {} {}", v[0] as f32, v[1] as f32, v[2] as f32);
    }
    s
}

/// `sh.txt` in cmgen's layout.
pub fn sh_txt(c: &[[f64; 3]; 9]) -> String {
    let mut s = String::new();
    for (v, name) in c.iter().zip(NAMES) {
        let _ = writeln!(
            s,
            "({:18.15}, {:18.15}, {:18.15}); // {name}, irradiance, pre-scaled base",
            v[0], v[1], v[2]
        );
    }
    s
}

/// `sh.txt`, when the bake has SH9.
pub fn extra_files(sh: Option<&Sh9>) -> Vec<ExtraFile> {
    sh.map(|sh| ExtraFile {
        name: "sh.txt".into(),
        bytes: sh_txt(&prescaled(sh)).into_bytes(),
        format: "cmgen's sh.txt: 9 lines (r, g, b), irradiance / pi, pre-scaled polynomial coefficients, cube frame",
    })
    .into_iter()
    .collect()
}
