//! Engine profiles and texel formats: each profile's orientation, roughness per level and SH,
//! read back from the files it writes; what each format's packing costs; zstd; options an
//! engine cannot read refused. (The engines' own loaders read these files in
//! `cargo xtask engines`.)

use glam::{DVec3, Vec3};
use iblbake::cube::{self, Cube};
use iblbake::encode::{self, ktx1, Precision};
use iblbake::profile::{babylon, filament};
use iblbake::{Bake, OutputFormat, Products, Profile};
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(name)
}

fn manifest(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("bake.json")).unwrap()).unwrap()
}

/// The cube levels of a KTX2 file, as RGB cubes.
fn ktx2_cubes(path: &Path) -> Vec<Cube> {
    let bytes = std::fs::read(path).unwrap();
    let (_, channels, levels) = encode::ktx2::decode(&bytes).unwrap();
    levels
        .into_iter()
        .map(|l| {
            let size = ((l.len() / channels / 6) as f64).sqrt() as usize;
            Cube {
                size,
                data: l
                    .chunks_exact(channels)
                    .map(|t| [t[0], t[1], t[2]])
                    .collect(),
            }
        })
        .collect()
}

fn small(profile: Profile) -> Bake {
    Bake::new(fixture("interior.exr"))
        .profile(profile)
        .quality(iblbake::Quality::Draft)
        .force(true)
}

/// The default profile's bake of `products` in float32, the frame-neutral one each profile's
/// files are compared with, into `dir`.
fn float_default(products: Products, dir: &Path) {
    small(Profile::Default)
        .products(products)
        .precision(Precision::Float32)
        .out_dir(dir)
        .run()
        .unwrap();
}

#[test]
fn bevy_files_hold_the_default_bake_at_bevys_z_flipped_lookup() {
    let tmp = tempfile::tempdir().unwrap();
    let (def, bevy) = (tmp.path().join("default"), tmp.path().join("bevy"));
    let products = Products::SKYBOX | Products::SPECULAR | Products::IRRADIANCE;
    float_default(products, &def);
    small(Profile::Bevy)
        .products(products)
        .precision(Precision::Float32)
        .zstd(None)
        .out_dir(&bevy)
        .run()
        .unwrap();
    for (product, role) in [
        ("skybox", "skybox"),
        ("specular", "specular"),
        ("irradiance", "diffuse"),
    ] {
        let theirs = ktx2_cubes(&def.join(format!("{product}.ktx2")));
        let ours = ktx2_cubes(&bevy.join(format!("interior_{role}_float32.ktx2")));
        assert_eq!(ours.len(), theirs.len());
        for (o, t) in ours.iter().zip(&theirs) {
            let n = o.size;
            let mut mirrored_differs = 0;
            for i in 0..o.data.len() {
                let (f, c, r) = (i / (n * n), i % n, (i / n) % n);
                let s = cube::texel_dir(f, n, c, r);
                let w = Vec3::new(s.x, s.y, -s.z);
                assert_eq!(
                    o.data[i],
                    t.data[cube::dir_to_index(n, w)],
                    "{product} texel {i}"
                );
                mirrored_differs += (o.data[i] != t.data[i]) as usize;
            }
            // The environment is asymmetric, so the flip is visible in the file (a 1- or 2-px
            // level has too few texels for that to hold).
            if n >= 4 {
                assert!(
                    mirrored_differs * 2 > o.data.len(),
                    "{product}: {mirrored_differs}"
                );
            }
        }
    }
    let m = manifest(&bevy);
    assert_eq!(m["conventions"]["cube_profile"], "bevy");
    // Linear roughness over the chain, the last level at 1, as Bevy's lod mapping reads it.
    let levels = m["products"]["specular"]["levels"].as_array().unwrap();
    for (k, l) in levels.iter().enumerate() {
        let want = k as f64 / (levels.len() - 1) as f64;
        assert!((l["roughness"].as_f64().unwrap() - want).abs() < 1e-6);
    }
}

#[test]
fn bevy_defaults_to_rgb9e5_with_zstd_in_bevys_file_names() {
    let tmp = tempfile::tempdir().unwrap();
    small(Profile::Bevy).out_dir(tmp.path()).run().unwrap();
    for role in ["skybox", "specular", "diffuse"] {
        let path = tmp.path().join(format!("interior_{role}_rgb9e5_zstd.ktx2"));
        let bytes = std::fs::read(&path).unwrap();
        let r = ktx2::Reader::new(&bytes[..]).unwrap();
        assert_eq!(
            r.header().format,
            Some(ktx2::Format::E5B9G9R9_UFLOAT_PACK32)
        );
        assert_eq!(
            r.header().supercompression_scheme,
            Some(ktx2::SupercompressionScheme::Zstandard)
        );
        assert_eq!(r.header().face_count, 6);
    }
}

