//! Every input layout against the lat-long it was made from: crosses, strips, six face files,
//! KTX2 and DDS cubes bake to within the default preset's 1 % of the lat-long's own bake; a
//! swapped face or a mirrored cross is a large error; LDR inputs are sRGB-decoded; bad
//! layouts are one-line errors naming the file.

mod common;

use iblbake::bake::{self, Options};
use iblbake::cube::Cube;
use iblbake::{Environment, Products};
use std::path::Path;

/// The bound a layout must meet: the default preset's promise on a specular level.
const BOUND: f64 = 0.01;

fn opts() -> Options {
    Options {
        products: Products::SPECULAR | Products::IRRADIANCE,
        size: 64,
        irradiance_size: 16,
        ..Options::default()
    }
}

/// The cube of `env` made with the project's own resample, 256 px (a quarter of the
/// lat-long's width: its resolution at the equator).
fn own_cube(env: &Environment) -> Cube {
    let o = Options {
        products: Products::SKYBOX,
        size: 256,
        ..Options::default()
    };
    bake::bake(env, &o).unwrap().skybox.unwrap().remove(0)
}

/// The cube of `env` made independently: each texel the mean of the lat-long pixels under a
/// 16 x 16 grid of points in it, each weighted by the texel's solid-angle density there, by the
/// tests' own mappings.
fn reference_cube(env: &Environment, n: usize) -> Cube {
    use std::f64::consts::PI;
    const G: usize = 16;
    Cube::from_fn(n, |f, x, y| {
        let (mut acc, mut wsum) = ([0.0f64; 3], 0.0f64);
        for a in 0..G {
            for b in 0..G {
                let sc = 2.0 * (x as f64 + (b as f64 + 0.5) / G as f64) / n as f64 - 1.0;
                let tc = 2.0 * (y as f64 + (a as f64 + 0.5) / G as f64) / n as f64 - 1.0;
                let d = common::cube_point(f, sc, tc);
                let w = 1.0 / (1.0 + sc * sc + tc * tc).powf(1.5);
                let u = 0.5 + d[2].atan2(d[0]) / (2.0 * PI);
                let v = d[1].clamp(-1.0, 1.0).acos() / PI;
                let col = ((u * env.width as f64) as usize).min(env.width - 1);
                let row = ((v * env.height as f64) as usize).min(env.height - 1);
                let p = env.pixels[row * env.width + col];
                for k in 0..3 {
                    acc[k] += w * p[k] as f64;
                }
                wsum += w;
            }
        }
        acc.map(|v| (v / wsum) as f32)
    })
}

/// Relative RMSE of `a` against `b` over every texel and channel, over `b`'s mean.
fn rel_rmse(a: &Cube, b: &Cube) -> f64 {
    let (mut se, mut sum) = (0.0, 0.0);
    for (x, y) in a.data.iter().zip(&b.data) {
        for k in 0..3 {
            se += ((x[k] - y[k]) as f64).powi(2);
            sum += y[k] as f64;
        }
    }
    let n = 3.0 * a.data.len() as f64;
    (se / n).sqrt() / (sum / n)
}

/// The worst of the irradiance's and each filtered specular level's error of the bake of
/// `path` against the bake `want`.
fn bake_error(path: &Path, want: &bake::Baked) -> f64 {
    let env = iblbake::input::load(path, iblbake::NonFinitePolicy::Refuse)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .env;
    let got = bake::bake(&env, &opts()).unwrap();
    let mut worst = rel_rmse(
        got.irradiance.as_ref().unwrap(),
        want.irradiance.as_ref().unwrap(),
    );
    let (gp, gc) = got.specular.as_ref().unwrap();
    let (_, wc) = want.specular.as_ref().unwrap();
    for ((l, a), b) in gp.iter().zip(gc).zip(wc) {
        if l.roughness >= 0.2 {
            worst = worst.max(rel_rmse(a, b));
        }
    }
    worst
}

