//! The skybox: the lat-long source area-resampled onto a cube, with a box-filtered chain.
//!
//! Two ways, by how fine the source is against the cube:
//! - `strips`: exact overlaps of pixels and texels, for a source with at most as many
//!   pixels around its equator as the cube's side faces have texels (1k or 2k at the
//!   default sizes);
//! - `splat`: a sub-cell splat for finer sources (4k, 8k), where each texel averages
//!   many pixels and the overlaps matter less than the cost per pixel.
//!
//! Either way a constant source comes back exactly, a sun of a few pixels keeps its energy,
//! and no texel exceeds the source's brightest pixel. The same pass also yields the *dim*
//! cube: the resample without the bright set, which is what the specular and irradiance
//! filters read (the bright pixels they add exactly).

use crate::bright::BrightSet;
use crate::cube::{self, Cube, Rgb, FACES};
use crate::equirect;
use crate::input::Environment;
use rayon::prelude::*;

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

/// The skybox and dim cubes, face by face in parallel: `face(f, (sky, dim))` fills face
/// `f`'s texels.
fn by_face(n: usize, face: impl Fn(usize, (&mut [Rgb], &mut [Rgb])) + Sync) -> Resampled {
    let mut sky = vec![[0.0f32; 3]; FACES * n * n];
    let mut dim = vec![[0.0f32; 3]; FACES * n * n];
    sky.par_chunks_mut(n * n)
        .zip(dim.par_chunks_mut(n * n))
        .enumerate()
        .for_each(|(f, faces)| face(f, faces));
    Resampled {
        skybox: Cube { size: n, data: sky },
        dim: Cube { size: n, data: dim },
    }
}

/// The skybox and dim cubes: `texel(face, k)` gives (skybox, dim) of texel `k` of `face`
/// from what the resample gathered, or `None` where nothing reached it; such a texel takes
/// the pixel under its centre.
fn finish(
    env: &Environment,
    bright: &BrightSet,
    n: usize,
    texel: impl Fn(usize, usize) -> Option<(Rgb, Rgb)> + Sync,
) -> Resampled {
    by_face(n, |face, faces| {
        finish_face(env, bright, (n, face), faces, |k| texel(face, k))
    })
}

/// [`finish`] for one face's `sky` and `dim` texels, in order (`texel(k)` as there).
fn finish_face(
    env: &Environment,
    bright: &BrightSet,
    (n, face): (usize, usize),
    (sky, dim): (&mut [Rgb], &mut [Rgb]),
    mut texel: impl FnMut(usize) -> Option<(Rgb, Rgb)>,
) {
    for (k, (sky, dim)) in sky.iter_mut().zip(dim.iter_mut()).enumerate() {
        (*sky, *dim) = texel(k).unwrap_or_else(|| unreached(env, bright, n, face, k));
    }
}

/// (skybox, dim) of a texel no piece reached: the pixel under its centre.
fn unreached(env: &Environment, bright: &BrightSet, n: usize, face: usize, k: usize) -> (Rgb, Rgb) {
    let (w, h) = (env.width, env.height);
    let d = cube::texel_dir(face, n, k % n, k / n).as_dvec3();
    let (col, row) = equirect::dir_to_pixel(w, h, d);
    let i = row * w + col;
    let dim = if bright.mask[i] {
        [0.0; 3]
    } else {
        env.pixels[i]
    };
    (env.pixels[i], dim)
}
