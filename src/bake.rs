//! The in-memory bake: options, and the pipeline from an environment to its products.
//! Only the products asked for are computed; the skybox chain is made once and feeds
//! the specular and sheen filters, and the dim chain feeds them and irradiance. Products
//! that need nothing of each other are computed at the same time.

use crate::brdf::Lobe;
use crate::bright::{self, BrightSet};
use crate::cube::{Cube, Rgb, SeamlessChain};
use crate::error::{Error, Result};
use crate::input::{Environment, NonFinitePolicy};
use crate::products::{irradiance, lut, sh9, skybox, specular};
use crate::profile::Profile;
use crate::sampling::Sequence;
use crate::sun::{self, Sun, SunMode};
use crate::{GeometryTerm, OutputFormat, Precision, Products, Quality};
use std::time::Instant;

/// Every option of a bake; bake.json records them all.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Options {
    /// What to bake.
    #[serde(serialize_with = "ser_products")]
    pub products: Products,
    /// Which files to write.
    pub format: OutputFormat,
    /// How EXR files lay out a cube level.
    pub layout: crate::ExrLayout,
    /// The engine the files are written for (orientation, roughness per level, containers,
    /// names); see `iblbake::profile`.
    pub profile: Profile,
    /// Texel precision of KTX2/KTX1 files (EXR is always 32-bit float).
    pub precision: Precision,
    /// Zstandard level of KTX2 supercompression (scheme 2), per level (`None`: none).
    pub zstd: Option<i32>,
    /// The `<name>` of the profile's file names (`None`: the profile's choice).
    pub name: Option<String>,
    /// Face width of the skybox and of specular level 0.
    pub size: usize,
    /// Face width of the resample the filters read (`None`: `size` doubled until it matches
    /// the source's resolution, and once more for `Quality::High`).
    pub source_size: Option<usize>,
    /// Number of specular levels (`0`: down to 8 px, at least 1).
    pub specular_levels: usize,
    /// Face width of specular level 0 when smaller than `size` (a scene plan's choice).
    pub specular_size: Option<usize>,
    /// Only levels `a..=b` of the specular chain are filtered; the others are copies of the
    /// skybox at their size, which a scene's roughness range never reads (`None`: all).
    pub specular_filtered: Option<[usize; 2]>,
    /// Face width of the sheen chain's level 0 (`None`: the specular chain's width).
    pub sheen_size: Option<usize>,
    /// Only levels `a..=b` of the sheen chain are filtered (`None`: all).
    pub sheen_filtered: Option<[usize; 2]>,
    /// Sample-count preset.
    pub quality: Quality,
    /// Explicit samples per specular level (overrides `quality`; level 0 ignores it).
    pub samples: Option<Vec<u32>>,
    /// Filtered importance sampling: each sample reads the source mip matching its solid
    /// angle (off: every sample reads the finest level, plain importance sampling).
    pub filtered: bool,
    /// Added to every sample's source mip level.
    pub lod_bias: f32,
    /// The point set of the specular samples.
    pub sequence: Sequence,
    /// A different random shift of the point set for every texel.
    pub per_texel_rotation: bool,
    /// Sample wide GGX lobes on a node grid coarser than the level and interpolate (see
    /// `products::specular::node_grid`); off: every texel is sampled.
    pub node_grid: bool,
    /// Target relative RMSE per specular level: each level raises its samples (from the
    /// preset's count) until its error estimate is at most this.
    pub max_error: Option<f64>,
    /// A source pixel is integrated exactly when its luminance exceeds this many times the
    /// mean (0 disables the bright set).
    pub bright_factor: f64,
    /// Face width of the irradiance cube.
    pub irradiance_size: usize,
    /// Face width of the dim-chain level the irradiance convolution sums over.
    pub irradiance_source_size: usize,
    /// LUT width and height.
    pub lut_size: usize,
    /// Samples per LUT texel of the sampled estimator (`None`: the deterministic quadrature,
    /// the default; see `products::lut::Quadrature`).
    pub lut_samples: Option<u32>,
    /// The LUT's geometry term.
    pub geometry: GeometryTerm,
    /// NaN/Inf input policy.
    pub nonfinite: NonFinitePolicy,
    /// How the input image is laid out (`--input-layout`; auto: from its content and shape).
    pub input_layout: crate::input::InputLayout,
    /// Every input value is scaled by `2^exposure_ev` before anything else (`--exposure`).
    pub exposure_ev: f64,
    /// Yaw of the environment about +Y in degrees (right-hand rule), applied before anything
    /// else (`--rotate`; see `iblbake::input::rotate`).
    pub rotate_deg: f64,
    /// What to do with the environment's sun (`--extract-sun`, `--keep-sun`).
    pub sun: SunMode,
    /// The sun's direction, when the user gives it (`--sun-direction`): the bright region
    /// nearest to it is the sun.
    pub sun_direction: Option<[f64; 3]>,
    /// Turn the environment about +Y so its sun's azimuth is this direction's (a scene's
    /// directional light, `bake --scene --align-sun`); the turn replaces `rotate_deg`.
    pub align_sun_to: Option<[f64; 3]>,
    /// Also write lat-long EXR views (at the input's resolution) of the skybox's level 0 and
    /// of every specular level (EXR output only).
    pub latlong: bool,
    /// The scene plan these options were made from (`iblbake bake --scene`), as bake.json
    /// records it.
    pub scene_plan: Option<serde_json::Value>,
    /// Worker threads (`None`: all cores). The output does not depend on it.
    #[serde(skip)]
    pub threads: Option<usize>,
}