fn write_exr(path: &Path, w: usize, h: usize, px: impl Fn(usize, usize) -> [f32; 3] + Sync) {
    exr::prelude::write_rgb_file(path, w, h, |x, y| {
        let p = px(x, y);
        (p[0], p[1], p[2])
    })
    .unwrap();
}

/// A horizontal (4N x 3N) or vertical (3N x 4N) cross of `c`, the cmft/cmgen layout.
fn write_cross(path: &Path, c: &Cube, vertical: bool, mirror: bool) {
    // `mirror`: every face written mirrored left to right in its cell.
    let n = c.size;
    let cells: [(usize, usize); 6] = if vertical {
        [(2, 1), (0, 1), (1, 0), (1, 2), (1, 1), (1, 3)]
    } else {
        [(2, 1), (0, 1), (1, 0), (1, 2), (1, 1), (3, 1)]
    };
    let (w, h) = if vertical {
        (3 * n, 4 * n)
    } else {
        (4 * n, 3 * n)
    };
    write_exr(path, w, h, |x, y| {
        let (cx, cy) = (x / n, y / n);
        match cells.iter().position(|&c| c == (cx, cy)) {
            Some(f) => {
                let (mut u, mut v) = (x % n, y % n);
                if mirror {
                    u = n - 1 - u;
                }
                if vertical && f == 5 {
                    (u, v) = (n - 1 - u, n - 1 - v);
                }
                c.texel(f, u, v)
            }
            None => [0.0; 3],
        }
    });
}

/// `c` written in every cube layout an input can have (two crosses, two strips, a face
/// directory, a `{face}` pattern, a KTX2 and a DDS cube) under `dir`, named after `maker`.
fn write_every_layout(dir: &Path, maker: &str, c: &Cube) -> Vec<std::path::PathBuf> {
    let n = c.size;
    let p = |name: &str| dir.join(format!("{maker}_{name}"));
    write_cross(&p("hcross.exr"), c, false, false);
    write_cross(&p("vcross.exr"), c, true, false);
    write_exr(&p("strip.exr"), n, 6 * n, |x, y| c.texel(y / n, x, y % n));
    write_exr(&p("hstrip.exr"), 6 * n, n, |x, y| c.texel(x / n, x % n, y));
    let faces = p("faces");
    std::fs::create_dir_all(&faces).unwrap();
    for (f, name) in ["posx", "negx", "posy", "negy", "posz", "negz"]
        .iter()
        .enumerate()
    {
        write_exr(&faces.join(format!("{name}.exr")), n, n, |x, y| {
            c.texel(f, x, y)
        });
        write_exr(
            &p(&format!(
                "face_{}.exr",
                ["px", "nx", "py", "ny", "pz", "nz"][f]
            )),
            n,
            n,
            |x, y| c.texel(f, x, y),
        );
    }
    let (ktx, _) = iblbake::encode::ktx2::encode_cube_chain(
        std::slice::from_ref(c),
        iblbake::Precision::Float32,
        None,
    )
    .unwrap();
    std::fs::write(p("cube.ktx2"), ktx).unwrap();
    // A DX10-header float cube, as texconv writes one.
    let mut dds = ddsfile::Dds::new_dxgi(ddsfile::NewDxgiParams {
        height: n as u32,
        width: n as u32,
        depth: None,
        format: ddsfile::DxgiFormat::R32G32B32A32_Float,
        mipmap_levels: Some(1),
        array_layers: Some(1),
        caps2: Some(ddsfile::Caps2::CUBEMAP | ddsfile::Caps2::CUBEMAP_ALLFACES),
        is_cubemap: true,
        resource_dimension: ddsfile::D3D10ResourceDimension::Texture2D,
        alpha_mode: ddsfile::AlphaMode::Unknown,
    })
    .unwrap();
    dds.data = c
        .data
        .iter()
        .flat_map(|t| [t[0], t[1], t[2], 1.0])
        .flat_map(f32::to_le_bytes)
        .collect();
    let mut bytes = Vec::new();
    dds.write(&mut bytes).unwrap();
    std::fs::write(p("cube.dds"), bytes).unwrap();
    let pattern = dir.join(format!("{maker}_face_{{face}}.exr"));
    vec![
        p("hcross.exr"),
        p("vcross.exr"),
        p("strip.exr"),
        p("hstrip.exr"),
        faces,
        pattern,
        p("cube.ktx2"),
        p("cube.dds"),
    ]
}

