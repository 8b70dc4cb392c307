//! The sun as a light (`--extract-sun`): synthetic suns found where they are with the energy
//! they hold, the split `original = without sun + sun term` on real fixtures by the tests'
//! own brute force, no sun where there is none, the rotation, and the CLI's reports.

mod common;

use common::{dot, normalize, Source, V3};
use iblbake::bake::{self, Options};
use iblbake::sun::{self, SunMode};
use iblbake::{Environment, Products, Quality};
use std::f64::consts::PI;

const SUN_COLOUR: [f32; 3] = [1.0, 0.9, 0.7];

/// A smooth sky `0.4 + 0.3 y` (bluish) of `w x h`.
fn sky(w: usize, h: usize) -> Environment {
    Environment::from_fn(w, h, |d| {
        let v = (0.4 + 0.3 * d.y) as f32;
        [0.8 * v, 0.9 * v, v]
    })
}

fn pixel_dir(w: usize, h: usize, i: usize) -> V3 {
    let (col, row) = (i % w, i / w);
    common::ll_dir(
        PI * (row as f64 + 0.5) / h as f64,
        2.0 * PI * ((col as f64 + 0.5) / w as f64 - 0.5),
    )
}

fn pixel_omega(w: usize, h: usize, i: usize) -> f64 {
    let row = i / w;
    let (t0, t1) = (PI * row as f64 / h as f64, PI * (row + 1) as f64 / h as f64);
    2.0 * PI / w as f64 * (t0.cos() - t1.cos())
}

/// Adds `radiance * SUN_COLOUR` to `pixels` of `env`; returns the true energy-weighted
/// centre and `E_sun` of what was added.
fn add_sun(env: &mut Environment, pixels: &[usize], radiance: f32) -> (V3, [f64; 3]) {
    let (w, h) = (env.width, env.height);
    let mut c = [0.0; 3];
    for &i in pixels {
        for k in 0..3 {
            env.pixels[i][k] += radiance * SUN_COLOUR[k];
        }
        let (d, om) = (pixel_dir(w, h, i), pixel_omega(w, h, i));
        for k in 0..3 {
            c[k] += d[k] * om;
        }
    }
    let centre = normalize(c);
    let mut e = [0.0; 3];
    for &i in pixels {
        let k = dot(centre, pixel_dir(w, h, i)).max(0.0) * pixel_omega(w, h, i);
        for ch in 0..3 {
            e[ch] += (radiance * SUN_COLOUR[ch]) as f64 * k;
        }
    }
    (centre, e)
}

/// A `rows x cols` block of pixels whose top-left is at (`col`, `row`), wrapping in u.
fn block(w: usize, col: usize, row: usize, cols: usize, rows: usize) -> Vec<usize> {
    let mut v: Vec<usize> = (row..row + rows)
        .flat_map(|r| (0..cols).map(move |c| r * w + (col + c) % w))
        .collect();
    v.sort_unstable();
    v
}

fn angle(a: V3, b: V3) -> f64 {
    dot(a, b).clamp(-1.0, 1.0).acos()
}

