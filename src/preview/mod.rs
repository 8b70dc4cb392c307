//! `iblbake preview`: a PNG contact sheet of a bake, shaded on the CPU as an engine shades
//! from the baked files.
//!
//! - [`read`]: a bake directory's files back into cubes, the LUT and SH9 ([`Products`]);
//! - [`material`]: a sphere's material and where its diffuse term comes from;
//! - [`shade`]: the split-sum shading of a sphere point (LUT, trilinear chain lookup,
//!   irradiance or SH9), in linear radiance;
//! - [`reference`]: the same spheres by brute force from the source environment (the full
//!   BRDF, not the split sum);
//! - [`viewer`]: the same sphere grid as one self-contained WebGL2 page;
//! - [`sheet`]: the layout (lat-long strips of every level, the sphere grid, labels), tone
//!   mapping and PNG encoding.

pub mod material;
pub mod read;
pub mod reference;
pub mod shade;
pub mod sheet;
pub mod viewer;

pub use read::Products;
pub use sheet::{render, Sheet};