#[test]
fn filament_chain_is_256_to_16_px_on_filaments_roughness_curve_with_cmgens_files() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("studio_env");
    small(Profile::Filament).out_dir(&out).run().unwrap();
    let m = manifest(&out);
    let levels = m["products"]["specular"]["levels"].as_array().unwrap();
    let sizes: Vec<u64> = levels.iter().map(|l| l["size"].as_u64().unwrap()).collect();
    assert_eq!(sizes, [256, 128, 64, 32, 16]);
    for (i, l) in levels.iter().enumerate() {
        let pr = l["roughness"].as_f64().unwrap();
        // The shader's lod = (n - 1) pr (2 - pr) must land on the level's index.
        assert!(
            (4.0 * pr * (2.0 - pr) - i as f64).abs() < 1e-5,
            "level {i}: {pr}"
        );
    }
    // cmgen names the files after the --deploy directory.
    let ibl = ktx1::read(&std::fs::read(out.join("studio_env_ibl.ktx")).unwrap()).unwrap();
    // R11F_G11F_B10F in cmgen's header form (glType and glBaseInternalFormat 0x8C3A,
    // glTypeSize 1): Filament's web build aborts making a texture from the KTX1
    // specification's form (docs/engines.md, `cargo xtask renders`).
    assert_eq!(
        ibl.gl,
        [0x8C3A, 1, 0x1907, 0x8C3A, 0x8C3A],
        "R11F_G11F_B10F as cmgen writes it"
    );
    assert_eq!((ibl.faces, ibl.levels.len(), ibl.width), (6, 5, 256));
    let sky = ktx1::read(&std::fs::read(out.join("studio_env_skybox.ktx")).unwrap()).unwrap();
    assert_eq!(sky.levels.len(), 1);
    // The `sh` entry and sh.txt hold the same nine pre-scaled coefficients.
    let txt = std::fs::read_to_string(out.join("sh.txt")).unwrap();
    let from_txt: Vec<Vec<f64>> = txt
        .lines()
        .map(|l| {
            l[l.find('(').unwrap() + 1..l.find(')').unwrap()]
                .split(',')
                .map(|v| v.trim().parse().unwrap())
                .collect()
        })
        .collect();
    let from_ktx: Vec<Vec<f64>> = ibl
        .value("sh")
        .unwrap()
        .lines()
        .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(from_txt.len(), 9);
    for (a, b) in from_txt.iter().zip(&from_ktx) {
        for c in 0..3 {
            assert!(
                (a[c] - b[c]).abs() <= 1e-6 * a[c].abs().max(1.0),
                "{a:?} vs {b:?}"
            );
        }
    }
    assert!(txt
        .lines()
        .next()
        .unwrap()
        .ends_with("// L00, irradiance, pre-scaled base"));
}

/// Solid-angle-weighted relative RMSE of the SH polynomial `eval` against a cube.
fn sh_error(cube: &Cube, eval: impl Fn(DVec3) -> [f64; 3]) -> f64 {
    let n = cube.size;
    let omega = cube::face_solid_angles(n);
    let (mut err, mut norm) = (0.0, 0.0);
    for (i, t) in cube.data.iter().enumerate() {
        let (f, c, r) = (i / (n * n), i % n, (i / n) % n);
        let e = eval(cube::texel_dir(f, n, c, r).as_dvec3());
        for k in 0..3 {
            err += omega[i % (n * n)] * (e[k] - t[k] as f64).powi(2);
            norm += omega[i % (n * n)] * (t[k] as f64).powi(2);
        }
    }
    (err / norm).sqrt()
}

