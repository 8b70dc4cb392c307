//! The bright set: source pixels far above the mean luminance (a sun, a lamp). They are
//! removed from what the samplers read and integrated exactly instead, which is what keeps
//! a 3e4 sun from turning into fireflies or a biased lobe (see docs/estimators.md).

use crate::equirect;
use crate::input::Environment;
use glam::Vec3;

/// Default threshold: a pixel is bright when its luminance exceeds this many times the mean.
pub const DEFAULT_FACTOR: f64 = 30.0;
/// At most this many pixels are treated exactly (the brightest, when more pass the threshold).
/// Pixels above 30x the mean cover at most 1/30 of the sphere, so this cap only binds on
/// inputs above 4096x2048 with bright regions of thousands of square degrees.
pub const DEFAULT_MAX: usize = 1 << 18;

/// Bright pixels per side of a [`Tile`].
pub const TILE: usize = 8;

pub use crate::colour::luminance;

/// One source pixel integrated exactly.
#[derive(Clone, Debug)]
pub struct BrightPixel {
    /// Column in the source image.
    pub col: usize,
    /// Row in the source image.
    pub row: usize,
    /// Its radiance.
    pub radiance: Vec3,
    /// Direction of its centre.
    pub dir: Vec3,
    /// Its exact solid angle.
    pub solid_angle: f32,
}

/// The bright pixels of an environment and the rule that chose them.
#[derive(Clone, Debug)]
pub struct BrightSet {
    /// Solid-angle-weighted mean luminance of the source.
    pub mean_luminance: f64,
    /// Luminance above which a pixel is bright.
    pub threshold: f64,
    /// The chosen pixels, in source order.
    pub pixels: Vec<BrightPixel>,
    /// `mask[row * width + col]` is true for a bright pixel.
    pub mask: Vec<bool>,
    /// The pixels grouped into [`TILE`]-pixel squares of the source grid.
    pub tiles: Vec<Tile>,
}

/// The bright pixels of one `TILE x TILE` square of the source grid, summarised for lobes far
/// from it.
#[derive(Clone, Debug)]
pub struct Tile {
    /// Indices into [`BrightSet::pixels`].
    pub pixels: Vec<u32>,
    /// Energy-weighted centre direction (unit).
    pub dir: Vec3,
    /// Angle from `dir` within which every point of the tile's pixels lies.
    pub radius: f32,
    /// `Σ L ω` over the tile's pixels.
    pub energy: Vec3,
    /// Per channel `c`: `Σ L_c ω dir` (so `moment[c] . d = Σ L_c ω (d . dir)`).
    pub moment: [Vec3; 3],
    /// Per channel `c`: `Σ L_c ω (p - dir)` over the pixel centres `p`, the first moment
    /// about `dir`.
    pub first: [Vec3; 3],
    /// Per channel `c`: `Σ L_c ω (p - dir)(p - dir)ᵀ`, the second moment about `dir`, as
    /// `[xx, yy, zz, xy, xz, yz]`.
    pub second: [[f32; 6]; 3],
    /// The tile's `TILE / 2`-pixel quarters that hold bright pixels, summarised the same way
    /// (for lobes too near the tile to see it as one point but far from a quarter); their
    /// pixels together are the tile's. Empty in a quarter itself.
    pub quarters: Vec<Tile>,
}

impl BrightSet {
    /// The bright pixels grouped into [`TILE`]-pixel squares of the `width x height` source,
    /// each with its quarters.
    fn make_tiles(&self, width: usize, height: usize) -> Vec<Tile> {
        self.group(&(0..self.pixels.len() as u32).collect::<Vec<_>>(), TILE)
            .into_iter()
            .map(|pixels| {
                let quarters = self
                    .group(&pixels, TILE / 2)
                    .into_iter()
                    .map(|q| self.summarise(q, Vec::new(), width, height))
                    .collect();
                self.summarise(pixels, quarters, width, height)
            })
            .collect()
    }

    /// `pixels` (indices, in source order) grouped into `side`-pixel squares of the source
    /// grid, in the squares' order (row, then column); each group in source order.
    fn group(&self, pixels: &[u32], side: usize) -> Vec<Vec<u32>> {
        let mut groups: std::collections::BTreeMap<(usize, usize), Vec<u32>> = Default::default();
        for &k in pixels {
            let p = &self.pixels[k as usize];
            groups
                .entry((p.row / side, p.col / side))
                .or_default()
                .push(k);
        }
        groups.into_values().collect()
    }