fn ser_products<S: serde::Serializer>(p: &Products, s: S) -> std::result::Result<S::Ok, S::Error> {
    use serde::Serialize;
    p.names().serialize(s)
}

impl Default for Options {
    fn default() -> Self {
        Options {
            products: Products::ALL,
            format: OutputFormat::Ktx2,
            layout: crate::ExrLayout::Strip,
            profile: Profile::Default,
            precision: Precision::Half,
            zstd: None,
            name: None,
            size: 256,
            source_size: None,
            specular_levels: 0,
            specular_size: None,
            specular_filtered: None,
            sheen_size: None,
            sheen_filtered: None,
            quality: Quality::Default,
            samples: None,
            filtered: true,
            lod_bias: 0.0,
            sequence: Sequence::Hammersley,
            per_texel_rotation: false,
            node_grid: true,
            max_error: None,
            bright_factor: bright::DEFAULT_FACTOR,
            irradiance_size: 32,
            irradiance_source_size: irradiance::SOURCE_SIZE,
            lut_size: 128,
            lut_samples: None,
            geometry: GeometryTerm::SmithGgxCorrelated,
            nonfinite: NonFinitePolicy::Refuse,
            input_layout: crate::input::InputLayout::Auto,
            exposure_ev: 0.0,
            rotate_deg: 0.0,
            sun: SunMode::Off,
            sun_direction: None,
            align_sun_to: None,
            latlong: false,
            scene_plan: None,
            threads: None,
        }
    }
}

/// Default samples per texel of a specular level `size` wide: fewer where there are many
/// texels, more where the lobe is wide and the level small.
pub fn default_samples(size: usize, quality: Quality) -> u32 {
    let base = match size {
        s if s >= 128 => 384,
        64 => 512,
        32 => 1024,
        _ => 2048,
    };
    match quality {
        Quality::Draft => base / 4,
        Quality::Default | Quality::Reference => base,
        Quality::High => base * 4,
    }
}

