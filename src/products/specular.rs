//! The prefiltered chains: GGX specular (split sum, Karis 2013) and, with the same machinery,
//! the Charlie sheen chain ([`Lobe::Charlie`]).
//!
//! Level `k` holds `∫ L(l) D(h) n.l dl / ∫ D(h) n.l dl` with `n = v = d` at roughness `r_k`.
//! The integral is split in two:
//! - the *dim* environment (bright set removed) by filtered importance sampling
//!   (Křivánek & Colbert 2008): GGX-distributed low-discrepancy samples, each read from the
//!   mip whose texel solid angle matches the sample's, with the ratio estimator
//!   `Σ L n.l / Σ n.l`, which is exact for a constant environment;
//! - the *bright set* exactly: every bright source pixel's kernel integral, over sub-cells
//!   where the lobe is narrow next to the pixel, divided by the kernel's exact normaliser;
//!   GGX lobes far from a tile of bright pixels (more than [`FAR_TILE_RADII`] of its radii)
//!   take the tile as one point at its energy centre, and lobes nearer the tile but that far
//!   from one of its 4x4-pixel quarters take the quarter so.
//!
//! Where a GGX lobe spans several texels, the sampled part is taken on a coarser grid of
//! nodes on each face ([`node_grid`]: at least 2.5 nodes across the lobe's width `2 alpha`,
//! evenly spaced in angle) and interpolated to the texels (quintic Lagrange in the angles
//! `atan` of the face coordinates); the result is band-limited by the lobe, so a few nodes
//! across it hold it, and at the default chain's r = 0.2 level this is
//! (50 + 4)^2 / 128^2 = 0.18 of the samples. The bright set is still
//! integrated at every texel.
//!
//! Every level estimates its own error: on a fixed pseudo-random subset of its texels
//! (about 1500, or all) the sampled part is also computed with half the samples, and
//! `|E(N) - E(N/2)|` estimates the error of `E(N)`. This is Richardson's argument for an
//! error that falls as `1/N` with the same sign (as low-discrepancy sets give here): then
//! `E(N/2) - I = 2 (E(N) - I)`, so the difference is the error itself. The tests check it
//! against the brute-force truth across fixtures and sample counts. On a node grid the same
//! subset texels are also sampled directly with `N`, and the interpolated values' RMS
//! difference from those is the interpolation's part ([`Estimate`]).

use crate::brdf::{self, Lobe};
use crate::bright::{BrightSet, Tile};
use crate::cube::{self, Cube, SeamlessChain};
use crate::gather::{Tap, Taps};
use crate::sampling::{self, Sequence};
use glam::{DVec3, Vec3};
use std::f64::consts::FRAC_PI_4;

/// How one level of the chain is filtered.
#[derive(Clone, Debug, PartialEq)]
pub struct LevelPlan {
    /// Face width in texels.
    pub size: usize,
    /// Perceptual roughness `r_k`.
    pub roughness: f32,
    /// Importance samples per texel (0 for a level copied from the skybox).
    pub samples: u32,
}

/// How the sampled part of a level is estimated.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Method {
    /// Filtered importance sampling (each sample reads the level matching its solid angle)
    /// or plain importance sampling (the finest level).
    pub filtered: bool,
    /// Added to every sample's source level.
    pub lod_bias: f32,
    /// The point set.
    pub sequence: Sequence,
    /// A different random shift of the point set for every texel (else one per level).
    pub per_texel_rotation: bool,
    /// Sample GGX levels on a node grid coarser than their texels where the lobe is wide
    /// enough ([`node_grid`]) and interpolate (else at every texel). Off under per-texel
    /// rotation, which has no one point set for the nodes to share.
    pub node_grid: bool,
}

impl Method {
    /// Whether wide GGX lobes are sampled on node grids: asked for, and one point set is
    /// shared by all texels (not under per-texel rotation).
    pub fn uses_node_grids(&self) -> bool {
        self.node_grid && !self.per_texel_rotation
    }
}

impl Default for Method {
    fn default() -> Self {
        Method {
            filtered: true,
            lod_bias: 0.0,
            sequence: Sequence::Hammersley,
            per_texel_rotation: false,
            node_grid: true,
        }
    }
}

/// What filtering one level produced besides its texels.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct LevelReport {
    /// Samples per texel used.
    pub samples: u32,
    /// Face width of the node grid the sampled part was computed on and interpolated from
    /// (the level's own width: at every texel; 0 for copied levels).
    pub grid: usize,
    /// Estimated relative RMSE of the level ([`Estimate::total`]: from `E(N)` vs `E(N/2)`
    /// and, on a node grid, the interpolated vs the sampled values, on a subset of texels;
    /// solid-angle weighted, worst channel, over the level's mean); 0 for copied levels.
    pub estimated_rel_rmse: f64,
}

/// Samples `range` of an `n`-point set for `lobe` at `alpha`, the set shifted by `shift`;
/// each sample's solid angle is that of one of `n` samples.
fn sample_set(
    range: std::ops::Range<u32>,
    n: u32,
    (lobe, alpha): (Lobe, f64),
    source_size: usize,
    m: &Method,
    shift: (f64, f64),
) -> Vec<Tap> {
    let texel_omega = 4.0 * std::f64::consts::PI / (6.0 * (source_size * source_size) as f64);
    let exponent = brdf::charlie_exponent(alpha);
    range
        .filter_map(|i| {
            let u = m.sequence.point(i, n, shift);
            let (l, pdf) = match lobe {
                Lobe::Ggx => {
                    let h = sampling::ggx_half_vector(u, alpha);
                    // v = n = z: l = 2 (v.h) h - v
                    let l = [
                        2.0 * h[2] * h[0],
                        2.0 * h[2] * h[1],
                        2.0 * h[2] * h[2] - 1.0,
                    ];
                    (l, sampling::ggx_reflected_pdf(h[2], h[2], alpha))
                }
                Lobe::Charlie => {
                    let l = sampling::charlie_reflected(u, exponent);
                    (l, sampling::charlie_reflected_pdf(l[2], exponent))
                }
            };
            if l[2] <= 0.0 {
                return None;
            }
            let sample_omega = 1.0 / (n as f64 * pdf);
            let fis = if m.filtered {
                0.5 * (sample_omega / texel_omega).log2() as f32
            } else {
                0.0
            };
            // Both lobes: kernel / pdf is n.l up to a constant, which the ratio cancels.
            Some(Tap {
                dir: Vec3::new(l[0] as f32, l[1] as f32, l[2] as f32),
                weight: l[2] as f32,
                lod: (fis + m.lod_bias).max(0.0),
            })
        })
        .collect()
}

/// Orthonormal tangents of unit `n` (Duff et al. 2017).
#[inline]
fn tangents(n: Vec3) -> (Vec3, Vec3) {
    let sign = 1.0f32.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        Vec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}

