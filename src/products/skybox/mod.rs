//! The skybox: the lat-long source area-resampled onto a cube, with a box-filtered chain.
//!
//! Two ways, by how fine the source is against the cube:
//! - [`strips`]: exact overlaps of pixels and texels, for a source at most four pixels a
//!   texel around the equator (a 1k or 2k input at the default sizes);
//! - [`splat`]: a sub-cell splat for finer sources (4k, 8k), where each texel averages
//!   many pixels and the overlaps matter less than the cost per pixel.
//!
//! Either way a constant source comes back exactly, a sun of a few pixels keeps its energy,
//! and no texel exceeds the source's brightest pixel. The same pass also yields the *dim*
//! cube: the resample without the bright set, which is what the specular and irradiance
//! filters read (the bright pixels they add exactly).

use crate::bright::BrightSet;
use crate::cube::Cube;
use crate::input::Environment;

mod splat;
mod strips;

/// The resampled environment, with and without its bright pixels.
pub struct Resampled {
    /// The environment on the cube.
    pub skybox: Cube,
    /// The environment on the cube with the bright set left out.
    pub dim: Cube,
}

/// Whether a source `width` pixels wide is resampled onto a cube `size` wide by the
/// sub-cell splat (else by exact overlaps).
pub fn splats(width: usize, size: usize) -> bool {
    width > 4 * size
}

/// Resamples `env` onto a cube with faces `size` wide.
pub fn resample(env: &Environment, bright: &BrightSet, size: usize) -> Resampled {
    if splats(env.width, size) {
        splat::resample(env, bright, size)
    } else {
        strips::resample(env, bright, size)
    }
}
