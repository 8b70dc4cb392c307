//! iblbake: bake image-based lighting from an equirectangular HDR environment on the CPU.
//!
//! The pipeline, one module a step: [`input`] (load, validate) → [`products::skybox`]
//! (area-resample onto a [`cube`], mip chain) → the other [`products`] (GGX specular chain,
//! Charlie sheen chain, irradiance, SH9, BRDF LUT) → [`encode`] (KTX2, EXR) → [`manifest`]
//! (`bake.json`). With the `scene` feature (default), `scene` reads a glTF scene's materials
//! and `plan` turns them into the options that bake only what the scene calls for.
//! Math lives apart from I/O: [`equirect`], [`cube`], [`gather`], [`sampling`], [`brdf`], [`sh`], [`bright`].
//!
//! ```no_run
//! use iblbake::{Bake, Products, Quality};
//! let out = Bake::new("assets/sky.exr")
//!     .products(Products::SPECULAR | Products::SH9)
//!     .quality(Quality::Default)
//!     .out_dir("target/ibl")
//!     .run()?;
//! println!("wrote {:?}, SH9 {:?}", out.files, out.sh9);
//! # Ok::<(), iblbake::Error>(())
//! ```

pub mod bake;
pub mod batch;
pub mod brdf;
pub mod bright;
pub mod cache;
pub mod colour;
pub(crate) mod commit;
pub mod cube;
pub mod encode;
pub mod equirect;
pub mod error;
#[doc(hidden)]
pub mod fuzzing;
pub mod gather;
pub mod info;
pub mod input;
pub mod interrupt;
pub mod limits;
pub mod manifest;
pub mod metrics;
pub mod output;
pub(crate) mod paths;
#[cfg(feature = "preview")]
pub mod preview;
pub mod products;
pub mod profile;
pub mod quadrature;
pub mod reference;
pub mod sampling;
#[cfg(feature = "scene")]
pub mod scene;
#[cfg(feature = "scene")]
pub use scene::plan;
pub mod sh;
pub(crate) mod simd;
pub mod stats;
pub mod sun;

pub use bake::{Baked, Options};
pub use encode::Precision;
pub use error::{Error, Result};
pub use input::{Environment, NonFinitePolicy};
pub use products::lut::GeometryTerm;
pub use profile::Profile;
pub use sun::SunMode;

use std::path::{Path, PathBuf};

/// A set of products to bake.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Products(u32);

impl Products {
    /// The environment as a cubemap with its box-filtered chain.
    pub const SKYBOX: Products = Products(1);
    /// The GGX prefiltered specular chain.
    pub const SPECULAR: Products = Products(2);
    /// The irradiance cube.
    pub const IRRADIANCE: Products = Products(4);
    /// SH9 radiance and irradiance coefficients (in bake.json).
    pub const SH9: Products = Products(8);
    /// The split-sum BRDF LUT.
    pub const BRDF_LUT: Products = Products(16);
    /// The Charlie-prefiltered sheen chain (and the LUT's sheen channel), for
    /// `KHR_materials_sheen`.
    pub const SHEEN: Products = Products(32);
    /// The default set: everything but the sheen chain.
    pub const ALL: Products = Products(31);
    /// Nothing.
    pub const NONE: Products = Products(0);

    /// Names as the CLI and bake.json spell them, in pipeline order.
    pub const NAMES: [(&'static str, Products); 6] = [
        ("skybox", Products::SKYBOX),
        ("specular", Products::SPECULAR),
        ("irradiance", Products::IRRADIANCE),
        ("sh9", Products::SH9),
        ("brdf_lut", Products::BRDF_LUT),
        ("sheen", Products::SHEEN),
    ];

    /// Whether every product of `other` is in `self`.
    pub fn contains(self, other: Products) -> bool {
        self.0 & other.0 == other.0
    }

    /// Parses a comma-separated list such as `specular,sh9` (or `all`).
    pub fn parse(list: &str) -> Result<Products> {
        let mut p = Products::NONE;
        for item in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            if item == "all" {
                p = Products::ALL;
                continue;
            }
            let name = if item == "lut" { "brdf_lut" } else { item };
            match Products::NAMES.iter().find(|(n, _)| *n == name) {
                Some((_, q)) => p = p | *q,
                None => {
                    return Err(Error::Option(format!(
                        "unknown product '{item}' (known: skybox, specular, irradiance, sh9, brdf_lut, sheen, all)"
                    )))
                }
            }
        }
        if p == Products::NONE {
            return Err(Error::Option("no product asked for".into()));
        }
        Ok(p)
    }