/// The bright set's exact contribution for one lobe and roughness.
struct BrightTerm<'a> {
    bright: &'a BrightSet,
    lobe: Lobe,
    /// GGX alpha, or the Charlie exponent `m`.
    shape: f32,
    /// The kernel's integral (1 for Charlie, whose kernel comes normalised).
    norm: f32,
    /// Refine a pixel over sub-cells when `d . dir` lies in this range.
    near: (f32, f32),
    split: usize,
    subcells: Vec<(Vec3, f32)>,
    /// Per tile, for each of its quarters: a lobe centred where `d . quarter.dir` is below
    /// this sees the quarter as one point (GGX only).
    far_quarters: Vec<Vec<f32>>,
    /// Per tile and quarter, its pixels eight at a time for the GGX loop (empty for Charlie).
    chunks: Vec<Vec<Vec<BrightChunk>>>,
    /// The chunks' pixels' sub-cells, `split^2` entries a chunk (GGX only).
    sub_lanes: Vec<SubLanes>,
    /// The tiles eight at a time for the GGX loop (empty for Charlie).
    tile_chunks: Vec<TileChunk>,
}

/// Eight vectors, structure of arrays.
#[derive(Clone, Copy, Default)]
struct VecLanes {
    x: [f32; BRIGHT_LANES],
    y: [f32; BRIGHT_LANES],
    z: [f32; BRIGHT_LANES],
}

impl VecLanes {
    /// Sets lane `j` to `v`.
    #[inline(always)]
    fn set(&mut self, j: usize, v: Vec3) {
        (self.x[j], self.y[j], self.z[j]) = (v.x, v.y, v.z);
    }

    /// `d . v` of lane `j`.
    #[inline(always)]
    fn dot(&self, d: Vec3, j: usize) -> f32 {
        d.x * self.x[j] + d.y * self.y[j] + d.z * self.z[j]
    }
}

/// Eight tiles' summaries, structure of arrays, for the lobes that see them as points
/// (padding lanes have no energy and are always far).
#[derive(Clone, Copy, Default)]
struct TileChunk {
    dir: VecLanes,
    /// A lobe centred where `d . dir` is below this sees the tile as one point.
    far: [f32; BRIGHT_LANES],
    energy: [[f32; BRIGHT_LANES]; 3],
    /// Per channel, the first moment.
    first: [VecLanes; 3],
    /// Per channel, the second moment's six entries.
    second: [[[f32; BRIGHT_LANES]; 6]; 3],
}

impl TileChunk {
    /// The tiles `group` (at most eight) with their `far` bounds.
    fn of(group: &[(&Tile, f32)]) -> Self {
        let mut c = TileChunk {
            far: [2.0; BRIGHT_LANES],
            ..Default::default()
        };
        for (j, &(t, far)) in group.iter().enumerate() {
            c.dir.set(j, t.dir);
            c.far[j] = far;
            for ch in 0..3 {
                c.energy[ch][j] = t.energy[ch];
                c.first[ch].set(j, t.first[ch]);
                for a in 0..6 {
                    c.second[ch][a][j] = t.second[ch][a];
                }
            }
        }
        c
    }
}

/// Bright pixels per chunk of the GGX loop.
const BRIGHT_LANES: usize = 8;

/// Eight bright pixels of one tile's quarter, structure of arrays (padding lanes have no
/// weight).
#[derive(Clone, Copy, Default)]
struct BrightChunk {
    dir: VecLanes,
    omega: [f32; BRIGHT_LANES],
    radiance: [[f32; BRIGHT_LANES]; 3],
    /// Index into the bright set's pixels (padding: 0, with no weight).
    pixel: [u32; BRIGHT_LANES],
    /// Where its pixels' sub-cells start in [`BrightTerm::sub_lanes`].
    sub: u32,
}

/// Sub-cell `s` of each of a chunk's eight pixels: direction and solid angle.
#[derive(Clone, Copy, Default)]
struct SubLanes {
    dir: VecLanes,
    omega: [f32; BRIGHT_LANES],
}

impl BrightChunk {
    /// The bright pixels `group` (at most eight).
    fn of(bright: &BrightSet, group: &[u32]) -> Self {
        let mut c = BrightChunk::default();
        for (j, &k) in group.iter().enumerate() {
            let p = &bright.pixels[k as usize];
            c.dir.set(j, p.dir);
            c.omega[j] = p.solid_angle;
            for ch in 0..3 {
                c.radiance[ch][j] = p.radiance[ch];
            }
            c.pixel[j] = k;
        }
        c
    }
}

/// A GGX lobe centred farther than this many tile (or quarter) radii beyond a tile (or one
/// of its quarters) sees it as one point at its energy centre, with the kernel's second-order
/// Taylor terms over the tile's first and second moments: the third-order rest leaves an
/// error below 1e-3 of that tile's share (the test
/// `far_tiles_seen_as_points_with_their_moments_are_within_1e_3_of_their_pixels`).
pub const FAR_TILE_RADII: f32 = 12.0;

/// Most sub-cells kept for refining bright pixels next to a lobe (the split is coarsened
/// for very large bright sets).
const MAX_SUBCELLS: usize = 1 << 22;

