//! The contact sheet (`iblbake preview`): the CPU shading against brute-force integrals under
//! a constant and an `a + b y` environment, the sheet's layout and labels, and its bytes.

use glam::Vec3;
use iblbake::bake::{self, Options};
use iblbake::preview::shade::{Diffuse, Shader};
use iblbake::preview::{self, Products};
use iblbake::{Environment, GeometryTerm, Products as P};

fn small(products: P) -> Options {
    Options {
        products,
        size: 32,
        irradiance_size: 16,
        lut_size: 64,
        precision: iblbake::Precision::Float32,
        ..Options::default()
    }
}

fn normals() -> Vec<Vec3> {
    [
        (0.0, 0.0),
        (0.5, 0.2),
        (-0.6, 0.5),
        (0.1, -0.9),
        (0.85, -0.3),
    ]
    .iter()
    .map(|&(x, y): &(f32, f32)| Vec3::new(x, y, (1.0 - x * x - y * y).max(0.0).sqrt()).normalize())
    .collect()
}

#[test]
fn under_a_constant_sky_the_split_sum_spheres_equal_the_full_brdf_integral() {
    let c = 0.7f32;
    let env = Environment::from_fn(64, 32, |_| [c, c, c]);
    let b = bake::bake(&env, &small(P::ALL)).unwrap();
    let p = Products::from_baked(&b, "constant");
    let s = Shader::new(&p);
    for m in preview::sheet::materials(&p) {
        for r in [0.0f32, 0.3, 0.6, 1.0] {
            for n in normals() {
                let got = s.shade(n, Vec3::Z, &m.1, r, m.2);
                // The full BRDF under a constant sky: c_diff c + c (F0 A + B), with (A, B)
                // the directional albedo by the library's brute-force tensor quadrature.
                // The LUT holds texel centres and is read clamped to its edge (as a GPU
                // sampler with clamp-to-edge does): the truth is taken where the lookup lands.
                let half = 0.5 / 64.0;
                let nv = (n.z as f64).clamp(half, 1.0 - half);
                let rr = (r as f64).clamp(half, 1.0 - half);
                let [a, bb] =
                    iblbake::reference::lut_texel(nv, rr, GeometryTerm::SmithGgxCorrelated, 256);
                let base = Vec3::from_array(m.1.base);
                let f0 = Vec3::splat(0.04).lerp(base, m.1.metallic);
                let want =
                    base * (1.0 - m.1.metallic) * c + c * (f0 * a as f32 + Vec3::splat(bb as f32));
                let err = (got - want).abs().max_element() / want.max_element();
                // Bilinear interpolation between texel centres of a 64 x 64 LUT.
                assert!(err < 0.005, "{} r {r} n {n}: {got} vs {want}", m.0);
            }
        }
    }
}

#[test]
fn under_an_a_plus_b_y_sky_the_diffuse_term_is_the_analytic_irradiance() {
    let (a, b) = (1.0f32, 0.6f32);
    let env = Environment::from_fn(256, 128, |d| {
        let v = a + b * d.y as f32;
        [v, v, v]
    });
    let baked = bake::bake(&env, &small(P::IRRADIANCE | P::SH9)).unwrap();
    let p = Products::from_baked(&baked, "a + b y");
    let s = Shader::new(&p);
    for n in normals().into_iter().chain([Vec3::Y, -Vec3::Y, Vec3::X]) {
        // (1/pi) ∫ (a + b l.y) max(n.l, 0) dl = a + (2/3) b n.y.
        let want = a + 2.0 / 3.0 * b * n.y;
        // The cube is held to the irradiance product's 1 % (tests/diffuse_accuracy.rs); SH9
        // represents a linear sky exactly, up to its projection's quadrature.
        for (from, bound) in [(Diffuse::Cube, 0.01), (Diffuse::Sh9, 1e-3)] {
            let got = s.irradiance(n, from).x;
            assert!(
                (got - want).abs() < bound * want,
                "{from:?} n {n}: {got} vs {want}"
            );
        }
    }
}