#[test]
fn filament_sh_evaluated_as_filaments_shader_fits_its_irradiance_cube_as_ours_fits_ours() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("env");
    let baked = small(Profile::Filament)
        .precision(Precision::Half)
        .out_dir(&out)
        .run()
        .unwrap();
    let sh = baked.manifest.unwrap().products.sh9.unwrap().sh;
    let file = ktx1::read(&std::fs::read(out.join("env_irradiance.ktx")).unwrap()).unwrap();
    let rgb = file.level_rgb(0).unwrap();
    let irr_file = Cube {
        size: file.width as usize,
        data: rgb.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect(),
    };
    let c = filament::prescaled(&sh);
    let theirs = sh_error(&irr_file, |d| filament::evaluate_prescaled(&c, d));
    // The same fit in the world frame, with our own basis and the default irradiance cube
    // (undoing Filament's orientation on the texels).
    let irr_world = irr_file.reoriented(|w| Vec3::new(-w.z, w.y, w.x));
    let ours = sh_error(&irr_world, |d| {
        iblbake::sh::evaluate(&sh.irradiance, d).map(|v| v.max(0.0))
    });
    // Evaluated in the wrong frame, the SH would not fit.
    let unrotated = sh_error(&irr_file, |d| {
        iblbake::sh::evaluate(&sh.irradiance, d).map(|v| v.max(0.0))
    });
    eprintln!(
        "SH9 fit: filament frame {theirs:.5}, world frame {ours:.5}, unrotated {unrotated:.5}"
    );
    assert!((theirs - ours).abs() < 1e-3 * ours, "{theirs} vs {ours}");
    assert!(unrotated > 3.0 * ours, "{unrotated} vs {ours}");
}

/// Each format rounds to the nearest value it holds: the error of every channel is at most
/// half a step, `2^-(mantissa bits + 1)` of the value (of the texel's largest channel for the
/// shared exponent of RGB9E5), or half the smallest denormal step.
#[test]
fn packed_formats_round_every_texel_of_a_real_bake_to_within_half_a_step() {
    let loaded =
        iblbake::input::load(&fixture("sunrise.exr"), iblbake::NonFinitePolicy::Refuse).unwrap();
    let opts = iblbake::Options {
        products: Products::SKYBOX | Products::SPECULAR,
        quality: iblbake::Quality::Draft,
        ..Default::default()
    };
    let baked = iblbake::bake::bake(&loaded.env, &opts).unwrap();
    let mut chain = baked.specular.unwrap().1;
    chain.extend(baked.skybox.unwrap());
    // (precision, relative half step per channel R G B, smallest step)
    let formats = [
        (Precision::Half, [2f32.powi(-11); 3], false, 2f32.powi(-24)),
        (Precision::Rgb9e5, [2f32.powi(-9); 3], true, 2f32.powi(-24)),
        (
            Precision::B10g11r11,
            [2f32.powi(-7), 2f32.powi(-7), 2f32.powi(-6)],
            false,
            2f32.powi(-19),
        ),
    ];
    for (precision, half_step, shared, tiny) in formats {
        for c in &chain {
            let n = c.size;
            let rgba = encode::cube_levels_rgba(std::slice::from_ref(c));
            let (bytes, clamped) = encode::encode_level(precision, 4, (n, n, 6), &rgba[0]).unwrap();
            assert_eq!(clamped, 0, "sunrise's 3.4e4 sun fits every format");
            let back = encode::decode_level(precision, 4, (n, n, 6), &bytes).unwrap();
            for (t, b) in c.data.iter().zip(back.chunks_exact(4)) {
                let maxc = t[0].max(t[1]).max(t[2]);
                for k in 0..3 {
                    // When the largest mantissa rounds up to 512 the exponent steps up: the
                    // half step is then 2^-9 of a maximum just below a power of two, up to
                    // 512/511 of it.
                    let scale = if shared { maxc * 512.0 / 511.0 } else { t[k] };
                    let bound = half_step[k] * scale * (1.0 + 1e-6) + tiny;
                    assert!(
                        (b[k] - t[k]).abs() <= bound,
                        "{} {n} px: {} -> {} (bound {bound})",
                        precision.name(),
                        t[k],
                        b[k]
                    );
                }
            }
        }
    }
}

#[test]
fn zstd_makes_the_default_bake_smaller_and_inflates_to_the_same_texels() {
    let tmp = tempfile::tempdir().unwrap();
    let (plain, packed) = (tmp.path().join("plain"), tmp.path().join("zstd"));
    small(Profile::Default).out_dir(&plain).run().unwrap();
    small(Profile::Default)
        .zstd(Some(3))
        .out_dir(&packed)
        .run()
        .unwrap();
    let (mut a, mut b) = (0u64, 0u64);
    for f in [
        "skybox.ktx2",
        "specular.ktx2",
        "irradiance.ktx2",
        "brdf_lut.ktx2",
    ] {
        let (x, y) = (
            std::fs::read(plain.join(f)).unwrap(),
            std::fs::read(packed.join(f)).unwrap(),
        );
        a += x.len() as u64;
        b += y.len() as u64;
        assert_eq!(
            encode::ktx2::decode(&x).unwrap().2,
            encode::ktx2::decode(&y).unwrap().2,
            "{f}"
        );
    }
    eprintln!("zstd 3: {a} -> {b} bytes ({:.2}x)", a as f64 / b as f64);
    assert!(a > b, "{a} vs {b}");
}