impl<'a> BrightTerm<'a> {
    fn new(bright: &'a BrightSet, (width, height): (usize, usize), lobe: Lobe, alpha: f64) -> Self {
        let pixel = std::f64::consts::PI / height as f64;
        // The lobe's width (in radians) sets how finely pixels next to it are split.
        let (shape, norm, width_rad, near) = match lobe {
            Lobe::Ggx => {
                let near = 4.0 * (alpha + pixel);
                (
                    alpha,
                    brdf::specular_kernel_norm(alpha),
                    alpha,
                    // Only pixels above the horizon, as GGX with n = v has nothing below it.
                    (near.min(std::f64::consts::PI).cos().max(0.0) as f32, 2.0),
                )
            }
            Lobe::Charlie => {
                // Peaks at n.l = 1 / (m + 1): refine from just below the horizon to well past it.
                let m = brdf::charlie_exponent(alpha);
                let w = 1.0 / (m + 2.0);
                (
                    m,
                    1.0,
                    w,
                    (-2.0 * pixel as f32, (12.0 * w + 2.0 * pixel) as f32),
                )
            }
        };
        let mut split = ((16.0 * pixel / width_rad).ceil() as usize).clamp(1, 8);
        while split > 1 && bright.pixels.len() * split * split > MAX_SUBCELLS {
            split -= 1;
        }
        // A tile is a point only beyond its far radii and where none of its pixels would be
        // refined (the point stands for the pixel centres).
        let refined_within = if split > 1 { near.0.acos() } else { 0.0 };
        let far_of = |t: &Tile| match lobe {
            Lobe::Ggx => ((FAR_TILE_RADII + 1.0) * t.radius)
                .max(refined_within + t.radius)
                .min(std::f32::consts::PI)
                .cos(),
            Lobe::Charlie => -2.0,
        };
        let tile_chunks = match lobe {
            Lobe::Ggx => {
                let tiles: Vec<(&Tile, f32)> =
                    bright.tiles.iter().map(|t| (t, far_of(t))).collect();
                tiles.chunks(BRIGHT_LANES).map(TileChunk::of).collect()
            }
            Lobe::Charlie => Vec::new(),
        };
        let far_quarters = bright
            .tiles
            .iter()
            .map(|t| t.quarters.iter().map(far_of).collect())
            .collect();
        let subcells = if split > 1 {
            bright.subcells(width, height, split)
        } else {
            Vec::new()
        };
        let mut chunks: Vec<Vec<Vec<BrightChunk>>> = match lobe {
            Lobe::Ggx => bright
                .tiles
                .iter()
                .map(|t| {
                    t.quarters
                        .iter()
                        .map(|q| {
                            q.pixels
                                .chunks(BRIGHT_LANES)
                                .map(|group| BrightChunk::of(bright, group))
                                .collect()
                        })
                        .collect()
                })
                .collect(),
            Lobe::Charlie => Vec::new(),
        };
        // Each chunk's sub-cells lane by lane, so a chunk next to a lobe is refined eight
        // pixels at a time.
        let m2 = if split > 1 { split * split } else { 0 };
        let mut sub_lanes = Vec::new();
        for ch in chunks.iter_mut().flatten().flatten() {
            ch.sub = sub_lanes.len() as u32;
            for s in 0..m2 {
                let mut l = SubLanes::default();
                for j in (0..BRIGHT_LANES).filter(|&j| ch.omega[j] > 0.0) {
                    let (dir, omega) = subcells[ch.pixel[j] as usize * m2 + s];
                    l.dir.set(j, dir);
                    l.omega[j] = omega;
                }
                sub_lanes.push(l);
            }
        }
        BrightTerm {
            bright,
            lobe,
            shape: shape as f32,
            norm: norm as f32,
            near,
            split,
            subcells,
            far_quarters,
            tile_chunks,
            chunks,
            sub_lanes,
        }
    }

    #[inline]
    fn kernel(&self, c: f32) -> f32 {
        match self.lobe {
            Lobe::Ggx => brdf::specular_kernel(c, self.shape),
            Lobe::Charlie => brdf::charlie_kernel(c, self.shape),
        }
    }

    /// The bright set's contribution to the texel in direction `d`.
    #[inline]
    fn eval(&self, d: Vec3) -> Vec3 {
        if self.lobe == Lobe::Ggx {
            #[cfg(target_arch = "x86_64")]
            if crate::simd::avx2() {
                // SAFETY: the CPU has AVX2 (crate::simd::avx2 checked it).
                return unsafe { self.eval_ggx_avx2(d) };
            }
            return self.eval_ggx(d);
        }
        self.eval_scalar(d)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn eval_ggx_avx2(&self, d: Vec3) -> Vec3 {
        self.eval_ggx(d)
    }

    /// [`Self::eval`] for GGX, eight pixels of a tile at a time; both builds perform the
    /// same operations in the same order.
    #[inline(always)]
    fn eval_ggx(&self, d: Vec3) -> Vec3 {
        let mut sum = Vec3::ZERO;
        let mut acc = [[0.0f32; BRIGHT_LANES]; 3];
        let mut points = [[0.0f32; BRIGHT_LANES]; 3];
        let dd = outer(d);
        for (i, tc) in self.tile_chunks.iter().enumerate() {
            // The far tiles, eight at a time ([`Self::as_point`] lane by lane); the near ones
            // are marked for their quarters.
            let mut near = [false; BRIGHT_LANES];
            for j in 0..BRIGHT_LANES {
                let c = tc.dir.dot(d, j);
                let [k0, k1, k2] = brdf::specular_kernel_taylor(c, self.shape);
                near[j] = c >= tc.far[j];
                // 1 or 0 as a factor: a select of the sum compiles to masked stores.
                let seen = if !near[j] && c > 0.0 { 1.0 } else { 0.0 };
                for ch in 0..3 {
                    let s = &tc.second[ch];
                    let first = tc.first[ch].dot(d, j);
                    let second = ((dd[0] * s[0][j] + dd[1] * s[1][j]) + (dd[2] * s[2][j]))
                        + ((dd[3] * s[3][j] + dd[4] * s[4][j]) + (dd[5] * s[5][j]));
                    points[ch][j] +=
                        moment_term(tc.energy[ch][j], [k0, k1, k2], first, second) * seen;
                }
            }
            for (j, _) in near.iter().enumerate().filter(|(_, &n)| n) {
                let t = i * BRIGHT_LANES + j;
                self.near_tile(t, d, &dd, &mut sum, &mut acc);
            }
        }
        let lanes = |a: &[f32; BRIGHT_LANES]| {
            ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7]))
        };
        let points = Vec3::new(lanes(&points[0]), lanes(&points[1]), lanes(&points[2]));
        let pixels = Vec3::new(lanes(&acc[0]), lanes(&acc[1]), lanes(&acc[2]));
        (points + sum + pixels) / self.norm
    }

    /// Tile `t`'s quarters for a lobe at `d` too near to see the tile as a point: each far
    /// quarter as a point (added to `sum`), the others' pixels eight at a time (into `acc`).
    #[inline(always)]
    fn near_tile(
        &self,
        t: usize,
        d: Vec3,
        dd: &[f32; 6],
        sum: &mut Vec3,
        acc: &mut [[f32; BRIGHT_LANES]; 3],
    ) {
        let tile = &self.bright.tiles[t];
        for (q, (quarter, &far)) in tile.quarters.iter().zip(&self.far_quarters[t]).enumerate() {
            if let Some(e) = self.as_point(quarter, far, d, dd) {
                *sum += e;
                continue;
            }
            for ch in &self.chunks[t][q] {
                let (mut c, mut k) = ([0.0f32; BRIGHT_LANES], [0.0f32; BRIGHT_LANES]);
                let mut refine = false;
                for j in 0..BRIGHT_LANES {
                    c[j] = ch.dir.dot(d, j);
                    k[j] = brdf::specular_kernel_lane(c[j], self.shape) * ch.omega[j];
                    refine |= ch.omega[j] > 0.0 && self.refines(c[j]);
                }
                if refine {
                    // Every lane's sub-cells, in the order and with the kernel of
                    // [`Self::refined`] (the same bits), kept where the lane refines.
                    let m2 = self.split * self.split;
                    let mut refined = [0.0f32; BRIGHT_LANES];
                    for sub in &self.sub_lanes[ch.sub as usize..][..m2] {
                        for j in 0..BRIGHT_LANES {
                            let c = sub.dir.dot(d, j);
                            refined[j] += brdf::specular_kernel_lane(c, self.shape) * sub.omega[j];
                        }
                    }
                    for j in 0..BRIGHT_LANES {
                        if ch.omega[j] > 0.0 && self.refines(c[j]) {
                            k[j] = refined[j];
                        }
                    }
                }
                for (a, r) in acc.iter_mut().zip(&ch.radiance) {
                    for j in 0..BRIGHT_LANES {
                        a[j] += r[j] * k[j];
                    }
                }
            }
        }
    }

    /// [`Self::eval`] pixel by pixel (the Charlie lobe).
    fn eval_scalar(&self, d: Vec3) -> Vec3 {
        let mut sum = Vec3::ZERO;
        for &k in self.bright.tiles.iter().flat_map(|t| &t.pixels) {
            let k = k as usize;
            let p = &self.bright.pixels[k];
            let c = d.dot(p.dir);
            let refine = self.refines(c);
            if c <= 0.0 && !refine {
                continue;
            }
            let k_int = if refine {
                self.refined(k, d)
            } else {
                self.kernel(c) * p.solid_angle
            };
            sum += p.radiance * k_int;
        }
        sum / self.norm
    }

    /// A tile's GGX contribution from its moments, where the lobe at `d` is far enough from
    /// it (`d . tile.dir < far`); `None` where its pixels are taken one by one. `dd` is
    /// [`outer`] of `d`.
    #[inline(always)]
    fn as_point(&self, tile: &Tile, far: f32, d: Vec3, dd: &[f32; 6]) -> Option<Vec3> {
        let c = d.dot(tile.dir);
        (c < far).then(|| {
            if c > 0.0 {
                // Σ w K(d . p) with d . p = c + d . (p - dir), to second order.
                let [k0, k1, k2] = brdf::specular_kernel_taylor(c, self.shape);
                Vec3::from_array(std::array::from_fn(|ch| {
                    let q: f32 = (0..6).map(|j| tile.second[ch][j] * dd[j]).sum();
                    moment_term(tile.energy[ch], [k0, k1, k2], d.dot(tile.first[ch]), q)
                }))
            } else {
                Vec3::ZERO
            }
        })
    }

    /// Whether a pixel at `c = d . dir` from the lobe is integrated over its sub-cells.
    #[inline(always)]
    fn refines(&self, c: f32) -> bool {
        self.split > 1 && c > self.near.0 && c < self.near.1
    }

    /// Bright pixel `k`'s kernel integral over its sub-cells, for the lobe at `d`.
    #[inline(always)]
    fn refined(&self, k: usize, d: Vec3) -> f32 {
        let m2 = self.split * self.split;
        self.subcells[k * m2..(k + 1) * m2]
            .iter()
            .map(|&(dir, omega)| self.kernel(d.dot(dir)) * omega)
            .sum::<f32>()
    }
}

