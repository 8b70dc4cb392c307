//! A bake's products, in memory: read back from a bake directory, or taken from a [`Baked`].

use crate::bake::Baked;
use crate::cube::Cube;
use crate::error::{Error, Result};
use crate::products::lut::Lut;
use std::path::Path;

/// What the contact sheet shades from.
pub struct Products {
    /// The skybox chain (finest first).
    pub skybox: Vec<Cube>,
    /// The specular chain and each level's roughness.
    pub specular: Option<(Vec<Cube>, Vec<f32>)>,
    /// The sheen chain and each level's roughness.
    pub sheen: Option<(Vec<Cube>, Vec<f32>)>,
    /// The irradiance cube (`E / pi`).
    pub irradiance: Option<Cube>,
    /// SH9 irradiance coefficients.
    pub sh9: Option<[[f64; 3]; 9]>,
    /// The BRDF LUT.
    pub lut: Option<Lut>,
    /// What the bake is, for the sheet's title.
    pub title: String,
    /// The engine profile the files were written for (cubes are held in the world frame
    /// whatever it is; it decides how roughness maps to a level).
    pub profile: crate::Profile,
    /// The source environment for the brute-force rows (`None`: the sheet has none).
    pub reference: Option<super::reference::Source>,
    /// Why there is no reference, when there is none.
    pub no_reference: Option<String>,
}

impl Products {
    /// The products of an in-memory bake.
    pub fn from_baked(b: &Baked, title: &str) -> Self {
        let levels = |p: &[crate::products::specular::LevelPlan]| {
            p.iter().map(|l| l.roughness).collect::<Vec<_>>()
        };
        Products {
            skybox: b.skybox.clone().unwrap_or_default(),
            specular: b.specular.as_ref().map(|(p, c)| (c.clone(), levels(p))),
            sheen: b.sheen.as_ref().map(|(p, c, _)| (c.clone(), levels(p))),
            irradiance: b.irradiance.clone(),
            sh9: b.sh9.as_ref().map(|s| s.irradiance),
            lut: b.lut.clone(),
            title: title.to_string(),
            profile: crate::Profile::Default,
            reference: None,
            no_reference: Some("no source environment given".into()),
        }
    }

    /// These products with `env` (as the bake saw it) as the brute-force rows' source.
    pub fn with_reference(mut self, env: &crate::Environment) -> Self {
        self.reference = Some(super::reference::Source::new(env));
        self.no_reference = None;
        self
    }

