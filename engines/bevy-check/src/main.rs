//! Loads every KTX2 file of a `--profile bevy` bake through Bevy's own loader
//! (`bevy_image::ktx2_buffer_to_image`, no App, no GPU) and checks what Bevy builds:
//! a cube view, the format, the size, the mip count bake.json lists, and the texels Bevy's
//! shader reads for chosen world directions (it samples `(x, y, -z)`) against the default
//! bake's texels at those directions. Shares no code with iblbake.
//!
//! Usage: bevy-check DEFAULT_BAKE_DIR BEVY_BAKE_DIR...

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

/// Unsigned 11/10-bit floats (5-bit exponent, bias 15), R in the low bits.
fn rg11b10(w: u32) -> [f32; 3] {
    let f = |code: u32, mbits: u32| {
        let (e, m) = ((code >> mbits) as i32, (code & ((1 << mbits) - 1)) as f32);
        let scale = (1u32 << mbits) as f32;
        if e == 0 {
            m / scale * 2f32.powi(-14)
        } else {
            (1.0 + m / scale) * 2f32.powi(e - 15)
        }
    };
    [f(w & 0x7ff, 6), f((w >> 11) & 0x7ff, 6), f(w >> 22, 5)]
}

/// The format Bevy should make of a file bake.json describes as `vk` (a VkFormat name).
fn expected_format(vk: &str) -> wgpu_types::TextureFormat {
    use wgpu_types::TextureFormat as F;
    match vk.split(',').next().unwrap_or("") {
        "E5B9G9R9_UFLOAT_PACK32" => F::Rgb9e5Ufloat,
        "B10G11R11_UFLOAT_PACK32" => F::Rg11b10Ufloat,
        "BC6H_UFLOAT_BLOCK" => F::Bc6hRgbUfloat,
        "R16G16B16A16_SFLOAT" => F::Rgba16Float,
        "R32G32B32A32_SFLOAT" => F::Rgba32Float,
        other => panic!("bake.json names a format this check does not know: {other}"),
    }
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
            F::Rg11b10Ufloat => rg11b10(u32::from_le_bytes([t[0], t[1], t[2], t[3]])),
            F::Rgba16Float => {
                let h = |i: usize| half::f16::from_le_bytes([t[2 * i], t[2 * i + 1]]).to_f32();
                [h(0), h(1), h(2)]
            }
            F::Rgba32Float => {
                let f = |i: usize| {
                    f32::from_le_bytes([t[4 * i], t[4 * i + 1], t[4 * i + 2], t[4 * i + 3]])
                };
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
        if x > 0.0 {
            (0, -z, -y, ax)
        } else {
            (1, z, -y, ax)
        }
    } else if ay >= az {
        if y > 0.0 {
            (2, x, z, ay)
        } else {
            (3, x, -z, ay)
        }
    } else if z > 0.0 {
        (4, x, -y, az)
    } else {
        (5, -x, -y, az)
    };
    let idx = |c: f64| (((c / ma + 1.0) * 0.5 * n as f64) as usize).min(n - 1);
    texels[(face * n + idx(tc)) * n + idx(sc)]
}

/// Whether `a` (a texel of `format`) and `b` (the default bake's half texel) agree within the
/// format's rounding: RGB9E5 keeps 9 bits of the largest channel (half a step: 2^-9 of it),
/// B10G11R11 5 bits of blue (2^-6), half 11 (2^-11).
fn close(a: [f32; 3], b: [f32; 3], format: wgpu_types::TextureFormat) -> bool {
    let step = match format {
        wgpu_types::TextureFormat::Rg11b10Ufloat => 2f32.powi(-6),
        wgpu_types::TextureFormat::Rgb9e5Ufloat => 2f32.powi(-9) * 512.0 / 511.0,
        _ => 2f32.powi(-11),
    } + 2f32.powi(-11);
    let m = a.iter().chain(&b).fold(0f32, |m, v| m.max(v.abs()));
    (0..3).all(|c| (a[c] - b[c]).abs() <= step * m * 1.0001 + 1e-6)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let default_dir = Path::new(&args[1]);
    let mut t = Tally {
        passed: 0,
        failed: 0,
    };
    for bevy_dir in args[2..].iter().map(Path::new) {
        check_bake(&mut t, bevy_dir, default_dir);
    }
    println!("bevy-check: {} passed, {} failed", t.passed, t.failed);
    if t.failed > 0 {
        std::process::exit(1);
    }
}

fn check_bake(t: &mut Tally, bevy_dir: &Path, default_dir: &Path) {
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(bevy_dir.join("bake.json")).expect("bake.json"))
            .expect("bake.json parses");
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
        let want_format = expected_format(info["files"][0]["format"].as_str().expect("format"));
        let img = load(&bevy_dir.join(file));
        let d = &img.texture_descriptor;
        let view = img
            .texture_view_descriptor
            .as_ref()
            .and_then(|v| v.dimension);
        t.check(
            view == Some(wgpu_types::TextureViewDimension::Cube),
            format!("{file}: view {view:?}, not Cube"),
        );
        t.check(
            d.format == want_format,
            format!(
                "{file}: format {:?}, bake.json says {want_format:?}",
                d.format
            ),
        );
        let size = info["face_size"].as_u64().expect("face_size") as u32;
        t.check(
            d.size.width == size && d.size.height == size && d.size.depth_or_array_layers == 6,
            format!("{file}: size {:?}", d.size),
        );
        let levels = info["level_count"].as_u64().expect("level_count") as u32;
        t.check(
            d.mip_level_count == levels,
            format!(
                "{file}: {} mips, bake.json says {levels}",
                d.mip_level_count
            ),
        );
        if d.format.block_dimensions() != (1, 1) {
            // Block-compressed (BC6H): Bevy hands the blocks to the GPU as they are.
            let blocks: usize = (0..levels as usize)
                .map(|k| {
                    let n = (size as usize >> k).max(1).div_ceil(4);
                    n * n * 16 * 6
                })
                .sum();
            let len = img.data.as_ref().map_or(0, Vec::len);
            t.check(
                len == blocks,
                format!("{file}: {len} bytes of blocks, {blocks} expected"),
            );
            println!(
                "{file}: Cube view, {:?}, {} px, {} mips, {len} bytes of 4x4 blocks",
                d.format, size, d.mip_level_count
            );
            continue;
        }
        let reference = load(&default_dir.join(default_file));
        let (mut same, mut unflipped_differs) = (0, 0);
        for k in 0..levels as usize {
            let n = (size as usize >> k).max(1);
            let (ours, theirs) = (level_texels(&img, k), level_texels(&reference, k));
            for w in &dirs {
                let bevy_sample = [w[0], w[1], -w[2]];
                let got = lookup(&ours, n, bevy_sample);
                let want = lookup(&theirs, n, *w);
                same += close(got, want, d.format) as usize;
                unflipped_differs += !close(lookup(&ours, n, *w), want, d.format) as usize;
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
}