#[test]
fn every_cube_layout_bakes_like_the_lat_long_it_was_made_from() {
    let env = common::load_fixture("interior.exr");
    let want = bake::bake(&env, &opts()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut errors = Vec::new();
    for (maker, c) in [
        ("own", own_cube(&env)),
        ("reference", reference_cube(&env, 256)),
    ] {
        for input in write_every_layout(dir.path(), maker, &c) {
            let e = bake_error(&input, &want);
            println!("{maker} {}: {:.3} %", input.display(), 100.0 * e);
            errors.push((input.display().to_string(), e));
        }
    }
    for (what, e) in errors {
        assert!(
            e <= BOUND,
            "{what}: {:.3} % from the lat-long's bake",
            100.0 * e
        );
    }
}

#[test]
fn a_swapped_face_or_a_mirrored_cross_is_a_large_error() {
    let env = common::load_fixture("interior.exr");
    let want = bake::bake(&env, &opts()).unwrap();
    let c = own_cube(&env);
    let dir = tempfile::tempdir().unwrap();
    let mirrored = dir.path().join("mirrored.exr");
    write_cross(&mirrored, &c, false, true);
    // +X and -X swapped.
    let mut swapped = c.clone();
    let n = c.size;
    let (a, b) = swapped.data.split_at_mut(n * n);
    a.swap_with_slice(&mut b[..n * n]);
    let swapped_path = dir.path().join("swapped.exr");
    write_cross(&swapped_path, &swapped, false, false);
    for p in [mirrored, swapped_path] {
        let e = bake_error(&p, &want);
        assert!(e > 5.0 * BOUND, "{}: only {:.3} %", p.display(), 100.0 * e);
    }
}

fn load_err(path: &Path) -> String {
    iblbake::input::load(path, iblbake::NonFinitePolicy::Refuse)
        .map(|_| ())
        .unwrap_err()
        .to_string()
}

#[test]
fn bad_cube_layouts_are_one_line_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    // Faces of mismatched size.
    let faces = dir.path().join("faces");
    std::fs::create_dir_all(&faces).unwrap();
    for (i, f) in ["px", "nx", "py", "ny", "pz", "nz"].iter().enumerate() {
        let n = if i == 3 { 8 } else { 16 };
        write_exr(&faces.join(format!("{f}.exr")), n, n, |_, _| [1.0; 3]);
    }
    let e = load_err(&faces);
    assert!(
        e.contains("ny.exr") && e.contains("one size") && !e.contains('\n'),
        "{e}"
    );
    // A face missing.
    std::fs::remove_file(faces.join("pz.exr")).unwrap();
    let e = load_err(&faces);
    assert!(
        e.contains("faces") && e.contains("no six face files"),
        "{e}"
    );
    // A 4:3 image whose corner cells are not empty is neither a lat-long nor a cross.
    let busy = dir.path().join("busy.exr");
    write_exr(&busy, 64, 48, |_, _| [1.0; 3]);
    let e = load_err(&busy);
    assert!(e.contains("busy.exr") && e.contains("not empty"), "{e}");
    // A cross of the wrong aspect, asked for as a cross.
    let wrong = dir.path().join("wrong.exr");
    write_exr(&wrong, 64, 40, |_, _| [1.0; 3]);
    let o = Options {
        input_layout: iblbake::input::InputLayout::Cross,
        ..Options::default()
    };
    let e = iblbake::Bake::new(&wrong)
        .options(o)
        .out_dir(dir.path().join("out"))
        .run()
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("wrong.exr") && e.contains("not a horizontal cross"),
        "{e}"
    );
    // A 2D KTX2 is not a cube; an unknown format is named as such.
    let (lut, _) = iblbake::output::lut_ktx2(
        &iblbake::products::lut::bake_quadrature(8, 8, iblbake::GeometryTerm::SmithGgxCorrelated),
        iblbake::Precision::Half,
    )
    .unwrap();
    let flat = dir.path().join("lut.ktx2");
    std::fs::write(&flat, lut).unwrap();
    let e = load_err(&flat);
    assert!(e.contains("lut.ktx2") && e.contains("a cube"), "{e}");
    let gif = dir.path().join("sky.gif");
    std::fs::write(&gif, b"GIF89a\x01\x00\x01\x00").unwrap();
    let e = load_err(&gif);
    assert!(
        e.contains("sky.gif") && e.contains("unknown signature"),
        "{e}"
    );
}