impl Options {
    /// Checks ranges; the error says which option and why.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::Option(m));
        if self.size == 0 || self.size > 8192 {
            return bad(format!("--size {} is outside 1..=8192", self.size));
        }
        if let Some(s) = self.source_size {
            if s < self.size || s > 8192 || s % self.size != 0 || !(s / self.size).is_power_of_two()
            {
                return bad(format!(
                    "--source-size {s} must be --size ({}) times a power of two, at most 8192",
                    self.size
                ));
            }
        }
        if self.irradiance_size == 0 || self.irradiance_size > 1024 {
            return bad(format!(
                "--irradiance-size {} is outside 1..=1024",
                self.irradiance_size
            ));
        }
        crate::limits::check_lut(
            self.lut_size,
            self.lut_samples,
            ("--lut-size", "--lut-samples"),
        )
        .map_err(Error::Option)?;
        crate::limits::check_threads(self.threads).map_err(Error::Option)?;
        for (name, v) in [("specular", self.specular_size), ("sheen", self.sheen_size)] {
            if let Some(v) = v {
                if v == 0 || v > self.size {
                    return bad(format!(
                        "the {name} chain's size {v} is outside 1..={} (--size)",
                        self.size
                    ));
                }
            }
        }
        let max_levels = self.chain_size().ilog2() as usize + 1;
        if self.specular_levels > max_levels {
            return bad(format!(
                "--levels {} is more than a {}-px face has ({max_levels})",
                self.specular_levels,
                self.chain_size()
            ));
        }
        if let Some(s) = &self.samples {
            if s.len() != self.specular_plan().len() {
                return bad(format!(
                    "--samples lists {} counts but the chain has {} levels",
                    s.len(),
                    self.specular_plan().len()
                ));
            }
            use crate::limits::{MAX_SAMPLES, MIN_SAMPLES};
            for (k, &n) in s.iter().enumerate() {
                // Level 0 copies the skybox and takes no samples.
                if k > 0 && !(MIN_SAMPLES..=MAX_SAMPLES).contains(&n) {
                    return bad(format!(
                        "--samples {n} (level {k}) is outside {MIN_SAMPLES}..={MAX_SAMPLES}: a level's error estimate compares N samples with N/2"
                    ));
                }
            }
        }
        if !self.lod_bias.is_finite() || !self.bright_factor.is_finite() {
            return bad("--lod-bias and --bright-factor must be finite".into());
        }
        if self.layout != crate::ExrLayout::Strip && !self.format.exr() {
            return bad(
                "--layout lays out EXR files, and this bake writes none (--format exr or both)"
                    .into(),
            );
        }
        if !self.exposure_ev.is_finite() || self.exposure_ev.abs() > 64.0 {
            return bad(format!(
                "--exposure {} is outside -64..=64 EV",
                self.exposure_ev
            ));
        }
        if !self.rotate_deg.is_finite() {
            return bad("--rotate must be a finite number of degrees".into());
        }
        if let Some(d) = self.sun_direction {
            let v = glam::DVec3::from_array(d);
            if !v.is_finite() || v.length() < 1e-9 {
                return bad(format!(
                    "--sun-direction {},{},{} is not a direction (three finite numbers, not all 0)",
                    d[0], d[1], d[2]
                ));
            }
            if self.sun == SunMode::Off {
                return bad("--sun-direction names the sun for --extract-sun or --keep-sun; pass one of them".into());
            }
        }
        if let Some(d) = self.align_sun_to {
            if !glam::DVec3::from_array(d).is_finite() || glam::DVec3::from_array(d).length() < 1e-9
            {
                return bad("the direction to align the sun to is not a direction".into());
            }
            if self.rotate_deg != 0.0 {
                return bad(
                    "--align-sun computes the rotation: it replaces --rotate, pass one of them"
                        .into(),
                );
            }
        }
        if let Some(e) = self.max_error {
            if !(crate::limits::MIN_MAX_ERROR..1.0).contains(&e) {
                return bad(format!(
                    "--max-error {e} is outside [{}, 1)",
                    crate::limits::MIN_MAX_ERROR
                ));
            }
        }
        let need = self.memory_estimate();
        crate::limits::check_memory(&format!("a bake at --size {}", self.size), need)
            .map_err(Error::Option)?;
        self.precision.available()?;
        self.profile.check(&self.profile_request())?;
        if let Some(z) = self.zstd {
            if !(1..=22).contains(&z) {
                return bad(format!("--zstd {z} is outside 1..=22"));
            }
            if !cfg!(feature = "zstd") {
                return Err(crate::encode::ktx2::zstd_missing());
            }
            if !self.format.ktx2() {
                return bad("--zstd compresses KTX2 files, and this bake writes none".into());
            }
        }
        if let Some(n) = &self.name {
            if n.is_empty() || n.contains(['/', '\\']) || n.starts_with('.') {
                return bad(format!("--name '{n}' is not a plain file-name prefix"));
            }
        }
        Ok(())
    }

    /// About the most memory the cube products of a bake with these options hold at once,
    /// in bytes (the input's pixels are checked when its header is read): each chain in f32
    /// RGB with its mips, and its encoded bytes beside it; `None` past `u64`.
    pub fn memory_estimate(&self) -> Option<u64> {
        let cube = |n: usize| crate::limits::product(&[6, n as u64, n as u64, 12 * 4 / 3]);
        let p = self.products_to_bake();
        let mut chains = vec![cube(self.size)?];
        if p.contains(Products::SPECULAR) {
            chains.push(cube(self.chain_size())?);
        }
        if p.contains(Products::SHEEN) {
            chains.push(cube(self.sheen_size.unwrap_or(self.size))?);
        }
        let sum = chains.iter().try_fold(0u64, |a, &b| a.checked_add(b))?;
        // The encoded files (at most as large as the floats) and working copies beside them:
        // a 2048-px default draft bake peaks at 1.93 GB against 2.0 GB estimated.
        sum.checked_mul(5).map(|b| b / 2)
    }

    /// These options with the profile `p` and its engine's own texel precision and zstd level.
    pub fn with_profile(mut self, p: Profile) -> Options {
        self.profile = p;
        (self.precision, self.zstd) = p.default_encoding();
        self
    }

    /// The products the bake computes: those asked for, plus SH9 for a Filament or Babylon
    /// specular chain (`<name>_ibl.ktx` and `<name>.env` carry it).
    pub fn products_to_bake(&self) -> Products {
        let carries_sh = matches!(self.profile, Profile::Filament | Profile::Babylon);
        if carries_sh && self.products.contains(Products::SPECULAR) {
            self.products | Products::SH9
        } else {
            self.products
        }
    }

    /// The specular sampling method these options select.
    pub fn method(&self) -> specular::Method {
        specular::Method {
            filtered: self.filtered,
            lod_bias: self.lod_bias,
            sequence: self.sequence,
            per_texel_rotation: self.per_texel_rotation,
            node_grid: self.node_grid,
        }
    }

    /// Whether level `k` of the chain of `lobe` is filtered (not a copy of the skybox).
    pub fn filters_level(&self, lobe: Lobe, k: usize) -> bool {
        let plan = match lobe {
            Lobe::Ggx => self.specular_plan(),
            Lobe::Charlie => self.sheen_plan(),
        };
        plan.get(k)
            .is_some_and(|l| !specular::copies_skybox(lobe, l.roughness, l.samples))
    }

    /// The parts of these options a profile checks.
    pub fn profile_request(&self) -> crate::profile::Request {
        crate::profile::Request {
            format: self.format,
            latlong: self.latlong,
            precision: self.precision,
            zstd: self.zstd,
            scene_plan: self.scene_plan.is_some(),
            products: self.products,
            chain_size: self.chain_size(),
            specular_levels: self.specular_levels,
            smallest_specular: self.specular_plan().last().map(|l| l.size),
            smallest_sheen: self.sheen_plan().last().map(|l| l.size),
        }
    }

    /// Face width of specular level 0.
    pub fn chain_size(&self) -> usize {
        self.specular_size.unwrap_or(self.size)
    }

    /// The specular chain: size, roughness (linear `k / (levels - 1)`) and samples per level
    /// (0 for levels copied from the skybox: level 0, and levels outside `specular_filtered`).
    pub fn specular_plan(&self) -> Vec<specular::LevelPlan> {
        let size = self.chain_size();
        let levels = if self.specular_levels > 0 {
            self.specular_levels
        } else {
            chain_levels_to(size, self.profile.smallest_level())
        };
        self.chain_plan(
            size,
            levels,
            self.specular_filtered,
            1,
            self.samples.as_ref(),
        )
    }

    /// The sheen chain: like the specular chain (down to 8 px, linear roughness), but level 0
    /// is filtered too, since the Charlie lobe at sheen roughness 0 is not a mirror.
    pub fn sheen_plan(&self) -> Vec<specular::LevelPlan> {
        let size = self.sheen_size.unwrap_or(self.chain_size());
        let levels = chain_levels_to(size, self.profile.smallest_level());
        self.chain_plan(size, levels, self.sheen_filtered, 0, None)
    }

    fn chain_plan(
        &self,
        size: usize,
        levels: usize,
        filtered: Option<[usize; 2]>,
        first_filtered: usize,
        explicit: Option<&Vec<u32>>,
    ) -> Vec<specular::LevelPlan> {
        (0..levels)
            .map(|k| {
                let size = (size >> k).max(1);
                let roughness = self.profile.roughness(k, levels);
                let outside = filtered.is_some_and(|[a, b]| k < a || k > b);
                let samples = if k < first_filtered || outside {
                    0
                } else if let Some(s) = explicit.and_then(|s| s.get(k)) {
                    *s
                } else {
                    default_samples(size, self.quality)
                };
                specular::LevelPlan {
                    size,
                    roughness,
                    samples,
                }
            })
            .collect()
    }
}