#[test]
fn profiles_refuse_options_their_engine_cannot_read_and_write_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let cases: Vec<(Bake, &str)> = vec![
        (
            small(Profile::Bevy).format(OutputFormat::Exr),
            "Bevy loads no EXR",
        ),
        (
            small(Profile::Filament).precision(Precision::Rgb9e5),
            "R11F_G11F_B10F",
        ),
        (
            small(Profile::Filament).zstd(Some(3)),
            "has no supercompression",
        ),
        (
            small(Profile::Filament).options(iblbake::Options {
                specular_levels: 6,
                ..iblbake::Options::default().with_profile(Profile::Filament)
            }),
            "at least 16 px",
        ),
        (
            small(Profile::Babylon).format(OutputFormat::Exr),
            "writes a .env",
        ),
        (
            small(Profile::Babylon).options(iblbake::Options {
                size: 96,
                ..iblbake::Options::default().with_profile(Profile::Babylon)
            }),
            "power-of-two specular size",
        ),
        (
            small(Profile::Babylon).options(iblbake::Options {
                specular_levels: 5,
                ..iblbake::Options::default().with_profile(Profile::Babylon)
            }),
            "down to 1 px",
        ),
        (
            small(Profile::Babylon).products(Products::SPECULAR | Products::SHEEN),
            "no sheen chain",
        ),
    ];
    for (k, (bake, needle)) in cases.into_iter().enumerate() {
        let out = tmp.path().join(k.to_string());
        let err = bake.out_dir(&out).run().unwrap_err().to_string();
        assert!(err.contains(needle), "{err}");
        assert!(!err.contains('\n'), "one line: {err}");
        assert!(!out.exists(), "case {k} wrote {}", out.display());
    }
}

#[test]
fn info_describes_several_files_with_format_names_ktx1_supercompression_and_key_values() {
    let tmp = tempfile::tempdir().unwrap();
    let (bevy, fil) = (tmp.path().join("b"), tmp.path().join("f"));
    small(Profile::Bevy).out_dir(&bevy).run().unwrap();
    small(Profile::Filament).out_dir(&fil).run().unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_iblbake"))
        .arg("info")
        .arg(bevy.join("interior_diffuse_rgb9e5_zstd.ktx2"))
        .arg(fil.join("f_ibl.ktx"))
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    for needle in [
        "format      E5B9G9R9_UFLOAT_PACK32",
        "supercompression Zstandard",
        "KTXwriter   iblbake",
        "f_ibl.ktx: KTX1",
        "format      R11F_G11F_B10F",
        "levels      5",
        "sh          ",
    ] {
        assert!(text.contains(needle), "missing '{needle}' in:\n{text}");
    }
    assert!(!text.contains("Some("), "{text}");
}

#[test]
fn stats_read_packed_zstd_and_ktx1_files_as_the_float_bake_within_their_rounding() {
    let tmp = tempfile::tempdir().unwrap();
    let (float, bevy, fil) = (
        tmp.path().join("f32"),
        tmp.path().join("b"),
        tmp.path().join("fil"),
    );
    let products = Products::SKYBOX | Products::SPECULAR;
    float_default(products, &float);
    small(Profile::Bevy)
        .products(products)
        .precision(Precision::B10g11r11)
        .out_dir(&bevy)
        .run()
        .unwrap();
    small(Profile::Filament)
        .products(products)
        .out_dir(&fil)
        .run()
        .unwrap();
    let mean = |p: &Path| {
        let s = &iblbake::stats::of_file(p, false).unwrap()[0];
        [0, 1, 2].map(|c| s.channels[c].avg)
    };
    let want = mean(&float.join("skybox.ktx2"));
    // A reorientation moves texels, not their mean; B10G11R11 rounds each by at most 2^-6.
    for p in [
        bevy.join("interior_skybox_b10g11r11_zstd.ktx2"),
        fil.join("fil_skybox.ktx"),
    ] {
        let got = mean(&p);
        for c in 0..3 {
            assert!(
                (got[c] - want[c]).abs() <= 2f64.powi(-6) * want[c],
                "{}: {got:?} vs {want:?}",
                p.display()
            );
        }
    }
}

