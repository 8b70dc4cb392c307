//! Yaw of the whole environment about +Y at bake time (`--rotate DEGREES`).
//!
//! Positive angles turn the environment by the right-hand rule about +Y: a feature at
//! azimuth `phi = atan2(z, x)` moves to `phi - angle`. Every lat-long row keeps its polar
//! angle, so the rotation is a shift of each row by `angle / 360 * width` columns; a shift
//! that is not a whole number of columns is area-resampled (each output pixel takes the
//! overlapping lengths of the two input pixels it covers), which keeps every row's energy
//! exactly and is a plain permutation when the shift is whole.

use super::Environment;
use crate::cube::Rgb;
use rayon::prelude::*;

/// The environment turned by `degrees` about +Y (right-hand rule); `None` when the turn is a
/// whole number of full turns, which changes nothing.
pub fn yaw(env: &Environment, degrees: f64) -> Option<Environment> {
    let w = env.width;
    // Output column c reads the input from column c + shift (mod w).
    let turns = (degrees / 360.0).rem_euclid(1.0);
    let shift = turns * w as f64;
    let whole = shift.floor();
    let frac = shift - whole;
    let whole = whole as usize % w;
    if whole == 0 && frac == 0.0 {
        return None;
    }
    let mut pixels = vec![[0.0f32; 3]; env.pixels.len()];
    pixels
        .par_chunks_mut(w)
        .zip(env.pixels.par_chunks(w))
        .for_each(|(out, row)| {
            for (c, o) in out.iter_mut().enumerate() {
                let a = row[(c + whole) % w];
                if frac == 0.0 {
                    *o = a;
                } else {
                    let b = row[(c + whole + 1) % w];
                    *o = blend(a, b, frac);
                }
            }
        });
    Some(Environment {
        width: w,
        height: env.height,
        pixels,
    })
}

/// Where a yaw by `degrees` about +Y (right-hand rule) takes direction `d`: the rotation
/// [`yaw`] applies to the whole environment.
pub fn yaw_dir(d: glam::DVec3, degrees: f64) -> glam::DVec3 {
    let (s, c) = degrees.to_radians().sin_cos();
    glam::DVec3::new(d.x * c + d.z * s, d.y, -d.x * s + d.z * c)
}

/// The cube turned by `quarters` quarter turns about +Y (right-hand rule, as [`yaw`] turns a
/// lat-long): a permutation of its texels, so nothing is resampled.
pub fn yaw_cube(c: &crate::cube::Cube, quarters: i64) -> crate::cube::Cube {
    use glam::Vec3;
    // Each output direction reads the input where the turn came from (`yaw_dir` by minus the
    // angle), written as the exact signed permutation of the axes.
    let from: fn(Vec3) -> Vec3 = match quarters.rem_euclid(4) {
        0 => return c.clone(),
        1 => |s: Vec3| Vec3::new(-s.z, s.y, s.x),
        2 => |s: Vec3| Vec3::new(-s.x, s.y, -s.z),
        _ => |s: Vec3| Vec3::new(s.z, s.y, -s.x),
    };
    c.reoriented(from)
}

/// `a` over `1 - t` of the output pixel, `b` over `t`.
fn blend(a: Rgb, b: Rgb, t: f64) -> Rgb {
    std::array::from_fn(|i| ((1.0 - t) * a[i] as f64 + t * b[i] as f64) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::equirect;
    use glam::DVec3;

    fn ramp(w: usize, h: usize) -> Environment {
        Environment {
            width: w,
            height: h,
            pixels: (0..w * h)
                .map(|i| [i as f32, (i % w) as f32, 1.0])
                .collect(),
        }
    }

    #[test]
    fn full_turns_change_nothing() {
        let env = ramp(16, 8);
        assert!(yaw(&env, 0.0).is_none());
        assert!(yaw(&env, 360.0).is_none());
        assert!(yaw(&env, -720.0).is_none());
    }

    #[test]
    fn quarter_turn_moves_plus_x_to_minus_z() {
        // Right-hand rule about +Y: +X turns towards -Z.
        let (w, h) = (64, 32);
        let env = Environment::from_fn(w, h, |d| [d.x.max(0.0) as f32, 0.0, 0.0]);
        let out = yaw(&env, 90.0).expect("a quarter turn changes the image");
        let at = |e: &Environment, d: DVec3| {
            let (c, r) = equirect::dir_to_pixel(w, h, d);
            e.pixels[r * w + c][0]
        };
        let probe = DVec3::new(0.05, 0.0, -1.0).normalize();
        let moved = DVec3::new(1.0, 0.0, 0.05).normalize();
        assert!((at(&out, probe) - at(&env, moved)).abs() < 1e-6);
        assert!(at(&out, DVec3::new(0.05, 0.0, 1.0).normalize()) < 1e-6);
    }

    #[test]
    fn fractional_shift_keeps_every_rows_energy() {
        let env = ramp(40, 20);
        let out = yaw(&env, 13.7).expect("changes");
        for (a, b) in env.pixels.chunks(40).zip(out.pixels.chunks(40)) {
            for c in 0..3 {
                let sa: f64 = a.iter().map(|p| p[c] as f64).sum();
                let sb: f64 = b.iter().map(|p| p[c] as f64).sum();
                assert!((sa - sb).abs() <= 1e-4 * sa.abs().max(1.0), "{sa} vs {sb}");
            }
        }
    }
}
