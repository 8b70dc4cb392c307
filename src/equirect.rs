//! The equirectangular (lat-long) mapping of CONVENTIONS.md: pixel <-> direction, solid angles.

use glam::DVec3;
use std::f64::consts::PI;

/// Polar angle range `[theta0, theta1]` of image row `row` of `h` rows (row 0 at the zenith).
pub fn row_theta(h: usize, row: usize) -> (f64, f64) {
    (PI * row as f64 / h as f64, PI * (row + 1) as f64 / h as f64)
}

/// Azimuth range `[phi0, phi1]` of image column `col` of `w` columns.
pub fn col_phi(w: usize, col: usize) -> (f64, f64) {
    let p = |c: f64| 2.0 * PI * (c / w as f64 - 0.5);
    (p(col as f64), p(col as f64 + 1.0))
}

/// Direction of the point at polar angle `theta` and azimuth `phi`.
pub fn dir(theta: f64, phi: f64) -> DVec3 {
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = phi.sin_cos();
    DVec3::new(st * cp, ct, st * sp)
}

/// Direction of the centre of pixel `(col, row)` in a `w x h` image.
pub fn pixel_dir(w: usize, h: usize, col: usize, row: usize) -> DVec3 {
    let u = (col as f64 + 0.5) / w as f64;
    let v = (row as f64 + 0.5) / h as f64;
    dir(PI * v, 2.0 * PI * (u - 0.5))
}

/// Image coordinates `(u, v)` in `[0, 1]` of a unit direction.
pub fn dir_to_uv(d: DVec3) -> (f64, f64) {
    let u = 0.5 + d.z.atan2(d.x) / (2.0 * PI);
    let v = d.y.clamp(-1.0, 1.0).acos() / PI;
    (u, v)
}

/// Pixel containing unit direction `d` in a `w x h` image (u wraps, v clamps).
pub fn dir_to_pixel(w: usize, h: usize, d: DVec3) -> (usize, usize) {
    let (u, v) = dir_to_uv(d);
    let col = ((u * w as f64).floor() as i64).rem_euclid(w as i64) as usize;
    let row = ((v * h as f64).floor() as i64).clamp(0, h as i64 - 1) as usize;
    (col, row)
}

/// Exact solid angle of a pixel of row `row` (all pixels of a row share it).
pub fn pixel_solid_angle(w: usize, h: usize, row: usize) -> f64 {
    let (t0, t1) = row_theta(h, row);
    (2.0 * PI / w as f64) * (t0.cos() - t1.cos())
}
