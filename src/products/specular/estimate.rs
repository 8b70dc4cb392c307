//! A level's estimate of its own error: the subset of texels it is taken on, its parts
//! (sampling, interpolation), and the pilots that measure it before a level is filtered.

use glam::{DVec3, Vec3};

/// Texels of a level `size` wide whose error is estimated: about 1500 of them, or all.
pub(super) fn in_estimate_subset(i: usize, size: usize) -> bool {
    let stride = (6 * size * size / 1536).max(1) as u64;
    stride == 1 || sampling_hash(i as u64).is_multiple_of(stride)
}

pub(super) fn sampling_hash(x: u64) -> u64 {
    let mut z = x.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z ^ (z >> 31)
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
pub(super) struct SubsetTexel {
    pub(super) index: usize,
    pub(super) full: DVec3,
    pub(super) half: DVec3,
    pub(super) value: DVec3,
    pub(super) bright: Vec3,
}

/// A pilot's run over a level's estimate subset at one sample count: its estimate, and the
/// texels' values, which the level's own run at that count takes instead of sampling them
/// again.
pub struct Pilot {
    pub(super) samples: u32,
    pub(super) texels: Vec<SubsetTexel>,
    /// The estimated relative RMSE of sampling.
    pub estimate: f64,
}

impl Pilot {
    pub(super) fn get(&self, samples: u32, i: usize) -> Option<&SubsetTexel> {
        if samples != self.samples {
            return None;
        }
        let k = self.texels.binary_search_by_key(&i, |t| t.index).ok()?;
        Some(&self.texels[k])
    }
}
