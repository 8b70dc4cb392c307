//! The default profile: CONVENTIONS.md unchanged. Cubes hold `C(s) = L(s)` (a GPU sampling
//! with the world direction gets that direction's radiance), level `k` of a chain holds
//! `r_k = k / (levels - 1)`, chains end at 8 px, files are `<product>.ktx2` (and EXR).

use super::{Container, CubeFile};

/// bake.json's statement of the orientation.
pub const ORIENTATION: &str = "C(s) = L(s): sample with the world direction, no flips";

/// bake.json's statement of the roughness mapping.
pub const ROUGHNESS_MAPPING: &str = "linear: r_k = k / (levels - 1)";

/// Face width of a chain's smallest level.
pub const SMALLEST_LEVEL: usize = 8;

/// Linear roughness: `r_k = k / (levels - 1)` (0 for a one-level chain).
pub fn roughness(k: usize, levels: usize) -> f32 {
    crate::products::specular::linear_roughness(k, levels)
}

/// `<product>.ktx2`, the whole chain.
pub fn cube_file(product: &str) -> CubeFile {
    CubeFile {
        name: format!("{product}.ktx2"),
        container: Container::Ktx2,
        first_level_only: false,
        key_values: Vec::new(),
        polynomial: None,
    }
}