#[test]
fn the_sheet_is_laid_out_labelled_and_deterministic() {
    let env = iblbake::input::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/sunrise.exr"),
        iblbake::NonFinitePolicy::Refuse,
    )
    .unwrap()
    .env;
    let b = bake::bake(&env, &small(P::ALL | P::SHEEN)).unwrap();
    let p = Products::from_baked(&b, "sunrise");
    let sheet = preview::render(&p);
    use preview::sheet::*;
    assert_eq!(sheet.width, 2 * MARGIN + LABEL_W + COLUMNS * CELL);
    assert_eq!(sheet.rgb.len(), 3 * sheet.width * sheet.height);
    let names: Vec<&str> = sheet.rows.iter().map(|r| r.0.as_str()).collect();
    assert_eq!(
        names,
        [
            "dielectric",
            "dielectric, SH9",
            "gold",
            "white metal",
            "cloth (sheen)"
        ]
    );
    // One strip label per level: the skybox, 3 specular levels (32..8 px), 3 sheen levels.
    let text: Vec<&str> = sheet.labels.iter().map(|l| l.2.as_str()).collect();
    for want in [
        "skybox",
        "r 0.00",
        "r 0.50",
        "r 1.00",
        "sheen r 0.00",
        "sheen r 1.00",
    ] {
        assert!(text.contains(&want), "{want} missing from {text:?}");
    }
    assert!(text
        .iter()
        .any(|t| t.starts_with("tone map: x ") && t.contains("Reinhard")));
    // Each label's first glyph left ink on the sheet.
    for (x, y, t) in &sheet.labels {
        if t.starts_with(' ') {
            continue;
        }
        let inked = (0..8).any(|gy| {
            (0..8).any(|gx| {
                let i = 3 * ((y + gy) * sheet.width + x + gx);
                sheet.rgb[i..i + 3] == [230, 230, 230]
            })
        });
        assert!(inked, "label '{t}' at ({x}, {y}) drew nothing");
    }
    // The spheres are lit: the centre of every cell is brighter than the background.
    let (gx, gy) = sheet.grid_origin;
    for row in 0..sheet.rows.len() {
        for col in 0..COLUMNS {
            let (x, y) = (gx + col * CELL + CELL / 2, gy + row * CELL + CELL / 2);
            let i = 3 * (y * sheet.width + x);
            assert!(
                sheet.rgb[i..i + 3].iter().map(|&v| v as u32).sum::<u32>() > 3 * 28,
                "cell {row} {col}"
            );
        }
    }
    let again = preview::render(&p);
    assert_eq!(
        sheet.rgb, again.rgb,
        "the same products give the same sheet"
    );
    assert_eq!(sheet.png().unwrap(), again.png().unwrap());
}

