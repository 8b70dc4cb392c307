//! `bake.json`: what was made, from what, how, and how well. Every field's meaning is in
//! docs/conventions.md; the image files are byte-identical across runs and thread counts,
//! and so is this file but for `timings_ms`.

use crate::bake::{Options, Timings};
use crate::input::InputReport;
use crate::products::sh9::Sh9;
use serde::Serialize;

/// The whole manifest.
#[derive(Clone, Debug, Serialize)]
pub struct Manifest {
    /// Tool name and version.
    pub tool: Tool,
    /// The content-hash cache key (crate version, options, input bytes); see `iblbake::cache`.
    pub cache_key: String,
    /// The conventions every number follows.
    pub conventions: Conventions,
    /// The source environment.
    pub input: Option<InputInfo>,
    /// Every option of the bake.
    pub options: Options,
    /// The environment's sun (`--extract-sun`, `--keep-sun`): how it was found, the light an
    /// engine sets from it, and whether the products hold it (`null` when not asked for).
    pub sun: Option<SunInfo>,
    /// Each product made, with its files.
    pub products: ProductsInfo,
    /// Extra files the engine profile wrote (Filament's `sh.txt`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub profile_files: Vec<FileInfo>,
    /// Values clamped to the storage range (half: 65504, RGB9E5: 65408, B10G11R11: 65024 /
    /// 64512) across all KTX files.
    pub overflow_clamped: u64,
    /// Wall time per step (the one part of the manifest that changes between runs).
    pub timings_ms: Timings,
}

/// Tool identity.
#[derive(Clone, Debug, Serialize)]
pub struct Tool {
    /// Always `iblbake`.
    pub name: &'static str,
    /// Crate version.
    pub version: &'static str,
}

impl Default for Tool {
    fn default() -> Self {
        Tool {
            name: "iblbake",
            version: env!("CARGO_PKG_VERSION"),
        }
    }
}

