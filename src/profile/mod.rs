//! Engine profiles: what one engine's loader and shaders expect of the files, one file per
//! engine, each owning all of that engine's conventions:
//! - [`default`]: CONVENTIONS.md as it stands (KTX2 and EXR, `C(s) = L(s)`, linear roughness);
//! - [`bevy`]: what Bevy's KTX2 loader and `EnvironmentMapLight` read;
//! - [`filament`]: a drop-in for `cmgen --deploy -f ktx` (KTX1, `sh.txt`);
//! - [`babylon`]: Babylon.js' `.env` (RGBD PNG faces, its spherical polynomial).
//!
//! Products are computed in the world frame; a profile reorients and names them only when
//! they are encoded, and bake.json records the profile by name with every convention it set.

pub mod babylon;
pub mod bevy;
pub mod default;
pub mod filament;

use crate::encode::Precision;
use crate::error::Result;
use crate::products::sh9::Sh9;
use glam::Vec3;
use std::path::Path;

/// What a profile checks of a bake's options: the parts its engine's reader constrains.
/// The pipeline's `Options` makes one ([`crate::bake::Options::profile_request`]).
#[derive(Clone, Debug)]
pub struct Request {
    /// The file formats written.
    pub format: crate::OutputFormat,
    /// Whether EXR lat-long views are written beside the cubes.
    pub latlong: bool,
    /// The texel precision.
    pub precision: Precision,
    /// The zstd level of KTX2 supercompression, if any.
    pub zstd: Option<i32>,
    /// Whether a scene plan shapes the chains.
    pub scene_plan: bool,
    /// The products baked.
    pub products: crate::Products,
    /// Face width of the specular chain's level 0.
    pub chain_size: usize,
    /// `--levels` as given (0: the profile's own length).
    pub specular_levels: usize,
    /// Face width of the specular plan's smallest level (`None`: an empty plan).
    pub smallest_specular: Option<usize>,
    /// Face width of the sheen plan's smallest level.
    pub smallest_sheen: Option<usize>,
}

/// An engine whose files a bake writes.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Profile {
    /// CONVENTIONS.md: KTX2/EXR, `C(s) = L(s)`, linear roughness, chain down to 8 px.
    #[default]
    Default,
    /// Bevy: KTX2 for `EnvironmentMapLight` (`C(s) = L(s.x, s.y, -s.z)`), RGB9E5 + zstd.
    Bevy,
    /// Filament: `cmgen --deploy -f ktx` files (KTX1 R11F_G11F_B10F, `sh.txt`).
    Filament,
    /// Babylon.js: a `.env` (RGBD PNG chain to 1 px, `C(s) = L(s.z, s.y, s.x)`, log2 lod).
    Babylon,
}

/// The container a cube product is written in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Container {
    /// KTX 2.0.
    Ktx2,
    /// KTX 1.1.
    Ktx1,
    /// Babylon.js `.env` (version 2).
    Env,
}

/// Where and how one cube product is written under a profile.
#[derive(Clone, Debug, PartialEq)]
pub struct CubeFile {
    /// File name in the output directory.
    pub name: String,
    /// Its container.
    pub container: Container,
    /// Only level 0 of the chain is written (Filament's skybox).
    pub first_level_only: bool,
    /// Key/value pairs the engine reads from the file (Filament's `sh`).
    pub key_values: Vec<(&'static str, String)>,
    /// The irradiance as Babylon's spherical polynomial, which a `.env` carries.
    pub polynomial: Option<[[f64; 3]; 9]>,
}

/// A file a profile adds beside the products (Filament's `sh.txt`).
pub struct ExtraFile {
    /// File name in the output directory.
    pub name: String,
    /// Its bytes.
    pub bytes: Vec<u8>,
    /// What it holds, for bake.json.
    pub format: &'static str,
}

impl Profile {
    /// The name the CLI and bake.json use.
    pub fn name(self) -> &'static str {
        match self {
            Profile::Default => "default",
            Profile::Bevy => "bevy",
            Profile::Filament => "filament",
            Profile::Babylon => "babylon",
        }
    }

    /// The world direction whose radiance the engine shows when its shader looks the cube up
    /// with `s` (the identity for the default profile).
    pub fn world_dir(self, s: Vec3) -> Vec3 {
        match self {
            Profile::Default => s,
            Profile::Bevy => bevy::world_dir(s),
            Profile::Filament => filament::world_dir(s),
            Profile::Babylon => babylon::world_dir(s),
        }
    }