/// One channel of a far tile's term: `Σ w K(d . p)` to second order in `d . (p - dir)`,
/// from its energy, the kernel's Taylor terms `k` at `d . dir`, and `d` against its first
/// (`first`) and second (`second`) moments; never below 0.
#[inline(always)]
fn moment_term(energy: f32, [k0, k1, k2]: [f32; 3], first: f32, second: f32) -> f32 {
    (energy * k0 + k1 * first + 0.5 * k2 * second).max(0.0)
}

/// `d dᵀ` as `[xx, yy, zz, 2xy, 2xz, 2yz]`, so `dᵀ S d` is its dot with a [`Tile::second`].
#[inline(always)]
fn outer(d: Vec3) -> [f32; 6] {
    [
        d.x * d.x,
        d.y * d.y,
        d.z * d.z,
        2.0 * d.x * d.y,
        2.0 * d.x * d.z,
        2.0 * d.y * d.z,
    ]
}

/// What a level's filter reads.
pub struct Sources<'a> {
    /// The resampled chain (level 0 and r = 0 levels are copied from it).
    pub skybox: &'a [Cube],
    /// The lookup chain without the bright set.
    pub dim: &'a SeamlessChain,
    /// The bright set, integrated exactly.
    pub bright: &'a BrightSet,
    /// Width and height of the lat-long source.
    pub source: (usize, usize),
}

/// Texels of a level `size` wide whose error is estimated: about 1500 of them, or all.
fn in_estimate_subset(i: usize, size: usize) -> bool {
    let stride = (6 * size * size / 1536).max(1) as u64;
    stride == 1 || sampling_hash(i as u64).is_multiple_of(stride)
}

fn sampling_hash(x: u64) -> u64 {
    let mut z = x.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z ^ (z >> 31)
}

/// Side of the square tiles of texels filtered one after another.
const TILE: usize = 8;

/// Every texel index of a level `size` wide, tile by tile ([`TILE`] x [`TILE`] within each
/// face): neighbouring texels' lobes read mostly the same source texels, so a tile's reads
/// stay in the nearest cache where a row's would not.
fn tile_order(size: usize) -> Vec<usize> {
    let mut order = Vec::with_capacity(6 * size * size);
    for face in 0..6 {
        for ty in (0..size).step_by(TILE) {
            for tx in (0..size).step_by(TILE) {
                for y in ty..(ty + TILE).min(size) {
                    for x in tx..(tx + TILE).min(size) {
                        order.push((face * size + y) * size + x);
                    }
                }
            }
        }
    }
    order
}

/// Face width of the node grid a level's sampled part is computed on, for a lobe at `alpha`
/// over texels `size` wide: nodes evenly spaced in the angles `atan(s)`, `atan(t)` of the
/// face coordinates, so no farther apart anywhere (by the most, at a face's centre) than
/// `1 / NODES_PER_WIDTH` of the GGX lobe's width `2 alpha`, and at least `MIN_NODES`
/// across; or `size` itself (every texel sampled) where that grid would not be at most half
/// as fine as the level. The Charlie lobe is sampled at every texel.
pub fn node_grid(lobe: Lobe, alpha: f64, size: usize) -> usize {
    if lobe != Lobe::Ggx {
        return size;
    }
    // Spacing (pi / 2) / m at a face's centre <= 2 alpha / NODES_PER_WIDTH. (A grid even in
    // the face coordinates and as fine at the centre is up to twice as fine in angle at the
    // edges: (63 + 4)^2 nodes a face at r = 0.2 instead of (50 + 4)^2.)
    let m = (NODES_PER_WIDTH * FRAC_PI_4 / alpha.max(1e-6))
        .ceil()
        .max(MIN_NODES as f64);
    if m > (size / 2) as f64 {
        size
    } else {
        m as usize
    }
}

/// Fewest nodes across a face: coarser grids reach too far past the face's edges, where its
/// coordinates stretch.
const MIN_NODES: usize = 12;

/// Nodes per GGX lobe width (`2 alpha`) of a level's node grid.
pub const NODES_PER_WIDTH: f64 = 2.5;

/// Nodes the interpolation reads on either axis (Lagrange of degree `POINTS - 1`).
const POINTS: usize = 6;