#[test]
fn the_suns_engine_direction_finds_the_sun_in_the_filament_skybox() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sunrise");
    Bake::new(fixture("sunrise.exr"))
        .profile(Profile::Filament)
        .extract_sun(iblbake::SunMode::Keep)
        .products(Products::SKYBOX)
        .out_dir(&out)
        .run()
        .unwrap();
    let m = manifest(&out);
    let d: Vec<f64> = m["sun"]["engine_direction"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let w: Vec<f64> = m["sun"]["direction"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let sky = ktx1::read(&std::fs::read(out.join("sunrise_skybox.ktx")).unwrap()).unwrap();
    let n = sky.width as usize;
    let rgb = sky.level_rgb(0).unwrap();
    let texel = |d: glam::Vec3| {
        let i = iblbake::cube::dir_to_index(n, d);
        0.2126 * rgb[3 * i] + 0.7152 * rgb[3 * i + 1] + 0.0722 * rgb[3 * i + 2]
    };
    let brightest = (0..6 * n * n)
        .map(|i| 0.2126 * rgb[3 * i] + 0.7152 * rgb[3 * i + 1] + 0.0722 * rgb[3 * i + 2])
        .fold(0.0f32, f32::max);
    // Filament looks the cube up with its own world direction: there, the sun is the
    // brightest texel; at the unturned direction it is not.
    let at = texel(glam::Vec3::new(d[0] as f32, d[1] as f32, d[2] as f32));
    assert!(at >= 0.5 * brightest, "{at} vs {brightest}");
    let unturned = texel(glam::Vec3::new(w[0] as f32, w[1] as f32, w[2] as f32));
    assert!(unturned < 0.01 * brightest, "{unturned} vs {brightest}");
}

/// A `.env`'s manifest and chain decoded (rows top to bottom, in the file's cube frame).
fn env_chain(path: &Path) -> (serde_json::Value, Vec<Cube>) {
    let (file, chain) = encode::env::decode_chain(&std::fs::read(path).unwrap()).unwrap();
    (file.manifest, chain)
}

#[test]
fn babylon_env_holds_the_default_bake_with_x_and_z_swapped_on_babylons_lod_to_1_px() {
    let tmp = tempfile::tempdir().unwrap();
    let (def, bab) = (tmp.path().join("default"), tmp.path().join("babylon"));
    let products = Products::SKYBOX | Products::SPECULAR | Products::IRRADIANCE;
    float_default(products, &def);
    let baked = small(Profile::Babylon)
        .products(products)
        .out_dir(&bab)
        .run()
        .unwrap();
    let (env_manifest, chain) = env_chain(&bab.join("interior.env"));
    // The chain reaches 1 px, each level at the roughness Babylon's lod reads it at.
    let n = chain[0].size;
    assert!(n.is_power_of_two());
    assert_eq!(chain.len(), n.ilog2() as usize + 1);
    assert_eq!(env_manifest["specular"]["lodGenerationScale"], 0.8);
    let m = manifest(&bab);
    let levels = m["products"]["specular"]["levels"].as_array().unwrap();
    assert_eq!(levels.len(), chain.len());
    for (k, l) in levels.iter().enumerate() {
        let r = l["roughness"].as_f64().unwrap();
        assert_eq!(r as f32, babylon::roughness(k, chain.len()), "level {k}");
        if k > 0 && r < 1.0 {
            assert!(
                (babylon::lod(r, n) - k as f64).abs() < 1e-3,
                "level {k}: r {r}"
            );
        }
    }
    // Level 0 (the mirror) is the default bake's, seen at (s.z, s.y, s.x), texel for texel
    // as RGBD rounds it.
    let def0 = &ktx2_cubes(&def.join("specular.ktx2"))[0];
    assert_eq!(def0.size, n);
    let mirrored = def0.reoriented(|s| Vec3::new(s.z, s.y, s.x));
    let differ = chain[0]
        .data
        .iter()
        .zip(&mirrored.data)
        .filter(|(a, b)| **a != encode::env::from_rgbd(encode::env::to_rgbd(**b).0))
        .count();
    assert_eq!(differ, 0, "level 0 texels that differ");
    // Unmirrored, it would not match.
    let off = chain[0]
        .data
        .iter()
        .zip(&def0.data)
        .filter(|(a, b)| (a[1] - b[1]).abs() > 0.05 * b[1].max(1e-3))
        .count();
    assert!(off > chain[0].data.len() / 10, "{off}");
    // The polynomial, as Babylon's shader evaluates it, fits the irradiance cube as SH9 does.
    let sh = baked.manifest.unwrap().products.sh9.unwrap().sh;
    let p = babylon::polynomial(&sh);
    let irr = &ktx2_cubes(&def.join("irradiance.ktx2"))[0];
    let ours = sh_error(irr, |d| iblbake::sh::evaluate(&sh.irradiance, d));
    let irr_babylon = irr.reoriented(|s| Vec3::new(s.z, s.y, s.x));
    let theirs = sh_error(&irr_babylon, |d| babylon::evaluate(&p, d));
    let unmirrored = sh_error(irr, |d| babylon::evaluate(&p, d));
    assert!((theirs - ours).abs() < 1e-3 * ours, "{theirs} vs {ours}");
    assert!(unmirrored > 3.0 * ours, "{unmirrored} vs {ours}");
    assert!(
        m["conventions"]["cube_orientation"]
            .as_str()
            .unwrap()
            .starts_with("C(s) = L(s.z, s.y, s.x)"),
        "{}",
        m["conventions"]
    );
}

#[test]
fn info_reads_a_babylon_env_and_refuses_one_with_a_damaged_face_byte() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("b");
    small(Profile::Babylon)
        .products(Products::SPECULAR)
        .out_dir(&out)
        .run()
        .unwrap();
    let file = out.join("interior.env");
    let info = |path: &Path| {
        std::process::Command::new(env!("CARGO_BIN_EXE_iblbake"))
            .arg("info")
            .arg(path)
            .output()
            .unwrap()
    };
    let ok = info(&file);
    assert!(ok.status.success());
    let text = String::from_utf8(ok.stdout).unwrap();
    for needle in [
        "Babylon .env, version 2",
        "lodGenerationScale 0.8",
        "level 8: 1 px",
        "polynomial xx",
    ] {
        assert!(text.contains(needle), "missing '{needle}' in:\n{text}");
    }
    // One byte changed inside a face's compressed data: its PNG checksum catches it.
    let mut bytes = std::fs::read(&file).unwrap();
    let env = encode::env::read(&bytes).unwrap();
    let first = &env.levels[1][2];
    let at = bytes
        .windows(first.len())
        .position(|w| w == &first[..])
        .unwrap()
        + first.len() / 2;
    bytes[at] ^= 0x10;
    let bad = tmp.path().join("bad.env");
    std::fs::write(&bad, &bytes).unwrap();
    let err = info(&bad);
    assert!(!err.status.success());
    let msg = String::from_utf8(err.stderr).unwrap();
    assert!(
        msg.contains("bad.env") && msg.contains("level 1, face 2"),
        "{msg}"
    );
    assert_eq!(msg.trim_end().lines().count(), 1, "{msg}");
}

