//! Cubemaps as CONVENTIONS.md lays them out: texel <-> direction, exact solid angles,
//! solid-angle-weighted mip chains and seamless trilinear lookups.

use glam::Vec3;

/// Number of faces, in the order `+X, -X, +Y, -Y, +Z, -Z`.
pub const FACES: usize = 6;

/// Linear RGB radiance of one texel.
pub type Rgb = [f32; 3];

/// Point `(sc, tc)` of a face in `[-1, 1]^2`, as an unnormalised direction.
#[inline]
pub fn face_point(face: usize, sc: f32, tc: f32) -> Vec3 {
    match face {
        0 => Vec3::new(1.0, -tc, -sc),
        1 => Vec3::new(-1.0, -tc, sc),
        2 => Vec3::new(sc, 1.0, tc),
        3 => Vec3::new(sc, -1.0, -tc),
        4 => Vec3::new(sc, -tc, 1.0),
        _ => Vec3::new(-sc, -tc, -1.0),
    }
}

/// Face coordinate of the centre of texel `i` of a face `n` texels wide.
#[inline]
pub fn texel_coord(n: usize, i: usize) -> f32 {
    2.0 * (i as f32 + 0.5) / n as f32 - 1.0
}

/// Unit direction of the centre of texel `(col, row)` of `face`.
#[inline]
pub fn texel_dir(face: usize, n: usize, col: usize, row: usize) -> Vec3 {
    face_point(face, texel_coord(n, col), texel_coord(n, row)).normalize()
}

/// Face and face coordinates `(sc, tc)` of a (non-zero) direction; ties go to X, then Y.
#[inline(always)]
pub fn dir_to_face(d: Vec3) -> (usize, f32, f32) {
    let (face, sc, tc) = dir_to_face_lanes(d.x, d.y, d.z);
    (face as usize, sc, tc)
}

/// Index into a face `n` wide of face coordinate `c` (clamped to the face).
#[inline]
pub fn coord_to_texel(n: usize, c: f32) -> usize {
    coord_to_texel_lanes(n, c) as usize
}

/// [`dir_to_face`]'s face (as `u32`) and face coordinates, without branches so loops over
/// it vectorise.
#[inline(always)]
pub fn dir_to_face_lanes(x: f32, y: f32, z: f32) -> (u32, f32, f32) {
    let (ax, ay, az) = (x.abs(), y.abs(), z.abs());
    let xm = ax >= ay && ax >= az;
    let ym = !xm && ay >= az;
    let major = if xm {
        ax
    } else if ym {
        ay
    } else {
        az
    };
    let sn = if xm {
        if x > 0.0 {
            -z
        } else {
            z
        }
    } else if ym || z > 0.0 {
        x
    } else {
        -x
    };
    let tn = if ym {
        if y > 0.0 {
            z
        } else {
            -z
        }
    } else {
        -y
    };
    let face: u32 = if xm {
        if x > 0.0 {
            0
        } else {
            1
        }
    } else if ym {
        if y > 0.0 {
            2
        } else {
            3
        }
    } else if z > 0.0 {
        4
    } else {
        5
    };
    let inv = 1.0 / major;
    (face, sn * inv, tn * inv)
}

/// [`coord_to_texel`] as a `u32`, without branches so loops over it vectorise.
#[inline(always)]
pub fn coord_to_texel_lanes(n: usize, c: f32) -> u32 {
    let f = ((c + 1.0) * 0.5 * n as f32).max(0.0).min(n as f32 - 0.5);
    // SAFETY: f is in [0, n - 0.5] (`max` turns a NaN into 0), so it fits a u32.
    unsafe { f.to_int_unchecked::<u32>() }
}

/// Index in [`Cube::data`] of the texel that direction `d` falls in.
#[inline]
pub fn dir_to_index(n: usize, d: Vec3) -> usize {
    let (f, sc, tc) = dir_to_face(d);
    (f * n + coord_to_texel(n, tc)) * n + coord_to_texel(n, sc)
}

#[inline]
fn area_element(x: f64, y: f64) -> f64 {
    (x * y).atan2((x * x + y * y + 1.0).sqrt())
}

/// The solid angle between four corners' area elements `[x0y0, x0y1, x1y0, x1y1]`.
#[inline]
fn between_corners([a00, a01, a10, a11]: [f64; 4]) -> f64 {
    (a00 - a01 - a10 + a11).abs()
}