/// Nodes beyond each face edge. A texel in the grid's interior reads the [`POINTS`] nodes
/// centred on it; one within half a node of an edge reads them one node off centre, so two
/// suffice.
const MARGIN: usize = POINTS / 2 - 1;

/// A level's sampled part at the nodes of an `m`-wide grid on each face (with [`MARGIN`]
/// nodes past the edges, on the face's plane extended), evenly spaced in the angles
/// `atan(s)`, `atan(t)` of the face coordinates and read back by Lagrange interpolation in
/// them.
struct NodeGrid {
    m: usize,
    values: Vec<DVec3>,
}

impl NodeGrid {
    fn node_dir(m: usize, face: usize, i: usize, j: usize) -> Vec3 {
        // Evenly spaced in the angle atan(c), as the texels of an equi-angular cube are.
        let c = |k: usize| {
            let u = 2.0 * (k as f64 - MARGIN as f64 + 0.5) / m as f64 - 1.0;
            (u * FRAC_PI_4).tan() as f32
        };
        cube::face_point(face, c(i), c(j)).normalize()
    }

    fn new(m: usize, f: impl Fn(Vec3) -> DVec3 + Sync) -> NodeGrid {
        use rayon::prelude::*;
        let w = m + 2 * MARGIN;
        let values = (0..6 * w * w)
            .into_par_iter()
            .map(|k| {
                let (face, r) = (k / (w * w), k % (w * w));
                f(Self::node_dir(m, face, r % w, r / w))
            })
            .collect();
        NodeGrid { m, values }
    }

    /// The first of the [`POINTS`] nodes around face coordinate `c`, and their weights.
    fn weights(&self, c: f32) -> (usize, [f64; POINTS]) {
        let u = (c as f64).atan() / FRAC_PI_4;
        let g = (u + 1.0) * 0.5 * self.m as f64 - 0.5 + MARGIN as f64;
        let i0 = g.floor();
        let t = g - i0;
        // The stencil centred on the interval holding g, moved inside the nodes at the edges.
        let centred = i0 as i64 + 1 - (POINTS / 2) as i64;
        let last = (self.m + 2 * MARGIN - POINTS) as i64;
        let start = centred.clamp(0, last);
        let first = POINTS as f64 / 2.0 - 1.0 - (start - centred) as f64;
        let w = std::array::from_fn(|j| {
            let xj = j as f64 - first;
            (0..POINTS)
                .filter(|&k| k != j)
                .map(|k| {
                    let xk = k as f64 - first;
                    (t - xk) / (xj - xk)
                })
                .product()
        });
        (start as usize, w)
    }

    /// [`Self::weights`] at the texel centres of a face `size` wide, by column (or row).
    fn texel_weights(&self, size: usize) -> Vec<(usize, [f64; POINTS])> {
        (0..size)
            .map(|x| self.weights(cube::texel_coord(size, x)))
            .collect()
    }

    /// The interpolated value on `face` between the nodes and weights `(x0, wx)` of a
    /// column and `(y0, wy)` of a row (from [`Self::weights`]).
    fn at(
        &self,
        face: usize,
        &(x0, wx): &(usize, [f64; POINTS]),
        &(y0, wy): &(usize, [f64; POINTS]),
    ) -> DVec3 {
        let w = self.m + 2 * MARGIN;
        let mut sum = DVec3::ZERO;
        for (b, wyb) in wy.iter().enumerate() {
            let row = (face * w + y0 + b) * w + x0;
            let mut r = DVec3::ZERO;
            for (a, wxa) in wx.iter().enumerate() {
                r += self.values[row + a] * *wxa;
            }
            sum += r * *wyb;
        }
        sum
    }
}

/// The parts of a level's estimated relative RMSE (solid-angle weighted, worst channel, over
/// the level's mean, on the estimate's subset of texels).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Estimate {
    /// Of the sampling: `E(N)` against `E(N/2)` at the texels themselves.
    pub sampling: f64,
    /// Of the node grid: the interpolated values against `E(N)` sampled at the texels
    /// themselves (0 when every texel was sampled).
    pub interpolation: f64,
}

impl Estimate {
    /// The level's estimated error: the larger part. The interpolation part holds the
    /// interpolation's own error plus sampling noise (the texels' and the nodes', which the
    /// interpolation averages down), so adding the sampling part to it would count that
    /// noise twice; if each part bounds its own error, the truth is at most sqrt(2) times
    /// their maximum.
    pub fn total(&self) -> f64 {
        self.sampling.max(self.interpolation)
    }
}

/// One texel of the estimate's subset: `E(N)` and `E(N/2)` sampled at the texel, the value
/// the level holds there before the bright set (the interpolated one on a node grid), and
/// the bright set's term.
#[derive(Clone, Copy, Debug)]
struct SubsetTexel {
    index: usize,
    full: DVec3,
    half: DVec3,
    value: DVec3,
    bright: Vec3,
}

/// A pilot's run over a level's estimate subset at one sample count: its estimate, and the
/// texels' values, which the level's own run at that count takes instead of sampling them
/// again.
pub struct Pilot {
    samples: u32,
    texels: Vec<SubsetTexel>,
    /// The estimated relative RMSE of sampling.
    pub estimate: f64,
}

impl Pilot {
    fn get(&self, samples: u32, i: usize) -> Option<&SubsetTexel> {
        if samples != self.samples {
            return None;
        }
        let k = self.texels.binary_search_by_key(&i, |t| t.index).ok()?;
        Some(&self.texels[k])
    }
}

/// Filters one level with `samples` per texel, its sampled part on a node grid `grid` wide
/// (`size`: at every texel), reusing the subset texels of a `pilot` at the same count;
/// returns the level and its estimated relative RMSE.
pub fn filter_level(
    level: (Lobe, usize, f32, u32),
    grid: usize,
    src: &Sources,
    method: &Method,
    level_key: u64,
    pilot: Option<&Pilot>,
) -> (Cube, Estimate) {
    let (cube, est, _) = run_level(
        level,
        grid,
        (src, None),
        method,
        level_key,
        Some(pilot),
        None,
    );
    (cube.expect("every texel filtered"), est)
}

/// The estimated relative RMSE of sampling [`filter_level`] would report, from the texels of
/// the estimate's subset alone (their mean standing in for the level's): a pilot, ~1.5 % of
/// a large level's work. A `previous` pilot at half the count lends its values as this
/// one's `E(N/2)` (the same point set).
pub fn pilot_estimate(
    level: (Lobe, usize, f32, u32),
    src: &Sources,
    method: &Method,
    level_key: u64,
    previous: Option<&Pilot>,
) -> Pilot {
    run_level(
        level,
        level.1,
        (src, None),
        method,
        level_key,
        None,
        previous,
    )
    .2
    .expect("a pilot's texels")
}