#[test]
fn stats_read_a_babylon_env_as_babylon_decodes_its_rgbd_texels() {
    let tmp = tempfile::tempdir().unwrap();
    let (float, bab) = (tmp.path().join("f32"), tmp.path().join("b"));
    float_default(Products::SPECULAR, &float);
    small(Profile::Babylon)
        .products(Products::SPECULAR)
        .out_dir(&bab)
        .run()
        .unwrap();
    // Level 0 holds the default bake's level 0, moved (which leaves its statistics) and
    // rounded by RGBD.
    let def0 = &ktx2_cubes(&float.join("specular.ktx2"))[0];
    let rounded: Vec<f32> = def0
        .data
        .iter()
        .flat_map(|t| encode::env::from_rgbd(encode::env::to_rgbd(*t).0))
        .collect();
    let want =
        iblbake::stats::of_values("want", def0.size, 6 * def0.size, &["R", "G", "B"], &rounded);
    let got = &iblbake::stats::of_file(&bab.join("interior.env"), false).unwrap()[0];
    for c in 0..3 {
        let (g, w) = (&got.channels[c], &want.channels[c]);
        assert_eq!((g.min, g.max), (w.min, w.max), "channel {c}");
        assert!(
            (g.avg - w.avg).abs() <= 1e-9 * w.avg.abs(),
            "channel {c}: {} vs {}",
            g.avg,
            w.avg
        );
    }
    let levels = iblbake::stats::of_file(&bab.join("interior.env"), true).unwrap();
    let chain_levels = def0.size.ilog2() as usize + 1;
    assert_eq!(levels.len(), 6 * chain_levels, "every face of every level");
}