#[test]
fn ldr_inputs_are_srgb_decoded_warned_about_and_exposure_scales_them() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("sky.png");
    // sRGB 188 is linear 0.5029 (IEC 61966-2-1).
    let img = image::RgbImage::from_pixel(64, 32, image::Rgb([188, 188, 188]));
    img.save(&png).unwrap();
    let loaded = iblbake::input::load(&png, iblbake::NonFinitePolicy::Refuse).unwrap();
    let v = loaded.env.pixels[100][0];
    assert!((v - 0.502_886).abs() < 1e-4, "{v}");
    let w = loaded.report.warning.clone().unwrap();
    assert!(w.contains("sky.png") && w.contains("no sun energy"), "{w}");
    let o = Options {
        products: Products::IRRADIANCE,
        irradiance_size: 4,
        ..Options::default()
    };
    let a = bake::bake(&loaded.env, &o).unwrap().irradiance.unwrap();
    let b = bake::bake(
        &loaded.env,
        &Options {
            exposure_ev: 2.0,
            ..o
        },
    )
    .unwrap()
    .irradiance
    .unwrap();
    for (x, y) in a.data.iter().zip(&b.data) {
        for k in 0..3 {
            assert!(
                (y[k] - 4.0 * x[k]).abs() <= 1e-5 * y[k],
                "{} vs 4 x {}",
                y[k],
                x[k]
            );
        }
    }
}