#[test]
fn synthetic_suns_are_found_at_their_direction_with_their_irradiance() {
    let (w, h) = (512, 256);
    let pixel = PI / h as f64;
    // (what, top-left col, row, cols, rows)
    let places: Vec<(&str, usize, usize, usize, usize)> = vec![
        ("1 px at 45 degrees", 300, 64, 1, 1),
        ("2x2 at the horizon", 200, 127, 2, 2),
        ("5x4 at the horizon", 380, 126, 5, 4),
        ("4x4 across the u wrap", w - 2, 90, 4, 4),
        ("1 px across nothing: at the seam's left", 0, 100, 1, 1),
        ("2x2 at the zenith", 10, 0, 2, 2),
        ("the zenith's whole first row (a cap)", 0, 0, w, 1),
        ("3x3 at the nadir", 250, h - 3, 3, 3),
    ];
    for (what, col, row, cols, rows) in places {
        for radiance in [1e3f32, 1e4, 1e5, 1e6] {
            let mut env = sky(w, h);
            let px = block(w, col, row, cols, rows);
            let (centre, e_true) = add_sun(&mut env, &px, radiance);
            let (s, filled) = sun::extract(&env, SunMode::Extract, None)
                .unwrap_or_else(|e| panic!("{what}, {radiance}: no sun: {e}"))
                .expect("asked for");
            let err = angle(s.direction, centre);
            assert!(
                err <= pixel,
                "{what}, {radiance}: direction off by {:.4} degrees (a pixel is {:.4})",
                err.to_degrees(),
                pixel.to_degrees()
            );
            for k in 0..3 {
                let rel = (s.irradiance[k] - e_true[k]).abs() / e_true[k];
                assert!(
                    rel <= 0.005,
                    "{what}, {radiance}: E_sun[{k}] {} vs {} ({:.3} %)",
                    s.irradiance[k],
                    e_true[k],
                    100.0 * rel
                );
            }
            assert_eq!(s.pixels, px.len(), "{what}: the region is the sun's pixels");
            // Nothing invented, nothing lost: the filled sky plus the removed energy is the
            // original, and the sky around is what fills the disc.
            let filled = filled.expect("extract returns the environment without the sun");
            let (a, b) = (
                Source::from_env(&env).mean(),
                Source::from_env(&filled).mean(),
            );
            for k in 0..3 {
                let lhs = a[k] * 4.0 * PI;
                let rhs = b[k] * 4.0 * PI + s.energy[k];
                assert!(
                    (lhs - rhs).abs() <= 1e-6 * lhs,
                    "{what}: energy {lhs} vs {rhs}"
                );
            }
            let plain = sky(w, h);
            for &i in &px {
                for k in 0..3 {
                    let (f, want) = (filled.pixels[i][k], plain.pixels[i][k]);
                    // The sky under a 1e6 sun is only known to the f32 input's rounding of
                    // sun + sky (its ULP at 1e6 is 0.06), twice: for the channel and for the
                    // one that limits the sun's colour.
                    let ulp = 2.0 * f32::EPSILON * env.pixels[i][k];
                    assert!(
                        (f - want).abs() <= 0.05 * want + ulp,
                        "{what}, {radiance}: fill {f} where the sky is {want}"
                    );
                }
            }
        }
    }
}

#[test]
fn the_sun_is_a_region_above_30x_the_mean_that_holds_3x_the_next_ones_energy() {
    let (w, h) = (512, 256);
    // The sky's mean luminance: 0.4 (its y term averages to 0 over the sphere and over rows).
    let mean = 0.4 * lum([0.8, 0.9, 1.0]);
    let sun_lum = lum(SUN_COLOUR.map(f64::from));
    let one_pixel = |times_mean: f64| {
        let mut env = sky(w, h);
        let i = 64 * w + 300;
        let sky_lum = lum(env.pixels[i].map(f64::from));
        add_sun(
            &mut env,
            &[i],
            ((times_mean * mean - sky_lum) / sun_lum) as f32,
        );
        sun::extract(&env, SunMode::Extract, None)
    };
    // One pixel at 20x the mean is no region; at 45x it is the sun.
    let why = one_pixel(20.0).expect_err("20x the mean");
    assert!(why.contains("no pixel is brighter"), "{why}");
    assert!(one_pixel(45.0).is_ok(), "45x the mean is a sun");
    // Two one-pixel regions on the same row: the larger is the sun when it holds 3.5x the
    // other's energy, and nothing is when it holds 2.5x.
    let two = |ratio: f32| {
        let mut env = sky(w, h);
        let (a, b) = (64 * w + 300, 64 * w + 44);
        let (centre, _) = add_sun(&mut env, &[a], 1e4);
        add_sun(&mut env, &[b], 1e4 / ratio);
        (centre, sun::extract(&env, SunMode::Extract, None))
    };
    let why = two(2.5).1.expect_err("2.5x apart");
    assert!(why.contains("dominates"), "{why}");
    let (centre, found) = two(3.5);
    let (s, _) = found.expect("3.5x apart").expect("asked for");
    assert!(
        angle(s.direction, centre) < 1e-3,
        "the larger region is the sun"
    );
}

