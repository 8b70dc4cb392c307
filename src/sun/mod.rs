//! The sun as a light: find the environment's sun, describe it so an engine can set a
//! directional (or disc) light from it, and remove it from what the IBL bakes.
//!
//! - [`find`]: the bright regions and the rule that picks the sun, or says there is none;
//! - [`fill`]: the sun's pixels replaced by the sky around them, and what was removed;
//! - [`light`]: what the description gives a surface: the disc's irradiance (clipped by the
//!   horizon) and its GGX lobe, as an engine would evaluate them.

pub mod fill;
pub mod find;
pub mod light;

use crate::input::Environment;
use glam::DVec3;

/// What a bake does with the environment's sun.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SunMode {
    /// Nothing: the sun stays in the IBL and is not described.
    #[default]
    Off,
    /// Find the sun, describe it, and bake every product without it (`--extract-sun`).
    Extract,
    /// Find and describe the sun but leave it in the IBL (`--keep-sun`).
    Keep,
    /// As `Extract` when the environment has a sun, else bake with none and say why (what a
    /// scene with a directional light asks for).
    ExtractIfFound,
}

/// The sun as bake.json and the emitted code describe it (directions in the world frame,
/// radiometric values per RGB channel in the input's units).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Sun {
    /// How the region was chosen.
    pub chosen_by: String,
    /// Unit direction towards the sun: the energy-weighted centre of what was removed (or
    /// `--sun-direction`).
    pub direction: [f64; 3],
    /// Azimuth of `direction`, `atan2(z, x)` in degrees (CONVENTIONS.md's lat-long `u`).
    pub azimuth_deg: f64,
    /// Elevation of `direction` above the horizon (y = 0), in degrees.
    pub elevation_deg: f64,
    /// Radius of the uniform disc with the same mean angular distance from `direction`, in
    /// degrees (what sets the disc's irradiance where a horizon cuts it).
    pub angular_radius_deg: f64,
    /// Solid angle of that disc, in steradians.
    pub solid_angle_sr: f64,
    /// `E_sun`: the irradiance the sun gives a surface facing it, `∫ S(l) (d.l) dl`.
    pub irradiance: [f64; 3],
    /// Radiance of the uniform disc that gives `irradiance`: `E_sun / (pi sin^2 radius)`.
    pub mean_radiance: [f64; 3],
    /// Source pixels of the region.
    pub pixels: usize,
    /// Whether the products were baked without the sun (`--extract-sun`).
    pub removed: bool,
    /// `∫ S(l) dl` per channel: what the sun adds to the environment above the fill.
    pub energy: [f64; 3],
    /// The sun's share of the environment's luminance energy (`∫ lum dl`).
    pub energy_share: f64,
    /// The share held by the next brightest region (0 when there is none).
    pub next_region_share: f64,
}

impl Sun {
    /// `direction` as a vector.
    pub fn dir(&self) -> DVec3 {
        DVec3::from_array(self.direction)
    }

    /// Angular radius in radians.
    pub fn radius(&self) -> f64 {
        self.angular_radius_deg.to_radians()
    }
}

/// The sun of `env` under `mode` (taken near `direction` when given): its description and,
/// when it is removed, the environment without it. `Err` carries the reason no sun was found,
/// one line (under [`SunMode::ExtractIfFound`] too: the caller decides).
pub fn extract(
    env: &Environment,
    mode: SunMode,
    direction: Option<DVec3>,
) -> Result<Option<(Sun, Option<Environment>)>, String> {
    if mode == SunMode::Off {
        return Ok(None);
    }
    let found = find::find(env, direction)?;
    let filled = fill::fill(env, &found);
    let mut sun = filled.describe(env, &found, direction);
    sun.removed = mode != SunMode::Keep;
    let env = sun.removed.then_some(filled.env);
    Ok(Some((sun, env)))
}

/// The yaw (degrees, in `(-180, 180]`) that turns a sun at `sun` to the azimuth of `target`
/// (elevation is not changed by a yaw).
pub fn aligning_yaw(sun: DVec3, target: DVec3) -> f64 {
    let az = |d: DVec3| d.z.atan2(d.x).to_degrees();
    // A yaw by theta moves azimuth phi to phi - theta.
    let mut t = az(sun) - az(target);
    while t <= -180.0 {
        t += 360.0;
    }
    while t > 180.0 {
        t -= 360.0;
    }
    t
}