/// Exact solid angle of texel `(col, row)` of a face `n` wide (the same on every face).
pub fn texel_solid_angle(n: usize, col: usize, row: usize) -> f64 {
    let c = |i: usize| 2.0 * i as f64 / n as f64 - 1.0;
    let (x0, x1, y0, y1) = (c(col), c(col + 1), c(row), c(row + 1));
    between_corners([
        area_element(x0, y0),
        area_element(x0, y1),
        area_element(x1, y0),
        area_element(x1, y1),
    ])
}

/// Solid angles of every texel of one face, row-major (shared by all six faces): the same
/// values as [`texel_solid_angle`], from each corner's area element computed once. Faces up
/// to 512 wide are kept after their first call (a bake asks for each size many times).
pub fn face_solid_angles(n: usize) -> std::sync::Arc<[f64]> {
    use std::sync::{Arc, Mutex};
    static KEPT: Mutex<Vec<(usize, Arc<[f64]>)>> = Mutex::new(Vec::new());
    let kept = |k: &Vec<(usize, Arc<[f64]>)>| k.iter().find(|(m, _)| *m == n).map(|e| e.1.clone());
    if let Some(v) = KEPT.lock().ok().as_deref().and_then(kept) {
        return v;
    }
    let v: Arc<[f64]> = compute_face_solid_angles(n).into();
    if n <= 512 {
        if let Ok(mut k) = KEPT.lock() {
            if kept(&k).is_none() {
                k.push((n, v.clone()));
            }
        }
    }
    v
}

fn compute_face_solid_angles(n: usize) -> Vec<f64> {
    use rayon::prelude::*;
    let c = |i: usize| 2.0 * i as f64 / n as f64 - 1.0;
    let corner: Vec<f64> = (0..(n + 1) * (n + 1))
        .into_par_iter()
        .map(|i| area_element(c(i % (n + 1)), c(i / (n + 1))))
        .collect();
    let at = |col: usize, row: usize| corner[row * (n + 1) + col];
    (0..n * n)
        .into_par_iter()
        .map(|i| {
            let (col, row) = (i % n, i / n);
            between_corners([
                at(col, row),
                at(col, row + 1),
                at(col + 1, row),
                at(col + 1, row + 1),
            ])
        })
        .collect()
}

/// One cube level: six `size x size` faces of RGB, face-major, rows top to bottom.
#[derive(Clone, Debug, PartialEq)]
pub struct Cube {
    /// Face width and height in texels.
    pub size: usize,
    /// `6 * size * size` texels: index `(face * size + row) * size + col`.
    pub data: Vec<Rgb>,
}

impl Cube {
    /// A cube whose every texel is `value`.
    pub fn filled(size: usize, value: Rgb) -> Self {
        Cube {
            size,
            data: vec![value; FACES * size * size],
        }
    }

    /// Builds a cube by evaluating `f(face, col, row)` for every texel, in parallel.
    pub fn from_fn(size: usize, f: impl Fn(usize, usize, usize) -> Rgb + Sync) -> Self {
        use rayon::prelude::*;
        let data = (0..FACES * size * size)
            .into_par_iter()
            .map(|i| {
                let (face, rem) = (i / (size * size), i % (size * size));
                f(face, rem % size, rem / size)
            })
            .collect();
        Cube { size, data }
    }

    /// Texel at `(face, col, row)`.
    #[inline]
    pub fn texel(&self, face: usize, col: usize, row: usize) -> Rgb {
        self.data[(face * self.size + row) * self.size + col]
    }

    /// The cube a GPU looks up with `s` to get what this one holds at `world(s)`: every texel
    /// `s` takes the texel of this cube that `world(s)` falls in. Exact (a permutation of
    /// texels) when `world` is a signed permutation of the axes, as engine profiles use.
    pub fn reoriented(&self, world: impl Fn(Vec3) -> Vec3 + Sync) -> Cube {
        let n = self.size;
        Cube::from_fn(n, |f, c, r| {
            self.data[dir_to_index(n, world(texel_dir(f, n, c, r)))]
        })
    }

    /// Solid-angle-weighted sum over the sphere of what `f` makes of each texel (f64).
    pub fn integrate(&self, f: impl Fn(Rgb) -> f64) -> f64 {
        let n = self.size;
        let omega = face_solid_angles(n);
        self.data
            .iter()
            .enumerate()
            .map(|(i, t)| omega[i % (n * n)] * f(*t))
            .sum()
    }