/// Directions spread over the sphere (a Fibonacci lattice).
fn spread(n: usize) -> Vec<V3> {
    let golden = PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let y = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let r = (1.0 - y * y).sqrt();
            let phi = golden * i as f64;
            [r * phi.cos(), y, r * phi.sin()]
        })
        .collect()
}

/// Normals whose horizon cuts through the sun (at `beta` degrees from it), in several planes.
fn around_the_sun_horizon(s: V3) -> Vec<V3> {
    let a = if s[1].abs() < 0.9 {
        [0.0, 1.0, 0.0]
    } else {
        [1.0, 0.0, 0.0]
    };
    let t = normalize(cross(a, s));
    let b = cross(s, t);
    let mut out = Vec::new();
    for beta in [0.0f64, 30.0, 60.0, 85.0, 89.5, 90.0, 90.5, 95.0] {
        for k in 0..4 {
            let phi = PI / 2.0 * k as f64;
            let (sb, cb) = beta.to_radians().sin_cos();
            out.push(std::array::from_fn(|i| {
                cb * s[i] + sb * (phi.cos() * t[i] + phi.sin() * b[i])
            }));
        }
    }
    out
}

fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn lum(v: V3) -> f64 {
    0.2126 * v[0] + 0.7152 * v[1] + 0.0722 * v[2]
}

/// The reference irradiance, with every pixel within 5 degrees of `sun` integrated over
/// 16 x 16 sub-cells: the exact integral of the piecewise-constant image where a horizon
/// cuts through the sun's pixels (the midpoint rule counts a pixel wholly in or out).
fn irradiance_fine(src: &Source, n: V3, sun: V3) -> V3 {
    let mut e = src.irradiance(n);
    let (w, h) = (src.w, src.h);
    let near = 5f64.to_radians().cos();
    const SPLIT: usize = 16;
    for i in 0..w * h {
        let d = pixel_dir(w, h, i);
        if dot(d, sun) < near {
            continue;
        }
        let (col, row) = (i % w, i / w);
        let (t0, t1) = (PI * row as f64 / h as f64, PI * (row + 1) as f64 / h as f64);
        let (p0, p1) = (
            2.0 * PI * (col as f64 / w as f64 - 0.5),
            2.0 * PI * ((col + 1) as f64 / w as f64 - 0.5),
        );
        let (mut fine, coarse) = (0.0, dot(n, d).max(0.0) * pixel_omega(w, h, i));
        for a in 0..SPLIT {
            let ta = t0 + (t1 - t0) * a as f64 / SPLIT as f64;
            let tb = t0 + (t1 - t0) * (a + 1) as f64 / SPLIT as f64;
            for b in 0..SPLIT {
                let ph = p0 + (p1 - p0) * (b as f64 + 0.5) / SPLIT as f64;
                let om = (p1 - p0) / SPLIT as f64 * (ta.cos() - tb.cos());
                fine += dot(n, common::ll_dir(0.5 * (ta + tb), ph)).max(0.0) * om;
            }
        }
        for k in 0..3 {
            e[k] += src.px[i][k] as f64 * (fine - coarse) / PI;
        }
    }
    e
}

