//! What a sphere of the grid is made of, and where its diffuse term comes from: shared by the
//! split-sum shading and the brute force, below both.

/// A material of the sphere grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// Base colour (linear).
    pub base: [f32; 3],
    /// Metalness.
    pub metallic: f32,
    /// Sheen colour (zero: no sheen layer).
    pub sheen: [f32; 3],
}

/// Where the diffuse term comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Diffuse {
    /// The irradiance cube.
    Cube,
    /// The SH9 coefficients.
    Sh9,
}