    /// Where the engine, reading this profile's files, shows the environment's world
    /// direction `w` (the direction to give a light taken from it, such as the sun).
    pub fn engine_dir(self, w: glam::DVec3) -> glam::DVec3 {
        match self {
            Profile::Default => w,
            Profile::Bevy => bevy::engine_dir(w),
            Profile::Filament => filament::engine_dir(w),
            Profile::Babylon => babylon::engine_dir(w),
        }
    }

    /// The orientation, as bake.json states it.
    pub fn orientation(self) -> &'static str {
        match self {
            Profile::Default => default::ORIENTATION,
            Profile::Bevy => bevy::ORIENTATION,
            Profile::Filament => filament::ORIENTATION,
            Profile::Babylon => babylon::ORIENTATION,
        }
    }

    /// Perceptual roughness of level `k` of a chain of `levels`.
    pub fn roughness(self, k: usize, levels: usize) -> f32 {
        match self {
            Profile::Default | Profile::Bevy => default::roughness(k, levels),
            Profile::Filament => filament::roughness(k, levels),
            Profile::Babylon => babylon::roughness(k, levels),
        }
    }

    /// The roughness mapping, as bake.json states it.
    pub fn roughness_mapping(self) -> &'static str {
        match self {
            Profile::Default => default::ROUGHNESS_MAPPING,
            Profile::Bevy => bevy::ROUGHNESS_MAPPING,
            Profile::Filament => filament::ROUGHNESS_MAPPING,
            Profile::Babylon => babylon::ROUGHNESS_MAPPING,
        }
    }

    /// Face width of the smallest level of a chain when the level count is not given.
    pub fn smallest_level(self) -> usize {
        match self {
            Profile::Default | Profile::Bevy => default::SMALLEST_LEVEL,
            Profile::Filament => filament::SMALLEST_LEVEL,
            Profile::Babylon => babylon::SMALLEST_LEVEL,
        }
    }

    /// The texel precision and zstd level the engine's own assets use.
    pub fn default_encoding(self) -> (Precision, Option<i32>) {
        match self {
            Profile::Default => (Precision::Half, None),
            Profile::Bevy => bevy::DEFAULT_ENCODING,
            Profile::Filament => filament::DEFAULT_ENCODING,
            Profile::Babylon => babylon::DEFAULT_ENCODING,
        }
    }

    /// Refuses, in one line that says what the engine needs, options whose files the engine
    /// cannot read.
    pub fn check(self, req: &Request) -> Result<()> {
        match self {
            Profile::Default => Ok(()),
            Profile::Bevy => bevy::check(req),
            Profile::Filament => filament::check(req),
            Profile::Babylon => babylon::check(req),
        }
    }

    /// The `<name>` in the engine's file names: `name` (`--name`), else the profile's choice
    /// (Bevy: the input's file stem; Filament, as cmgen: the output directory's name).
    pub fn base_name(self, name: Option<&str>, input: &Path, out_dir: &Path) -> String {
        if let Some(n) = name {
            return n.to_string();
        }
        let stem = |p: &Path| {
            p.file_stem()
                .and_then(|s| s.to_str())
                .filter(|s| !s.is_empty())
                .unwrap_or("env")
                .to_string()
        };
        match self {
            Profile::Default | Profile::Bevy | Profile::Babylon => stem(input),
            Profile::Filament => {
                let abs = std::path::absolute(out_dir).unwrap_or_else(|_| out_dir.to_path_buf());
                stem(&abs)
            }
        }
    }

    /// Where cube product `product` (`skybox`, `specular`, `irradiance`, `sheen`) goes.
    pub fn cube_file(
        self,
        product: &str,
        name: &str,
        encoding: (Precision, Option<i32>),
        sh: Option<&Sh9>,
    ) -> CubeFile {
        match self {
            Profile::Default => default::cube_file(product),
            Profile::Bevy => bevy::cube_file(product, name, encoding),
            Profile::Filament => filament::cube_file(product, name, sh),
            Profile::Babylon => babylon::cube_file(product, name, sh),
        }
    }

    /// Files the engine reads beside the cubes.
    pub fn extra_files(self, sh: Option<&Sh9>) -> Vec<ExtraFile> {
        match self {
            Profile::Default | Profile::Bevy | Profile::Babylon => Vec::new(),
            Profile::Filament => filament::extra_files(sh),
        }
    }
}