/// Checks `E(original) = E(without) + sun term` and the same for the specular chain at
/// r >= 0.2, by the tests' own brute force, at normals all over and around the sun's horizon.
fn check_split(name: &str, env: &Environment, direction: Option<[f64; 3]>) {
    let (s, filled) = sun::extract(
        env,
        SunMode::Extract,
        direction.map(glam::DVec3::from_array),
    )
    .unwrap_or_else(|e| panic!("{name}: {e}"))
    .expect("asked for");
    let filled = filled.expect("removed");
    let (orig, without) = (Source::from_env(env), Source::from_env(&filled));
    let mut normals = spread(96);
    normals.extend(around_the_sun_horizon(s.direction));
    // Luminance, since a light has one direction (the sun's luminance-weighted centre); the
    // worst single channel is printed beside it (a sun whose colour varies across its disc
    // has a slightly different centre per channel, which shows at grazing normals).
    let (mut worst, mut worst_channel) = (0.0f64, 0.0f64);
    for n in &normals {
        let (a, b) = (
            irradiance_fine(&orig, *n, s.direction),
            irradiance_fine(&without, *n, s.direction),
        );
        // The reference's irradiance is E / pi (the product's units).
        let t = s.irradiance_at(glam::DVec3::from_array(*n)).map(|e| e / PI);
        let split: V3 = std::array::from_fn(|k| b[k] + t[k]);
        worst = worst.max((lum(a) - lum(split)).abs() / lum(a));
        for k in 0..3 {
            worst_channel = worst_channel.max((a[k] - split[k]).abs() / a[k]);
        }
    }
    assert!(
        worst <= 0.005,
        "{name}: irradiance split off by {:.3} %",
        100.0 * worst
    );
    println!(
        "{name}: irradiance split worst {:.4} % (luminance), {:.4} % (worst channel) over {} normals",
        100.0 * worst,
        100.0 * worst_channel,
        normals.len()
    );
    // The specular chain: directions all over, and at 0..20 degrees from the sun.
    let mut dirs = spread(24);
    dirs.extend(around_the_sun_horizon(s.direction).into_iter().take(12));
    for r in [0.2, 0.4, 0.6, 1.0] {
        let (mut worst, mut worst_point) = (0.0f64, 0.0f64);
        for d in &dirs {
            let (a, b) = (orig.specular(*d, r), without.specular(*d, r));
            let dv = glam::DVec3::from_array(*d);
            let (t, p) = (s.specular_at(dv, r), s.specular_point(dv, r));
            let split: V3 = std::array::from_fn(|k| b[k] + t[k]);
            let point: V3 = std::array::from_fn(|k| b[k] + p[k]);
            worst = worst.max((lum(a) - lum(split)).abs() / lum(a));
            worst_point = worst_point.max((lum(a) - lum(point)).abs() / lum(a));
        }
        assert!(
            worst <= 0.005,
            "{name}: specular split at r {r} off by {:.3} %",
            100.0 * worst
        );
        println!(
            "{name}: specular split at r {r}: disc {:.4} %, point form {:.4} % (worst of {} directions)",
            100.0 * worst,
            100.0 * worst_point,
            dirs.len()
        );
    }
}

#[test]
fn removing_the_sun_splits_sunrise_exactly_into_sky_and_light() {
    check_split("sunrise", &common::load_fixture("sunrise.exr"), None);
}

#[test]
fn a_named_lamp_of_interior_splits_exactly_too() {
    let env = common::load_fixture("interior.exr");
    // The brightest lamp, named by direction (interior has two; neither dominates).
    let d = Source::from_env(&env).brightest_dir();
    check_split("interior, --sun-direction", &env, Some(d));
}

#[test]
fn overcast_studio_and_two_lamp_environments_have_no_sun() {
    let overcast = Environment::from_fn(256, 128, |d| {
        let v = (1.0 + 0.5 * d.y + 0.1 * (7.0 * d.x).sin()) as f32;
        [v, v, v]
    });
    let why = sun::extract(&overcast, SunMode::Extract, None).expect_err("overcast");
    assert!(why.contains("no pixel is brighter"), "{why}");
    for f in ["studio.exr", "interior.exr"] {
        let env = common::load_fixture(f);
        let why = sun::extract(&env, SunMode::Extract, None).expect_err(f);
        assert!(
            why.contains("dominates") || why.contains("not compact"),
            "{f}: {why}"
        );
    }
    // A named direction far from every bright region is refused too.
    let env = common::load_fixture("sunrise.exr");
    let why = sun::extract(&env, SunMode::Extract, Some(glam::DVec3::NEG_Y)).expect_err("nadir");
    assert!(why.contains("within"), "{why}");
}

fn small_opts() -> Options {
    Options {
        products: Products::SKYBOX | Products::IRRADIANCE | Products::SH9,
        size: 32,
        irradiance_size: 16,
        ..Options::default()
    }
}

/// The texel of `cube` containing direction `d`.
fn lookup(cube: &iblbake::cube::Cube, d: glam::Vec3) -> [f32; 3] {
    cube.data[iblbake::cube::dir_to_index(cube.size, d)]
}

