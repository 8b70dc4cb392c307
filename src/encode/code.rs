//! Source code for engines that embed results: the LUT as a Rust or C array, SH9 as Rust
//! constants, each with its size and conventions in comments (for `include!`).

use crate::products::lut::{GeometryTerm, Lut};
use crate::products::sh9::Sh9;
use crate::sun::Sun;
use std::fmt::Write;

/// A language to emit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum Language {
    /// A Rust `pub static` array.
    Rust,
    /// A C `static const float` array.
    C,
}

fn header(lut: &Lut, samples: Option<u32>, g: GeometryTerm, comment: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{comment} BRDF LUT baked by iblbake {}: split sum, second half.",
        env!("CARGO_PKG_VERSION")
    );
    let method = match samples {
        Some(n) => format!("{n} samples a texel"),
        None => "Gauss-Legendre quadrature".to_string(),
    };
    let _ = writeln!(
        s,
        "{comment} {} x {} texels of [A, B], row-major, row 0 first; {method}; geometry term {}.",
        lut.width,
        lut.height,
        g.name()
    );
    let _ = writeln!(s, "{comment} Column i: n.v = (i + 0.5) / W. Row j: perceptual roughness r = (j + 0.5) / H, alpha = r^2.");
    let _ = writeln!(
        s,
        "{comment} Specular = F0 * A + B (A: scale of F0, B: bias)."
    );
    s
}

/// The LUT as source code in `lang`.
pub fn lut(lut: &Lut, samples: Option<u32>, g: GeometryTerm, lang: Language) -> String {
    let mut s;
    match lang {
        Language::Rust => {
            s = header(lut, samples, g, "//");
            let _ = writeln!(s, "pub const BRDF_LUT_WIDTH: usize = {};", lut.width);
            let _ = writeln!(s, "pub const BRDF_LUT_HEIGHT: usize = {};", lut.height);
            let _ = writeln!(s, "pub static BRDF_LUT: [[f32; 2]; {}] = [", lut.data.len());
            for t in &lut.data {
                let _ = writeln!(s, "    [{:?}, {:?}],", t[0], t[1]);
            }
            let _ = writeln!(s, "];");
        }
        Language::C => {
            s = header(lut, samples, g, "//");
            let _ = writeln!(s, "#define BRDF_LUT_WIDTH {}", lut.width);
            let _ = writeln!(s, "#define BRDF_LUT_HEIGHT {}", lut.height);
            let _ = writeln!(
                s,
                "static const float brdf_lut[BRDF_LUT_HEIGHT][BRDF_LUT_WIDTH][2] = {{"
            );
            for row in lut.data.chunks(lut.width) {
                let cells: Vec<String> = row
                    .iter()
                    .map(|t| format!("{{{:e}f, {:e}f}}", t[0], t[1]))
                    .collect();
                let _ = writeln!(s, "    {{{}}},", cells.join(", "));
            }
            let _ = writeln!(s, "}};");
        }
    }
    s
}

fn rust_coeffs(s: &mut String, name: &str, doc: &str, c: &[[f64; 3]; 9]) {
    let _ = writeln!(s, "/// {doc}");
    let _ = writeln!(s, "pub const {name}: [[f32; 3]; 9] = [");
    for v in c {
        let _ = writeln!(
            s,
            "    [{:?}, {:?}, {:?}],",
            v[0] as f32, v[1] as f32, v[2] as f32
        );
    }
    let _ = writeln!(s, "];");
}

/// The sun's description as source code in `lang`: direction, angular radius, `E_sun` and
/// mean radiance, with what each means in comments.
pub fn sun(sun: &Sun, lang: Language) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "// The environment's sun, described by iblbake {} ({} from the IBL).",
        env!("CARGO_PKG_VERSION"),
        if sun.removed {
            "removed"
        } else {
            "not removed"
        }
    );
    let _ = writeln!(s, "// Direction: unit vector towards the sun, world frame (+Y up). Irradiance: E_sun, what it gives a");
    let _ = writeln!(s, "// surface facing it, per RGB channel in the input's units (a directional light's illuminance).");
    let _ = writeln!(
        s,
        "// Mean radiance: of the uniform disc of SUN_ANGULAR_RADIUS (radians) that gives E_sun."
    );
    let v3 = |v: [f64; 3]| v.map(|x| x as f32);
    let d = v3(sun.direction);
    let e = v3(sun.irradiance);
    let l = v3(sun.mean_radiance);
    let r = sun.radius() as f32;
    match lang {
        Language::Rust => {
            let _ = writeln!(
                s,
                "pub const SUN_DIRECTION: [f32; 3] = [{:?}, {:?}, {:?}];",
                d[0], d[1], d[2]
            );
            let _ = writeln!(s, "pub const SUN_ANGULAR_RADIUS: f32 = {r:?};");
            let _ = writeln!(
                s,
                "pub const SUN_IRRADIANCE: [f32; 3] = [{:?}, {:?}, {:?}];",
                e[0], e[1], e[2]
            );
            let _ = writeln!(
                s,
                "pub const SUN_MEAN_RADIANCE: [f32; 3] = [{:?}, {:?}, {:?}];",
                l[0], l[1], l[2]
            );
            let _ = writeln!(s, "pub const SUN_REMOVED: bool = {};", sun.removed);
        }
        Language::C => {
            let _ = writeln!(
                s,
                "static const float sun_direction[3] = {{{:e}f, {:e}f, {:e}f}};",
                d[0], d[1], d[2]
            );
            let _ = writeln!(s, "static const float sun_angular_radius = {r:e}f;");
            let _ = writeln!(
                s,
                "static const float sun_irradiance[3] = {{{:e}f, {:e}f, {:e}f}};",
                e[0], e[1], e[2]
            );
            let _ = writeln!(
                s,
                "static const float sun_mean_radiance[3] = {{{:e}f, {:e}f, {:e}f}};",
                l[0], l[1], l[2]
            );
            let _ = writeln!(s, "#define SUN_REMOVED {}", u8::from(sun.removed));
        }
    }
    s
}

/// SH9 coefficients as Rust constants, and the sun's when one was described.
pub fn sh9_rust(sh: &Sh9, sun_desc: Option<&Sun>) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "// SH9 baked by iblbake {}. Basis (no Condon-Shortley phase, three.js order) on the world direction (x, y, z), +Y up:", env!("CARGO_PKG_VERSION"));
    let _ = writeln!(s, "// 0.282095, 0.488603 y, 0.488603 z, 0.488603 x, 1.092548 xy, 1.092548 yz, 0.315392 (3z^2 - 1), 1.092548 xz, 0.546274 (x^2 - y^2).");
    let _ = writeln!(s, "// irradiance(d) ~= sum_i SH9_IRRADIANCE[i] * Y_i(d), in the units of the irradiance cube (E / pi).");
    rust_coeffs(
        &mut s,
        "SH9_RADIANCE",
        "Radiance coefficients L_i = ∫ L Y_i.",
        &sh.radiance,
    );
    rust_coeffs(
        &mut s,
        "SH9_IRRADIANCE",
        "Irradiance coefficients E_i = a_l L_i, a = (1, 2/3, 1/4).",
        &sh.irradiance,
    );
    rust_coeffs(
        &mut s,
        "SH9_IRRADIANCE_WINDOWED",
        &format!("Irradiance, windowed w_l = exp(-gamma l (l + 1)) with gamma = {} so it never goes negative.", sh.windowed.gamma),
        &sh.windowed.irradiance,
    );
    if let Some(d) = sun_desc {
        s.push_str(&sun(d, Language::Rust));
    }
    s
}