    /// Solid-angle-weighted mean radiance over the sphere (f64 sums).
    pub fn mean(&self) -> [f64; 3] {
        let n = self.size;
        let omega = face_solid_angles(n);
        let mut acc = [0.0f64; 3];
        let mut wsum = 0.0f64;
        for (i, t) in self.data.iter().enumerate() {
            let w = omega[i % (n * n)];
            wsum += w;
            for c in 0..3 {
                acc[c] += w * t[c] as f64;
            }
        }
        acc.map(|a| a / wsum)
    }

    /// Box-filters to a face `dst` wide (`dst <= size`), weighting children by solid angle.
    pub fn downsample(&self, dst: usize) -> Cube {
        let (n, m) = (self.size, dst);
        let omega = face_solid_angles(n);
        let parent = |i: usize| (2 * i + 1) * m / (2 * n);
        // Children of parent row (or column) p: `first[p]..first[p + 1]` (parent() never
        // decreases, and with `dst <= size` it steps by at most 1, so every parent has one).
        let mut first = vec![n; m + 1];
        for i in (0..n).rev() {
            first[parent(i)] = i;
        }
        use rayon::prelude::*;
        let mut data = Vec::with_capacity(FACES * m * m);
        data.resize(FACES * m * m, [0.0f32; 3]);
        // Parent rows in parallel, written in place.
        data.par_chunks_mut(m).enumerate().for_each(|(k, out)| {
            let (face, pr) = (k / m, k % m);
            for (pc, out) in out.iter_mut().enumerate() {
                let mut a = [0.0f64; 4];
                for row in first[pr]..first[pr + 1] {
                    for col in first[pc]..first[pc + 1] {
                        let w = omega[row * n + col];
                        let t = self.texel(face, col, row);
                        for c in 0..3 {
                            a[c] += w * t[c] as f64;
                        }
                        a[3] += w;
                    }
                }
                *out = [0, 1, 2].map(|c| (a[c] / a[3]) as f32);
            }
        });
        Cube { size: m, data }
    }

    /// The cube with faces `size` wide whose every texel is the solid-angle-weighted mean of
    /// this cube's texels under it, their overlaps exact on the face plane: any size ratio,
    /// up or down; a constant stays that constant and every texel hands on its energy.
    pub fn resampled(&self, size: usize) -> Cube {
        let (n, m) = (self.size, size);
        if n == m {
            return self.clone();
        }
        // Edge `i` of a face `k` texels wide, in face coordinates.
        let edge = |i: usize, k: usize| 2.0 * i as f64 / k as f64 - 1.0;
        // Source texels `lo..hi` that overlap output interval `j`, with each overlap's ends.
        let spans: Vec<Vec<(usize, f64, f64)>> = (0..m)
            .map(|j| {
                let (a, b) = (edge(j, m), edge(j + 1, m));
                let first = (j * n) / m;
                let last = ((j + 1) * n).div_ceil(m).min(n);
                (first..last)
                    .filter_map(|i| {
                        let (lo, hi) = (edge(i, n).max(a), edge(i + 1, n).min(b));
                        (hi > lo).then_some((i, lo, hi))
                    })
                    .collect()
            })
            .collect();
        Cube::from_fn(m, |face, col, row| {
            let mut acc = [0.0f64; 4];
            for &(r, y0, y1) in &spans[row] {
                for &(c, x0, x1) in &spans[col] {
                    let w = between_corners([
                        area_element(x0, y0),
                        area_element(x0, y1),
                        area_element(x1, y0),
                        area_element(x1, y1),
                    ]);
                    let t = self.texel(face, c, r);
                    for k in 0..3 {
                        acc[k] += w * t[k] as f64;
                    }
                    acc[3] += w;
                }
            }
            [0, 1, 2].map(|k| (acc[k] / acc[3]) as f32)
        })
    }

    /// This level followed by its box-filtered mips, halving down to 1 texel.
    pub fn mip_chain(self) -> Vec<Cube> {
        self.mip_chain_to(1)
    }

    /// This level followed by its box-filtered mips, halving until a level is at most `min`
    /// wide.
    pub fn mip_chain_to(self, min: usize) -> Vec<Cube> {
        let mut chain = vec![self];
        while chain.last().is_some_and(|c| c.size > min.max(1)) {
            let next = chain.last().map(|c| c.downsample((c.size / 2).max(1)));
            chain.extend(next);
        }
        chain
    }
}

/// A mip chain with a one-texel border copied from the neighbouring faces,
/// so bilinear lookups are seamless across edges. All levels share one flat array.
pub struct SeamlessChain {
    /// Every level's padded faces, finest first: RGB plus a pad lane, one aligned load a texel.
    data: Vec<glam::Vec4>,
    levels: Vec<PaddedLevel>,
}