#[test]
fn a_quarter_turn_bakes_the_same_cube_with_its_texels_permuted_and_a_full_turn_changes_nothing() {
    let env = common::load_fixture("sunrise.exr");
    let opts = small_opts();
    let plain = bake::bake(&env, &opts).unwrap();
    let turned = bake::bake(
        &env,
        &Options {
            rotate_deg: 90.0,
            ..opts.clone()
        },
    )
    .unwrap();
    // Yaw +90 (right-hand rule about +Y): the product at R d is the original at d, with
    // R (x, y, z) = (z, y, -x).
    let check = |a: &iblbake::cube::Cube, b: &iblbake::cube::Cube, what: &str| {
        let n = a.size;
        let mut worst = 0.0f64;
        let mean = lum(a.mean());
        for f in 0..6 {
            for row in 0..n {
                for col in 0..n {
                    let d = iblbake::cube::texel_dir(f, n, col, row);
                    let r = glam::Vec3::new(d.z, d.y, -d.x);
                    let (x, y) = (a.texel(f, col, row), lookup(b, r));
                    for k in 0..3 {
                        worst = worst.max((x[k] - y[k]).abs() as f64 / mean);
                    }
                }
            }
        }
        // The same pixels land in the same texels; only the sub-cells' trigonometry rounds
        // differently.
        assert!(
            worst < 1e-4,
            "{what}: quarter turn differs by {worst:.2e} of the mean"
        );
    };
    check(
        &plain.skybox.as_ref().unwrap()[0],
        &turned.skybox.as_ref().unwrap()[0],
        "skybox",
    );
    check(
        plain.irradiance.as_ref().unwrap(),
        turned.irradiance.as_ref().unwrap(),
        "irradiance",
    );
    // SH9 evaluated at R d equals the original at d.
    let eval = |c: &[[f64; 3]; 9], d: glam::DVec3| -> f64 {
        let y = iblbake::sh::basis(d);
        (0..9).map(|i| c[i][1] * y[i]).sum()
    };
    for d in spread(40) {
        let d = glam::DVec3::from_array(d);
        let r = glam::DVec3::new(d.z, d.y, -d.x);
        let (a, b) = (
            eval(&plain.sh9.as_ref().unwrap().irradiance, d),
            eval(&turned.sh9.as_ref().unwrap().irradiance, r),
        );
        assert!((a - b).abs() <= 1e-9 * a.abs().max(1.0), "SH9 {a} vs {b}");
    }
    let full = bake::bake(
        &env,
        &Options {
            rotate_deg: 360.0,
            ..opts
        },
    )
    .unwrap();
    assert_eq!(
        full.skybox.as_ref().unwrap()[0].data,
        plain.skybox.as_ref().unwrap()[0].data,
        "360 degrees is no turn"
    );
    assert_eq!(
        full.irradiance.unwrap().data,
        plain.irradiance.unwrap().data
    );
}

/// The sun of `env` as `--keep-sun` describes it.
fn described(env: &Environment) -> sun::Sun {
    bake::prepare(
        env,
        &Options {
            sun: SunMode::Keep,
            ..Options::default()
        },
    )
    .unwrap()
    .sun
    .unwrap()
}

#[test]
fn a_turned_sun_is_found_turned() {
    let env = common::load_fixture("sunrise.exr");
    let a = described(&env);
    let b = bake::prepare(
        &env,
        &Options {
            sun: SunMode::Keep,
            rotate_deg: 30.0,
            ..Options::default()
        },
    )
    .unwrap()
    .sun
    .unwrap();
    let mut turned = a.azimuth_deg - 30.0;
    if turned < -180.0 {
        turned += 360.0;
    }
    // Sunrise is 1024 wide: 30 degrees is 85.3 columns, so the fractional shift blends
    // pixels; the centre moves by the turn within a tenth of a pixel.
    assert!(
        (b.azimuth_deg - turned).abs() < 0.1 * 360.0 / 1024.0,
        "{} vs {turned}",
        b.azimuth_deg
    );
    assert!((b.elevation_deg - a.elevation_deg).abs() < 0.1 * 180.0 / 512.0);
    for k in 0..3 {
        assert!(
            (b.irradiance[k] - a.irradiance[k]).abs() <= 0.005 * a.irradiance[k],
            "{:?} vs {:?} {} {}",
            b,
            a,
            b.pixels,
            a.pixels
        );
    }
}

