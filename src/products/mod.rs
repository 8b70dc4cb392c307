//! The products of a bake, each from what the pipeline already made.

pub mod irradiance;
pub mod lut;
pub mod sh9;
pub mod skybox;
pub mod specular;
