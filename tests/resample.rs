//! The lat-long -> cube resample against a brute force that shares none of its code: each
//! texel's area average taken from a fine grid of points on the texel, weighted by the
//! cube's area element, each point reading the source pixel it falls in. Exact overlaps are
//! held to it texel by texel, and so is the splat (sources finer than the cube), with its
//! own, larger figures, and a sun's energy.

use iblbake::bright::{self, BrightSet};
use iblbake::cube::{self, Cube};
use iblbake::products::skybox;
use iblbake::{equirect, Environment};

/// The area average of `env` over texel `(col, row)` of `face` (`n` wide) from `k x k`
/// points. Its own error falls as 1/k.
fn brute_force_texel(
    env: &Environment,
    (n, face, col, row): (usize, usize, usize, usize),
    k: usize,
) -> [f64; 3] {
    let (mut sum, mut weight) = ([0.0f64; 3], 0.0f64);
    for a in 0..k {
        for b in 0..k {
            let s = 2.0 * (col as f64 + (b as f64 + 0.5) / k as f64) / n as f64 - 1.0;
            let t = 2.0 * (row as f64 + (a as f64 + 0.5) / k as f64) / n as f64 - 1.0;
            let w = (1.0 + s * s + t * t).powf(-1.5);
            let d = cube::face_point(face, s as f32, t as f32)
                .as_dvec3()
                .normalize();
            let (c, r) = equirect::dir_to_pixel(env.width, env.height, d);
            let p = env.pixels[r * env.width + c];
            for ch in 0..3 {
                sum[ch] += w * p[ch] as f64;
            }
            weight += w;
        }
    }
    sum.map(|v| v / weight)
}

/// A checkerboard of single pixels (contrast 10:1) with a colour ramp: every pixel edge is
/// an edge in the source.
fn checker(w: usize, h: usize) -> Environment {
    let mut env = Environment::from_fn(w, h, |_| [0.0; 3]);
    for r in 0..h {
        for c in 0..w {
            let v = if (r + c) % 2 == 0 { 1.0 } else { 0.1 };
            env.pixels[r * w + c] = [v, v * (0.5 + 0.5 * c as f32 / w as f32), v * 0.25];
        }
    }
    env
}

/// Per-texel relative RMS and largest relative error (red channel) of `cube` against the
/// brute force, over a fixed sample of 150 texels of all six faces.
fn errors(env: &Environment, cube: &Cube) -> (f64, f64) {
    let n = cube.size;
    let (mut se, mut worst, mut count) = (0.0f64, 0.0f64, 0usize);
    let total = 6 * n * n;
    for i in (0..150).map(|j| (j * 7919) % total) {
        let (face, k) = (i / (n * n), i % (n * n));
        // At 256 points a side the checker's texels are settled to the third digit (256 and
        // 512 agree).
        let want = brute_force_texel(env, (n, face, k % n, k / n), 256)[0];
        let e = (cube.data[i][0] as f64 - want) / want;
        se += e * e;
        worst = worst.max(e.abs());
        count += 1;
    }
    ((se / count as f64).sqrt(), worst)
}

#[test]
fn resample_of_a_pixel_checkerboard_is_its_area_average_on_every_face() {
    // A 10:1 checker of single pixels is the hardest input for an overlap: every pixel edge
    // is an edge of the image. Pixels as wide as the texels (the 1k-on-256 case) and twice
    // as wide, both resampled by exact overlaps: what is left is where a texel row's curve
    // crosses a pixel row inside one strip, largest at the side faces' corners.
    for (w, h, n, rms_max, worst_max) in [(128, 64, 32, 0.02, 0.15), (64, 32, 32, 0.02, 0.15)] {
        assert!(!skybox::splats(w, n));
        let env = checker(w, h);
        let r = skybox::resample(&env, &BrightSet::none(&env), n);
        let (rms, worst) = errors(&env, &r.skybox);
        eprintln!("{w}x{h} on {n}: relative error RMS {rms:.5}, largest {worst:.4}");
        assert!(
            rms < rms_max && worst < worst_max,
            "{w}x{h} on {n}: RMS {rms}, largest {worst}"
        );
        assert_eq!(r.dim, r.skybox, "no bright set: the dim cube is the skybox");
    }
}

