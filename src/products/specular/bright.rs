//! The bright set's exact term of a level: every bright source pixel's kernel integral
//! (sub-cells where the lobe is narrow beside it), far tiles and their quarters as points
//! at their energy centres, eight lanes at a time.

use crate::brdf::{self, Lobe};
use crate::bright::{BrightSet, Tile};
use glam::Vec3;

/// The bright set's exact contribution for one lobe and roughness.
pub(super) struct BrightTerm<'a> {
    pub(super) bright: &'a BrightSet,
    pub(super) lobe: Lobe,
    /// GGX alpha, or the Charlie exponent `m`.
    pub(super) shape: f32,
    /// The kernel's integral (1 for Charlie, whose kernel comes normalised).
    pub(super) norm: f32,
    /// Refine a pixel over sub-cells when `d . dir` lies in this range.
    pub(super) near: (f32, f32),
    pub(super) split: usize,
    pub(super) subcells: Vec<(Vec3, f32)>,
    /// Per tile, for each of its quarters: a lobe centred where `d . quarter.dir` is below
    /// this sees the quarter as one point (GGX only).
    pub(super) far_quarters: Vec<Vec<f32>>,
    /// Per tile and quarter, its pixels eight at a time for the GGX loop (empty for Charlie).
    pub(super) chunks: Vec<Vec<Vec<BrightChunk>>>,
    /// The chunks' pixels' sub-cells, `split^2` entries a chunk (GGX only).
    pub(super) sub_lanes: Vec<SubLanes>,
    /// The tiles eight at a time for the GGX loop (empty for Charlie).
    pub(super) tile_chunks: Vec<TileChunk>,
}

/// Eight vectors, structure of arrays.
#[derive(Clone, Copy, Default)]
pub(super) struct VecLanes {
    pub(super) x: [f32; BRIGHT_LANES],
    pub(super) y: [f32; BRIGHT_LANES],
    pub(super) z: [f32; BRIGHT_LANES],
}

impl VecLanes {
    /// Sets lane `j` to `v`.
    #[inline(always)]
    pub(super) fn set(&mut self, j: usize, v: Vec3) {
        (self.x[j], self.y[j], self.z[j]) = (v.x, v.y, v.z);
    }

    /// `d . v` of lane `j`.
    #[inline(always)]
    pub(super) fn dot(&self, d: Vec3, j: usize) -> f32 {
        d.x * self.x[j] + d.y * self.y[j] + d.z * self.z[j]
    }
}

/// Eight tiles' summaries, structure of arrays, for the lobes that see them as points
/// (padding lanes have no energy and are always far).
#[derive(Clone, Copy, Default)]
pub(super) struct TileChunk {
    pub(super) dir: VecLanes,
    /// A lobe centred where `d . dir` is below this sees the tile as one point.
    pub(super) far: [f32; BRIGHT_LANES],
    pub(super) energy: [[f32; BRIGHT_LANES]; 3],
    /// Per channel, the first moment.
    pub(super) first: [VecLanes; 3],
    /// Per channel, the second moment's six entries.
    pub(super) second: [[[f32; BRIGHT_LANES]; 6]; 3],
}

impl TileChunk {
    /// The tiles `group` (at most eight) with their `far` bounds.
    pub(super) fn of(group: &[(&Tile, f32)]) -> Self {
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
pub(super) const BRIGHT_LANES: usize = 8;

/// Eight bright pixels of one tile's quarter, structure of arrays (padding lanes have no
/// weight).
#[derive(Clone, Copy, Default)]
pub(super) struct BrightChunk {
    pub(super) dir: VecLanes,
    pub(super) omega: [f32; BRIGHT_LANES],
    pub(super) radiance: [[f32; BRIGHT_LANES]; 3],
    /// Index into the bright set's pixels (padding: 0, with no weight).
    pub(super) pixel: [u32; BRIGHT_LANES],
    /// Where its pixels' sub-cells start in [`BrightTerm::sub_lanes`].
    pub(super) sub: u32,
}

/// Sub-cell `s` of each of a chunk's eight pixels: direction and solid angle.
#[derive(Clone, Copy, Default)]
pub(super) struct SubLanes {
    pub(super) dir: VecLanes,
    pub(super) omega: [f32; BRIGHT_LANES],
}

impl BrightChunk {
    /// The bright pixels `group` (at most eight).
    pub(super) fn of(bright: &BrightSet, group: &[u32]) -> Self {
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
pub(super) const MAX_SUBCELLS: usize = 1 << 22;

impl<'a> BrightTerm<'a> {
    pub(super) fn new(
        bright: &'a BrightSet,
        (width, height): (usize, usize),
        lobe: Lobe,
        alpha: f64,
    ) -> Self {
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
    pub(super) fn kernel(&self, c: f32) -> f32 {
        match self.lobe {
            Lobe::Ggx => brdf::specular_kernel(c, self.shape),
            Lobe::Charlie => brdf::charlie_kernel(c, self.shape),
        }
    }

    /// The bright set's contribution to the texel in direction `d`.
    #[inline]
    pub(super) fn eval(&self, d: Vec3) -> Vec3 {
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
    pub(super) fn eval_ggx(&self, d: Vec3) -> Vec3 {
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
    pub(super) fn near_tile(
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
    pub(super) fn eval_scalar(&self, d: Vec3) -> Vec3 {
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
    pub(super) fn as_point(&self, tile: &Tile, far: f32, d: Vec3, dd: &[f32; 6]) -> Option<Vec3> {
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
    pub(super) fn refines(&self, c: f32) -> bool {
        self.split > 1 && c > self.near.0 && c < self.near.1
    }

    /// Bright pixel `k`'s kernel integral over its sub-cells, for the lobe at `d`.
    #[inline(always)]
    pub(super) fn refined(&self, k: usize, d: Vec3) -> f32 {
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
pub(super) fn moment_term(energy: f32, [k0, k1, k2]: [f32; 3], first: f32, second: f32) -> f32 {
    (energy * k0 + k1 * first + 0.5 * k2 * second).max(0.0)
}

/// `d dᵀ` as `[xx, yy, zz, 2xy, 2xz, 2yz]`, so `dᵀ S d` is its dot with a [`Tile::second`].
#[inline(always)]
pub(super) fn outer(d: Vec3) -> [f32; 6] {
    [
        d.x * d.x,
        d.y * d.y,
        d.z * d.z,
        2.0 * d.x * d.y,
        2.0 * d.x * d.z,
        2.0 * d.y * d.z,
    ]
}
