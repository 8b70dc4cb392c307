//! Every file a bake writes reads back through independent readers (the `ktx2` and `exr`
//! crates) with the right layout, and its values are the baked ones.

mod common;
use common::*;
use iblbake::{bake, input, output, Options, OutputFormat, Precision, Products};

fn small(format: OutputFormat, precision: Precision) -> Options {
    Options {
        products: Products::ALL,
        format,
        precision,
        size: 32,
        irradiance_size: 8,
        lut_size: 16,
        lut_samples: Some(64),
        ..Options::default()
    }
}

fn bake_fixture(opts: &Options) -> (tempfile::TempDir, iblbake::Baked) {
    let path = fixture("studio.exr");
    let loaded = input::load(&path, opts.nonfinite).unwrap();
    let baked = bake::bake(&loaded.env, opts).unwrap();
    let dir = tempfile::tempdir().unwrap();
    output::write(&path, &loaded, &baked, dir.path(), opts, String::new()).unwrap();
    (dir, baked)
}

fn half_at(bytes: &[u8], i: usize) -> f32 {
    half::f16::from_le_bytes([bytes[2 * i], bytes[2 * i + 1]]).to_f32()
}

fn f32_at(bytes: &[u8], i: usize) -> f32 {
    f32::from_le_bytes(bytes[4 * i..4 * i + 4].try_into().unwrap())
}

fn check_cube_ktx2(path: &std::path::Path, chain: &[iblbake::cube::Cube], precision: Precision) {
    let bytes = std::fs::read(path).unwrap();
    let r = ktx2::Reader::new(&bytes).expect("valid KTX2");
    let h = r.header();
    let want = match precision {
        Precision::Half => ktx2::Format::R16G16B16A16_SFLOAT,
        Precision::Float32 => ktx2::Format::R32G32B32A32_SFLOAT,
        _ => unreachable!("packed formats are checked by their own tests"),
    };
    assert_eq!(h.format, Some(want));
    assert_eq!(h.face_count, 6);
    assert_eq!(h.level_count as usize, chain.len());
    assert_eq!(
        (h.pixel_width as usize, h.pixel_height as usize),
        (chain[0].size, chain[0].size)
    );
    assert_eq!(
        h.type_size,
        if precision == Precision::Half { 2 } else { 4 }
    );
    assert!(h.supercompression_scheme.is_none());
    let kv: std::collections::HashMap<_, _> = r.key_value_data().collect();
    assert_eq!(kv["KTXorientation"], b"rd\0");
    assert!(r.writer().unwrap().starts_with("iblbake "));
    let dfd = r.basic_dfd().expect("basic DFD");
    assert_eq!(dfd.sample_information.len(), 4);
    let texel = if precision == Precision::Half { 8 } else { 16 };
    for (k, (level, cube)) in r.levels().zip(chain).enumerate() {
        let n = cube.size;
        assert_eq!(level.data.len(), 6 * n * n * texel, "level {k} byte size");
        let off = level.data.as_ptr() as usize - bytes.as_ptr() as usize;
        assert_eq!(off % texel, 0, "level {k} alignment");
        for (i, t) in cube.data.iter().enumerate() {
            for c in 0..4 {
                let got = match precision {
                    Precision::Half => half_at(level.data, 4 * i + c),
                    _ => f32_at(level.data, 4 * i + c),
                };
                let want = if c == 3 { 1.0 } else { t[c] };
                let tol = if precision == Precision::Half {
                    1e-3 * want.abs() + 1e-7
                } else {
                    0.0
                };
                assert!(
                    (got - want).abs() <= tol,
                    "level {k} texel {i} ch {c}: {got} vs {want}"
                );
            }
        }
    }
}

#[test]
fn half_ktx2_cubemaps_read_back_with_their_layout_and_values() {
    let opts = small(OutputFormat::Ktx2, Precision::Half);
    let (dir, baked) = bake_fixture(&opts);
    check_cube_ktx2(
        &dir.path().join("skybox.ktx2"),
        baked.skybox.as_ref().unwrap(),
        Precision::Half,
    );
    check_cube_ktx2(
        &dir.path().join("specular.ktx2"),
        &baked.specular.as_ref().unwrap().1,
        Precision::Half,
    );
    check_cube_ktx2(
        &dir.path().join("irradiance.ktx2"),
        std::slice::from_ref(baked.irradiance.as_ref().unwrap()),
        Precision::Half,
    );
}

#[test]
fn float_ktx2_cubemaps_round_trip_exactly() {
    let opts = small(OutputFormat::Ktx2, Precision::Float32);
    let (dir, baked) = bake_fixture(&opts);
    check_cube_ktx2(
        &dir.path().join("specular.ktx2"),
        &baked.specular.as_ref().unwrap().1,
        Precision::Float32,
    );
}