#[test]
fn extracting_under_the_reference_quality_finds_the_planted_sun_as_the_fast_path_does() {
    // A 256x128 sky with a 1e4 sun: small enough for the brute-force products.
    let mut env = sky(256, 128);
    let (centre, e_true) = add_sun(&mut env, &block(256, 40, 30, 2, 2), 1e4);
    let opts = Options {
        products: Products::SPECULAR | Products::IRRADIANCE,
        size: 32,
        irradiance_size: 8,
        sun: SunMode::Extract,
        ..Options::default()
    };
    let fast = bake::bake(&env, &opts).unwrap();
    let reference = bake::bake(
        &env,
        &Options {
            quality: Quality::Reference,
            ..opts
        },
    )
    .unwrap();
    // Each quality's sun against the planted one, by the tests' own mappings (within a pixel
    // and 0.5 %, as the extraction's own test holds it), not against each other.
    let pixel = PI / 128.0;
    for (what, s) in [("fast", &fast.sun), ("reference", &reference.sun)] {
        let s = s.as_ref().expect("a sun");
        assert!(
            angle(s.direction, centre) <= pixel,
            "{what}: {:?}",
            s.direction
        );
        for k in 0..3 {
            let rel = (s.irradiance[k] - e_true[k]).abs() / e_true[k];
            assert!(
                rel <= 0.005,
                "{what}: E_sun[{k}] {} vs {}",
                s.irradiance[k],
                e_true[k]
            );
        }
    }
    let (fi, ri) = (fast.irradiance.unwrap(), reference.irradiance.unwrap());
    let mean = lum(ri.mean());
    for (a, b) in fi.data.iter().zip(&ri.data) {
        for k in 0..3 {
            assert!(
                (a[k] - b[k]).abs() as f64 <= 0.01 * mean,
                "irradiance {a:?} vs {b:?}"
            );
        }
    }
    let (fs, rs) = (fast.specular.unwrap().1, reference.specular.unwrap().1);
    for (k, (a, b)) in fs.iter().zip(&rs).enumerate().skip(1) {
        let mean = lum(b.mean());
        let se: f64 = a
            .data
            .iter()
            .zip(&b.data)
            .map(|(x, y)| (0..3).map(|c| ((x[c] - y[c]) as f64).powi(2)).sum::<f64>())
            .sum();
        let rmse = (se / (3 * a.data.len()) as f64).sqrt() / mean;
        assert!(
            rmse <= 0.01,
            "specular level {k}: {:.3} % from the reference",
            100.0 * rmse
        );
    }
}

fn scene_fixture(name: &str) -> std::path::PathBuf {
    common::fixture("scenes").join(name)
}

#[test]
fn the_scene_reader_places_directional_lights_by_their_nodes() {
    let s = iblbake::scene::load(&scene_fixture("sunlit.gltf")).unwrap();
    let kinds: Vec<(&str, &str)> = s
        .lights
        .iter()
        .map(|l| (l.name.as_str(), l.kind.as_str()))
        .collect();
    // The unplaced light is not in the scene; the point light has no direction.
    assert_eq!(kinds, [("sun", "directional"), ("lamp", "point")]);
    let d = s.lights[0].towards_light.expect("directional");
    let want = [0.5, 3f64.sqrt() / 2.0, 0.0];
    assert!(angle(d, want) < 1e-9, "{d:?} vs {want:?}");
    assert!(s.lights[1].towards_light.is_none());
}

#[test]
fn a_bad_light_reference_is_a_one_line_error_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.gltf");
    let doc = serde_json::json!({
        "asset": {"version": "2.0"},
        "extensions": {"KHR_lights_punctual": {"lights": [{"type": "directional"}]}},
        "nodes": [{"extensions": {"KHR_lights_punctual": {"light": 4}}}]
    });
    std::fs::write(&path, doc.to_string()).unwrap();
    let e = iblbake::scene::load(&path).unwrap_err().to_string();
    assert!(
        e.contains("bad.gltf") && e.contains("light 4") && !e.contains('\n'),
        "{e}"
    );
}

