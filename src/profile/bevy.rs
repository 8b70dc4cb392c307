//! Bevy (0.20): what `bevy_image`'s KTX2 loader and `EnvironmentMapLight` read.
//! - Lookup: Bevy's environment-map and skybox shaders negate z before sampling
//!   (crates/bevy_pbr/src/light_probe/environment_map.wesl: "cubemaps are left-handed"), so
//!   the file holds `C(s) = L(s.x, s.y, -s.z)`: the +Z and -Z faces swapped, every face
//!   mirrored horizontally.
//! - Roughness: `lod = perceptual_roughness * (mip_level_count - 1)`: linear, the last level
//!   at r = 1; any chain length.
//! - Diffuse: the irradiance cube (`E / pi`) read at mip 0, as baked.
//! - Files: `<name>_diffuse_<precision>[_zstd].ktx2`, `<name>_specular_...`,
//!   `<name>_skybox_...` as Bevy's own assets are named; RGB9E5 with zstd level 3 by default
//!   (its `zstd_rust` feature inflates them). KTX2 only: Bevy reads no EXR cube.

use super::Request;
use super::{Container, CubeFile};
use crate::encode::Precision;
use crate::error::{Error, Result};
use glam::Vec3;

/// bake.json's statement of the orientation.
pub const ORIENTATION: &str =
    "C(s) = L(s.x, s.y, -s.z): Bevy negates z before sampling; +Z/-Z swapped, faces mirrored";

/// bake.json's statement of the roughness mapping.
pub const ROUGHNESS_MAPPING: &str =
    "linear: r_k = k / (levels - 1), as Bevy's lod = perceptual_roughness * (mip_level_count - 1)";

/// RGB9E5 with zstd level 3, as Bevy's own environment maps ship.
pub const DEFAULT_ENCODING: (Precision, Option<i32>) = (Precision::Rgb9e5, Some(3));

/// The world direction Bevy shows at lookup `s`.
pub fn world_dir(s: Vec3) -> Vec3 {
    Vec3::new(s.x, s.y, -s.z)
}

/// Where Bevy shows world direction `w`: at `w` itself, since its shaders negate z before
/// the lookup and [`world_dir`] negates it back.
pub fn engine_dir(w: glam::DVec3) -> glam::DVec3 {
    w
}

/// KTX2 only (no EXR, no lat-long views).
pub fn check(req: &Request) -> Result<()> {
    if req.format != crate::OutputFormat::Ktx2 || req.latlong {
        return Err(Error::Option(
            "--profile bevy writes KTX2 only (Bevy loads no EXR cube): drop --format exr/both and --latlong".into(),
        ));
    }
    Ok(())
}

/// Bevy's file name of a cube product: `skybox`, `specular`, `diffuse` (irradiance), `sheen`.
/// `encoding` is the texel precision and zstd level the files are written at.
pub fn cube_file(product: &str, name: &str, encoding: (Precision, Option<i32>)) -> CubeFile {
    let (precision, zstd) = encoding;
    let role = match product {
        "irradiance" => "diffuse",
        other => other,
    };
    let zstd = if zstd.is_some() { "_zstd" } else { "" };
    CubeFile {
        name: format!("{name}_{role}_{}{zstd}.ktx2", precision.name()),
        container: Container::Ktx2,
        first_level_only: false,
        key_values: Vec::new(),
        polynomial: None,
    }
}