#[test]
fn every_exr_output_layout_reads_back_as_an_input_that_bakes_the_same() {
    let env = common::load_fixture("interior.exr");
    let want = bake::bake(&env, &opts()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    for layout in [
        iblbake::ExrLayout::Strip,
        iblbake::ExrLayout::Cross,
        iblbake::ExrLayout::Faces,
        iblbake::ExrLayout::Latlong,
    ] {
        let out = dir.path().join(format!("{layout:?}"));
        let o = Options {
            products: Products::SKYBOX,
            format: iblbake::OutputFormat::Exr,
            layout,
            ..Options::default()
        };
        let res = iblbake::Bake::new(common::fixture("interior.exr"))
            .options(o)
            .out_dir(&out)
            .run()
            .unwrap();
        let m = res.manifest.unwrap();
        let files = &m.products.skybox.as_ref().unwrap().files;
        let level0: Vec<&str> = files
            .iter()
            .filter(|f| f.levels == "0")
            .map(|f| f.path.as_str())
            .collect();
        let input = match layout {
            iblbake::ExrLayout::Faces => {
                assert_eq!(level0.len(), 6, "{level0:?}");
                out.join("skybox_mip0_{face}.exr")
            }
            _ => {
                assert_eq!(level0, ["skybox_mip0.exr"]);
                out.join("skybox_mip0.exr")
            }
        };
        let e = bake_error(&input, &want);
        println!("--layout {layout:?} read back: {:.3} %", 100.0 * e);
        assert!(
            e <= BOUND,
            "{layout:?}: {:.3} % from the lat-long's bake",
            100.0 * e
        );
    }
    // --layout without EXR output is refused.
    let e = iblbake::Bake::new(common::fixture("interior.exr"))
        .options(Options {
            layout: iblbake::ExrLayout::Cross,
            ..Options::default()
        })
        .out_dir(dir.path().join("none"))
        .run()
        .unwrap_err()
        .to_string();
    assert!(e.contains("--layout"), "{e}");
}

/// The skybox a bake of `input` writes (level 0 of skybox.ktx2, read back as a cube input).
fn baked_skybox(input: &Path, out: &Path, size: usize) -> (Cube, String) {
    let o = Options {
        products: Products::SKYBOX,
        size,
        ..Options::default()
    };
    iblbake::output::run(input, out, &o, true)
        .unwrap_or_else(|e| panic!("{}: {e}", input.display()));
    let sky = iblbake::input::load(&out.join("skybox.ktx2"), iblbake::NonFinitePolicy::Refuse)
        .unwrap()
        .cube
        .expect("skybox.ktx2 is a cube");
    let manifest = std::fs::read_to_string(out.join("bake.json")).unwrap();
    (sky, manifest)
}

/// A half float's rounding of `v`: half its spacing at `v` (10 mantissa bits).
fn half_step(v: f32) -> f32 {
    v.abs() * 2f32.powi(-11)
}

#[test]
fn a_constant_cube_in_every_layout_bakes_to_that_constant_skybox() {
    // Not exactly halves, so the check sees the output's own rounding and nothing more.
    let value = [0.7f32, 1.3, 2.9];
    let dir = tempfile::tempdir().unwrap();
    let inputs = write_every_layout(dir.path(), "constant", &Cube::filled(48, value));
    // The same size, a finer skybox (4:3) and a coarser one (2:3): no whole ratio.
    for size in [48, 64, 32] {
        for input in &inputs {
            let (sky, manifest) = baked_skybox(input, &dir.path().join("out"), size);
            assert_eq!(sky.size, size);
            assert!(
                manifest.contains("cube's own texels"),
                "{}",
                input.display()
            );
            for (i, t) in sky.data.iter().enumerate() {
                for k in 0..3 {
                    assert!(
                        (t[k] - value[k]).abs() <= half_step(value[k]),
                        "{} at {size} px: texel {i} channel {k} is {} for {}",
                        input.display(),
                        t[k],
                        value[k]
                    );
                }
            }
        }
    }
}

#[test]
fn rebaking_a_bakes_own_skybox_reproduces_it_texel_for_texel() {
    // The bound: a skybox as large as the input cube is the identity resample, and its texels
    // are already halves, so the re-bake must give them back bit for bit (the lat-long detour
    // this replaced was off by a median 3.8 % per texel on sunrise at 64 px).
    let dir = tempfile::tempdir().unwrap();
    for fixture in ["sunrise.exr", "interior.exr"] {
        let input = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("fixtures")
            .join(fixture);
        let first = dir.path().join("first");
        let (want, _) = baked_skybox(&input, &first, 64);
        let (got, manifest) =
            baked_skybox(&first.join("skybox.ktx2"), &dir.path().join("again"), 64);
        assert!(manifest.contains("cube's own texels"), "{manifest}");
        let moved = want
            .data
            .iter()
            .zip(&got.data)
            .filter(|(a, b)| a != b)
            .count();
        assert_eq!(
            moved,
            0,
            "{fixture}: {moved} of {} texels changed",
            want.data.len()
        );
    }
}

#[test]
fn a_cube_input_turned_by_quarter_turns_permutes_its_texels_and_any_other_turn_says_so() {
    // Every texel different, so a texel moved to the wrong place shows.
    let n = 16;
    let c = Cube::from_fn(n, |f, x, y| {
        let v = (1 + f * 1000 + y * 31 + x) as f32;
        [v, 0.5 * v, 2.0 * v]
    });
    let dir = tempfile::tempdir().unwrap();
    let inputs = write_every_layout(dir.path(), "turned", &c);
    let bake = |deg: f64| {
        let o = Options {
            products: Products::SKYBOX,
            size: n,
            rotate_deg: deg,
            ..Options::default()
        };
        let out = dir.path().join(format!("out{deg}"));
        iblbake::output::run(&inputs[2], &out, &o, true).unwrap();
        let sky = iblbake::input::load(&out.join("skybox.ktx2"), iblbake::NonFinitePolicy::Refuse)
            .unwrap()
            .cube
            .unwrap();
        (sky, std::fs::read_to_string(out.join("bake.json")).unwrap())
    };
    let (plain, _) = bake(0.0);
    // --rotate D moves a feature at azimuth atan2(z, x) to that minus D: the output at s reads
    // the input at s's azimuth plus D (the tests' own rotation and cube mapping).
    for deg in [90.0f64, 180.0, -90.0] {
        let (turned, manifest) = bake(deg);
        assert!(manifest.contains("cube's own texels"), "{deg}: {manifest}");
        let (sn, cs) = deg.to_radians().sin_cos();
        for f in 0..6 {
            for row in 0..n {
                for col in 0..n {
                    let [x, y, z] = common::cube_dir(f, n, col, row);
                    let from = [x * cs - z * sn, y, x * sn + z * cs];
                    let (g, c2, r2) = common::cube_texel(n, from);
                    assert_eq!(
                        turned.texel(f, col, row),
                        plain.texel(g, c2, r2),
                        "--rotate {deg}: texel ({f}, {col}, {row})"
                    );
                }
            }
        }
    }
    let (_, manifest) = bake(30.0);
    assert!(manifest.contains("skybox from the lat-long"), "{manifest}");
}

/// Each channel's energy `Σ L Ω` of a lat-long, with the tests' own pixel solid angles.
fn latlong_energy(env: &Environment) -> [f64; 3] {
    use std::f64::consts::PI;
    let (w, h) = (env.width, env.height);
    let mut e = [0.0f64; 3];
    for row in 0..h {
        let (t0, t1) = (PI * row as f64 / h as f64, PI * (row + 1) as f64 / h as f64);
        let om = (t0.cos() - t1.cos()) * 2.0 * PI / w as f64;
        for col in 0..w {
            let p = env.pixels[row * w + col];
            for k in 0..3 {
                e[k] += p[k] as f64 * om;
            }
        }
    }
    e
}

#[test]
fn cube_to_latlong_hands_every_texels_energy_over_exactly() {
    // One lit texel at a time (a face centre, an edge, a corner, on three faces) and a sun-like
    // texel next to dark ones: the lat-long must hold exactly that texel's energy, so no
    // energy moves between texels on the way (f32 pixel sums: 1e-5 relative is the bound).
    let n = 24;
    let mut cases = Vec::new();
    for (face, col, row) in [(0, 12, 12), (2, 0, 7), (5, 23, 23), (4, 0, 0), (3, 11, 23)] {
        let mut c = Cube::filled(n, [0.0; 3]);
        c.data[(face * n + row) * n + col] = [1.0, 2.0, 4.0];
        cases.push((
            format!("texel ({face}, {col}, {row})"),
            c,
            common::texel_omega(n, col, row),
        ));
    }
    for (what, c, omega) in cases {
        let e = latlong_energy(&iblbake::input::layout::cube_to_latlong(&c));
        for (k, want) in [1.0, 2.0, 4.0].iter().enumerate() {
            let want = want * omega;
            assert!(
                (e[k] - want).abs() <= 1e-5 * want,
                "{what}: channel {k} energy {} for {want}",
                e[k]
            );
        }
    }
    // Every texel different, with a 1e4 spike: the totals agree.
    let mut c = Cube::from_fn(n, |f, x, y| {
        let v = 0.1 + ((f * 7 + x * 3 + y * 5) % 11) as f32;
        [v, 2.0 * v, 0.5 * v]
    });
    c.data[3 * n * n + 40] = [1e4; 3];
    let e = latlong_energy(&iblbake::input::layout::cube_to_latlong(&c));
    for k in 0..3 {
        let mut want = 0.0;
        for (i, t) in c.data.iter().enumerate() {
            want += t[k] as f64 * common::texel_omega(n, i % n, (i / n) % n);
        }
        assert!(
            (e[k] - want).abs() <= 1e-5 * want,
            "channel {k}: {} for {want}",
            e[k]
        );
    }
}