#[test]
fn a_scene_with_a_directional_light_plans_the_suns_extraction_and_its_alignment() {
    use iblbake::plan::{self, Settings};
    let s = iblbake::scene::load(&scene_fixture("sunlit.gltf")).unwrap();
    let mut p = plan::plan(&s, Settings::default());
    assert!(p.sun.extract, "{}", p.sun.reason);
    let env = common::load_fixture("sunrise.exr");
    p.sun.with_environment("sunrise.exr", &env);
    let e = p.sun.environment.clone().unwrap();
    let sun = described(&env);
    let light = [0.5, 3f64.sqrt() / 2.0, 0.0];
    assert!((e.angle_deg.unwrap() - angle(sun.direction, light).to_degrees()).abs() < 0.05);
    // The light is at azimuth 0: the turn is the sun's azimuth, and what is left is the
    // difference in elevation.
    assert!(
        (e.rotate_deg.unwrap() - sun.azimuth_deg).abs() < 0.05,
        "{e:?}"
    );
    assert!(
        (e.angle_after_deg.unwrap() - (60.0 - sun.elevation_deg)).abs() < 0.05,
        "{e:?}"
    );
    assert!(p.to_text().contains("--rotate"), "{}", p.to_text());
    let o = p.apply(&Options::default());
    assert_eq!(o.sun, SunMode::ExtractIfFound);
    // Without a directional light the sun stays.
    let plain = plan::plan(
        &iblbake::scene::load(&scene_fixture("rough.gltf")).unwrap(),
        Settings::default(),
    );
    assert!(!plain.sun.extract && plain.sun.reason.contains("stays in the IBL"));
    assert_eq!(plain.apply(&Options::default()).sun, SunMode::Off);
}

fn bake_json(dir: &std::path::Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("bake.json")).unwrap()).unwrap()
}

#[test]
fn bake_scene_extracts_the_sun_and_align_sun_turns_it_under_the_light() {
    let dir = tempfile::tempdir().unwrap();
    let out = iblbake::Bake::new(common::fixture("sunrise.exr"))
        .scene(scene_fixture("sunlit.gltf"), false)
        .align_sun(true)
        .out_dir(dir.path())
        .run()
        .unwrap();
    assert!(out.files.iter().any(|f| f.ends_with("sun.h")));
    let m = bake_json(dir.path());
    let s = &m["sun"];
    assert_eq!(s["removed"], true);
    // Turned under the light (azimuth 0), its elevation unchanged.
    assert!(s["azimuth_deg"].as_f64().unwrap().abs() < 0.1, "{s}");
    // The elevation of sunrise's brightest pixel, found by the tests' own mapping: the turn
    // about +Y keeps it (within the pixel, 180/512 degrees tall, the sun's centre lies in).
    let src = common::Source::from_env(&common::load_fixture("sunrise.exr"));
    let want = src.brightest_dir()[1].asin().to_degrees();
    assert!(
        (s["elevation_deg"].as_f64().unwrap() - want).abs() < 180.0 / 512.0,
        "{s} against the brightest pixel's elevation {want}"
    );
    let rot = m["conventions"]["input_rotation"].as_str().unwrap();
    assert!(rot.contains("aligns its sun"), "{rot}");
    let header = std::fs::read_to_string(dir.path().join("sun.h")).unwrap();
    assert!(header.contains("sun_direction") && header.contains("#define SUN_REMOVED 1"));
    // The same scene over an environment with no sun bakes, and says why there is none.
    let dir2 = tempfile::tempdir().unwrap();
    iblbake::Bake::new(common::fixture("interior.exr"))
        .scene(scene_fixture("sunlit.gltf"), false)
        .out_dir(dir2.path())
        .run()
        .unwrap();
    let m = bake_json(dir2.path());
    assert!(
        m["sun"]["not_found"]
            .as_str()
            .unwrap()
            .contains("dominates"),
        "{}",
        m["sun"]
    );
}
