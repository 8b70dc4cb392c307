//! `cargo xtask chains`: what a chain's layout does to a highlight, per profile. For each
//! environment (the fixtures `sunrise`, `interior` and `studio`, and two made here: a low
//! sun over a sunset sky, and a room lit by a window and a small lamp) and each chain a
//! profile's lookup can read (default and Bevy: `r_k = k / (levels - 1)` at any length;
//! Filament: its quadratic curve at any length down to its 16-px floor; Babylon: its log2
//! lod, whose chain always ends at 1 px), it bakes at the default size and quality and prints
//! the contact sheet's numbers for the white metal at r = 0.1 .. 0.5: the per-pixel error of
//! the supersampled split-sum sphere against the brute force (relative RMS over the sphere's
//! pixels) and the error of its mean. docs/conventions.md quotes the run; the rule it
//! chooses is held by tests/chains.rs.

use crate::root;
use iblbake::bake::{self, Options};
use iblbake::preview::{self, Products};
use iblbake::{Environment, Profile};

/// The two environments made here, 1024 x 512 lat-long.
fn made() -> Vec<(&'static str, Environment)> {
    let (w, h) = (1024usize, 512usize);
    let dir = |x: usize, y: usize, sx: f32, sy: f32| {
        let phi = 2.0 * std::f32::consts::PI * (x as f32 + sx) / w as f32;
        let theta = std::f32::consts::PI * (y as f32 + sy) / h as f32;
        glam::Vec3::new(
            theta.sin() * phi.sin(),
            theta.cos(),
            -theta.sin() * phi.cos(),
        )
    };
    // Each pixel is the mean of 4 x 4 sub-pixel samples, so a small source's edge is
    // area-weighted, not aliased.
    let make = |f: &dyn Fn(glam::Vec3) -> glam::Vec3| {
        let mut pixels = Vec::with_capacity(w * h);
        for y in 0..h {
            for x in 0..w {
                let mut c = glam::Vec3::ZERO;
                for s in 0..16 {
                    let d = dir(
                        x,
                        y,
                        (s % 4) as f32 / 4.0 + 0.125,
                        (s / 4) as f32 / 4.0 + 0.125,
                    );
                    c += f(d);
                }
                pixels.push((c / 16.0).to_array());
            }
        }
        Environment {
            width: w,
            height: h,
            pixels,
        }
    };
    let sun = glam::Vec3::new(0.6, 0.07, -0.8).normalize();
    let sunset = make(&|d| {
        if d.dot(sun) > (0.27f32).to_radians().cos() {
            return glam::Vec3::new(3.0e4, 1.6e4, 0.8e4);
        }
        if d.y < 0.0 {
            return glam::Vec3::new(0.08, 0.06, 0.05);
        }
        let t = d.y.sqrt();
        glam::Vec3::new(2.0, 1.0, 0.5).lerp(glam::Vec3::new(0.3, 0.5, 1.0), t)
            * (1.0 + 4.0 * d.dot(sun).max(0.0).powi(8))
    });
    let lamp = glam::Vec3::new(-0.3, 0.9, 0.2).normalize();
    let room = make(&|d| {
        if d.dot(lamp) > (1.5f32).to_radians().cos() {
            return glam::Vec3::splat(600.0);
        }
        // A window 40 x 30 degrees on the +X wall.
        let (az, el) = (d.z.atan2(d.x).to_degrees(), d.y.asin().to_degrees());
        if d.x > 0.0 && az.abs() < 20.0 && (0.0..30.0).contains(&el) {
            return glam::Vec3::new(6.0, 7.0, 8.0);
        }
        let wall = if d.y < -0.3 {
            0.15
        } else if d.y > 0.7 {
            0.4
        } else {
            0.3
        };
        glam::Vec3::splat(wall)
    });
    vec![("sunset (made)", sunset), ("room (made)", room)]
}

/// The chains measured for `profile`: (label, options).
fn candidates(profile: Profile) -> Vec<(String, Options)> {
    let with = |levels: usize| Options {
        profile,
        specular_levels: levels,
        ..Options::default()
    };
    match profile {
        Profile::Default | Profile::Bevy => (6..=9)
            .map(|l| (format!("{l} levels, to {} px", 256 >> (l - 1)), with(l)))
            .collect(),
        Profile::Filament => (3..=5)
            .map(|l| (format!("{l} levels, to {} px", 256 >> (l - 1)), with(l)))
            .collect(),
        Profile::Babylon => vec![("9 levels, to 1 px".to_string(), with(0))],
    }
}

/// The roughness columns the chain's layout is measured at.
const RS: [usize; 5] = [1, 2, 3, 4, 5];

pub fn run(args: &[String]) -> Result<(), String> {
    let profiles: Vec<Profile> = match args {
        [] => vec![Profile::Default, Profile::Filament, Profile::Babylon],
        [flag, p] if flag == "--profile" => vec![match p.as_str() {
            "default" => Profile::Default,
            "bevy" => Profile::Bevy,
            "filament" => Profile::Filament,
            "babylon" => Profile::Babylon,
            _ => return Err(format!("chains: no profile {p}")),
        }],
        _ => return Err("usage: cargo xtask chains [--profile NAME]".into()),
    };
    let mut envs: Vec<(String, Environment)> = Vec::new();
    for f in ["sunrise", "interior", "studio"] {
        let path = root().join(format!("fixtures/{f}.exr"));
        let env = iblbake::input::load(&path, iblbake::NonFinitePolicy::Refuse)
            .map_err(|e| e.to_string())?
            .env;
        envs.push((f.to_string(), env));
    }
    envs.extend(made().into_iter().map(|(n, e)| (n.to_string(), e)));
    for profile in profiles {
        println!(
            "== {profile:?}: white metal, per-pixel error / error of the mean, r = 0.1 .. 0.5"
        );
        for (label, opts) in candidates(profile) {
            for (name, env) in &envs {
                let baked = bake::bake(env, &opts).map_err(|e| format!("{name}: {e}"))?;
                let sheet =
                    preview::render(&Products::from_baked(&baked, name).with_reference(env));
                let cells: Vec<String> = RS
                    .iter()
                    .map(|&c| {
                        let s = sheet
                            .spheres
                            .iter()
                            .find(|s| {
                                s.material == "white metal" && (s.r * 10.0).round() as usize == c
                            })
                            .expect("the sheet has every column");
                        format!(
                            "{:5.1}/{:+5.1}",
                            100.0 * s.rel_rms_per_pixel,
                            100.0 * s.rel_error_of_mean
                        )
                    })
                    .collect();
                println!("{profile:?} {label:18} {name:15} {}", cells.join("  "));
            }
        }
    }
    Ok(())
}