    /// A [`Tile`] of `pixels` with its `quarters`.
    fn summarise(
        &self,
        pixels: Vec<u32>,
        quarters: Vec<Tile>,
        width: usize,
        height: usize,
    ) -> Tile {
        let dtheta = std::f64::consts::PI / height as f64;
        let dphi = 2.0 * std::f64::consts::PI / width as f64;
        let (mut centre, mut energy) = (glam::DVec3::ZERO, glam::DVec3::ZERO);
        let mut moment = [glam::DVec3::ZERO; 3];
        for &k in &pixels {
            let p = &self.pixels[k as usize];
            let e = p.radiance.as_dvec3() * p.solid_angle as f64;
            let dir = p.dir.as_dvec3();
            centre += dir * (luminance(e.as_vec3().to_array()) + 1e-30);
            energy += e;
            for c in 0..3 {
                moment[c] += dir * e[c];
            }
        }
        // A tile whose energy sums to zero takes its first pixel's direction.
        let dir = centre.normalize_or(self.pixels[pixels[0] as usize].dir.as_dvec3());
        // The farthest pixel centre, plus half of that pixel's diagonal.
        let radius = pixels
            .iter()
            .map(|&k| {
                let p = &self.pixels[k as usize];
                let (t0, t1) = equirect::row_theta(height, p.row);
                let half = 0.5 * (dtheta.powi(2) + (dphi * t0.sin().max(t1.sin())).powi(2)).sqrt();
                p.dir.as_dvec3().dot(dir).clamp(-1.0, 1.0).acos() + half
            })
            .fold(0.0, f64::max);
        // The moments about the (rounded) centre the lobes read, in f64: they are small
        // differences of large sums.
        let (mut first, mut second) = ([glam::DVec3::ZERO; 3], [[0.0f64; 6]; 3]);
        let centre = dir.as_vec3().as_dvec3();
        for &k in &pixels {
            let p = &self.pixels[k as usize];
            let e = p.radiance.as_dvec3() * p.solid_angle as f64;
            let o = p.dir.as_dvec3() - centre;
            let outer = [
                o.x * o.x,
                o.y * o.y,
                o.z * o.z,
                o.x * o.y,
                o.x * o.z,
                o.y * o.z,
            ];
            for c in 0..3 {
                first[c] += o * e[c];
                for j in 0..6 {
                    second[c][j] += outer[j] * e[c];
                }
            }
        }
        Tile {
            pixels,
            dir: dir.as_vec3(),
            radius: radius as f32,
            energy: energy.as_vec3(),
            moment: moment.map(|m| m.as_vec3()),
            first: first.map(|m| m.as_vec3()),
            second: second.map(|m| m.map(|v| v as f32)),
            quarters,
        }
    }

    /// Picks the pixels brighter than `factor` times the mean luminance, at most `max` of them.
    pub fn select(env: &Environment, factor: f64, max: usize) -> Self {
        let (w, h) = (env.width, env.height);
        let mean = env.mean();
        let mean_luminance = 0.2126 * mean[0] + 0.7152 * mean[1] + 0.0722 * mean[2];
        let threshold = factor * mean_luminance;
        // Candidates chunk by chunk in parallel, kept in source order.
        use rayon::prelude::*;
        const CHUNK: usize = 1 << 16;
        let mut chosen: Vec<(f64, usize)> = env
            .pixels
            .par_chunks(CHUNK)
            .enumerate()
            .flat_map_iter(|(ci, chunk)| {
                chunk
                    .iter()
                    .enumerate()
                    .map(move |(j, p)| (luminance(*p), ci * CHUNK + j))
                    .filter(|&(y, _)| y > threshold && threshold > 0.0)
            })
            .collect();
        if chosen.len() > max {
            chosen.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
            chosen.truncate(max);
            chosen.sort_by_key(|&(_, i)| i);
        }
        let mut mask = vec![false; w * h];
        let pixels = chosen
            .iter()
            .map(|&(_, i)| {
                mask[i] = true;
                let (col, row) = (i % w, i / w);
                BrightPixel {
                    col,
                    row,
                    radiance: Vec3::from_array(env.pixels[i]),
                    dir: equirect::pixel_dir(w, h, col, row).as_vec3(),
                    solid_angle: equirect::pixel_solid_angle(w, h, row) as f32,
                }
            })
            .collect();
        let mut set = BrightSet {
            mean_luminance,
            threshold,
            pixels,
            mask,
            tiles: Vec::new(),
        };
        set.tiles = set.make_tiles(w, h);
        set
    }

