//! Embeds what the build script baked and prints a checksum of it.

include!(concat!(env!("OUT_DIR"), "/sh9.rs"));
include!(concat!(env!("OUT_DIR"), "/brdf_lut.rs"));

fn main() {
    let sh: f32 = SH9_IRRADIANCE.iter().flatten().sum();
    let lut: f32 = BRDF_LUT.iter().flatten().sum();
    println!(
        "SH9 E0 = {:?}; LUT {}x{}; checksum {:.6}",
        SH9_IRRADIANCE[0],
        BRDF_LUT_WIDTH,
        BRDF_LUT_HEIGHT,
        sh + lut
    );
}