/// The sheen chain's error target under the default preset (half of it under `high`):
/// the 2 % floor the specular chain meets; each sheen level samples until its estimate is at
/// most half of it ([`specular::TARGET_SAFETY`]).
pub const SHEEN_TARGET: f64 = 0.02;

/// Levels of a chain `size` wide: down to 8 px (or the face size if smaller).
pub fn chain_levels(size: usize) -> usize {
    chain_levels_to(size, 8)
}

/// Levels of a chain `size` wide down to `smallest` px (or the face size if smaller).
pub fn chain_levels_to(size: usize, smallest: usize) -> usize {
    let smallest = smallest.min(size).max(1);
    (size / smallest).ilog2() as usize + 1
}

/// Wall time of each step, in milliseconds. Independent steps run at once (SH9 and the LUT
/// beside the cube's products, the irradiance beside the filtered chains), so their times
/// overlap and need not add up to the bake's.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Timings {
    /// The rotation (`--rotate`, `--align-sun`) and finding and removing the sun.
    pub prepare_ms: f64,
    /// Bright-set selection and the resample onto the cube, with both mip chains.
    pub resample_ms: f64,
    /// The specular chain.
    pub specular_ms: f64,
    /// The sheen chain.
    pub sheen_ms: f64,
    /// The irradiance cube.
    pub irradiance_ms: f64,
    /// The SH9 projection.
    pub sh9_ms: f64,
    /// The BRDF LUT.
    pub lut_ms: f64,
    /// Encoding every file (KTX2/KTX1/EXR, zstd, BC6H, reorienting for a profile).
    pub encode_ms: f64,
    /// The whole in-memory bake, from `prepare` to the last product (the steps above but
    /// `encode_ms`, overlapping where they run at once).
    pub bake_ms: f64,
}

/// Everything a bake computed, before encoding.
pub struct Baked {
    /// The skybox chain (finest first), when asked for or needed.
    pub skybox: Option<Vec<Cube>>,
    /// The specular chain and its plan (with the samples each level used).
    pub specular: Option<(Vec<specular::LevelPlan>, Vec<Cube>)>,
    /// Per specular level: samples and estimated error.
    pub specular_reports: Vec<specular::LevelReport>,
    /// The sheen chain, its plan and per-level reports.
    pub sheen: Option<(
        Vec<specular::LevelPlan>,
        Vec<Cube>,
        Vec<specular::LevelReport>,
    )>,
    /// The irradiance cube.
    pub irradiance: Option<Cube>,
    /// SH9 coefficients.
    pub sh9: Option<sh9::Sh9>,
    /// The BRDF LUT.
    pub lut: Option<lut::Lut>,
    /// The bright set the filters integrated exactly.
    pub bright: Option<BrightSet>,
    /// The sun, when asked for (`Options::sun`), as found before the bake.
    pub sun: Option<Sun>,
    /// Why there is no sun, when one was asked for only if found.
    pub sun_not_found: Option<String>,
    /// The yaw the environment was turned by, in degrees.
    pub rotate_deg: f64,
    /// Whether the skybox was resampled from the input's own cube (else from the lat-long).
    pub skybox_from_cube: bool,
    /// Time per step.
    pub timings: Timings,
}

/// Face size of the resample the filters read: `size`, doubled while a texel of it is larger
/// than a quarter of `finest_sample` (the solid angle of the sharpest importance sample any
/// planned level draws: so every filtered sample reads at least one level above the finest,
/// and never the finest level's own bilinear blur), while the source resolves it (a quarter
/// of its width, the lat-long pixel at the equator) and up to 1024. The skybox is this chain
/// from `size` down, so nothing is made twice.
pub fn source_size(size: usize, source_width: usize, finest_sample: f64) -> usize {
    let texel = |s: usize| 4.0 * std::f64::consts::PI / (6.0 * (s * s) as f64);
    let mut s = size;
    while texel(s) > 0.25 * finest_sample && s < source_width / 4 && s * 2 <= 1024 {
        s *= 2;
    }
    s
}

impl Options {
    /// The relative RMSE every filtered level of the `lobe` chain is held to (its estimate to
    /// half of it): `--max-error`, else the preset's target for GGX, else the sheen chain's
    /// target under `default` and `high`; `None` for fixed work (`--samples`, `draft` sheen)
    /// and under the reference quality.
    pub fn error_target(&self, lobe: Lobe) -> Option<f64> {
        if self.quality == Quality::Reference {
            return None;
        }
        match (self.max_error, lobe) {
            (Some(t), _) => Some(t),
            // The sheen chain's low-roughness levels (a thin ring) need more samples than the
            // GGX counts give: each level's samples rise until its estimate meets the sheen
            // target.
            (None, Lobe::Charlie) => match self.quality {
                Quality::Default => Some(SHEEN_TARGET),
                Quality::High => Some(SHEEN_TARGET / 2.0),
                _ => None,
            },
            (None, Lobe::Ggx) => self.preset_target(),
        }
    }