#[test]
fn preview_reads_a_bake_directory_and_the_cli_writes_the_png() {
    let dir = tempfile::tempdir().unwrap();
    let fixture = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/sunrise.exr");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_iblbake"))
        .args([
            "bake",
            fixture.to_str().unwrap(),
            "-o",
            dir.path().to_str().unwrap(),
            "--size",
            "32",
            "--preview",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let png = dir.path().join("preview.png");
    let img = image::open(&png).unwrap();
    let from_dir = preview::render(&Products::read(dir.path()).unwrap());
    assert_eq!(
        (img.width() as usize, img.height() as usize),
        (from_dir.width, from_dir.height)
    );
    let out = dir.path().join("sheet.png");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_iblbake"))
        .args([
            "preview",
            dir.path().to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read(&out).unwrap(),
        std::fs::read(&png).unwrap(),
        "preview of the same bake, the same bytes"
    );
}

/// The median over texels of the relative luminance difference of two cubes (robust to the
/// few sun texels a packed format rounds far more coarsely in absolute terms).
fn cube_median(a: &iblbake::cube::Cube, b: &iblbake::cube::Cube) -> f64 {
    let lum = |t: &[f32; 3]| 0.2126 * t[0] as f64 + 0.7152 * t[1] as f64 + 0.0722 * t[2] as f64;
    let mut e: Vec<f64> = a
        .data
        .iter()
        .zip(&b.data)
        .map(|(x, y)| (lum(x) - lum(y)).abs() / lum(y).max(1e-6))
        .collect();
    e.sort_by(f64::total_cmp);
    e[e.len() / 2]
}

#[test]
fn bevy_filament_and_babylon_bakes_are_read_back_into_the_world_frame_their_engines_see() {
    let fixture = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/sunrise.exr");
    let bake_to = |profile: iblbake::Profile, dir: &std::path::Path| {
        iblbake::Bake::new(&fixture)
            .options(Options::default().with_profile(profile))
            .out_dir(dir)
            .run()
            .unwrap();
        Products::read(dir).unwrap()
    };
    let (d0, d1, d2, d3) = (
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
    );
    // `sunrise` names Filament's files after the directory, as cmgen does.
    let fdir = d2.path().join("sunrise");
    let default = bake_to(iblbake::Profile::Default, d0.path());
    for (name, p) in [
        ("bevy", bake_to(iblbake::Profile::Bevy, d1.path())),
        ("filament", bake_to(iblbake::Profile::Filament, &fdir)),
        ("babylon", bake_to(iblbake::Profile::Babylon, d3.path())),
    ] {
        // The skybox turned back equals the default bake's, up to the packed format's
        // rounding; read as stored (the engine's raw file orientation) it does not.
        let turned = cube_median(&p.skybox[0], &default.skybox[0]);
        let profile = p.profile;
        let raw = cube_median(
            &p.skybox[0].reoriented(|s| profile.world_dir(s)),
            &default.skybox[0],
        );
        println!(
            "{name}: skybox median {:.3} % from the default bake, {:.1} % as stored",
            100.0 * turned,
            100.0 * raw
        );
        // RGB9E5 and B10G11R11 round to 9 and 6 mantissa bits: well under 2 % a texel.
        assert!(
            turned < 0.02 && raw > 5.0 * turned,
            "{name}: {turned} vs {raw}"
        );
        if name == "babylon" {
            // The .env's level 0 (the mirror) turned back equals the default chain's level 0,
            // up to RGBD's 8-bit rounding; as stored it does not. Its other levels hold
            // Babylon's roughness per level, not the default's.
            let (spec, def) = (
                &p.specular.as_ref().unwrap().0,
                &default.specular.as_ref().unwrap().0,
            );
            let turned = cube_median(&spec[0], &def[0]);
            let raw = cube_median(&spec[0].reoriented(|s| profile.world_dir(s)), &def[0]);
            println!(
                "babylon: .env level 0 median {:.3} % from the default bake, {:.1} % as stored",
                100.0 * turned,
                100.0 * raw
            );
            assert!(turned < 0.01 && raw > 5.0 * turned, "{turned} vs {raw}");
            continue;
        }
        // The split-sum spheres agree with the default bake's within the formats' rounding
        // where both chains hold a level at r (bevy's chain is the default's; Filament's holds
        // r = 0, 0.13, 0.29, 0.5, 1, and between levels it blends differently by design).
        let (a, b) = (Shader::new(&p), Shader::new(&default));
        let at: &[f32] = if name == "bevy" {
            &[0.2, 0.4, 0.8]
        } else {
            &[0.0, 1.0]
        };
        for m in preview::sheet::materials(&default)
            .iter()
            .filter(|m| m.2 == Diffuse::Cube)
        {
            for &r in at {
                for n in normals() {
                    let (x, y) = (
                        a.shade(n, Vec3::Z, &m.1, r, m.2),
                        b.shade(n, Vec3::Z, &m.1, r, m.2),
                    );
                    let e = (x - y).abs().max_element() / y.max_element();
                    assert!(e < 0.03, "{name} {} r {r} n {n}: {x} vs {y}", m.0);
                }
            }
        }
    }
}

#[test]
fn the_brute_force_spheres_under_a_constant_sky_equal_the_full_brdf_integral() {
    let c = 0.7f32;
    let env = Environment::from_fn(256, 128, |_| [c, c, c]);
    let src = iblbake::preview::reference::Source::new(&env);
    let p = Products::from_baked(&bake::bake(&env, &small(P::ALL)).unwrap(), "constant");
    for (name, m, _) in preview::sheet::materials(&p) {
        for r in [0.0f32, 0.3, 0.6, 1.0] {
            for n in normals() {
                let got = src.shade(n, Vec3::Z, &m, r);
                let nv = (n.z as f64).max(1e-4);
                let [a, b] = iblbake::reference::lut_texel(
                    nv,
                    (r as f64).max(1e-3),
                    GeometryTerm::SmithGgxCorrelated,
                    256,
                );
                let base = Vec3::from_array(m.base);
                let f0 = Vec3::splat(0.04).lerp(base, m.metallic);
                let want =
                    base * (1.0 - m.metallic) * c + c * (f0 * a as f32 + Vec3::splat(b as f32));
                let err = (got - want).abs().max_element() / want.max_element();
                // 24 x 32 half-vector nodes (midpoints, so the rings that cross n.l = 0 cost
                // up to ~1 %) and 24 x 48 cosine nodes: the brute force's own accuracy.
                assert!(err < 0.015, "{name} r {r} n {n}: {got} vs {want}");
            }
        }
    }
}

#[test]
fn a_mirrored_bake_shows_as_a_large_difference_against_the_brute_force_rows() {
    let env = iblbake::input::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/sunrise.exr"),
        iblbake::NonFinitePolicy::Refuse,
    )
    .unwrap()
    .env;
    let w = env.width;
    let mirrored = Environment {
        width: w,
        height: env.height,
        pixels: (0..env.pixels.len())
            .map(|i| env.pixels[i - i % w + (w - 1 - i % w)])
            .collect(),
    };
    let o = small(P::ALL);
    let good = preview::render(
        &Products::from_baked(&bake::bake(&env, &o).unwrap(), "good").with_reference(&env),
    );
    let bad = preview::render(
        &Products::from_baked(&bake::bake(&mirrored, &o).unwrap(), "mirrored").with_reference(&env),
    );
    for ((name, g), (_, b)) in good.differences.iter().zip(&bad.differences) {
        let (mg, mb) = (
            g.iter().sum::<f64>() / g.len() as f64,
            b.iter().sum::<f64>() / b.len() as f64,
        );
        println!(
            "{name}: mean difference {:.1} % (bake) vs {:.1} % (mirrored bake)",
            100.0 * mg,
            100.0 * mb
        );
        // The dielectric's difference is the bake's. The metals' means hold the split sum's
        // own error near a low sun (tens of percent at high roughness), which a mirrored sun
        // can lower as well as raise: their per-pixel difference is what shows the mirror,
        // where it measures the lobe's shape: from r = 0.5 (below, a sun's mirror image
        // narrower than a pixel dominates it, even at 4 x 4 sub-pixels) to r = 0.8 (above, the
        // lobe is wide enough that a mirrored sky changes little).
        if name == "dielectric" {
            assert!(mb > 10.0 * mg && mb > 0.1, "{name}: {mg} vs {mb}");
        } else {
            let rms = |s: &preview::sheet::Sheet| {
                let v: Vec<f64> = s
                    .spheres
                    .iter()
                    .filter(|n| &n.material == name && (0.45..0.85).contains(&n.r))
                    .map(|n| n.rel_rms_per_pixel)
                    .collect();
                v.iter().sum::<f64>() / v.len() as f64
            };
            let (rg, rb) = (rms(&good), rms(&bad));
            println!(
                "{name}: mean per-pixel RMS at r = 0.5..0.8 {:.1} % (bake) vs {:.1} % (mirrored bake)",
                100.0 * rg,
                100.0 * rb
            );
            assert!(rb > 2.0 * rg, "{name}: {rg} vs {rb}");
        }
    }
}
