//! Error metrics between two bakes (or a bake and the reference): the numbers the tests,
//! the accuracy report and users share.

use crate::cube::{self, Cube};
use crate::products::lut::Lut;

/// How far one cube level is from a reference.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct LevelMetrics {
    /// Relative RMSE per channel: solid-angle-weighted RMS of the difference over the
    /// reference's solid-angle-weighted mean.
    pub rel_rmse_rgb: [f64; 3],
    /// The worst channel's relative RMSE.
    pub rel_rmse: f64,
    /// Largest `|a - b|` over texels and channels, relative to that texel's reference value
    /// (floored at 1 % of the reference's mean, so black texels do not divide by zero).
    pub max_rel: f64,
    /// `mean(a) / mean(b) - 1` for the worst channel (solid-angle-weighted means).
    pub energy: f64,
}

/// Compares texels `indices` of `got` with `reference` values at the same texels (all
/// texels when `indices` is every index), weighting by exact texel solid angle.
pub fn compare_texels(got: &Cube, indices: &[usize], reference: &[[f64; 3]]) -> LevelMetrics {
    let n = got.size;
    let omega = cube::face_solid_angles(n);
    let (mut w, mut se, mut ma, mut mb) = (0.0, [0.0f64; 3], [0.0f64; 3], [0.0f64; 3]);
    for (&i, r) in indices.iter().zip(reference) {
        let om = omega[i % (n * n)];
        w += om;
        let g = got.data[i];
        for c in 0..3 {
            se[c] += om * (g[c] as f64 - r[c]).powi(2);
            ma[c] += om * g[c] as f64;
            mb[c] += om * r[c];
        }
    }
    let mean_b = mb.map(|m| m / w);
    let rel_rmse_rgb: [f64; 3] = std::array::from_fn(|c| {
        if mean_b[c] > 0.0 {
            (se[c] / w).sqrt() / mean_b[c]
        } else {
            0.0
        }
    });
    let mut max_rel = 0.0f64;
    for (&i, r) in indices.iter().zip(reference) {
        let g = got.data[i];
        for c in 0..3 {
            let denom = r[c].abs().max(0.01 * mean_b[c]).max(f64::MIN_POSITIVE);
            max_rel = max_rel.max((g[c] as f64 - r[c]).abs() / denom);
        }
    }
    let energy = (0..3)
        .map(|c| {
            if mb[c] > 0.0 {
                ma[c] / mb[c] - 1.0
            } else {
                0.0
            }
        })
        .fold(0.0f64, |acc, e| if e.abs() > acc.abs() { e } else { acc });
    LevelMetrics {
        rel_rmse: rel_rmse_rgb.iter().cloned().fold(0.0, f64::max),
        rel_rmse_rgb,
        max_rel,
        energy,
    }
}

/// Compares two whole cube levels of the same size.
pub fn compare_cubes(got: &Cube, reference: &Cube) -> LevelMetrics {
    let idx: Vec<usize> = (0..reference.data.len()).collect();
    let r: Vec<[f64; 3]> = reference.data.iter().map(|t| t.map(f64::from)).collect();
    compare_texels(got, &idx, &r)
}

/// Largest absolute difference between two LUTs of the same size, over both channels.
pub fn compare_luts(got: &Lut, reference: &Lut) -> f64 {
    got.data
        .iter()
        .zip(&reference.data)
        .map(|(a, b)| (a[0] - b[0]).abs().max((a[1] - b[1]).abs()) as f64)
        .fold(0.0, f64::max)
}

/// Largest SH coefficient difference relative to `|L0|` (worst channel).
pub fn compare_sh(got: &[[f64; 3]; 9], reference: &[[f64; 3]; 9]) -> f64 {
    let mut worst = 0.0f64;
    for c in 0..3 {
        let l0 = reference[0][c].abs().max(f64::MIN_POSITIVE);
        for i in 0..9 {
            worst = worst.max((got[i][c] - reference[i][c]).abs() / l0);
        }
    }
    worst
}

/// A deterministic pseudo-random subset of `count` texel indices of a cube `n` wide
/// (all of them when the level has fewer), sorted.
pub fn texel_subset(n: usize, count: usize, seed: u64) -> Vec<usize> {
    let total = 6 * n * n;
    if total <= count {
        return (0..total).collect();
    }
    let mut keyed: Vec<(u64, usize)> = (0..total)
        .map(|i| {
            let mut z = (i as u64 ^ seed.rotate_left(32)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            (z ^ (z >> 31), i)
        })
        .collect();
    keyed.sort_unstable();
    let mut out: Vec<usize> = keyed[..count].iter().map(|&(_, i)| i).collect();
    out.sort_unstable();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identical_cubes_have_zero_error() {
        let c = Cube::filled(4, [1.0, 2.0, 3.0]);
        let m = compare_cubes(&c, &c);
        assert_eq!((m.rel_rmse, m.max_rel, m.energy), (0.0, 0.0, 0.0));
    }

    #[test]
    fn a_uniform_one_percent_offset_is_one_percent_everywhere() {
        let a = Cube::filled(4, [1.01, 2.02, 3.03]);
        let b = Cube::filled(4, [1.0, 2.0, 3.0]);
        let m = compare_cubes(&a, &b);
        assert!((m.rel_rmse - 0.01).abs() < 1e-6 && (m.max_rel - 0.01).abs() < 1e-6);
        assert!((m.energy - 0.01).abs() < 1e-6);
    }

    #[test]
    fn one_bad_texel_of_n_gives_rmse_sqrt_of_its_area_share() {
        // One texel off by 100 % in a 1x1x6 cube: every face has the same solid angle,
        // so RMSE = sqrt(1/6) of the mean, max error 1, energy +1/6.
        let b = Cube::filled(1, [1.0; 3]);
        let mut a = b.clone();
        a.data[2] = [2.0; 3];
        let m = compare_cubes(&a, &b);
        assert!((m.rel_rmse - (1.0f64 / 6.0).sqrt()).abs() < 1e-9, "{m:?}");
        assert!((m.max_rel - 1.0).abs() < 1e-9 && (m.energy - 1.0 / 6.0).abs() < 1e-9);
    }

    #[test]
    fn lut_and_sh_errors_are_the_largest_differences() {
        let a = Lut {
            width: 2,
            height: 1,
            data: vec![[0.5, 0.1], [0.7, 0.2]],
            sheen: None,
        };
        let b = Lut {
            width: 2,
            height: 1,
            data: vec![[0.5, 0.1], [0.6, 0.25]],
            sheen: None,
        };
        assert!((compare_luts(&a, &b) - 0.1).abs() < 1e-6);
        let mut s = [[0.0; 3]; 9];
        s[0] = [2.0; 3];
        let mut t = s;
        t[4][1] = 0.1;
        assert!((compare_sh(&t, &s) - 0.05).abs() < 1e-12);
    }
}
