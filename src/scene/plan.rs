//! Scene-driven bake plans: which products a glTF scene's materials call for, at which
//! sizes and over which roughness ranges, each with the material and property that asked.
//!
//! The rules (docs/plans.md restates them with their reasons):
//! - unlit materials need nothing; the environment as a background needs the skybox;
//! - a lit material with a GGX lobe (metallic > 0, or a dielectric whose
//!   `KHR_materials_specular` strength is not 0) needs the specular chain over its roughness
//!   range (factor x texture G); clearcoat adds its roughness range; transmission adds the
//!   refraction roughness `r * clamp(2 ior - 2, 0, 1)` (the glTF Sample Viewer's rule);
//! - the chain keeps the linear mapping `r_k = k / (L - 1)` down to 8 px; its base size is
//!   the smallest power of two at which every level a lookup in the range reads is as well
//!   resolved as the default chain resolves its sharpest filtered level (lobe width, the
//!   interquartile range of the lobe's angle, over the centre texel's angle); levels outside
//!   the range are copies of the skybox, not filtered;
//! - a diffuse lobe ((1 - metallic)(1 - transmission) > 0) needs irradiance and SH9;
//! - sheen needs the Charlie chain over the sheen roughness range and the LUT's sheen channel;
//! - the LUT is needed by any GGX lobe or sheen;
//! - when every GGX lobe is a dielectric's at roughness >= [`diffuse_only_roughness`] and
//!   there is no clearcoat or transmission, the specular lookups read the irradiance cube
//!   (at r = 1 the GGX kernel with n = v is exactly the cosine lobe), so no chain is baked;
//! - a scene with a `KHR_lights_punctual` directional light lights itself with a (usually
//!   shadowed) sun: the environment's sun is extracted, else it would light the scene twice,
//!   once unshadowed from the IBL; without one, the sun stays in the IBL. With the
//!   environment known, the plan gives the angle between the light and the environment's
//!   sun and the yaw that lines their azimuths up (`--align-sun` applies it).

use crate::bake::{chain_levels, Options};
use crate::brdf::{self, Lobe};
use crate::scene::{Material, Scene, Span};
use crate::Products;
use serde::Serialize;

/// Largest total-variation distance between the GGX kernel (n = v) and the cosine lobe at
/// which the specular term may be read from the irradiance cube.
pub const DIFFUSE_ONLY_TV: f64 = 0.05;

/// What the plan is made for.
#[derive(Clone, Copy, Debug)]
pub struct Settings {
    /// The environment is seen as the background (the skybox at display size is needed).
    pub background: bool,
    /// Display face size: the skybox's, and the largest chain base.
    pub size: usize,
    /// Irradiance face size (reported; the plan does not change it).
    pub irradiance_size: usize,
    /// LUT width and height (reported; the plan does not change it).
    pub lut_size: usize,
    /// Turn the environment so its sun lines up with the scene's directional light.
    pub align_sun: bool,
}

impl Settings {
    /// The settings a bake with `opts` plans under.
    pub fn of(opts: &Options, background: bool) -> Self {
        Settings {
            background,
            size: opts.size,
            irradiance_size: opts.irradiance_size,
            lut_size: opts.lut_size,
            align_sun: false,
        }
    }
}

impl Default for Settings {
    fn default() -> Self {
        Settings::of(&Options::default(), false)
    }
}

/// Why a product is in the plan.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Reason {
    /// The product (`specular`, `sheen`, `irradiance`, `sh9`, `brdf_lut`, `skybox`).
    pub product: &'static str,
    /// The material, as [`Material::label`] names it (or `scene` for the background flag).
    pub material: String,
    /// The glTF property.
    pub property: String,
    /// The value or range and what it asks for.
    pub detail: String,
}

/// A prefiltered chain as planned.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ChainPlan {
    /// Face width of level 0.
    pub size: usize,
    /// Number of levels (down to 8 px).
    pub levels: usize,
    /// Roughness of every level, `k / (levels - 1)`.
    pub level_roughness: Vec<f32>,
    /// The roughness range the scene uses.
    pub roughness: [f32; 2],
    /// Levels a lookup in that range reads: only these are filtered.
    pub filtered: [usize; 2],
    /// The resolution rule's numbers: lobe width / texel angle of the sharpest filtered level
    /// (the default chain's sharpest level sets the bound).
    pub resolution: f64,
    /// The bound it had to reach.
    pub resolution_bound: f64,
}

