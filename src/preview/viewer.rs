//! `iblbake preview --html view.html`: one self-contained page (the bake's cubes, LUT and SH
//! embedded as base64 half floats; no network, no build step) that renders the sphere grid of
//! the contact sheet with WebGL2, the way the sheet's CPU shading does, and lets the user
//! orbit (drag), change exposure, pick a material and roughness for a large sphere, and toggle
//! SH9 against the irradiance cube. The page writes `ok` or its errors into `#status`.
//!
//! Any profile: the cubes are uploaded in the world frame ([`Products::read`] turns a
//! profile's files back, which is what that engine's lookups see; CONVENTIONS.md's texel
//! orientation is the GL cube-map convention), and the level read at roughness `r` is the
//! engine's (Filament's `(n - 1) r (2 - r)`, else the level whose roughness is `r`).

use super::read::Products;
use super::sheet::{materials, CELL, COLUMNS, SPHERE};
use base64::Engine as _;
use std::fmt::Write;

fn b64_half(values: impl Iterator<Item = f32>) -> String {
    let bytes: Vec<u8> = values
        .flat_map(|v| half::f16::from_f32(v).to_le_bytes())
        .collect();
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

fn cube_json(chain: &[crate::cube::Cube]) -> String {
    let levels: Vec<String> = chain
        .iter()
        .map(|c| {
            format!(
                "{{\"size\":{},\"data\":\"{}\"}}",
                c.size,
                b64_half(c.data.iter().flat_map(|t| [t[0], t[1], t[2], 1.0]))
            )
        })
        .collect();
    format!("[{}]", levels.join(","))
}

/// The page for `p` (which needs the specular chain, the irradiance cube and the LUT).
pub fn html(p: &Products) -> Result<String, String> {
    let (spec, roughness) = p
        .specular
        .as_ref()
        .ok_or("the bake has no specular chain")?;
    let irr = p
        .irradiance
        .as_ref()
        .ok_or("the bake has no irradiance cube")?;
    let lut = p.lut.as_ref().ok_or("the bake has no BRDF LUT")?;
    let exposure = super::sheet::exposure_of(p);
    let sh = p.sh9.unwrap_or([[0.0; 3]; 9]);
    let rows: Vec<String> = materials(p)
        .iter()
        .filter(|(n, _, _)| !n.starts_with("cloth"))
        .map(|(n, m, from)| {
            format!(
                "{{\"name\":\"{n}\",\"base\":[{},{},{}],\"metallic\":{},\"sh\":{}}}",
                m.base[0],
                m.base[1],
                m.base[2],
                m.metallic,
                *from == super::shade::Diffuse::Sh9
            )
        })
        .collect();
    let mut data = String::new();
    let _ = write!(
        data,
        "{{\"exposure\":{exposure},\"columns\":{COLUMNS},\"cell\":{CELL},\"sphere\":{SPHERE},\"roughness\":{:?},\"specular\":{},\"irradiance\":{},\"lut\":{{\"w\":{},\"h\":{},\"data\":\"{}\"}},\"sh\":{:?},\"rows\":[{}],\"hasSh\":{},\"filament\":{},\"babylon\":{}}}",
        roughness,
        cube_json(spec),
        cube_json(std::slice::from_ref(irr)),
        lut.width,
        lut.height,
        b64_half(lut.data.iter().flat_map(|t| [t[0], t[1]])),
        sh.iter().flatten().map(|v| *v as f32).collect::<Vec<_>>(),
        rows.join(","),
        p.sh9.is_some(),
        p.profile == crate::Profile::Filament,
        if p.profile == crate::Profile::Babylon {
            format!(
                "[{},{}]",
                crate::profile::babylon::LOD_GENERATION_SCALE,
                crate::profile::babylon::MINIMUM_VARIANCE
            )
        } else {
            "null".to_string()
        }
    );
    Ok(PAGE
        .replace("@TITLE@", &p.title.replace('<', "&lt;"))
        .replace("@DATA@", &data))
}

const PAGE: &str = include_str!("viewer.html");