/// The conventions, named (docs/conventions.md defines each).
#[derive(Clone, Debug, Serialize)]
pub struct Conventions {
    /// World frame.
    pub world: &'static str,
    /// Lat-long mapping.
    pub equirect: &'static str,
    /// Cube face order.
    pub cube_faces: [&'static str; 6],
    /// Cube texel to direction.
    pub cube_texel_direction: &'static str,
    /// Engine profile (`default`: CONVENTIONS.md; see `iblbake::profile`).
    pub cube_profile: &'static str,
    /// What a GPU lookup with direction `s` returns, under the profile.
    pub cube_orientation: &'static str,
    /// Roughness parameterisation.
    pub roughness: &'static str,
    /// Roughness per specular level.
    pub roughness_mapping: &'static str,
    /// The integral the specular chain holds.
    pub specular_integral: &'static str,
    /// The integral the irradiance cube holds.
    pub irradiance_integral: &'static str,
    /// SH basis, order and normalisation.
    pub sh_basis: &'static str,
    /// LUT axes and channels.
    pub lut_axes: &'static str,
    /// The integral the sheen chain holds (when baked).
    pub sheen_integral: &'static str,
    /// The LUT's third channel (when the sheen chain is baked).
    pub lut_sheen_channel: &'static str,
    /// How the products' world frame relates to the input's (`--rotate`).
    pub input_rotation: String,
}

impl Conventions {
    /// The conventions of a bake with `opts` whose input was turned by `rotate_deg`.
    pub fn of(opts: &Options, rotate_deg: f64) -> Self {
        let profile = opts.profile;
        Conventions {
            input_rotation: if rotate_deg == 0.0 {
                "none: the products' world frame is the input's".into()
            } else {
                format!(
                    "the input turned by {rotate_deg} degrees about +Y (right-hand rule) before baking{}: a feature at input azimuth phi = atan2(z, x) is at phi - {rotate_deg} degrees in every product",
                    if opts.align_sun_to.is_some() { " (the turn that aligns its sun with the scene's light)" } else { "" }
                )
            },
            cube_profile: profile.name(),
            cube_orientation: profile.orientation(),
            roughness_mapping: profile.roughness_mapping(),
            ..Conventions::default()
        }
    }
}

impl Default for Conventions {
    fn default() -> Self {
        Conventions {
            world: "right-handed, +Y up; a direction points from the viewer towards the light",
            equirect: "u = 0.5 + atan2(z, x) / 2pi, v = acos(y) / pi; row 0 = +Y, centre = +X, right of centre = +Z",
            cube_faces: ["+X", "-X", "+Y", "-Y", "+Z", "-Z"],
            cube_texel_direction: "sc = 2(col+0.5)/N-1, tc = 2(row+0.5)/N-1; +X (1,-tc,-sc) -X (-1,-tc,sc) +Y (sc,1,tc) -Y (sc,-1,-tc) +Z (sc,-tc,1) -Z (-sc,-tc,-1)",
            cube_profile: "default",
            cube_orientation: crate::profile::default::ORIENTATION,
            roughness: "perceptual r in [0,1]; GGX alpha = r^2",
            roughness_mapping: "linear: r_k = k / (levels - 1)",
            specular_integral: "∫ L(l) D(h) max(n.l,0) dl / ∫ D(h) max(n.l,0) dl, n = v = d (split sum)",
            irradiance_integral: "(1/pi) ∫ L(l) max(d.l,0) dl",
            sh_basis: "real SH9, three.js order and constants, no Condon-Shortley phase; radiance L_i = ∫ L Y_i; irradiance E_i = a_l L_i, a = (1, 2/3, 1/4)",
            lut_axes: "column i: n.v = (i+0.5)/W; row j: r = (j+0.5)/H; R = A (scale of F0), G = B (bias)",
            sheen_integral: "∫ L(l) D_charlie(h) max(n.l,0) dl / ∫ D_charlie(h) max(n.l,0) dl, n = v = d; D_charlie = (2 + 1/alpha) sin(θh)^(1/alpha) / 2pi (Estevez & Kulla 2017), alpha = sheen r^2, r_k = k / (levels - 1)",
            lut_sheen_channel: crate::products::lut::SHEEN_CHANNEL,
            input_rotation: "none: the products' world frame is the input's".into(),
        }
    }
}

/// The SH9 irradiance coefficients a written bake.json holds (`products.sh9.irradiance`).
pub fn sh9_irradiance(m: &serde_json::Value) -> Option<[[f64; 3]; 9]> {
    let rows = m["products"]["sh9"]["irradiance"].as_array()?;
    let mut out = [[0.0f64; 3]; 9];
    for (o, r) in out.iter_mut().zip(rows) {
        for (c, v) in o.iter_mut().zip(r.as_array().into_iter().flatten()) {
            *c = v.as_f64().unwrap_or(0.0);
        }
    }
    Some(out)
}

/// The sun's description and the code files that carry it.
#[derive(Clone, Debug, Serialize)]
pub struct SunInfo {
    /// The description (see `iblbake::sun::Sun`), when a sun was found.
    #[serde(flatten)]
    pub sun: Option<crate::sun::Sun>,
    /// Why no sun was found (a scene asked for one only if the environment has it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub not_found: Option<String>,
    /// `direction` as the profile's engine shows it (the direction to give its light; equal
    /// to `direction` but for the filament profile, whose cubes are in cmgen's orientation).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub engine_direction: Option<[f64; 3]>,
    /// `sun.h` (and `sh9.rs` when SH9 was baked, which carries the same constants).
    pub files: Vec<FileInfo>,
}

/// The source environment.
#[derive(Clone, Debug, Serialize)]
pub struct InputInfo {
    /// As given.
    pub path: String,
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// BLAKE3 of the file's bytes, hex.
    pub blake3: String,
    /// Per-channel minimum after validation.
    pub min: [f32; 3],
    /// Per-channel maximum after validation.
    pub max: [f32; 3],
    /// Solid-angle-weighted mean radiance.
    pub mean: [f64; 3],
    /// What validation changed.
    pub report: InputReport,
    /// The bright set integrated exactly.
    pub bright: Option<BrightInfo>,
}

/// How the bright set was chosen.
#[derive(Clone, Debug, Serialize)]
pub struct BrightInfo {
    /// Luminance threshold as a multiple of the mean.
    pub factor: f64,
    /// Solid-angle-weighted mean luminance.
    pub mean_luminance: f64,
    /// Absolute luminance threshold.
    pub threshold: f64,
    /// Pixels in the set.
    pub count: usize,
}

/// One written file.
#[derive(Clone, Debug, Serialize)]
pub struct FileInfo {
    /// File name, relative to bake.json.
    pub path: String,
    /// `ktx2` or `exr`.
    pub container: &'static str,
    /// Texel format (VkFormat name or EXR channel type).
    pub format: String,
    /// Which mip level(s) the file holds.
    pub levels: String,
    /// BLAKE3 of the file, hex.
    pub blake3: String,
}

/// One specular level.
#[derive(Clone, Debug, Serialize)]
pub struct LevelInfo {
    /// Mip level.
    pub level: usize,
    /// Face width.
    pub size: usize,
    /// Perceptual roughness `r_k`.
    pub roughness: f32,
    /// GGX alpha `r_k^2`.
    pub alpha: f32,
    /// Importance samples per texel (0: copied from the skybox, or the reference quadrature).
    pub samples: u32,
    /// Face width of the node grid the samples were taken on, the level's texels then
    /// interpolated from it (quintic Lagrange in face coordinates) and the bright set added
    /// at each texel; equal to `size` when every texel was sampled, 0 when none was.
    pub node_grid: usize,
    /// The bake's own estimate of this level's relative RMSE (see docs/accuracy.md).
    pub estimated_rel_rmse: f64,
    /// False for a level copied from the skybox instead of filtered: level 0 of the
    /// specular chain, and levels outside a scene plan's roughness range.
    pub filtered: bool,
}

/// A cube product.
#[derive(Clone, Debug, Serialize)]
pub struct CubeInfo {
    /// Face width of level 0.
    pub face_size: usize,
    /// Number of mip levels.
    pub level_count: usize,
    /// Files holding it.
    pub files: Vec<FileInfo>,
    /// What the texel format could not hold.
    pub clamped: Clamped,
}

/// Values a texel format clamped, and the share of the product's energy that removed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Clamped {
    /// Values (texel channels) clamped to the format's largest value.
    pub values: u64,
    /// Solid-angle-weighted energy removed over the energy of the levels written (RGB
    /// summed, every level written counted once).
    pub energy_share: f64,
    /// The format's largest value per R, G, B.
    pub format_max: [f32; 3],
}