/// A bake plan for one scene.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Plan {
    /// The scene file.
    pub scene: String,
    /// Whether the environment is seen as the background.
    pub background: bool,
    /// Materials the scene uses, and how many are lit.
    pub materials: usize,
    /// Lit materials (not `KHR_materials_unlit`).
    pub lit_materials: usize,
    /// The products to bake, by name.
    pub products: Vec<&'static str>,
    /// Skybox face size, when baked.
    pub skybox_size: Option<usize>,
    /// The GGX chain, when baked.
    pub specular: Option<ChainPlan>,
    /// Set when specular lookups read the irradiance cube instead of a chain.
    pub specular_from_irradiance: bool,
    /// The Charlie chain, when baked.
    pub sheen: Option<ChainPlan>,
    /// The LUT's channels, when baked.
    pub lut_channels: Vec<&'static str>,
    /// Irradiance face size and LUT size, as the bake will use them.
    pub irradiance_size: usize,
    /// LUT width and height.
    pub lut_size: usize,
    /// Why each product is there (one line a material and property).
    pub reasons: Vec<Reason>,
    /// Properties present that need nothing beyond the plan, and why.
    pub notes: Vec<String>,
    /// Textures that could not be read, extensions not interpreted.
    pub warnings: Vec<String>,
    /// What the scene's lights ask of the environment's sun.
    pub sun: SunPlan,
}

/// What a scene's lights ask of the environment's sun.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SunPlan {
    /// Whether the sun is extracted (the scene has a directional light).
    pub extract: bool,
    /// Why, in one line.
    pub reason: String,
    /// The scene's directional light the sun is compared with (the first placed).
    pub light: Option<crate::scene::lights::Light>,
    /// The environment's sun against that light, when the environment is known.
    pub environment: Option<SunAlignment>,
    /// Whether the bake turns the environment by `environment.rotate_deg`.
    pub align: bool,
}

/// The environment's sun against the scene's light.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SunAlignment {
    /// The environment's file.
    pub path: String,
    /// Its sun's direction (`None`: it has none, and `reason` says why).
    pub sun_direction: Option<[f64; 3]>,
    /// Why there is no sun.
    pub reason: Option<String>,
    /// Angle between the light's direction and the sun's, in degrees.
    pub angle_deg: Option<f64>,
    /// The `--rotate` value that lines their azimuths up.
    pub rotate_deg: Option<f64>,
    /// The angle left after that turn (their elevations differ by it).
    pub angle_after_deg: Option<f64>,
}

impl SunPlan {
    /// The sun plan for a scene's `lights`.
    pub fn of(lights: &[crate::scene::lights::Light], align: bool) -> Self {
        let light = lights
            .iter()
            .find(|l| l.kind == "directional" && l.towards_light.is_some())
            .cloned();
        let reason = match &light {
            Some(l) => format!(
                "the scene lights itself with directional light '{}' (node {}): the environment's sun is extracted so it does not light the scene twice, once unshadowed from the IBL",
                l.name, l.node
            ),
            None => "the scene has no directional light: the sun stays in the IBL".into(),
        };
        SunPlan {
            extract: light.is_some(),
            reason,
            align: align && light.is_some(),
            light,
            environment: None,
        }
    }

    /// Compares the light with the sun of `env` (read from `path`).
    pub fn with_environment(&mut self, path: &str, env: &crate::Environment) {
        let Some(light) = self.light.as_ref().and_then(|l| l.towards_light) else {
            return;
        };
        let l = glam::DVec3::from_array(light);
        let angle = |a: glam::DVec3, b: glam::DVec3| a.dot(b).clamp(-1.0, 1.0).acos().to_degrees();
        self.environment = Some(match crate::sun::find::find(env, None) {
            Ok(found) => {
                let s = found.region.centre;
                let yaw = crate::sun::aligning_yaw(s, l);
                let turned = crate::input::rotate::yaw_dir(s, yaw);
                SunAlignment {
                    path: path.into(),
                    sun_direction: Some(s.to_array()),
                    reason: None,
                    angle_deg: Some(angle(s, l)),
                    rotate_deg: Some(yaw),
                    angle_after_deg: Some(angle(turned, l)),
                }
            }
            Err(reason) => SunAlignment {
                path: path.into(),
                sun_direction: None,
                reason: Some(reason),
                angle_deg: None,
                rotate_deg: None,
                angle_after_deg: None,
            },
        });
    }
}