#[test]
fn lut_ktx2_is_a_two_channel_2d_image() {
    let opts = small(OutputFormat::Ktx2, Precision::Half);
    let (dir, baked) = bake_fixture(&opts);
    let bytes = std::fs::read(dir.path().join("brdf_lut.ktx2")).unwrap();
    let r = ktx2::Reader::new(&bytes).unwrap();
    let h = r.header();
    assert_eq!(h.format, Some(ktx2::Format::R16G16_SFLOAT));
    assert_eq!(
        (h.face_count, h.level_count, h.pixel_width, h.pixel_height),
        (1, 1, 16, 16)
    );
    let level = r.levels().next().unwrap();
    let lut = baked.lut.unwrap();
    assert_eq!(level.data.len(), 16 * 16 * 4);
    for (i, t) in lut.data.iter().enumerate() {
        for c in 0..2 {
            assert!((half_at(level.data, 2 * i + c) - t[c]).abs() <= 1e-3 * t[c] + 1e-6);
        }
    }
}

#[test]
fn exr_cube_levels_are_faces_stacked_top_to_bottom() {
    use exr::prelude::*;
    let opts = small(OutputFormat::Exr, Precision::Half);
    let (dir, baked) = bake_fixture(&opts);
    let (_, chain) = baked.specular.as_ref().unwrap();
    for (k, cube) in chain.iter().enumerate() {
        let path = dir.path().join(format!("specular_mip{k}.exr"));
        let img = read_first_rgba_layer_from_file(
            &path,
            |res, _| (res.width(), vec![[0f32; 3]; res.width() * res.height()]),
            |(w, px): &mut (usize, Vec<[f32; 3]>), p, (r, g, b, _a): (f32, f32, f32, f32)| {
                px[p.y() * *w + p.x()] = [r, g, b];
            },
        )
        .unwrap();
        let n = cube.size;
        assert_eq!(img.layer_data.size, Vec2(n, 6 * n));
        let px = &img.layer_data.channel_data.pixels.1;
        for face in 0..6 {
            for row in 0..n {
                for col in 0..n {
                    assert_eq!(px[(face * n + row) * n + col], cube.texel(face, col, row));
                }
            }
        }
    }
    assert!(dir.path().join("irradiance.exr").exists());
    assert!(dir.path().join("brdf_lut.exr").exists());
    assert!(!dir.path().join("specular.ktx2").exists());
}

#[test]
fn cube_faces_follow_the_conventions_orientation() {
    // A sky lit only in +Z (u = 0.75 in the lat-long image): the +Z face must be bright,
    // and on the +X face the right edge (col -> -Z) dark, the left edge (towards +Z) bright.
    let env = iblbake::Environment::from_fn(256, 128, |d| {
        let v = if d.z > 0.5 { 1.0 } else { 0.0 };
        [v, v, v]
    });
    let opts = Options {
        products: Products::SKYBOX,
        size: 16,
        ..Options::default()
    };
    let sky = bake::bake(&env, &opts).unwrap().skybox.unwrap();
    let c = &sky[0];
    assert!(c.texel(4, 8, 8)[0] > 0.99, "+Z face centre");
    assert!(c.texel(5, 8, 8)[0] < 0.01, "-Z face centre");
    assert!(
        c.texel(0, 0, 8)[0] > 0.9 && c.texel(0, 15, 8)[0] < 0.1,
        "+X face: col 0 is towards +Z"
    );
    // The reference mapping agrees texel by texel.
    for f in 0..6 {
        for r in 0..16 {
            for col in 0..16 {
                let d = cube_dir(f, 16, col, r);
                let got = c.texel(f, col, r)[0];
                if d[2] > 0.55 {
                    assert!(got > 0.9, "face {f} ({col},{r}) {got}");
                } else if d[2] < 0.45 {
                    assert!(got < 0.1, "face {f} ({col},{r}) {got}");
                }
            }
        }
    }
}

#[test]
fn rgb9e5_ktx2_cubemaps_read_back_within_shared_exponent_precision() {
    let opts = small(OutputFormat::Ktx2, Precision::Rgb9e5);
    let (dir, baked) = bake_fixture(&opts);
    let bytes = std::fs::read(dir.path().join("specular.ktx2")).unwrap();
    let r = ktx2::Reader::new(&bytes).unwrap();
    assert_eq!(
        r.header().format,
        Some(ktx2::Format::E5B9G9R9_UFLOAT_PACK32)
    );
    assert_eq!(r.header().type_size, 4);
    let (_, chain) = baked.specular.as_ref().unwrap();
    for (level, cube) in r.levels().zip(chain) {
        assert_eq!(level.data.len(), 6 * cube.size * cube.size * 4);
        for (i, t) in cube.data.iter().enumerate() {
            let w = u32::from_le_bytes(level.data[4 * i..4 * i + 4].try_into().unwrap());
            let got = iblbake::encode::packed::unpack_rgb9e5(w);
            let maxc = t.iter().cloned().fold(0.0f32, f32::max);
            for c in 0..3 {
                assert!(
                    (got[c] - t[c]).abs() <= maxc / 512.0 + 1e-7,
                    "{got:?} vs {t:?}"
                );
            }
        }
    }
    // The LUT stays half float under rgb9e5.
    let lut = std::fs::read(dir.path().join("brdf_lut.ktx2")).unwrap();
    assert_eq!(
        ktx2::Reader::new(&lut).unwrap().header().format,
        Some(ktx2::Format::R16G16_SFLOAT)
    );
}