/// Filters a level (`whole`, with an optional pilot to reuse) or only its estimate subset
/// (`None`: a pilot), taking `E(N/2)` from a `previous` pilot at half the count where given,
/// and the bright set's term from `term` where given (else made here).
fn run_level(
    (lobe, size, roughness, samples): (Lobe, usize, f32, u32),
    grid: usize,
    (src, term): (&Sources, Option<&BrightTerm>),
    method: &Method,
    level_key: u64,
    whole: Option<Option<&Pilot>>,
    previous: Option<&Pilot>,
) -> (Option<Cube>, Estimate, Option<Pilot>) {
    if copies_skybox(lobe, roughness, samples) {
        let c = match src.skybox.iter().find(|c| c.size == size) {
            // Copied in parallel: level 0 is megabytes of fresh pages.
            Some(c) => {
                use rayon::prelude::*;
                Cube {
                    size,
                    data: c.data.par_iter().copied().collect(),
                }
            }
            None => src.skybox[0].downsample(size),
        };
        return (Some(c), Estimate::default(), None);
    }
    let subset_only = whole.is_none();
    let pilot = whole.flatten();
    let alpha = level_alpha(lobe, roughness);
    let (n, half) = (samples.max(2), (samples / 2).max(1));
    let base = src.dim.base_size();
    let sets = |shift| {
        [
            Taps::new(
                src.dim,
                &sample_set(0..n, n, (lobe, alpha), base, method, shift),
            ),
            Taps::new(
                src.dim,
                &sample_set(0..half, half, (lobe, alpha), base, method, shift),
            ),
        ]
    };
    let fixed = (!method.per_texel_rotation).then(|| sets((0.0, 0.0)));
    // Nodes need one point set for all (the grid is off under per-texel rotation).
    let nodes = match &fixed {
        Some([full, _]) if grid < size && !subset_only => {
            let g = NodeGrid::new(grid, |d| {
                let (t, b) = tangents(d);
                full.weighted_mean(src.dim, [t, b, d])
            });
            // The weights of a texel column (or row), shared by every texel in it.
            let w = g.texel_weights(size);
            Some((g, w))
        }
        _ => None,
    };
    let own;
    let term = match term {
        Some(t) => t,
        None => {
            own = BrightTerm::new(src.bright, src.source, lobe, alpha);
            &own
        }
    };
    let texels: Vec<usize> = if subset_only {
        (0..6 * size * size)
            .filter(|&i| in_estimate_subset(i, size))
            .collect()
    } else {
        tile_order(size)
    };
    // Per texel: its value, and on the estimate's subset (~1.5 % of texels, boxed so the
    // rest stay small) what the estimate is made of.
    type Texel = (Vec3, Option<Box<SubsetTexel>>);
    let per_texel: Vec<Texel> = {
        use rayon::prelude::*;
        texels
            .par_iter()
            .map(|&i| {
                let (face, k) = (i / (size * size), i % (size * size));
                let (sc, tc) = (
                    cube::texel_coord(size, k % size),
                    cube::texel_coord(size, k / size),
                );
                let d = cube::face_point(face, sc, tc).normalize();
                // Before the bright set: interpolated from the nodes where there is a grid.
                let interpolated = nodes
                    .as_ref()
                    .map(|(g, w)| g.at(face, &w[k % size], &w[k / size]));
                let texel = |v: DVec3, bright: Vec3| v.max(DVec3::ZERO).as_vec3() + bright;
                let subset = in_estimate_subset(i, size);
                if let Some(p) = pilot.filter(|_| subset).and_then(|p| p.get(n, i)) {
                    let value = interpolated.unwrap_or(p.full);
                    return (
                        texel(value, p.bright),
                        Some(Box::new(SubsetTexel { value, ..*p })),
                    );
                }
                let bright = term.eval(d);
                if let (Some(v), false) = (interpolated, subset) {
                    return (texel(v, bright), None);
                }
                let (t, b) = tangents(d);
                let own;
                let [full, coarse] = match &fixed {
                    Some(s) => s,
                    None => {
                        own = sets(sampling::shift_for((level_key << 40) ^ i as u64));
                        &own
                    }
                };
                let frame = [t, b, d];
                let e = full.weighted_mean(src.dim, frame);
                let value = interpolated.unwrap_or(e);
                if !subset {
                    return (texel(value, bright), None);
                }
                let half = match previous.and_then(|p| p.get(half, i)) {
                    Some(t) => t.full,
                    None => coarse.weighted_mean(src.dim, frame),
                };
                let sub = SubsetTexel {
                    index: i,
                    full: e,
                    half,
                    value,
                    bright,
                };
                (texel(value, bright), Some(Box::new(sub)))
            })
            .collect()
    };
    // Back to index order (the subset is in it already).
    let mut values = vec![Vec3::ZERO; if subset_only { 0 } else { texels.len() }];
    let mut subset: Vec<SubsetTexel> = Vec::new();
    for (&i, (v, sub)) in texels.iter().zip(per_texel) {
        if !subset_only {
            values[i] = v;
        }
        if let Some(t) = sub {
            subset.push(*t);
        }
    }
    if !subset_only {
        subset.sort_by_key(|t| t.index);
    }
    let omega = cube::face_solid_angles(size);
    let (mut wsum, mut mean, mut esum) = (0.0f64, DVec3::ZERO, 0.0f64);
    let (mut var_s, mut var_i) = (DVec3::ZERO, DVec3::ZERO);
    let mut add = |i: usize, v: Vec3| {
        let w = omega[i % (size * size)];
        wsum += w;
        mean += v.as_dvec3() * w;
    };
    if subset_only {
        // A pilot's texels are all in the subset: each one's value as the level has it.
        for t in &subset {
            add(t.index, t.value.max(DVec3::ZERO).as_vec3() + t.bright);
        }
    } else {
        for (i, &v) in values.iter().enumerate() {
            add(i, v);
        }
    }
    for t in &subset {
        // E(N/2) - E(N), and the interpolated value - E(N) (0 without a grid).
        let w = omega[t.index % (size * size)];
        let (s, d) = (t.half - t.full, t.value - t.full);
        esum += w;
        var_s += s * s * w;
        var_i += d * d * w;
    }
    let mean = mean / wsum;
    let rel = |var: DVec3| {
        (0..3)
            .map(|c| {
                if mean[c] > 0.0 {
                    (var[c] / esum).sqrt() / mean[c]
                } else {
                    0.0
                }
            })
            .fold(0.0, f64::max)
    };
    let est = Estimate {
        sampling: rel(var_s),
        interpolation: if nodes.is_some() { rel(var_i) } else { 0.0 },
    };
    if subset_only {
        let pilot = Pilot {
            samples: n,
            texels: subset,
            estimate: est.sampling,
        };
        return (None, est, Some(pilot));
    }
    let cube = Cube {
        size,
        data: values.iter().map(|v| v.to_array()).collect(),
    };
    // The subset's texels, for a run at this count on another grid or at twice it.
    let texels = Pilot {
        samples: n,
        texels: subset,
        estimate: est.sampling,
    };
    (Some(cube), est, Some(texels))
}