    /// Reads the KTX2/KTX1/`.env` files bake.json lists in `dir`, for any profile (each turned
    /// back to the world frame, which is what that engine's lookups see).
    pub fn read(dir: &Path) -> Result<Self> {
        let bad = |path: &Path, reason: String| Error::Decode {
            path: path.to_path_buf(),
            reason,
        };
        let mpath = dir.join("bake.json");
        let text = std::fs::read(&mpath).map_err(|source| Error::Read {
            path: mpath.clone(),
            source,
        })?;
        let m: serde_json::Value = serde_json::from_slice(&text)
            .map_err(|e| bad(&mpath, format!("not a bake.json: {e}")))?;
        let profile: crate::Profile =
            serde_json::from_value(m["options"]["profile"].clone()).unwrap_or_default();
        // The products' files as bake.json lists them (KTX2, or KTX1 for Filament, or .env for
        // Babylon).
        let file_of = |product: &str| -> Option<(std::path::PathBuf, String)> {
            m["products"][product]["files"]
                .as_array()?
                .iter()
                .find_map(|f| {
                    let c = f["container"].as_str()?;
                    matches!(c, "ktx2" | "ktx1" | "env").then(|| {
                        (
                            dir.join(f["path"].as_str().unwrap_or_default()),
                            c.to_string(),
                        )
                    })
                })
        };
        if file_of("skybox").is_none() && file_of("specular").is_none() {
            return Err(bad(
                &mpath,
                "the bake wrote no KTX files; preview reads them (--format ktx2 or both)".into(),
            ));
        }
        // The texels a lookup with s returns are L(world(s)) under the profile: turned back
        // to the world frame (world is a signed permutation; its inverse is its transpose).
        let to_world = |c: Cube| -> Cube {
            if profile == crate::Profile::Default {
                return c;
            }
            let (x, y, z) = (
                profile.world_dir(glam::Vec3::X),
                profile.world_dir(glam::Vec3::Y),
                profile.world_dir(glam::Vec3::Z),
            );
            c.reoriented(|d| glam::Vec3::new(x.dot(d), y.dot(d), z.dot(d)))
        };
        let cube_chain = |name: &str| -> Result<Option<Vec<Cube>>> {
            let Some((path, container)) = file_of(name) else {
                return Ok(None);
            };
            let bytes = std::fs::read(&path).map_err(|source| Error::Read {
                path: path.clone(),
                source,
            })?;
            let levels = if container == "env" {
                crate::encode::env::decode_chain(&bytes).map(|(_, chain)| chain)
            } else if container == "ktx1" {
                crate::input::containers::ktx1_cube_levels(&bytes)
            } else {
                crate::input::containers::ktx2_cube_levels(&bytes, usize::MAX)
            }
            .map_err(|e| bad(&path, e))?;
            Ok(Some(levels.into_iter().map(to_world).collect()))
        };
        let roughness = |p: &str| -> Vec<f32> {
            m["products"][p]["levels"]
                .as_array()
                .map(|ls| {
                    ls.iter()
                        .map(|l| l["roughness"].as_f64().unwrap_or(0.0) as f32)
                        .collect()
                })
                .unwrap_or_default()
        };
        let lut = {
            let path = dir.join("brdf_lut.ktx2");
            if path.exists() {
                let bytes = std::fs::read(&path).map_err(|source| Error::Read {
                    path: path.clone(),
                    source,
                })?;
                let r = crate::encode::ktx2::reader(&bytes[..]).map_err(|e| bad(&path, e))?;
                let (w, h) = (
                    r.header().pixel_width as usize,
                    r.header().pixel_height as usize,
                );
                let (_, ch, levels) =
                    crate::encode::ktx2::decode(&bytes).map_err(|e| bad(&path, e))?;
                let v = match levels.first() {
                    Some(v) if ch >= 2 && v.len() >= w * h * ch => v,
                    _ => return Err(bad(&path, "not a BRDF LUT as iblbake writes it".into())),
                };
                Some(Lut {
                    width: w,
                    height: h,
                    data: (0..w * h).map(|i| [v[i * ch], v[i * ch + 1]]).collect(),
                    sheen: (ch == 4).then(|| (0..w * h).map(|i| v[i * ch + 2]).collect()),
                })
            } else {
                None
            }
        };
        let sh9 = crate::manifest::sh9_irradiance(&m);
        let skybox = cube_chain("skybox")?.ok_or_else(|| {
            bad(
                &dir.join("skybox.ktx2"),
                "missing: preview needs the skybox (bake it with --products including skybox)"
                    .into(),
            )
        })?;
        // The source, as the bake saw it: loaded again and turned, exposed and without its
        // sun as bake.json's options say.
        let (reference, no_reference) = match m["input"]["path"].as_str() {
            Some(p) => match crate::input::load(Path::new(p), crate::NonFinitePolicy::Replace) {
                Ok(l) => {
                    let o = &m["options"];
                    let opts = crate::bake::Options {
                        rotate_deg: o["rotate_deg"].as_f64().unwrap_or(0.0),
                        exposure_ev: o["exposure_ev"].as_f64().unwrap_or(0.0),
                        sun: serde_json::from_value(o["sun"].clone()).unwrap_or_default(),
                        sun_direction: serde_json::from_value(o["sun_direction"].clone())
                            .unwrap_or(None),
                        align_sun_to: serde_json::from_value(o["align_sun_to"].clone())
                            .unwrap_or(None),
                        ..crate::bake::Options::default()
                    };
                    match crate::bake::prepare(&l.env, &opts) {
                        Ok(prep) => (
                            Some(super::reference::Source::new(
                                prep.env.as_ref().unwrap_or(&l.env),
                            )),
                            None,
                        ),
                        Err(e) => (None, Some(e.to_string())),
                    }
                }
                Err(e) => (None, Some(format!("the source cannot be read again: {e}"))),
            },
            None => (None, Some("bake.json names no input".into())),
        };
        Ok(Products {
            profile,
            reference,
            no_reference,
            skybox,
            specular: cube_chain("specular")?.map(|c| (c, roughness("specular"))),
            sheen: cube_chain("sheen")?.map(|c| (c, roughness("sheen"))),
            irradiance: cube_chain("irradiance")?.map(|mut c| c.remove(0)),
            sh9,
            lut,
            title: format!(
                "{} ({})",
                dir.display(),
                m["input"]["path"].as_str().unwrap_or("?")
            ),
        })
    }
}