/// Where one padded level lies in [`SeamlessChain`]'s array.
#[derive(Clone, Copy, Debug)]
pub struct PaddedLevel {
    /// Face width in texels (without the border).
    pub size: usize,
    /// Row stride of a padded face (`size + 2`).
    pub stride: usize,
    /// Index of the level's first texel.
    pub offset: usize,
}

impl PaddedLevel {
    /// Index of the texel at padded coordinates `(x, y)` of `face`.
    #[inline(always)]
    pub fn index(&self, face: usize, x: usize, y: usize) -> usize {
        self.offset + (face * self.stride + y) * self.stride + x
    }
}

/// Writes face `face` of `cube` with its one-texel border into `out` (`(size + 2)^2`).
fn pad_face(cube: &Cube, face: usize, out: &mut [glam::Vec4]) {
    let n = cube.size;
    let s = n + 2;
    for j in 0..s {
        for i in 0..s {
            let inside = (1..=n).contains(&i) && (1..=n).contains(&j);
            let t = if inside {
                cube.texel(face, i - 1, j - 1)
            } else {
                // The virtual texel centre half a texel past the edge, looked up on the cube.
                let c = |k: usize| 2.0 * (k as f32 - 0.5) / n as f32 - 1.0;
                cube.data[dir_to_index(n, face_point(face, c(i), c(j)))]
            };
            out[j * s + i] = Vec3::from_array(t).extend(0.0);
        }
    }
}

impl SeamlessChain {
    /// Prepares a chain (finest level first) for lookups.
    pub fn new(chain: &[Cube]) -> Self {
        use rayon::prelude::*;
        let mut levels = Vec::with_capacity(chain.len());
        let mut total = 0;
        for c in chain {
            levels.push(PaddedLevel {
                size: c.size,
                stride: c.size + 2,
                offset: total,
            });
            total += FACES * (c.size + 2).pow(2);
        }
        let mut data = Vec::with_capacity(total);
        data.resize(total, glam::Vec4::ZERO);
        // Every level's faces padded at once.
        let mut faces: Vec<(&Cube, usize, &mut [glam::Vec4])> = Vec::new();
        let mut rest = &mut data[..];
        for (c, l) in chain.iter().zip(&levels) {
            let face = l.stride * l.stride;
            let (level, tail) = rest.split_at_mut(FACES * face);
            rest = tail;
            for (f, out) in level.chunks_mut(face).enumerate() {
                faces.push((c, f, out));
            }
        }
        faces
            .into_par_iter()
            .for_each(|(c, f, out)| pad_face(c, f, out));
        SeamlessChain { data, levels }
    }

    /// Number of levels.
    pub fn levels(&self) -> usize {
        self.levels.len()
    }

    /// Face width of the finest level.
    pub fn base_size(&self) -> usize {
        self.levels[0].size
    }

    /// Where level `l` lies in [`SeamlessChain::texels`].
    pub fn level(&self, l: usize) -> PaddedLevel {
        self.levels[l]
    }

    /// Every padded texel of every level.
    #[inline(always)]
    pub fn texels(&self) -> &[glam::Vec4] {
        &self.data
    }

    #[inline(always)]
    fn bilinear(&self, l: usize, face: usize, sc: f32, tc: f32) -> glam::Vec4 {
        let lv = self.levels[l];
        let n = lv.size as f32;
        let fx = ((sc + 1.0) * 0.5 * n + 0.5).clamp(0.0, n + 0.999);
        let fy = ((tc + 1.0) * 0.5 * n + 0.5).clamp(0.0, n + 0.999);
        let (x0, y0) = (fx as usize, fy as usize);
        let (ax, ay) = (fx - x0 as f32, fy - y0 as f32);
        let base = lv.index(face, x0, y0);
        let (d, s) = (&self.data, lv.stride);
        let top = d[base].lerp(d[base + 1], ax);
        let bottom = d[base + s].lerp(d[base + s + 1], ax);
        top.lerp(bottom, ay)
    }