/// Angle (radians) spanned by the centre texel of a face `size` wide.
pub fn texel_angle(size: usize) -> f64 {
    2.0 * (1.0 / size as f64).atan()
}

/// The normalised kernel of `lobe` (n = v) at roughness `r` as a function of `c = n.l`.
fn kernel(lobe: Lobe, r: f64) -> impl Fn(f64) -> f64 {
    let alpha = match lobe {
        Lobe::Ggx => (r * r).max(brdf::ALPHA_MIN),
        Lobe::Charlie => brdf::charlie_alpha(r),
    };
    // Only GGX needs its normaliser computed; the Charlie kernel comes normalised.
    let shape = match lobe {
        Lobe::Ggx => brdf::specular_kernel_norm(alpha) as f32,
        Lobe::Charlie => brdf::charlie_exponent(alpha) as f32,
    };
    move |c: f64| match lobe {
        Lobe::Ggx => (brdf::specular_kernel(c as f32, alpha as f32) / shape) as f64,
        Lobe::Charlie => brdf::charlie_kernel(c as f32, shape) as f64,
    }
}

/// Quantiles of `c = n.l` under `kernel` (per unit `c`, which is the measure `sinθ dθ`), on a
/// grid dense at both ends.
fn c_quantiles(k: impl Fn(f64) -> f64, qs: &[f64]) -> Vec<f64> {
    let n = 40_000;
    let cs: Vec<f64> = (0..=n)
        .map(|i| 0.5 * (1.0 - (std::f64::consts::PI * i as f64 / n as f64).cos()))
        .collect();
    let mut cum = vec![0.0; n + 1];
    for i in 1..=n {
        cum[i] = cum[i - 1] + 0.5 * (k(cs[i]) + k(cs[i - 1])) * (cs[i] - cs[i - 1]);
    }
    let total = cum[n].max(1e-300);
    qs.iter()
        .map(|q| {
            let i = cum.partition_point(|&x| x < q * total).clamp(1, n);
            let (a, b) = (cum[i - 1], cum[i]);
            let t = if b > a {
                (q * total - a) / (b - a)
            } else {
                0.0
            };
            cs[i - 1] + t * (cs[i] - cs[i - 1])
        })
        .collect()
}

/// A lobe's angular width at roughness `r`: the interquartile range of the angle between
/// `l` and `n = v`, in radians.
pub fn lobe_width(lobe: Lobe, r: f64) -> f64 {
    let q = c_quantiles(kernel(lobe, r), &[0.25, 0.75]);
    (q[0].clamp(-1.0, 1.0).acos() - q[1].clamp(-1.0, 1.0).acos()).abs()
}

/// Total-variation distance between the GGX kernel at `r` and the cosine lobe `c / π`.
pub fn ggx_cosine_distance(r: f64) -> f64 {
    let k = kernel(Lobe::Ggx, r);
    let n = 20_000;
    let mut s = 0.0;
    for i in 0..n {
        let c = (i as f64 + 0.5) / n as f64;
        s += (k(c) - c / std::f64::consts::PI).abs();
    }
    0.5 * 2.0 * std::f64::consts::PI * s / n as f64
}