/// The specular chain.
#[derive(Clone, Debug, Serialize)]
pub struct SpecularInfo {
    /// Size, levels, files.
    #[serde(flatten)]
    pub cube: CubeInfo,
    /// Every level's roughness and samples.
    pub levels: Vec<LevelInfo>,
    /// The relative RMSE every filtered level was held to, its estimate to half of it
    /// (`null`: fixed samples, or the reference).
    pub error_target: Option<f64>,
    /// Method summary.
    pub method: String,
}

/// The LUT.
#[derive(Clone, Debug, Serialize)]
pub struct LutInfo {
    /// Width (n.v axis).
    pub width: usize,
    /// Height (roughness axis).
    pub height: usize,
    /// Samples per texel of the sampled estimator (`null`: the quadrature).
    pub samples: Option<u32>,
    /// How the LUT was computed.
    pub method: &'static str,
    /// Geometry term name.
    pub geometry_term: &'static str,
    /// Channels in order.
    pub channels: Vec<&'static str>,
    /// Files holding it.
    pub files: Vec<FileInfo>,
}

/// SH9 coefficients as written.
#[derive(Clone, Debug, Serialize)]
pub struct Sh9Info {
    /// Coefficients (unwindowed).
    #[serde(flatten)]
    pub sh: Sh9,
    /// How they were computed.
    pub method: &'static str,
    /// `sh9.rs`: the coefficients as Rust constants, for `include!`.
    pub files: Vec<FileInfo>,
}

/// Each product, when made.
#[derive(Clone, Debug, Default, Serialize)]
pub struct ProductsInfo {
    /// The skybox.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub skybox: Option<CubeInfo>,
    /// The specular chain.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub specular: Option<SpecularInfo>,
    /// The sheen (Charlie) chain.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sheen: Option<SpecularInfo>,
    /// The irradiance cube.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub irradiance: Option<CubeInfo>,
    /// SH9.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sh9: Option<Sh9Info>,
    /// The BRDF LUT.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub brdf_lut: Option<LutInfo>,
}

/// The largest bake.json iblbake reads back (its own are a few tens of KB).
pub const MAX_MANIFEST_BYTES: u64 = 16 << 20;

/// The bake.json in `dir`, parsed, if it is at most [`MAX_MANIFEST_BYTES`]; else why not.
pub fn read(dir: &std::path::Path) -> Result<serde_json::Value, String> {
    use std::io::Read;
    let path = dir.join("bake.json");
    let mut bytes = Vec::new();
    std::fs::File::open(&path)
        .and_then(|f| f.take(MAX_MANIFEST_BYTES + 1).read_to_end(&mut bytes))
        .map_err(|e| format!("{}: {e}", path.display()))?;
    if bytes.len() as u64 > MAX_MANIFEST_BYTES {
        return Err(format!("{}: too large", path.display()));
    }
    serde_json::from_slice(&bytes).map_err(|e| format!("{}: {e}", path.display()))
}

/// Every file a parsed bake.json lists (products, the sun's code, the profile's extras) as
/// `(path relative to its directory, BLAKE3 hex)`; bake.json itself is not among them. Paths
/// that are not one plain file name are left out.
pub fn listed_files(m: &serde_json::Value) -> Vec<(String, String)> {
    let mut lists: Vec<&serde_json::Value> = Vec::new();
    if let Some(products) = m.get("products").and_then(|p| p.as_object()) {
        lists.extend(products.values().filter_map(|p| p.get("files")));
    }
    lists.extend(m.get("sun").and_then(|s| s.get("files")));
    lists.extend(m.get("profile_files"));
    let mut out = Vec::new();
    for f in lists.into_iter().filter_map(|l| l.as_array()).flatten() {
        let (Some(path), Some(hash)) = (
            f.get("path").and_then(|p| p.as_str()),
            f.get("blake3").and_then(|h| h.as_str()),
        ) else {
            continue;
        };
        let plain =
            !path.is_empty() && path != "." && path != ".." && !path.contains(['/', '\\', '\0']);
        if plain {
            out.push((path.to_string(), hash.to_string()));
        }
    }
    out
}