/// GGX alpha, or the Charlie lobe's, of perceptual roughness `r`.
fn level_alpha(lobe: Lobe, r: f32) -> f64 {
    match lobe {
        Lobe::Ggx => (r as f64).powi(2),
        Lobe::Charlie => brdf::charlie_alpha(r as f64),
    }
}

/// The node grid [`filter_level`] uses for a level unless told otherwise.
pub fn default_grid(lobe: Lobe, size: usize, roughness: f32, method: &Method) -> usize {
    if !method.uses_node_grids() {
        size
    } else {
        node_grid(lobe, level_alpha(lobe, roughness), size)
    }
}

/// Whether a level is a copy of the skybox's level of its size rather than filtered: GGX at
/// r = 0 (a mirror), or any level planned with no samples (outside a scene's range).
pub fn copies_skybox(lobe: Lobe, roughness: f32, samples: u32) -> bool {
    samples == 0 || (lobe == Lobe::Ggx && roughness <= 0.0)
}

/// Filters every level of `plan` with `lobe`.
pub fn prefilter(
    lobe: Lobe,
    plan: &[LevelPlan],
    src: &Sources,
    method: &Method,
) -> Vec<(Cube, LevelReport)> {
    plan.iter()
        .enumerate()
        .map(|(k, level)| {
            let grid = default_grid(lobe, level.size, level.roughness, method);
            let (cube, est) = filter_level(
                (lobe, level.size, level.roughness, level.samples),
                grid,
                src,
                method,
                k as u64,
                None,
            );
            let samples = if copies_skybox(lobe, level.roughness, level.samples) {
                0
            } else {
                level.samples.max(2)
            };
            (
                cube,
                LevelReport {
                    samples,
                    grid: if samples == 0 { 0 } else { grid },
                    estimated_rel_rmse: est.total(),
                },
            )
        })
        .collect()
}

/// How far below a `--max-error` target the estimate must fall: the estimate is tested never
/// to fall below half the true error, so half the target bounds the truth.
pub const TARGET_SAFETY: f64 = 0.5;

/// The sample count at which an estimate `e` at `n` samples falls to `goal` if the error
/// falls as `1 / N` (as the estimate itself assumes), with a tenth more in hand: at least
/// 5/4 of `n`, a multiple of 16, at most `max`.
pub fn next_count(n: u32, e: f64, goal: f64, max: u32) -> u32 {
    let ratio = if e.is_finite() && goal > 0.0 {
        (1.1 * e / goal).clamp(1.25, 64.0)
    } else {
        2.0
    };
    let want = (n as f64 * ratio).ceil() as u32;
    want.div_ceil(16).saturating_mul(16).min(max)
}

/// Filters one level with few samples (from `start`, each miss raised to the count the last
/// estimate predicts, [`next_count`], at most `max`) whose
/// estimated relative RMSE is at most `target * TARGET_SAFETY`, starting on a node grid
/// `grid` wide ([`default_grid`] unless testing); where the estimate misses and its
/// interpolation part outweighs its sampling part, the grid doubles instead (up to every
/// texel).
#[allow(clippy::too_many_arguments)]
pub fn filter_level_to_target(
    lobe: Lobe,
    level: &LevelPlan,
    src: &Sources,
    method: &Method,
    level_key: u64,
    target: f64,
    (start, max): (u32, u32),
    grid: usize,
) -> (Cube, LevelReport) {
    let copy = copies_skybox(lobe, level.roughness, level.samples);
    let key = (lobe, level.size, level.roughness);
    let mut n = if copy { 0 } else { start.max(2) };
    let mut grid = grid.min(level.size);
    let goal = target * TARGET_SAFETY;
    // Pilots on the estimate's texels find the count; the level is then filtered once (and
    // refined again in the rare case its own estimate, over the whole level's mean, misses).
    // Every pilot is kept, and the estimate subset of each whole run: their texels serve a
    // run at the same count (on a finer grid) and lend E(N/2) to one at twice it.
    let mut runs: Vec<Pilot> = Vec::new();
    // The bright set's term, made once for the level's pilots and runs.
    let term = (!copy).then(|| {
        BrightTerm::new(
            src.bright,
            src.source,
            lobe,
            level_alpha(lobe, level.roughness),
        )
    });
    let with_term = (src, term.as_ref());
    loop {
        // A small level's subset is most of it: filtering it whole costs no more.
        let pilots = 6 * level.size * level.size >= 4 * 1536;
        let at = |runs: &[Pilot], count: u32| runs.iter().position(|p| p.samples == count);
        while pilots && !copy && n < max {
            if runs.iter().any(|p| p.samples == n && p.estimate <= goal) {
                break; // met at this count before the grid was refined
            }
            let previous = at(&runs, n / 2).map(|k| &runs[k]);
            let p = run_level(
                (key.0, key.1, key.2, n),
                level.size,
                with_term,
                method,
                level_key,
                None,
                previous,
            )
            .2
            .expect("a pilot's texels");
            let e = p.estimate;
            runs.push(p);
            if e <= goal {
                break;
            }
            n = next_count(n, e, goal, max);
        }
        let (same, previous) = (at(&runs, n), at(&runs, n / 2));
        let (cube, est, texels) = run_level(
            (key.0, key.1, key.2, n),
            grid,
            with_term,
            method,
            level_key,
            Some(same.map(|k| &runs[k])),
            previous.map(|k| &runs[k]),
        );
        let cube = cube.expect("every texel filtered");
        // This run's subset replaces a pilot's at the same count (the same sampled values).
        runs.retain(|p| p.samples != n);
        runs.extend(texels);
        let refine_grid = grid < level.size && est.interpolation > est.sampling;
        if est.total() <= goal || copy || (n >= max && !refine_grid) {
            return (
                cube,
                LevelReport {
                    samples: n,
                    grid: if copy { 0 } else { grid },
                    estimated_rel_rmse: est.total(),
                },
            );
        }
        if refine_grid {
            grid = if 2 * grid > level.size / 2 {
                level.size
            } else {
                2 * grid
            };
        } else {
            n = next_count(n, est.total(), goal, max);
        }
    }
}