    /// An empty set (nothing is treated exactly).
    pub fn none(env: &Environment) -> Self {
        BrightSet {
            mean_luminance: 0.0,
            threshold: f64::INFINITY,
            pixels: Vec::new(),
            mask: vec![false; env.width * env.height],
            tiles: Vec::new(),
        }
    }

    /// Each pixel split into `m x m` sub-cells: `(direction, solid angle)`, `m * m` per pixel.
    pub fn subcells(&self, width: usize, height: usize, m: usize) -> Vec<(Vec3, f32)> {
        (0..self.pixels.len())
            .flat_map(|k| self.subcells_of(k, width, height, m))
            .collect()
    }

    /// Pixel `k` split into `m x m` sub-cells: `(direction, solid angle)`.
    pub fn subcells_of(&self, k: usize, width: usize, height: usize, m: usize) -> Vec<(Vec3, f32)> {
        let p = &self.pixels[k];
        let (t0, t1) = equirect::row_theta(height, p.row);
        let (p0, p1) = equirect::col_phi(width, p.col);
        let mut out = Vec::with_capacity(m * m);
        for a in 0..m {
            let ta = t0 + (t1 - t0) * a as f64 / m as f64;
            let tb = t0 + (t1 - t0) * (a + 1) as f64 / m as f64;
            for b in 0..m {
                let pa = p0 + (p1 - p0) * (b as f64 + 0.5) / m as f64;
                let omega = (p1 - p0) / m as f64 * (ta.cos() - tb.cos());
                out.push((equirect::dir(0.5 * (ta + tb), pa).as_vec3(), omega as f32));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tiles_quarters_hold_its_pixels_once_each_within_their_own_squares() {
        // A bright blob across several tiles, with gaps.
        let (w, h) = (128, 64);
        let mut env = Environment::from_fn(w, h, |_| [1.0; 3]);
        for r in 10..19 {
            for c in (5..22).filter(|c| (r + c) % 3 != 0) {
                env.pixels[r * w + c] = [1e5 + c as f32, 8e4, 6e4];
            }
        }
        let set = BrightSet::select(&env, DEFAULT_FACTOR, DEFAULT_MAX);
        assert!(set.tiles.len() > 2 && !set.pixels.is_empty());
        let mut seen = vec![0; set.pixels.len()];
        for t in &set.tiles {
            let mut of_quarters: Vec<u32> =
                t.quarters.iter().flat_map(|q| q.pixels.clone()).collect();
            of_quarters.sort();
            let mut of_tile = t.pixels.clone();
            of_tile.sort();
            assert_eq!(of_quarters, of_tile);
            for q in &t.quarters {
                assert!(q.quarters.is_empty());
                let p0 = &set.pixels[q.pixels[0] as usize];
                for &k in &q.pixels {
                    let p = &set.pixels[k as usize];
                    assert_eq!(
                        (p.row / (TILE / 2), p.col / (TILE / 2)),
                        (p0.row / (TILE / 2), p0.col / (TILE / 2))
                    );
                    // Every pixel centre lies within the quarter's radius of its centre.
                    assert!(p.dir.dot(q.dir).clamp(-1.0, 1.0).acos() <= q.radius + 1e-6);
                }
                let e: Vec3 = q
                    .pixels
                    .iter()
                    .map(|&k| {
                        let p = &set.pixels[k as usize];
                        p.radiance * p.solid_angle
                    })
                    .sum();
                assert!((e - q.energy).abs().max_element() <= 1e-4 * q.energy.max_element());
            }
            for &k in &t.pixels {
                seen[k as usize] += 1;
            }
        }
        assert!(
            seen.iter().all(|&n| n == 1),
            "every bright pixel in one tile"
        );
    }
}