/// The texels of BC6H KTX2 cube level `level` (`n` wide), decoded with `bcdec_rs` directly:
/// six faces of `(n / 4)^2` 16-byte blocks, row-major, zstd undone where the file says so.
fn bc6h_level(bytes: &[u8], level: usize, n: usize) -> Vec<[f32; 3]> {
    let r = ktx2::Reader::new(bytes).expect("valid KTX2");
    assert_eq!(r.header().format, Some(ktx2::Format::BC6H_UFLOAT_BLOCK));
    let raw = r.levels().nth(level).unwrap().data;
    let data = match r.header().supercompression_scheme {
        Some(ktx2::SupercompressionScheme::Zstandard) => zstd::decode_all(raw).unwrap(),
        None => raw.to_vec(),
        Some(s) => panic!("unexpected supercompression {s:?}"),
    };
    let b = n.div_ceil(4);
    assert_eq!(data.len(), 6 * b * b * 16, "level {level} byte size");
    let mut out = vec![[0.0f32; 3]; 6 * n * n];
    for face in 0..6 {
        for by in 0..b {
            for bx in 0..b {
                let at = ((face * b + by) * b + bx) * 16;
                let mut block = [0.0f32; 48];
                bcdec_rs::bc6h_float(&data[at..at + 16], &mut block, 12, false);
                for y in 0..4 {
                    for x in 0..4 {
                        let (col, row) = (bx * 4 + x, by * 4 + y);
                        if col < n && row < n {
                            let p = &block[(y * 4 + x) * 3..][..3];
                            out[(face * n + row) * n + col] = [p[0], p[1], p[2]];
                        }
                    }
                }
            }
        }
    }
    out
}

/// Per-texel relative RMS and largest error of `got` against `want` over every channel,
/// relative to the texel with a floor of 5 % of the level's mean (for dark texels).
fn bc6h_error(got: &[[f32; 3]], want: &[[f32; 3]], mean: [f64; 3]) -> (f64, f64) {
    let (mut se, mut worst, mut count) = (0.0f64, 0.0f64, 0usize);
    for (g, w) in got.iter().zip(want) {
        for ch in 0..3 {
            let e = (g[ch] as f64 - w[ch] as f64).abs() / (w[ch] as f64 + 0.05 * mean[ch]);
            se += e * e;
            worst = worst.max(e);
            count += 1;
        }
    }
    ((se / count as f64).sqrt(), worst)
}

#[test]
fn bc6h_cubes_decoded_independently_match_the_bake_texel_by_texel() {
    // sunrise is lopsided (a sun, a bright horizon on one side), so a swapped or mirrored
    // face, or blocks in the wrong order, would be far off; what is left is BC6H's own error.
    let path = fixture("sunrise.exr");
    let opts = Options {
        products: Products::SKYBOX | Products::SPECULAR,
        precision: Precision::Bc6h,
        size: 64,
        ..Options::default()
    };
    let loaded = input::load(&path, opts.nonfinite).unwrap();
    let baked = bake::bake(&loaded.env, &opts).unwrap();
    let dir = tempfile::tempdir().unwrap();
    output::write(&path, &loaded, &baked, dir.path(), &opts, String::new()).unwrap();
    let chains = [
        ("skybox.ktx2", baked.skybox.as_ref().unwrap()),
        ("specular.ktx2", &baked.specular.as_ref().unwrap().1),
    ];
    for (file, chain) in chains {
        let bytes = std::fs::read(dir.path().join(file)).unwrap();
        for (k, c) in chain.iter().enumerate().filter(|(_, c)| c.size >= 4) {
            let got = bc6h_level(&bytes, k, c.size);
            let (rms, worst) = bc6h_error(&got, &c.data, c.mean());
            eprintln!(
                "{file} level {k} ({} px): BC6H RMS {rms:.4}, largest {worst:.4}",
                c.size
            );
            // Measured: RMS 1.4-9.8 % (the 4 px level, one block a face, worst), largest
            // 71 % (the 4x4 block holding the sun, whose endpoints span the sun and the sky).
            // The bounds are about 2x the worst level's.
            assert!(
                rms < 0.2 && worst < 1.5,
                "{file} level {k}: RMS {rms}, largest {worst}"
            );
            if k == 0 {
                // The check sees a face out of place: +X and -X swapped is far outside it.
                let n2 = c.size * c.size;
                let mut swapped = c.data.clone();
                for i in 0..n2 {
                    swapped.swap(i, n2 + i);
                }
                let (rms, _) = bc6h_error(&got, &swapped, c.mean());
                assert!(rms > 0.2, "{file}: a swapped face gives only RMS {rms}");
            }
        }
    }
}