/// The smallest roughness from which the GGX kernel is within [`DIFFUSE_ONLY_TV`] of the
/// cosine lobe (bisection; about 0.9).
pub fn diffuse_only_roughness() -> f64 {
    let (mut lo, mut hi) = (0.5, 1.0);
    for _ in 0..24 {
        let mid = 0.5 * (lo + hi);
        if ggx_cosine_distance(mid) <= DIFFUSE_ONLY_TV {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

/// How well a level `size` wide resolves `lobe` at roughness `r`: lobe width over texel angle.
pub fn resolution(lobe: Lobe, r: f64, size: usize) -> f64 {
    lobe_width(lobe, r) / texel_angle(size)
}

/// The default chain's worst resolution over its filtered levels (the bound plans keep).
pub fn default_resolution(size: usize) -> f64 {
    let levels = chain_levels(size);
    (1..levels)
        .map(|k| {
            let r = k as f64 / (levels - 1) as f64;
            resolution(Lobe::Ggx, r, (size >> k).max(1))
        })
        .fold(f64::INFINITY, f64::min)
}

/// The chain `n` wide for `range` (levels down to 8 px), with the worst resolution over the
/// levels lookups in `range` read; a GGX mirror level counts as resolved only at `max_size`.
pub fn shape_at(lobe: Lobe, range: Span, n: usize, max_size: usize, bound: f64) -> ChainPlan {
    let levels = chain_levels(n);
    let last = levels - 1;
    let (lo, hi) = if last == 0 {
        (0, 0)
    } else {
        (
            ((range.min as f64 * last as f64).floor() as usize).min(last),
            ((range.max as f64 * last as f64).ceil() as usize).min(last),
        )
    };
    let worst = (lo..=hi)
        .map(|k| {
            let r = if last == 0 {
                0.0
            } else {
                k as f64 / last as f64
            };
            if lobe == Lobe::Ggx && r == 0.0 {
                // The mirror level is the environment itself: only the display size will do.
                if n == max_size {
                    f64::INFINITY
                } else {
                    0.0
                }
            } else {
                resolution(lobe, r, (n >> k).max(1))
            }
        })
        .fold(f64::INFINITY, f64::min);
    ChainPlan {
        size: n,
        levels,
        level_roughness: (0..levels)
            .map(|k| crate::products::specular::linear_roughness(k, levels))
            .collect(),
        roughness: [range.min, range.max],
        filtered: [lo, hi],
        resolution: worst,
        resolution_bound: bound,
    }
}

/// The smallest chain (base a power-of-two fraction of `max_size`, at least 8 px) whose
/// levels that lookups in `range` read all reach `bound`; `max_size` when none does.
pub fn shape_chain(lobe: Lobe, range: Span, max_size: usize, bound: f64) -> ChainPlan {
    let mut sizes = vec![max_size];
    while *sizes.last().expect("non-empty") / 2 >= 8 {
        sizes.push(sizes.last().expect("non-empty") / 2);
    }
    sizes.reverse();
    sizes
        .iter()
        .map(|&n| shape_at(lobe, range, n, max_size, bound))
        .find(|c| c.resolution >= bound)
        .unwrap_or_else(|| shape_at(lobe, range, max_size, max_size, bound))
}

fn union(a: Option<Span>, b: Span) -> Option<Span> {
    Some(match a {
        None => b,
        Some(a) => Span {
            min: a.min.min(b.min),
            max: a.max.max(b.max),
        },
    })
}

fn fmt_span(s: Span) -> String {
    let r = |x: f32| (x * 1000.0).round() / 1000.0;
    if s.min == s.max {
        format!("{}", r(s.min))
    } else {
        format!("{}..{}", r(s.min), r(s.max))
    }
}

/// What one material asks of the lighting, folded into a plan under construction.
#[derive(Default)]
struct Needs {
    ggx: Option<Span>,
    sheen: Option<Span>,
    diffuse: bool,
    lut: bool,
    /// Every GGX lobe is a dielectric's (metallic 0) without clearcoat or transmission.
    only_dielectric_base: bool,
    reasons: Vec<Reason>,
    notes: Vec<String>,
    warnings: Vec<String>,
}

impl Needs {
    fn reason(&mut self, product: &'static str, m: &Material, property: &str, detail: String) {
        self.reasons.push(Reason {
            product,
            material: m.label(),
            property: property.into(),
            detail,
        });
    }

    fn add(&mut self, m: &Material) {
        let who = m.label();
        if m.unlit {
            self.notes.push(format!(
                "{who}: KHR_materials_unlit: shaded without lighting, needs nothing"
            ));
            return;
        }
        // GGX base lobe: metals always; dielectrics unless KHR_materials_specular zeroes it.
        let dielectric_specular = m.specular.as_ref().is_none_or(|s| !s.span.is_zero());
        if m.metallic.span.max > 0.0 || dielectric_specular {
            self.ggx = union(self.ggx, m.roughness.span);
            self.lut = true;
            self.reason(
                "specular",
                m,
                "pbrMetallicRoughness.roughness",
                format!("{} ({})", fmt_span(m.roughness.span), m.roughness.source),
            );
            if m.metallic.span.max > 0.0 {
                self.only_dielectric_base = false;
            }
        } else {
            self.notes.push(format!(
                "{who}: metallic 0 and KHR_materials_specular strength 0: no GGX lobe"
            ));
        }
        if let Some(s) = &m.specular {
            if !s.span.is_zero() {
                self.notes.push(format!(
                    "{who}: KHR_materials_specular ({}): scales F0 and F90 of the dielectric lobe, which the LUT's A and B carry: nothing more",
                    s.source
                ));
            }
        }
        if m.ior != 1.5 {
            self.notes.push(format!(
                "{who}: KHR_materials_ior {}: sets the dielectric F0 = ((ior - 1)/(ior + 1))^2 = {:.4}, applied through the LUT's A and B{}",
                m.ior,
                ((m.ior - 1.0) / (m.ior + 1.0)).powi(2),
                if m.transmission.is_some() { ", and scales the refraction roughness" } else { ": nothing more" }
            ));
        }
        if let Some(c) = &m.clearcoat {
            self.ggx = union(self.ggx, c.roughness.span);
            self.lut = true;
            self.only_dielectric_base = false;
            self.reason(
                "specular",
                m,
                "KHR_materials_clearcoat.clearcoatRoughness",
                format!(
                    "{} ({}); clearcoat {}",
                    fmt_span(c.roughness.span),
                    c.roughness.source,
                    fmt_span(c.strength.span)
                ),
            );
        }
        let transmission = m.transmission.as_ref().map_or(Span::at(0.0), |t| t.span);
        if let Some(t) = &m.transmission {
            let scale = (2.0 * m.ior - 2.0).clamp(0.0, 1.0);
            let refr = Span {
                min: m.roughness.span.min * scale,
                max: m.roughness.span.max * scale,
            };
            self.ggx = union(self.ggx, refr);
            self.lut = true;
            self.only_dielectric_base = false;
            self.reason(
                "specular",
                m,
                "KHR_materials_transmission",
                format!(
                    "transmission {} ({}): the refracted environment is read at r x clamp(2 ior - 2, 0, 1) = {}",
                    fmt_span(t.span),
                    t.source,
                    fmt_span(refr)
                ),
            );
        }
        match (&m.volume, &m.transmission) {
            (Some(v), Some(_)) => self.notes.push(format!(
                "{who}: KHR_materials_volume (thickness {}): bends the refracted direction and tints it; it reads the same levels as transmission: nothing more",
                fmt_span(v.span)
            )),
            (Some(_), None) => self.notes.push(format!(
                "{who}: KHR_materials_volume without transmission: no visible effect, nothing needed"
            )),
            _ => {}
        }
        if let Some(s) = &m.sheen {
            self.sheen = union(self.sheen, s.roughness.span);
            self.lut = true;
            self.reason(
                "sheen",
                m,
                "KHR_materials_sheen.sheenRoughness",
                format!(
                    "{} ({}); sheen colour up to {}",
                    fmt_span(s.roughness.span),
                    s.roughness.source,
                    s.strength.span.max
                ),
            );
            self.reason(
                "brdf_lut",
                m,
                "KHR_materials_sheen",
                "the Charlie albedo E(n.v, r) that scales the base layer: the LUT's third channel"
                    .into(),
            );
        }
        if let Some(a) = &m.anisotropy {
            self.notes.push(format!(
                "{who}: KHR_materials_anisotropy (strength {}): image lighting bends the reflection vector and reads the GGX chain at the material roughness (glTF Sample Viewer): nothing more",
                fmt_span(a.span)
            ));
        }
        if let Some(i) = &m.iridescence {
            self.notes.push(format!(
                "{who}: KHR_materials_iridescence ({}): a thin-film Fresnel that replaces F0 in F0 A + B: the same chain and LUT, nothing more",
                fmt_span(i.span)
            ));
        }
        if let Some(e) = m.emissive_strength {
            self.notes.push(format!(
                "{who}: KHR_materials_emissive_strength {e}: light the surface emits, added after shading: nothing from the environment"
            ));
        }
        if m.dispersion {
            self.notes.push(format!(
                "{who}: KHR_materials_dispersion: spreads the refracted direction per wavelength; it reads the same levels as transmission: nothing more"
            ));
        }
        if let Some(d) = &m.diffuse_transmission {
            if m.metallic.span.min < 1.0 {
                self.diffuse = true;
                self.reason(
                    "irradiance",
                    m,
                    "KHR_materials_diffuse_transmission",
                    format!(
                        "{} ({}): light through the surface is the irradiance of the opposite side, -n",
                        fmt_span(d.span),
                        d.source
                    ),
                );
            }
        }
        if m.metallic.span.min < 1.0 && transmission.min < 1.0 {
            let w = (1.0 - m.metallic.span.min) * (1.0 - transmission.min);
            self.diffuse = true;
            self.reason(
                "irradiance",
                m,
                "pbrMetallicRoughness.metallic",
                format!(
                    "metallic {} ({}): a diffuse lobe of weight up to (1 - metallic)(1 - transmission) = {w}",
                    fmt_span(m.metallic.span),
                    m.metallic.source
                ),
            );
        }
        for e in &m.other_extensions {
            self.warnings.push(format!(
                "{who}: {e} is not interpreted: the plan ignores it"
            ));
        }
    }
}

/// The plan for `scene` under `settings`.
pub fn plan(scene: &Scene, settings: Settings) -> Plan {
    let mut needs = Needs {
        only_dielectric_base: true,
        ..Needs::default()
    };
    for m in &scene.materials {
        needs.add(m);
    }
    needs.warnings.extend(scene.warnings.iter().cloned());
    let lit = scene.materials.iter().filter(|m| !m.unlit).count();
    let bound = default_resolution(settings.size);

    let mut products = Products::NONE;
    let mut specular = None;
    let mut from_irradiance = false;
    if let Some(range) = needs.ggx {
        let threshold = diffuse_only_roughness() as f32;
        if needs.only_dielectric_base && range.min >= threshold {
            from_irradiance = true;
            needs.diffuse = true;
            needs.reasons.push(Reason {
                product: "irradiance",
                material: "scene".into(),
                property: "roughness".into(),
                detail: format!(
                    "every GGX lobe is a dielectric's at r >= {threshold:.3} (range {}), where the GGX kernel is within {:.0} % (total variation) of the cosine lobe: specular lookups read the irradiance cube, no chain is baked",
                    fmt_span(range),
                    DIFFUSE_ONLY_TV * 100.0
                ),
            });
        } else {
            products = products | Products::SPECULAR;
            specular = Some(shape_chain(Lobe::Ggx, range, settings.size, bound));
        }
    }
    let sheen = needs.sheen.map(|range| {
        products = products | Products::SHEEN;
        shape_chain(Lobe::Charlie, range, settings.size, bound)
    });
    if needs.diffuse {
        products = products | Products::IRRADIANCE | Products::SH9;
        needs.reasons.push(Reason {
            product: "sh9",
            material: "scene".into(),
            property: "diffuse".into(),
            detail:
                "the same diffuse lobes as irradiance, as nine coefficients (bake.json, sh9.rs)"
                    .into(),
        });
    }
    if needs.lut {
        products = products | Products::BRDF_LUT;
    }
    if settings.background {
        products = products | Products::SKYBOX;
        needs.reasons.push(Reason {
            product: "skybox",
            material: "scene".into(),
            property: "--background".into(),
            detail: format!(
                "the environment is seen behind the scene: the skybox at {} px",
                settings.size
            ),
        });
    }
    let mut lut_channels = Vec::new();
    if needs.lut {
        lut_channels.extend(["A (scale of F0)", "B (bias)"]);
        if sheen.is_some() {
            lut_channels.push("charlie sheen albedo");
        }
    }
    Plan {
        scene: scene.path.display().to_string(),
        background: settings.background,
        materials: scene.materials.len(),
        lit_materials: lit,
        products: products.names(),
        skybox_size: settings.background.then_some(settings.size),
        specular,
        specular_from_irradiance: from_irradiance,
        sheen,
        lut_channels,
        irradiance_size: settings.irradiance_size,
        lut_size: settings.lut_size,
        reasons: needs.reasons,
        notes: needs.notes,
        warnings: needs.warnings,
        sun: SunPlan::of(&scene.lights, settings.align_sun),
    }
}

impl Plan {
    /// The product set.
    pub fn product_set(&self) -> Products {
        self.products
            .iter()
            .filter_map(|n| Products::NAMES.iter().find(|(m, _)| m == n))
            .fold(Products::NONE, |a, (_, p)| a | *p)
    }

    /// `base` with this plan's products, chain sizes and filtered ranges, and the plan
    /// itself recorded (for bake.json and the cache key).
    pub fn apply(&self, base: &Options) -> Options {
        let mut o = base.clone();
        o.products = self.product_set();
        o.specular_levels = 0;
        if let Some(s) = &self.specular {
            o.specular_size = (s.size != o.size).then_some(s.size);
            o.specular_filtered = Some(s.filtered);
        }
        if let Some(s) = &self.sheen {
            o.sheen_size = Some(s.size);
            o.sheen_filtered = Some(s.filtered);
        }
        if self.sun.extract && o.sun == crate::SunMode::Off {
            o.sun = crate::SunMode::ExtractIfFound;
        }
        if self.sun.align {
            o.align_sun_to = self.sun.light.as_ref().and_then(|l| l.towards_light);
        }
        o.scene_plan = serde_json::to_value(self).ok();
        o
    }

    /// The plan as text, one line a product, then reasons, notes and warnings.
    pub fn to_text(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "plan for {} ({} materials, {} lit; background: {})",
            self.scene,
            self.materials,
            self.lit_materials,
            if self.background { "yes" } else { "no" }
        );
        if self.products.is_empty() {
            let _ = writeln!(s, "  nothing to bake");
        }
        let chain = |c: &ChainPlan| {
            format!(
                "{} px, {} levels (r = {}), roughness {}: levels {}..{} filtered (resolution {:.1} >= {:.1})",
                c.size,
                c.levels,
                c.level_roughness
                    .iter()
                    .map(|r| format!("{r:.2}"))
                    .collect::<Vec<_>>()
                    .join(", "),
                fmt_span(Span {
                    min: c.roughness[0],
                    max: c.roughness[1]
                }),
                c.filtered[0],
                c.filtered[1],
                c.resolution.min(999.0),
                c.resolution_bound
            )
        };
        for p in &self.products {
            let detail = match *p {
                "skybox" => format!("{} px", self.skybox_size.unwrap_or(0)),
                "specular" => self.specular.as_ref().map(chain).unwrap_or_default(),
                "sheen" => self.sheen.as_ref().map(chain).unwrap_or_default(),
                "irradiance" if self.specular_from_irradiance => format!(
                    "{} px; also serves the specular lookups",
                    self.irradiance_size
                ),
                "irradiance" => format!("{} px", self.irradiance_size),
                "sh9" => "9 RGB coefficients".into(),
                "brdf_lut" => format!(
                    "{} x {}: {}",
                    self.lut_size,
                    self.lut_size,
                    self.lut_channels.join(", ")
                ),
                _ => String::new(),
            };
            let _ = writeln!(s, "  {p:<10} {detail}");
        }
        if !self.reasons.is_empty() {
            let _ = writeln!(s, "because:");
            for r in &self.reasons {
                let _ = writeln!(
                    s,
                    "  {:<10} {}: {} = {}",
                    r.product, r.material, r.property, r.detail
                );
            }
        }
        if !self.notes.is_empty() {
            let _ = writeln!(s, "needs nothing more:");
            for n in &self.notes {
                let _ = writeln!(s, "  {n}");
            }
        }
        let _ = writeln!(s, "sun: {}", self.sun.reason);
        if let Some(e) = &self.sun.environment {
            match (e.angle_deg, e.rotate_deg, e.angle_after_deg) {
                (Some(a), Some(r), Some(after)) => {
                    let _ = writeln!(
                        s,
                        "  {}: its sun is {a:.1} degrees from the light; --rotate {r:.2} (or --align-sun) lines their azimuths up, leaving {after:.1} degrees of elevation{}",
                        e.path,
                        if self.sun.align { " (applied)" } else { "" }
                    );
                }
                _ => {
                    let _ = writeln!(
                        s,
                        "  {}: no sun to extract ({}); the IBL keeps what it has",
                        e.path,
                        e.reason.as_deref().unwrap_or("none found")
                    );
                }
            }
        }
        for w in &self.warnings {
            let _ = writeln!(s, "warning: {w}");
        }
        s
    }
}