/// A soft sky of 0.5 with a one-pixel sun of 1e5, its bright set, and the sky's and the
/// sun's energy.
fn one_pixel_sun(w: usize, h: usize) -> (Environment, BrightSet, f64, f64) {
    let mut env = Environment::from_fn(w, h, |_| [0.5; 3]);
    let row = h * 5 / 16;
    env.pixels[row * w + w * 3 / 10] = [1e5; 3];
    let bright = BrightSet::select(&env, 50.0, bright::DEFAULT_MAX);
    assert_eq!(bright.pixels.len(), 1);
    let pixel = equirect::pixel_solid_angle(w, h, row);
    (
        env,
        bright,
        0.5 * (4.0 * std::f64::consts::PI - pixel),
        1e5 * pixel,
    )
}

/// Red-channel energy of a cube: texels times their exact solid angles.
fn energy(c: &Cube) -> f64 {
    let n = c.size;
    let omega = cube::face_solid_angles(n);
    (0..c.data.len())
        .map(|i| c.data[i][0] as f64 * omega[i % (n * n)])
        .sum()
}

#[test]
fn resample_keeps_a_one_pixel_sun_energy_and_leaves_it_out_of_the_dim_cube() {
    // Exact overlaps (128 on 32) and the splat (512 on 32).
    for (w, h, n) in [(128, 64, 32), (512, 256, 32)] {
        let (env, bright, sky, sun) = one_pixel_sun(w, h);
        let r = skybox::resample(&env, &bright, n);
        let e = energy(&r.skybox);
        assert!(
            (e / (sky + sun) - 1.0).abs() < 1e-4,
            "{w}: skybox {e} vs {}",
            sky + sun
        );
        let dim = energy(&r.dim);
        assert!((dim / sky - 1.0).abs() < 1e-4, "{w}: dim {dim} vs {sky}");
        if skybox::splats(w, n) {
            continue;
        }
        // Exact overlaps share the sun among its texels as the brute force does.
        let worst = r
            .skybox
            .data
            .iter()
            .enumerate()
            .filter(|(_, t)| t[0] > 1.0)
            .map(|(i, t)| {
                let (face, k) = (i / (n * n), i % (n * n));
                // A texel's share of a 1e5 sun needs a finer brute force: 1024 points a side
                // (256 is still 1.3 % off here).
                let want = brute_force_texel(&env, (n, face, k % n, k / n), 1024)[0];
                ((t[0] as f64 - want) / want).abs()
            })
            .fold(0.0f64, f64::max);
        assert!(worst < 0.01, "sun texel off by {worst}");
    }
}

#[test]
fn splat_resample_of_a_pixel_checkerboard_is_near_its_area_average_texel_by_texel() {
    // Sources finer than the cube (4 and 8 pixels a texel across: the 4k and 8k inputs at
    // their default sizes) go through the sub-cell splat; each texel is held to the brute
    // force's area average on the same 10:1 single-pixel checker, the splat's hardest case.
    // A sub-cell goes whole to the texel its centre falls in, and a pixel a quarter of a
    // texel wide is not split (sub-cells are at most two thirds of a texel), so every texel
    // edge misplaces up to a pixel's strip: measured RMS 5.4 % and largest 26 % at 4 pixels a
    // texel, 1.6 % and 5.5 % at 8. The bounds are about 2x those; docs/accuracy.md and the
    // README state the splat's figures beside the exact overlaps'.
    for (w, h, n, rms_max, worst_max) in [
        (512usize, 256usize, 32usize, 0.11, 0.52),
        (1024, 512, 32, 0.032, 0.11),
    ] {
        assert!(skybox::splats(w, n));
        let env = checker(w, h);
        let r = skybox::resample(&env, &BrightSet::none(&env), n);
        let (rms, worst) = errors(&env, &r.skybox);
        eprintln!("splat {w}x{h} on {n}: relative error RMS {rms:.5}, largest {worst:.4}");
        assert!(
            rms < rms_max && worst < worst_max,
            "{w}x{h} on {n}: RMS {rms}, largest {worst}"
        );
    }
}