/// Roughness of level `k` of `levels` under the default linear mapping `r_k = k / (levels - 1)`.
pub fn linear_roughness(k: usize, levels: usize) -> f32 {
    if levels <= 1 {
        0.0
    } else {
        k as f32 / (levels - 1) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn next_count_is_where_the_estimate_meets_the_goal_under_the_1_over_n_law() {
        // Twice the goal at 384: 1.1 * 2 * 384 = 844.8, up to whole chunks of 16.
        assert_eq!(next_count(384, 0.02, 0.01, 1 << 16), 848);
        // Barely over: still a quarter more, so a noisy estimate cannot creep up.
        assert_eq!(next_count(384, 0.0101, 0.01, 1 << 16), 480);
        // Never past the cap; an estimate that is not a number doubles.
        assert_eq!(next_count(4096, 0.5, 0.01, 8192), 8192);
        assert_eq!(next_count(96, f64::NAN, 0.01, 1 << 16), 192);
        for (n, e) in [(96u32, 0.031), (100, 0.013), (2048, 0.0077), (3000, 0.02)] {
            let m = next_count(n, e, 0.005, 1 << 20);
            assert_eq!(m % 16, 0, "{n} {e}: {m}");
            // At m the law puts the estimate at or below the goal.
            assert!(e * n as f64 / m as f64 <= 0.005, "{n} {e}: {m}");
        }
    }

    #[test]
    fn far_tiles_seen_as_points_with_their_moments_are_within_1e_3_of_their_pixels() {
        use crate::input::Environment;
        // Bright regions of three shapes, coloured unevenly: a full window at the equator,
        // a sparse scatter (tiles with gaps, whose centres are off their squares'), and a
        // patch near the pole where pixels are far from square.
        let (w, h) = (1024, 512);
        let mut env = Environment::from_fn(w, h, |_| [0.5; 3]);
        let mut light = |r: usize, c: usize| {
            env.pixels[r * w + c] = [2e3 + 40.0 * (c % 7) as f32, 1.5e3 + 9.0 * r as f32, 1e3]
        };
        for r in 240..264 {
            (100..124).for_each(|c| light(r, c));
            (400..432)
                .filter(|c| (r * 3 + c) % 5 < 2)
                .for_each(|c| light(r, c));
        }
        for r in 3..12 {
            (700..716).for_each(|c| light(r, c));
        }
        let set = BrightSet::select(&env, crate::bright::DEFAULT_FACTOR, 1 << 20);
        assert!(set.tiles.len() > 20);
        for alpha in [0.04f64, 0.16, 0.36, 0.64, 1.0] {
            let term = BrightTerm::new(&set, (w, h), Lobe::Ggx, alpha);
            let mut checked = 0;
            let far = term.tile_chunks.iter().flat_map(|c| c.far);
            let groups = set.tiles.iter().zip(far).chain(
                set.tiles
                    .iter()
                    .zip(&term.far_quarters)
                    .flat_map(|(t, f)| t.quarters.iter().zip(f.iter().copied())),
            );
            for (tile, far) in groups {
                let (t, b) = tangents(tile.dir);
                // Its far bound: FAR_TILE_RADII + 1 radii, or past the refined ring.
                let bound = far.clamp(-1.0, 1.0).acos();
                assert!(bound >= (FAR_TILE_RADII + 1.0) * tile.radius - 1e-6);
                for step in [1.0f32, 1.5, 2.5, 4.0] {
                    let angle = step * bound + 1e-4;
                    // Lobes above the horizon of the whole tile.
                    if angle + tile.radius >= 0.5 * std::f32::consts::PI {
                        continue;
                    }
                    for k in 0..12 {
                        let phi = k as f32 * std::f32::consts::PI / 6.0;
                        let d = (tile.dir * angle.cos()
                            + (t * phi.cos() + b * phi.sin()) * angle.sin())
                        .normalize();
                        let dd = outer(d);
                        let got = term.as_point(tile, far, d, &dd).expect("a far lobe");
                        let want = tile.pixels.iter().fold(DVec3::ZERO, |acc, &i| {
                            let p = &set.pixels[i as usize];
                            let c = d.as_dvec3().dot(p.dir.as_dvec3());
                            let kernel = brdf::d_ggx(((1.0 + c) / 2.0).sqrt(), alpha) * c;
                            acc + p.radiance.as_dvec3() * (p.solid_angle as f64 * kernel)
                        });
                        for ch in 0..3 {
                            let err = (got[ch] as f64 - want[ch]).abs() / want[ch];
                            assert!(
                                err <= 1e-3,
                                "alpha {alpha}, tile of {} px at {}, {step} x far: {} vs {} ({err:.1e})",
                                tile.pixels.len(),
                                tile.dir,
                                got[ch],
                                want[ch]
                            );
                        }
                        checked += 1;
                    }
                }
            }
            assert!(checked > 1000, "{checked} lobes checked at alpha {alpha}");
        }
    }

    #[test]
    fn node_grid_interpolation_is_exact_for_quintic_polynomials_in_the_angles_up_to_the_face_edges()
    {
        // In the angles u = atan(c) / (pi / 4) of the face coordinates, which the nodes are
        // evenly spaced in.
        let p = |x: f64, y: f64| 1.0 + x - 2.0 * x.powi(5) + 0.5 * x * x * y.powi(3) + y.powi(5);
        let angle = |c: f64| c.atan() / FRAC_PI_4;
        let m = 12;
        let w = m + 2 * MARGIN;
        let c = |k: usize| 2.0 * (k as f64 - MARGIN as f64 + 0.5) / m as f64 - 1.0;
        let values = (0..6 * w * w)
            .map(|k| {
                let (f, r) = (k / (w * w), k % (w * w));
                DVec3::splat(p(c(r % w), c(r / w)) * (f + 1) as f64)
            })
            .collect();
        let grid = NodeGrid { m, values };
        for f in 0..6 {
            for (sc, tc) in [(-0.999, 0.3), (0.0, 0.0), (0.97, -0.999), (0.42, 0.999)] {
                let got = grid.at(f, &grid.weights(sc), &grid.weights(tc)).x;
                let want = p(angle(sc as f64), angle(tc as f64)) * (f + 1) as f64;
                assert!(
                    (got - want).abs() < 1e-9 * want.abs().max(1.0),
                    "{got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn node_grids_only_where_the_lobe_spans_several_texels() {
        // r = 0.2 at 128 px: 2.5 (pi / 4) / 0.04 = 49.1 nodes; at 64 px that is not half as
        // fine.
        assert_eq!(node_grid(Lobe::Ggx, 0.04, 128), 50);
        assert_eq!(node_grid(Lobe::Ggx, 0.04, 64), 64);
        // Never coarser than MIN_NODES, and a 16 px level cannot halve that.
        assert_eq!(node_grid(Lobe::Ggx, 1.0, 32), MIN_NODES);
        assert_eq!(node_grid(Lobe::Ggx, 1.0, 16), 16);
        assert_eq!(node_grid(Lobe::Charlie, 0.5, 128), 128);
    }

    #[test]
    fn tangent_frames_are_orthonormal_even_at_the_poles() {
        for n in [
            Vec3::Z,
            -Vec3::Z,
            Vec3::X,
            Vec3::new(0.3, -0.5, 0.81).normalize(),
        ] {
            let (t, b) = tangents(n);
            assert!(t.dot(b).abs() < 1e-6 && t.dot(n).abs() < 1e-6 && b.dot(n).abs() < 1e-6);
            assert!((t.length() - 1.0).abs() < 1e-6 && (b.length() - 1.0).abs() < 1e-6);
        }
    }
}