    /// The preset's error target for the specular chain, when it applies: not under
    /// `--max-error` (which replaces it) nor with `--samples` (fixed work).
    pub fn preset_target(&self) -> Option<f64> {
        if self.max_error.is_some() || self.samples.is_some() {
            None
        } else {
            self.quality.target()
        }
    }

    /// The filtered chains this bake makes (specular, sheen), each with its lobe and plan.
    pub(crate) fn baked_chains(&self) -> Vec<(Lobe, Vec<specular::LevelPlan>)> {
        let p = self.products_to_bake();
        let mut chains = Vec::new();
        if p.contains(Products::SPECULAR) {
            chains.push((Lobe::Ggx, self.specular_plan()));
        }
        if p.contains(Products::SHEEN) {
            chains.push((Lobe::Charlie, self.sheen_plan()));
        }
        chains
    }

    /// Solid angle of the sharpest importance sample the planned chains may draw (at their
    /// lobes' peaks, with the most samples a `--max-error` run reaches in practice: four
    /// times the plan); 0 when a filtered level reads the finest level whatever its sample.
    pub fn finest_sample(&self) -> f64 {
        use std::f64::consts::PI;
        if !self.method().filtered {
            return 0.0;
        }
        let mut finest = f64::INFINITY;
        let chains = self.baked_chains();
        // A preset's raised counts (up to 4x its counts) still read at lod >= 0 (source_size keeps
        // one level in hand); --max-error may go much further.
        let headroom = if self.max_error.is_some() { 4.0 } else { 1.0 };
        for (lobe, plan) in chains {
            for l in plan
                .iter()
                .filter(|l| !specular::copies_skybox(lobe, l.roughness, l.samples))
            {
                let n = headroom * l.samples.max(2) as f64;
                let r = l.roughness as f64;
                // 1 / (n pdf_max): GGX's reflected pdf peaks at 1 / (4 pi alpha^2) (l = n),
                // Charlie's at (m + 1) / (2 pi) (the horizon).
                let omega = match lobe {
                    Lobe::Ggx => {
                        let a = (r * r).max(crate::brdf::ALPHA_MIN);
                        4.0 * PI * a * a / n
                    }
                    Lobe::Charlie => {
                        let m = crate::brdf::charlie_exponent(crate::brdf::charlie_alpha(r));
                        2.0 * PI / (n * (m + 1.0))
                    }
                };
                finest = finest.min(omega);
            }
        }
        finest
    }
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// Runs `f` on a pool of `threads` workers (or the global pool).
pub fn with_threads<T: Send>(threads: Option<usize>, f: impl FnOnce() -> T + Send) -> T {
    match threads {
        Some(n) => match rayon::ThreadPoolBuilder::new().num_threads(n).build() {
            Ok(pool) => pool.install(f),
            Err(_) => f(),
        },
        None => f(),
    }
}

/// The environment a bake works from: the input turned by `Options::rotate_deg` (or by the
/// turn that aligns its sun, `Options::align_sun_to`), with its sun found and removed when
/// asked.
pub struct Prepared {
    /// The environment to bake, when it differs from the input.
    pub env: Option<Environment>,
    /// The sun's description, when one was asked for and found.
    pub sun: Option<Sun>,
    /// Why there is no sun, under [`SunMode::ExtractIfFound`].
    pub sun_not_found: Option<String>,
    /// The yaw applied, in degrees.
    pub rotate_deg: f64,
}

/// Applies `opts`'s rotation and sun handling to `env`. No sun where one was asked for is
/// [`Error::NoSun`], with the reason (except under [`SunMode::ExtractIfFound`]).
pub fn prepare(env: &Environment, opts: &Options) -> Result<Prepared> {
    let no_sun = |reason| Error::NoSun {
        path: std::path::PathBuf::from("the environment"),
        reason,
    };
    let direction = opts.sun_direction.map(glam::DVec3::from_array);
    let rotate_deg = match opts.align_sun_to {
        None => opts.rotate_deg,
        Some(target) => match sun::find::find(env, direction) {
            Ok(found) => sun::aligning_yaw(found.region.centre, glam::DVec3::from_array(target)),
            Err(_) if opts.sun == SunMode::ExtractIfFound => 0.0,
            Err(reason) => return Err(no_sun(reason)),
        },
    };
    let exposed = match exposed(&env.pixels, opts) {
        Ok(pixels) => pixels.map(|pixels| Environment {
            width: env.width,
            height: env.height,
            pixels,
        }),
        Err((i, value)) => {
            return Err(Error::Option(format!(
                "--exposure {} lifts pixel (col {}, row {}) to {value:e}, above {:e}, the most iblbake integrates without overflow",
                opts.exposure_ev,
                i % env.width,
                i / env.width,
                crate::limits::MAX_INPUT_VALUE
            )))
        }
    };
    let rotated =
        crate::input::rotate::yaw(exposed.as_ref().unwrap_or(env), rotate_deg).or(exposed);
    let base = rotated.as_ref().unwrap_or(env);
    // A named direction is in the turned frame when the user turned it (--rotate), in the
    // input's when the turn aligns the sun: then it turns with the environment.
    let direction = match (opts.align_sun_to, direction) {
        (Some(_), Some(d)) => Some(crate::input::rotate::yaw_dir(d, rotate_deg)),
        (_, d) => d,
    };
    match sun::extract(base, opts.sun, direction) {
        Ok(None) => Ok(Prepared {
            env: rotated,
            sun: None,
            sun_not_found: None,
            rotate_deg,
        }),
        Ok(Some((sun, filled))) => Ok(Prepared {
            env: filled.or(rotated),
            sun: Some(sun),
            sun_not_found: None,
            rotate_deg,
        }),
        Err(reason) if opts.sun == SunMode::ExtractIfFound => Ok(Prepared {
            env: rotated,
            sun: None,
            sun_not_found: Some(reason),
            rotate_deg,
        }),
        Err(reason) => Err(no_sun(reason)),
    }
}

/// Bakes the products `opts` asks for from `env` (already validated), after its rotation and
/// sun handling ([`prepare`]).
pub fn bake(env: &Environment, opts: &Options) -> Result<Baked> {
    opts.validate()?;
    with_threads(opts.threads, || bake_in_pool(env, None, opts, None))
}

/// [`bake`] of a loaded input: a cube input's skybox is resampled from its own texels (see
/// [`Baked::skybox_from_cube`]), where [`bake`] has only the lat-long.
pub fn bake_loaded(loaded: &crate::input::Loaded, opts: &Options) -> Result<Baked> {
    opts.validate()?;
    with_threads(opts.threads, || {
        bake_in_pool(&loaded.env, loaded.cube.as_ref(), opts, None)
    })
}

/// [`bake`] on the current pool, with the BRDF LUT already made where `lut` holds it (from
/// [`lut_product`], which needs no environment and so can run while the input is read).
/// `cube` is the input's own cube when it was one (`env` its lat-long): the skybox is then
/// resampled from its texels, unless the bake turns the environment by other than whole
/// quarter turns or removes its sun.
pub(crate) fn bake_in_pool(
    env: &Environment,
    cube: Option<&Cube>,
    opts: &Options,
    lut: Option<MadeLut>,
) -> Result<Baked> {
    let t = Instant::now();
    crate::interrupt::check()?;
    let prepared = prepare(env, opts)?;
    // A turn by whole quarter turns permutes the cube's texels exactly; any other turn, or a
    // removed sun, leaves only the turned or filled lat-long to resample.
    let quarters = prepared.rotate_deg / 90.0;
    let exact = quarters == quarters.round() && !prepared.sun.as_ref().is_some_and(|s| s.removed);
    let cube = match cube.filter(|_| exact) {
        Some(c) => Some(prepared_cube(c, opts, quarters as i64)?),
        None => None,
    };
    let prepare_ms = ms(t);
    crate::interrupt::check()?;
    let mut baked = bake_inner(prepared.env.as_ref().unwrap_or(env), cube, opts, lut)?;
    crate::interrupt::check()?;
    baked.timings.prepare_ms = prepare_ms;
    baked.timings.bake_ms = ms(t);
    baked.sun = prepared.sun;
    baked.sun_not_found = prepared.sun_not_found;
    baked.rotate_deg = prepared.rotate_deg;
    Ok(baked)
}

/// `pixels` scaled by `--exposure` (`None` at 0 EV), or the index of the first value the scale
/// lifts past what iblbake integrates without overflow, with that pixel's largest value.
fn exposed(pixels: &[Rgb], opts: &Options) -> std::result::Result<Option<Vec<Rgb>>, (usize, f32)> {
    if opts.exposure_ev == 0.0 {
        return Ok(None);
    }
    let k = 2f64.powf(opts.exposure_ev) as f32;
    let limit = crate::limits::MAX_INPUT_VALUE;
    let scaled: Vec<Rgb> = pixels.iter().map(|p| p.map(|v| v * k)).collect();
    match scaled
        .iter()
        .position(|p| p.iter().any(|&v| v.is_nan() || v > limit))
    {
        Some(i) => Err((i, scaled[i].iter().fold(0f32, |a, &b| a.max(b)))),
        None => Ok(Some(scaled)),
    }
}

/// The cube input as the bake reads it: scaled by `--exposure` (refused as [`prepare`]
/// refuses the lat-long where that overflows) and turned by `quarters` quarter turns.
fn prepared_cube(c: &Cube, opts: &Options, quarters: i64) -> Result<Cube> {
    let scaled = match exposed(&c.data, opts) {
        Ok(None) => None,
        Ok(Some(data)) => Some(Cube { size: c.size, data }),
        Err((_, value)) => {
            return Err(Error::Option(format!(
                "--exposure {} lifts a texel of the input cube to {value:e}, above {:e}, the most iblbake integrates without overflow",
                opts.exposure_ev,
                crate::limits::MAX_INPUT_VALUE
            )))
        }
    };
    let turned = |c: &Cube| crate::input::rotate::yaw_cube(c, quarters);
    Ok(match scaled {
        Some(s) if quarters.rem_euclid(4) == 0 => s,
        Some(s) => turned(&s),
        None => turned(c),
    })
}

fn bake_inner(
    env: &Environment,
    cube: Option<Cube>,
    opts: &Options,
    lut: Option<MadeLut>,
) -> Result<Baked> {
    let mut baked = bake_fast(env, cube, opts, lut)?;
    if opts.quality == Quality::Reference {
        crate::interrupt::check()?;
        reference_products(env, opts, &mut baked);
    }
    Ok(baked)
}

/// Fills the approximated products of `baked` with brute-force references: every specular
/// level above r = 0, the irradiance cube, the LUT by tensor quadrature. The skybox (the
/// resample itself), level 0 and SH9 (already an exact projection) stay.
fn reference_products(env: &Environment, opts: &Options, baked: &mut Baked) {
    use crate::reference;
    let cells = reference::Cells::new(env);
    if let Some((plan, chain)) = baked.specular.as_mut() {
        let t = Instant::now();
        for (k, (l, c)) in plan.iter_mut().zip(chain.iter_mut()).enumerate() {
            if opts.filters_level(Lobe::Ggx, k) && !crate::interrupt::requested() {
                let r = l.roughness as f64;
                *c = reference::cube_of(l.size, |d| cells.specular_at(d, r));
                l.samples = 0;
                baked.specular_reports[k] = specular::LevelReport {
                    samples: 0,
                    grid: 0,
                    estimated_rel_rmse: 0.0,
                };
            }
        }
        baked.timings.specular_ms += ms(t);
    }
    if let Some((plan, chain, reports)) = baked.sheen.as_mut() {
        let t = Instant::now();
        for (k, (l, c)) in plan.iter_mut().zip(chain.iter_mut()).enumerate() {
            if !opts.filters_level(Lobe::Charlie, k) || crate::interrupt::requested() {
                continue;
            }
            let r = l.roughness as f64;
            *c = reference::cube_of(l.size, |d| cells.sheen_at(d, r));
            l.samples = 0;
            reports[k] = specular::LevelReport {
                samples: 0,
                grid: 0,
                estimated_rel_rmse: 0.0,
            };
        }
        baked.timings.sheen_ms += ms(t);
    }
    if opts.products.contains(Products::IRRADIANCE) {
        let t = Instant::now();
        baked.irradiance = Some(reference::cube_of(opts.irradiance_size, |d| {
            cells.irradiance_at(d)
        }));
        baked.timings.irradiance_ms = ms(t);
    }
    if opts.products.contains(Products::BRDF_LUT) {
        let t = Instant::now();
        let mut l = reference::lut(opts.lut_size, opts.lut_size, opts.geometry, 256);
        if opts.products.contains(Products::SHEEN) {
            l.sheen = Some(reference::sheen_albedo(opts.lut_size, opts.lut_size, 256));
        }
        baked.lut = Some(l);
        baked.timings.lut_ms = ms(t);
    }
}

/// Filters every level of a chain with `lobe`: as planned, or to `--max-error`, or (under the
/// reference quality, which fills the levels afterwards) only copies of the skybox's sizes.
fn filter_chain(
    lobe: Lobe,
    plan: Vec<specular::LevelPlan>,
    src: &specular::Sources,
    opts: &Options,
) -> (
    Vec<specular::LevelPlan>,
    Vec<Cube>,
    Vec<specular::LevelReport>,
) {
    let method = opts.method();
    // Under --max-error a level starts from a quarter of its planned count.
    let divide = if opts.max_error.is_some() { 4 } else { 1 };
    let target = opts.error_target(lobe).map(|t| (t, divide));
    let levels: Vec<(Cube, specular::LevelReport)> = match target {
        _ if opts.quality == Quality::Reference => plan
            .iter()
            .map(|l| {
                let copy = specular::LevelPlan {
                    samples: 0,
                    ..l.clone()
                };
                specular::prefilter(lobe, std::slice::from_ref(&copy), src, &method).remove(0)
            })
            .collect(),
        None => specular::prefilter(lobe, &plan, src, &method),
        Some((target, divide)) => plan
            .iter()
            .enumerate()
            .map(|(k, l)| {
                let start = (l.samples / divide).max(16);
                specular::filter_level_to_target(
                    lobe,
                    l,
                    src,
                    &method,
                    k as u64,
                    target,
                    (start, 1 << 16),
                    specular::default_grid(lobe, l.size, l.roughness, &method),
                )
            })
            .collect(),
    };
    let mut plan = plan;
    for (p, (_, r)) in plan.iter_mut().zip(&levels) {
        p.samples = r.samples;
    }
    let (chain, reports) = levels.into_iter().unzip();
    (plan, chain, reports)
}

fn bake_fast(
    env: &Environment,
    cube: Option<Cube>,
    opts: &Options,
    lut: Option<MadeLut>,
) -> Result<Baked> {
    let p = opts.products_to_bake();
    let skybox_from_cube = cube.is_some();
    // SH9 and the LUT need neither the cube nor each other: they run beside the cube's
    // products, which keeps both cores busy through the serial parts of either.
    let (cubes, ((sh, sh9_ms), (lut_out, lut_ms))) = rayon::join(
        || cube_products(env, cube, opts, p),
        || {
            let t = Instant::now();
            let sh = p.contains(Products::SH9).then(|| sh9::project(env));
            let sh9_ms = if sh.is_some() { ms(t) } else { 0.0 };
            ((sh, sh9_ms), lut.unwrap_or_else(|| lut_product(opts)))
        },
    );
    let CubeProducts {
        bright,
        skybox,
        specular,
        specular_reports,
        sheen,
        irradiance: irr,
        mut timings,
    } = cubes;
    timings.sh9_ms = sh9_ms;
    timings.lut_ms = lut_ms;

    Ok(Baked {
        skybox: if p.contains(Products::SKYBOX) {
            skybox.map(|chain| {
                chain
                    .into_iter()
                    .skip_while(|c| c.size > opts.size)
                    .collect()
            })
        } else {
            None
        },
        specular,
        specular_reports,
        sheen,
        irradiance: irr,
        sh9: sh,
        lut: lut_out,
        bright,
        sun: None,
        sun_not_found: None,
        rotate_deg: 0.0,
        skybox_from_cube,
        timings,
    })
}

/// What the cube's products made: the bright set, the skybox chain, the filtered chains and
/// the irradiance cube, with their timings.
struct CubeProducts {
    bright: Option<BrightSet>,
    skybox: Option<Vec<Cube>>,
    specular: Option<(Vec<specular::LevelPlan>, Vec<Cube>)>,
    specular_reports: Vec<specular::LevelReport>,
    sheen: Option<(
        Vec<specular::LevelPlan>,
        Vec<Cube>,
        Vec<specular::LevelReport>,
    )>,
    irradiance: Option<Cube>,
    timings: Timings,
}

/// The resample and everything that reads it: the filtered chains beside the irradiance.
/// The skybox chain comes from `cube` when there is one (the input's own texels, exactly
/// overlapped), else from `env`; the dim chain the filters read always comes from `env`,
/// whose bright set they add exactly.
fn cube_products(
    env: &Environment,
    cube: Option<Cube>,
    opts: &Options,
    p: Products,
) -> CubeProducts {
    let mut timings = Timings::default();
    let needs_cube = p.contains(Products::SKYBOX)
        || p.contains(Products::SPECULAR)
        || p.contains(Products::SHEEN)
        || p.contains(Products::IRRADIANCE);
    let t = Instant::now();
    let (bright, skybox, dim) = if needs_cube {
        let bright = if opts.bright_factor > 0.0 {
            BrightSet::select(env, opts.bright_factor, bright::DEFAULT_MAX)
        } else {
            BrightSet::none(env)
        };
        let src_size = opts.source_size.unwrap_or_else(|| {
            let s = source_size(opts.size, env.width, opts.finest_sample());
            // `high` resamples one step finer still, which lowers the resample's own floor.
            if opts.quality == Quality::High {
                2 * s
            } else {
                s
            }
        });
        let size = src_size.max(opts.size);
        let r = skybox::resample(env, &bright, size);
        let sky = match cube {
            Some(c) if c.size == size => c,
            Some(c) => c.resampled(size),
            None => r.skybox,
        };
        // Only the filters read the chain without the bright set.
        let filters = p.contains(Products::SPECULAR)
            || p.contains(Products::SHEEN)
            || p.contains(Products::IRRADIANCE);
        // Without the skybox product its chain is read only by the levels that copy it.
        let copied = if p.contains(Products::SKYBOX) {
            Some(1)
        } else {
            opts.baked_chains()
                .into_iter()
                .flat_map(|(lobe, plan)| {
                    plan.into_iter()
                        .filter(move |l| specular::copies_skybox(lobe, l.roughness, l.samples))
                        .map(|l| l.size)
                })
                .min()
        };
        let (skybox_chain, dim_chain) = rayon::join(
            || sky.mip_chain_to(copied.unwrap_or(usize::MAX)),
            || filters.then(|| r.dim.mip_chain()),
        );
        (Some(bright), Some(skybox_chain), dim_chain)
    } else {
        (None, None, None)
    };
    timings.resample_ms = ms(t);

    // Under the reference quality the irradiance comes from quadrature alone.
    let irradiance = || {
        (p.contains(Products::IRRADIANCE) && opts.quality != Quality::Reference).then(|| {
            let t = Instant::now();
            let c = irradiance::convolve(
                opts.irradiance_size,
                opts.irradiance_source_size,
                dim.as_ref().expect("cube made"),
                bright.as_ref().expect("cube made"),
            );
            (c, ms(t))
        })
    };
    let (mut specular, mut specular_reports, mut sheen) = (None, Vec::new(), None);
    let filtered = || {
        if p.contains(Products::SPECULAR) || p.contains(Products::SHEEN) {
            let (sky, dim, bright) = (
                skybox.as_ref().expect("cube made"),
                dim.as_ref().expect("cube made"),
                bright.as_ref().expect("cube made"),
            );
            let lookup = SeamlessChain::new(dim);
            let src = specular::Sources {
                skybox: sky,
                dim: &lookup,
                bright,
                source: (env.width, env.height),
            };
            if p.contains(Products::SPECULAR) {
                let t = Instant::now();
                let (plan, chain, reports) =
                    filter_chain(Lobe::Ggx, opts.specular_plan(), &src, opts);
                (specular, specular_reports) = (Some((plan, chain)), reports);
                timings.specular_ms = ms(t);
            }
            if p.contains(Products::SHEEN) {
                let t = Instant::now();
                sheen = Some(filter_chain(Lobe::Charlie, opts.sheen_plan(), &src, opts));
                timings.sheen_ms = ms(t);
            }
        }
    };
    let ((), irr) = rayon::join(filtered, irradiance);
    let irradiance = irr.map(|(c, t)| {
        timings.irradiance_ms = t;
        c
    });
    CubeProducts {
        bright,
        skybox,
        specular,
        specular_reports,
        sheen,
        irradiance,
        timings,
    }
}

/// The BRDF LUT a bake asks for (if any), with its time in milliseconds.
pub(crate) type MadeLut = (Option<lut::Lut>, f64);

/// The BRDF LUT `opts` asks for, with its time in milliseconds. It needs no environment.
pub(crate) fn lut_product(opts: &Options) -> MadeLut {
    let p = opts.products_to_bake();
    // Under the reference quality the LUT comes from quadrature alone.
    let t = Instant::now();
    let lut = (p.contains(Products::BRDF_LUT) && opts.quality != Quality::Reference).then(|| {
        let mut l = match opts.lut_samples {
            None => lut::bake_quadrature(opts.lut_size, opts.lut_size, opts.geometry),
            Some(n) => lut::bake(opts.lut_size, opts.lut_size, n, opts.geometry),
        };
        if p.contains(Products::SHEEN) {
            l.sheen = Some(lut::sheen_albedo(
                opts.lut_size,
                opts.lut_size,
                opts.lut_samples.unwrap_or(lut::SHEEN_SAMPLES),
            ));
        }
        l
    });
    let lut_ms = if lut.is_some() { ms(t) } else { 0.0 };
    (lut, lut_ms)
}