    /// Whether the set is empty.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The products of `self` that are not in `other`.
    pub fn without(self, other: Products) -> Products {
        Products(self.0 & !other.0)
    }

    /// The names of the products in the set.
    pub fn names(self) -> Vec<&'static str> {
        Products::NAMES
            .iter()
            .filter(|(_, q)| self.contains(*q))
            .map(|(n, _)| *n)
            .collect()
    }
}

impl std::ops::BitOr for Products {
    type Output = Products;
    fn bitor(self, rhs: Products) -> Products {
        Products(self.0 | rhs.0)
    }
}

/// Sample-count presets of the specular filter.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum Quality {
    /// Every specular level within 3 % relative RMSE (its estimate held to half that), from a
    /// quarter of the default samples.
    Draft,
    /// Every specular level within 1 % relative RMSE (its estimate held to half that).
    #[default]
    Default,
    /// Every specular level within 0.3 % relative RMSE (its estimate held to half that), from
    /// four times the default samples.
    High,
    /// Brute-force quadrature over every source pixel in f64 (slow; the ground truth).
    Reference,
}

impl Quality {
    /// The relative RMSE every filtered specular level of this preset is held to (`None` for
    /// the reference, which has no sampling error).
    pub fn target(self) -> Option<f64> {
        match self {
            Quality::Draft => Some(0.03),
            Quality::Default => Some(0.01),
            Quality::High => Some(0.003),
            Quality::Reference => None,
        }
    }
}

/// Which file formats to write.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum OutputFormat {
    /// KTX2 only.
    #[default]
    Ktx2,
    /// EXR only.
    Exr,
    /// KTX2 and EXR.
    Both,
}

impl OutputFormat {
    /// Whether KTX2 files are written.
    pub fn ktx2(self) -> bool {
        matches!(self, OutputFormat::Ktx2 | OutputFormat::Both)
    }
    /// Whether EXR files are written.
    pub fn exr(self) -> bool {
        matches!(self, OutputFormat::Exr | OutputFormat::Both)
    }
}

/// How EXR files lay out a cube level (`--layout`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum ExrLayout {
    /// One `N x 6N` image, faces top to bottom in face order.
    #[default]
    Strip,
    /// One horizontal cross `4N x 3N` (cmft/cmgen's layout), empty cells 0.
    Cross,
    /// Six `N x N` images, `<product>_mip<k>_<px|nx|py|ny|pz|nz>.exr`.
    Faces,
    /// One lat-long image `4N x 2N` (area-weighted, every texel's energy kept).
    Latlong,
}

/// What a finished bake wrote and computed.
#[derive(Clone, Debug)]
pub struct Outputs {
    /// Every file written, bake.json last.
    pub files: Vec<PathBuf>,
    /// SH9 irradiance coefficients `E_i` (RGB), when SH9 was asked for.
    pub sh9: Option<[[f32; 3]; 9]>,
    /// Specular levels: `(face size, roughness)`, when the specular chain was asked for.
    pub specular_levels: Vec<(usize, f32)>,
    /// The manifest as written (`None` when the cache answered: see `bake.json`).
    pub manifest: Option<manifest::Manifest>,
    /// True when an identical earlier bake was found and nothing was written.
    pub cached: bool,
}

/// A bake of one environment into a directory, configured builder-style.
#[derive(Clone, Debug)]
pub struct Bake {
    input: PathBuf,
    out_dir: PathBuf,
    options: Options,
    force: bool,
    cargo_rerun: bool,
    #[cfg(feature = "scene")]
    scene: Option<(PathBuf, bool)>,
    #[cfg(feature = "scene")]
    align_sun: bool,
}

impl Bake {
    /// A bake of `input` with default options into `baked/`.
    pub fn new(input: impl AsRef<Path>) -> Self {
        Bake {
            input: input.as_ref().to_path_buf(),
            out_dir: PathBuf::from("baked"),
            options: Options::default(),
            force: false,
            cargo_rerun: false,
            #[cfg(feature = "scene")]
            scene: None,
            #[cfg(feature = "scene")]
            align_sun: false,
        }
    }

