//! Loads every KTX2 file of a `--profile bevy` bake through Bevy's own loader
//! (`bevy_image::ktx2_buffer_to_image`, no App, no GPU) and checks what Bevy builds:
//! a cube view, the format, the size, the mip count bake.json lists, and the texels Bevy's
//! shader reads for chosen world directions (it samples `(x, y, -z)`) against the default
//! bake's texels at those directions. Shares no code with iblbake.
//!
//! Usage: bevy-check BEVY_BAKE_DIR DEFAULT_BAKE_DIR

use bevy_image::{CompressedImageFormats, Image};
use std::path::Path;

struct Tally {
    passed: usize,
    failed: usize,
}

impl Tally {
    fn check(&mut self, ok: bool, what: String) {
        if ok {
            self.passed += 1;
        } else {
            self.failed += 1;
            println!("FAILED: {what}");
        }
    }
}

fn load(path: &Path) -> Image {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    bevy_image::ktx2_buffer_to_image(&bytes, CompressedImageFormats::all(), false)
        .unwrap_or_else(|e| panic!("Bevy's loader refused {}: {e:?}", path.display()))
}

/// Shared-exponent RGB9E5 as EXT_texture_shared_exponent defines it.
fn rgb9e5(w: u32) -> [f32; 3] {
    let scale = 2f32.powi((w >> 27) as i32 - 15 - 9);
    [w & 511, (w >> 9) & 511, (w >> 18) & 511].map(|m| m as f32 * scale)
}

/// The RGB texels of level `k` of a cube image, faces in order, as floats.
fn level_texels(img: &Image, k: usize) -> Vec<[f32; 3]> {
    use bevy_image::TextureFormatPixelInfo;
    let d = &img.texture_descriptor;
    let n = (d.size.width as usize >> k).max(1);
    let texel = d.format.pixel_size().expect("uncompressed format");
    let layers = d.size.depth_or_array_layers as usize;
    let offset: usize = (0..k)
        .map(|j| {
            let m = (d.size.width as usize >> j).max(1);
            m * m * texel * layers
        })
        .sum();
    let data = &img.data.as_ref().expect("data")[offset..offset + n * n * texel * layers];
    use wgpu_types::TextureFormat as F;
    data.chunks_exact(texel)
        .map(|t| match d.format {
            F::Rgb9e5Ufloat => rgb9e5(u32::from_le_bytes([t[0], t[1], t[2], t[3]])),
            F::Rgba16Float => {
                let h = |i: usize| half::f16::from_le_bytes([t[2 * i], t[2 * i + 1]]).to_f32();
                [h(0), h(1), h(2)]
            }
            F::Rgba32Float => {
                let f = |i: usize| f32::from_le_bytes([t[4 * i], t[4 * i + 1], t[4 * i + 2], t[4 * i + 3]]);
                [f(0), f(1), f(2)]
            }
            other => panic!("no texel decoder here for {other:?}"),
        })
        .collect()
}

/// The texel a GPU cube lookup with direction `d` reads (the Vulkan/GL face table).
fn lookup(texels: &[[f32; 3]], n: usize, d: [f64; 3]) -> [f32; 3] {
    let [x, y, z] = d;
    let (ax, ay, az) = (x.abs(), y.abs(), z.abs());
    let (face, sc, tc, ma) = if ax >= ay && ax >= az {
        if x > 0.0 { (0, -z, -y, ax) } else { (1, z, -y, ax) }
    } else if ay >= az {
        if y > 0.0 { (2, x, z, ay) } else { (3, x, -z, ay) }
    } else if z > 0.0 {
        (4, x, -y, az)
    } else {
        (5, -x, -y, az)
    };
    let idx = |c: f64| (((c / ma + 1.0) * 0.5 * n as f64) as usize).min(n - 1);
    texels[(face * n + idx(tc)) * n + idx(sc)]
}

fn close(a: [f32; 3], b: [f32; 3]) -> bool {
    // RGB9E5 keeps 9 bits of the largest channel; the default bake is half.
    let m = a.iter().chain(&b).fold(0f32, |m, v| m.max(v.abs()));
    (0..3).all(|c| (a[c] - b[c]).abs() <= 4e-3 * m + 1e-6)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (bevy_dir, default_dir) = (Path::new(&args[1]), Path::new(&args[2]));
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(bevy_dir.join("bake.json")).expect("bake.json"))
            .expect("bake.json parses");
    let mut t = Tally { passed: 0, failed: 0 };
    let products = &manifest["products"];
    // Fixed, well-spread world directions (not on face edges).
    let dirs: Vec<[f64; 3]> = (0..64)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / 64.0;
            let phi = 2.399963 * i as f64 + 0.1;
            let r = (1.0 - z * z).sqrt();
            [r * phi.cos(), z, r * phi.sin()]
        })
        .collect();
    for (product, default_file) in [
        ("skybox", "skybox.ktx2"),
        ("specular", "specular.ktx2"),
        ("irradiance", "irradiance.ktx2"),
    ] {
        let info = &products[product];
        let file = info["files"][0]["path"].as_str().expect("file listed");
        let img = load(&bevy_dir.join(file));
        let d = &img.texture_descriptor;
        let view = img.texture_view_descriptor.as_ref().and_then(|v| v.dimension);
        t.check(
            view == Some(wgpu_types::TextureViewDimension::Cube),
            format!("{file}: view {view:?}, not Cube"),
        );
        t.check(
            d.format == wgpu_types::TextureFormat::Rgb9e5Ufloat,
            format!("{file}: format {:?}", d.format),
        );
        let size = info["face_size"].as_u64().expect("face_size") as u32;
        t.check(
            d.size.width == size && d.size.height == size && d.size.depth_or_array_layers == 6,
            format!("{file}: size {:?}", d.size),
        );
        let levels = info["level_count"].as_u64().expect("level_count") as u32;
        t.check(
            d.mip_level_count == levels,
            format!("{file}: {} mips, bake.json says {levels}", d.mip_level_count),
        );
        let reference = load(&default_dir.join(default_file));
        let (mut same, mut unflipped_differs) = (0, 0);
        for k in 0..levels as usize {
            let n = (size as usize >> k).max(1);
            let (ours, theirs) = (level_texels(&img, k), level_texels(&reference, k));
            for w in &dirs {
                let bevy_sample = [w[0], w[1], -w[2]];
                let got = lookup(&ours, n, bevy_sample);
                let want = lookup(&theirs, n, *w);
                same += close(got, want) as usize;
                unflipped_differs += !close(lookup(&ours, n, *w), want) as usize;
            }
        }
        let total = dirs.len() * levels as usize;
        t.check(
            same == total,
            format!("{file}: {same} of {total} directions read what the default bake holds there"),
        );
        // The check means something: without Bevy's z flip the lookups would differ.
        t.check(
            unflipped_differs * 4 > total,
            format!("{file}: only {unflipped_differs} of {total} directions differ unflipped"),
        );
        println!(
            "{file}: Cube view, {:?}, {} px, {} mips; {same}/{total} directions match the default bake at (x, y, -z), {unflipped_differs} differ without the flip",
            d.format, size, d.mip_level_count
        );
    }
    if let Some(file) = products["brdf_lut"]["files"][0]["path"].as_str() {
        let img = load(&bevy_dir.join(file));
        t.check(
            img.texture_descriptor.format == wgpu_types::TextureFormat::Rg16Float,
            format!("{file}: format {:?}", img.texture_descriptor.format),
        );
    }
    println!("bevy-check: {} passed, {} failed", t.passed, t.failed);
    if t.failed > 0 {
        std::process::exit(1);
    }
}
