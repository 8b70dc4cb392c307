//! Node grids: where a GGX lobe spans several texels, the sampled part is taken on a coarser
//! grid of nodes evenly spaced in angle and interpolated to the texels (quintic Lagrange).

use crate::brdf::Lobe;
use crate::cube;
use glam::{DVec3, Vec3};
use std::f64::consts::FRAC_PI_4;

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
pub(super) const MIN_NODES: usize = 12;

/// Nodes per GGX lobe width (`2 alpha`) of a level's node grid.
pub const NODES_PER_WIDTH: f64 = 2.5;

/// Nodes the interpolation reads on either axis (Lagrange of degree `POINTS - 1`).
pub(super) const POINTS: usize = 6;

/// Nodes beyond each face edge. A texel in the grid's interior reads the [`POINTS`] nodes
/// centred on it; one within half a node of an edge reads them one node off centre, so two
/// suffice.
pub(super) const MARGIN: usize = POINTS / 2 - 1;

/// A level's sampled part at the nodes of an `m`-wide grid on each face (with [`MARGIN`]
/// nodes past the edges, on the face's plane extended), evenly spaced in the angles
/// `atan(s)`, `atan(t)` of the face coordinates and read back by Lagrange interpolation in
/// them.
pub(super) struct NodeGrid {
    pub(super) m: usize,
    pub(super) values: Vec<DVec3>,
}

impl NodeGrid {
    pub(super) fn node_dir(m: usize, face: usize, i: usize, j: usize) -> Vec3 {
        // Evenly spaced in the angle atan(c), as the texels of an equi-angular cube are.
        let c = |k: usize| {
            let u = 2.0 * (k as f64 - MARGIN as f64 + 0.5) / m as f64 - 1.0;
            (u * FRAC_PI_4).tan() as f32
        };
        cube::face_point(face, c(i), c(j)).normalize()
    }

    pub(super) fn new(m: usize, f: impl Fn(Vec3) -> DVec3 + Sync) -> NodeGrid {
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
    pub(super) fn weights(&self, c: f32) -> (usize, [f64; POINTS]) {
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
    pub(super) fn texel_weights(&self, size: usize) -> Vec<(usize, [f64; POINTS])> {
        (0..size)
            .map(|x| self.weights(cube::texel_coord(size, x)))
            .collect()
    }

    /// The interpolated value on `face` between the nodes and weights `(x0, wx)` of a
    /// column and `(y0, wy)` of a row (from [`Self::weights`]).
    pub(super) fn at(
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