    /// Bakes only what the glTF scene at `path` calls for (see `iblbake::plan`); `background`:
    /// the environment is also seen behind the scene. The plan replaces the products and
    /// chain shapes of the options; other options stay.
    #[cfg(feature = "scene")]
    pub fn scene(mut self, path: impl AsRef<Path>, background: bool) -> Self {
        self.scene = Some((path.as_ref().to_path_buf(), background));
        self
    }

    /// With [`Bake::scene`]: turns the environment about +Y so its sun lines up (in azimuth)
    /// with the scene's directional light.
    #[cfg(feature = "scene")]
    pub fn align_sun(mut self, on: bool) -> Self {
        self.align_sun = on;
        self
    }

    /// Bakes even when the output directory already holds this exact bake (default: reuse it).
    pub fn force(mut self, force: bool) -> Self {
        self.force = force;
        self
    }

    /// Prints `cargo:rerun-if-changed=<input>` (for use inside a build script).
    pub fn cargo_rerun(mut self, on: bool) -> Self {
        self.cargo_rerun = on;
        self
    }

    /// Sets the output directory.
    pub fn out_dir(mut self, dir: impl AsRef<Path>) -> Self {
        self.out_dir = dir.as_ref().to_path_buf();
        self
    }

    /// Sets the products to bake.
    pub fn products(mut self, products: Products) -> Self {
        self.options.products = products;
        self
    }

    /// Sets the sample-count preset.
    pub fn quality(mut self, quality: Quality) -> Self {
        self.options.quality = quality;
        self
    }

    /// Writes the files an engine loads as they are (see [`Profile`]), with that engine's
    /// texel precision and zstd level unless set after this call.
    pub fn profile(mut self, profile: Profile) -> Self {
        self.options = self.options.with_profile(profile);
        self
    }

    /// Sets the texel precision of KTX files.
    pub fn precision(mut self, precision: Precision) -> Self {
        self.options.precision = precision;
        self
    }

    /// Sets the zstd level of KTX2 supercompression (`None`: none).
    pub fn zstd(mut self, level: Option<i32>) -> Self {
        self.options.zstd = level;
        self
    }

    /// Finds the environment's sun and describes it in bake.json and sh9.rs;
    /// [`SunMode::Extract`] also bakes every product without it (see `iblbake::sun`).
    pub fn extract_sun(mut self, mode: SunMode) -> Self {
        self.options.sun = mode;
        self
    }

    /// Takes the sun as the bright region nearest to `direction` (world frame, after the
    /// rotation) instead of the most energetic one.
    pub fn sun_direction(mut self, direction: [f64; 3]) -> Self {
        self.options.sun_direction = Some(direction);
        self
    }

    /// Turns the environment by `degrees` about +Y (right-hand rule) before anything else.
    pub fn rotate(mut self, degrees: f64) -> Self {
        self.options.rotate_deg = degrees;
        self
    }

    /// Sets the file formats.
    pub fn format(mut self, format: OutputFormat) -> Self {
        self.options.format = format;
        self
    }

    /// Replaces every option at once.
    pub fn options(mut self, options: Options) -> Self {
        self.options = options;
        self
    }

    /// The options as they stand.
    pub fn current_options(&self) -> &Options {
        &self.options
    }

    /// Loads, bakes, encodes and writes; files appear only when everything succeeded. When
    /// the directory already holds the bake of the same input bytes with the same options
    /// and crate version, unchanged, nothing is written (unless [`Bake::force`]).
    pub fn run(&self) -> Result<Outputs> {
        if self.cargo_rerun {
            println!("cargo:rerun-if-changed={}", self.input.display());
        }
        #[cfg(feature = "scene")]
        if let Some((path, background)) = &self.scene {
            if self.cargo_rerun {
                println!("cargo:rerun-if-changed={}", path.display());
            }
            let scene = scene::load(path)?;
            let settings = plan::Settings {
                align_sun: self.align_sun,
                ..plan::Settings::of(&self.options, *background)
            };
            let planned = plan::plan(&scene, settings).apply(&self.options);
            return output::run(&self.input, &self.out_dir, &planned, self.force);
        }
        output::run(&self.input, &self.out_dir, &self.options, self.force)
    }
}