    /// Trilinear lookup of direction `d` (non-zero) at fractional level `lod`.
    #[inline(always)]
    pub fn sample(&self, d: Vec3, lod: f32) -> Vec3 {
        let (face, sc, tc) = dir_to_face(d);
        let max = (self.levels.len() - 1) as f32;
        let lod = lod.clamp(0.0, max);
        let l0 = lod as usize;
        let t = lod - l0 as f32;
        let a = self.bilinear(l0, face, sc, tc);
        let v = if t > 0.0 {
            a.lerp(self.bilinear(l0 + 1, face, sc, tc), t)
        } else {
            a
        };
        v.truncate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn face_coordinates_at_the_edges_fall_in_the_edge_texels() {
        for n in [1usize, 2, 7, 256] {
            assert_eq!(coord_to_texel(n, -1.0), 0, "n {n}");
            assert_eq!(
                coord_to_texel(n, 1.0),
                n - 1,
                "n {n}: the +1 edge is the last texel"
            );
            assert_eq!(coord_to_texel(n, f32::NAN), 0, "n {n}");
            for i in 0..n {
                let centre = 2.0 * (i as f32 + 0.5) / n as f32 - 1.0;
                assert_eq!(coord_to_texel(n, centre), i, "n {n}, texel {i}");
            }
        }
    }

    #[test]
    fn texel_directions_round_trip_through_face_lookup() {
        let n = 7;
        for face in 0..FACES {
            for row in 0..n {
                for col in 0..n {
                    let d = texel_dir(face, n, col, row);
                    assert_eq!(dir_to_index(n, d), (face * n + row) * n + col);
                }
            }
        }
    }

    #[test]
    fn face_solid_angles_are_each_texels_solid_angle() {
        for n in [1usize, 3, 16] {
            let face = face_solid_angles(n);
            for (i, w) in face.iter().enumerate() {
                assert_eq!(*w, texel_solid_angle(n, i % n, i / n), "n {n} texel {i}");
            }
        }
    }

    #[test]
    fn exact_solid_angles_sum_to_the_sphere() {
        for n in [1, 2, 3, 16, 255] {
            let total: f64 = face_solid_angles(n).iter().sum::<f64>() * 6.0;
            assert!(
                (total - 4.0 * std::f64::consts::PI).abs() < 1e-9,
                "n={n}: {total}"
            );
        }
    }

    #[test]
    fn face_centres_point_along_their_axes() {
        let axes = [Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z];
        for (f, a) in axes.iter().enumerate() {
            assert!((face_point(f, 0.0, 0.0) - *a).length() < 1e-6);
        }
        // +X face: column grows towards -Z, row grows towards -Y (CONVENTIONS table).
        assert!(face_point(0, 1.0, 0.0).z < 0.0 && face_point(0, 0.0, 1.0).y < 0.0);
    }

    /// A cube of varied texels (a hash per texel), so a moved or mis-weighted texel shows.
    fn varied(n: usize) -> Cube {
        Cube::from_fn(n, |f, c, r| {
            let h = ((f * 131 + r) * 977 + c) as u32;
            let h = h.wrapping_mul(2654435761) >> 8;
            let v = 0.25 + (h % 1000) as f32 / 250.0;
            [v, 0.5 * v, 2.0 - 0.3 * v]
        })
    }

    #[test]
    fn resampled_keeps_a_constant_exactly_at_any_ratio() {
        for (n, m) in [
            (8usize, 8usize),
            (64, 37),
            (37, 64),
            (100, 256),
            (256, 100),
            (6, 1),
        ] {
            let c = Cube::filled(n, [1.0, 0.25, 3.0]).resampled(m);
            assert_eq!(c.size, m);
            for (i, t) in c.data.iter().enumerate() {
                assert_eq!(*t, [1.0, 0.25, 3.0], "{n} -> {m}, texel {i}");
            }
        }
    }

    #[test]
    fn resampled_keeps_every_channels_energy() {
        for (n, m) in [(64usize, 37usize), (37, 64), (48, 16), (16, 48)] {
            let src = varied(n);
            let out = src.resampled(m);
            for k in 0..3 {
                let (a, b) = (
                    src.integrate(|t| t[k] as f64),
                    out.integrate(|t| t[k] as f64),
                );
                assert!(
                    (a - b).abs() <= 1e-6 * a,
                    "{n} -> {m} channel {k}: {a} vs {b}"
                );
            }
        }
    }

    #[test]
    fn resampled_up_by_a_whole_factor_repeats_each_texel_and_comes_back_down() {
        let src = varied(12);
        let up = src.resampled(36);
        for face in 0..FACES {
            for row in 0..36 {
                for col in 0..36 {
                    assert_eq!(up.texel(face, col, row), src.texel(face, col / 3, row / 3));
                }
            }
        }
        let back = up.resampled(12);
        for (a, b) in back.data.iter().zip(&src.data) {
            for k in 0..3 {
                assert!((a[k] - b[k]).abs() <= 1e-6 * b[k], "{a:?} vs {b:?}");
            }
        }
    }
}
