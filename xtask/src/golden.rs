//! `cargo xtask golden`: regenerates `fixtures/expected/<fixture>.json`, OpenImageIO's
//! statistics of every EXR of each fixture's default bake, and `interior_cloth.json`, those of
//! interior.exr baked with the `fixtures/scenes/cloth.gltf` plan (sheen chain, RGB LUT), with
//! `<stem>.regions.json` beside each: every EXR's tile means (4 x 4 tiles a face, or of the
//! LUT), read back from the written file, which see where texels are. `tests/golden.rs`
//! compares fresh bakes against them on any machine, without Python.
//!
//! Before it writes anything it measures each fixture's default bake against the library's
//! brute-force reference (`reference::Cells`, no code shared with the sampled filters): every
//! specular level from r = 0.2 and the irradiance, relative RMSE on 64 seeded texels. It
//! prints them beside the errors recorded at the last regeneration
//! (`fixtures/expected/errors.json`) and refuses to regenerate when any is worse by more than
//! 2 % of itself, unless `--accept-worse` says to.

use crate::oiio::{oiio_stats, tools};
use crate::root;
use iblbake::{Bake, Options, OutputFormat};
use std::collections::BTreeMap;

pub const FIXTURES: [&str; 3] = ["sunrise.exr", "interior.exr", "studio.exr"];

pub fn run(args: &[String]) -> Result<(), String> {
    let accept_worse = match args {
        [] => false,
        [a] if a == "--accept-worse" => true,
        _ => return Err("usage: cargo xtask golden [--accept-worse]".into()),
    };
    // The verdict first: a regeneration that makes a measured error worse is refused.
    verdict(accept_worse)?;
    let t = tools()?.ok_or("OpenImageIO is needed to regenerate the golden statistics")?;
    let dir = root().join("fixtures").join("expected");
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    let work = root().join("target").join("golden");
    let _ = std::fs::remove_dir_all(&work);
    let jobs = FIXTURES
        .iter()
        .map(|f| (f.trim_end_matches(".exr").to_string(), *f, None))
        .chain([(
            "interior_cloth".to_string(),
            "interior.exr",
            Some(root().join("fixtures/scenes/cloth.gltf")),
        )]);
    for (stem, f, scene) in jobs {
        let out = work.join(&stem);
        let opts = Options {
            format: OutputFormat::Exr,
            ..Options::default()
        };
        let mut bake = Bake::new(root().join("fixtures").join(f))
            .out_dir(&out)
            .options(opts);
        if let Some(s) = scene {
            bake = bake.scene(s, false);
        }
        let res = bake.run().map_err(|e| e.to_string())?;
        let mut stats = BTreeMap::new();
        for p in res
            .files
            .iter()
            .filter(|p| p.extension().is_some_and(|e| e == "exr"))
        {
            let mut s = oiio_stats(&t, p)?;
            let name = p
                .file_name()
                .and_then(|n| n.to_str())
                .unwrap_or("")
                .to_string();
            s.label = name.clone();
            stats.insert(name, s);
        }
        let mut regions = BTreeMap::new();
        for name in stats.keys() {
            regions.insert(name.clone(), tile_means(&out.join(name))?);
        }
        let path = dir.join(format!("{stem}.regions.json"));
        let json = serde_json::to_string_pretty(&regions).map_err(|e| e.to_string())?;
        std::fs::write(&path, json + "\n").map_err(|e| e.to_string())?;
        let path = dir.join(format!("{stem}.json"));
        let json = serde_json::to_string_pretty(&stats).map_err(|e| e.to_string())?;
        std::fs::write(&path, json + "\n").map_err(|e| e.to_string())?;
        println!("wrote {} ({} files)", path.display(), stats.len());
    }
    Ok(())
}

/// Tiles per side of a face (or of the LUT), as tests/golden.rs cuts them.
const TILES: usize = 4;

/// Means per channel (R, G and B where present) of the EXR at `path` in tiles: `T x 6T` for
/// a cube level (`N x 6N`, so each face holds `T x T`, `T = min(4, N)`), `4 x 4` for the LUT.
fn tile_means(path: &std::path::Path) -> Result<Vec<Vec<f64>>, String> {
    let img = exr::prelude::read_first_flat_layer_from_file(path)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let layer = &img.layer_data;
    let (w, h) = (layer.size.width(), layer.size.height());
    let channels: Vec<Vec<f32>> = ["R", "G", "B"]
        .iter()
        .filter_map(|want| {
            layer
                .channel_data
                .list
                .iter()
                .find(|c| c.name.to_string() == *want)
                .map(|c| c.sample_data.values_as_f32().collect())
        })
        .collect();
    let (tx, ty) = if h == 6 * w {
        (TILES.min(w), 6 * TILES.min(w))
    } else {
        (TILES, TILES)
    };
    let mut out = Vec::new();
    for j in 0..ty {
        for i in 0..tx {
            let (x0, x1) = (i * w / tx, (i + 1) * w / tx);
            let (y0, y1) = (j * h / ty, (j + 1) * h / ty);
            let n = ((x1 - x0) * (y1 - y0)) as f64;
            out.push(
                channels
                    .iter()
                    .map(|c| {
                        let mut s = 0.0;
                        for y in y0..y1 {
                            for x in x0..x1 {
                                s += c[y * w + x] as f64;
                            }
                        }
                        s / n
                    })
                    .collect(),
            );
        }
    }
    Ok(out)
}

/// Measured errors of each fixture's default bake: `"<fixture> <product>"` to relative RMSE.
fn measured_errors() -> Result<BTreeMap<String, f64>, String> {
    use iblbake::metrics::{compare_texels, texel_subset};
    use iblbake::reference::Cells;
    let mut out = BTreeMap::new();
    for f in FIXTURES {
        let env = iblbake::input::load(&root().join("fixtures").join(f), Default::default())
            .map_err(|e| e.to_string())?
            .env;
        let b = iblbake::bake::bake(&env, &Options::default()).map_err(|e| e.to_string())?;
        let cells = Cells::new(&env);
        let error =
            |c: &iblbake::cube::Cube, seed: u64, truth: &dyn Fn(glam::DVec3) -> glam::DVec3| {
                let n = c.size;
                let idx = texel_subset(n, 64, seed);
                let refs: Vec<[f64; 3]> = idx
                    .iter()
                    .map(|&i| {
                        let d = iblbake::cube::texel_dir(i / (n * n), n, i % n, (i / n) % n);
                        truth(d.as_dvec3()).to_array()
                    })
                    .collect();
                compare_texels(c, &idx, &refs).rel_rmse
            };
        let (plan, chain) = b
            .specular
            .as_ref()
            .ok_or("a default bake has a specular chain")?;
        for (k, (l, c)) in plan.iter().zip(chain).enumerate() {
            if l.roughness >= 0.2 - 1e-6 {
                let r = l.roughness as f64;
                let e = error(c, 7 + k as u64, &|d| cells.specular_at(d, r));
                out.insert(format!("{f} specular level {k} (r {r:.2})"), e);
            }
        }
        let irr = b
            .irradiance
            .as_ref()
            .ok_or("a default bake has an irradiance cube")?;
        out.insert(
            format!("{f} irradiance"),
            error(irr, 3, &|d| cells.irradiance_at(d)),
        );
    }
    Ok(out)
}

/// Prints the measured errors beside the recorded ones, and refuses (unless `accept_worse`)
/// when one is worse by more than 2 % of itself; on success records the new ones.
fn verdict(accept_worse: bool) -> Result<(), String> {
    let path = root().join("fixtures/expected/errors.json");
    let before: BTreeMap<String, f64> = std::fs::read(&path)
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
        .unwrap_or_default();
    let now = measured_errors()?;
    let mut worse = Vec::new();
    println!("measured error (relative RMSE against reference::Cells, 64 texels):");
    for (what, e) in &now {
        match before.get(what) {
            Some(b) => {
                let mark = if *e > 1.02 * b { "  WORSE" } else { "" };
                println!(
                    "  {what}: {:.4} % (was {:.4} %){mark}",
                    100.0 * e,
                    100.0 * b
                );
                if !mark.is_empty() {
                    worse.push(what.clone());
                }
            }
            None => println!("  {what}: {:.4} % (new)", 100.0 * e),
        }
    }
    if !worse.is_empty() && !accept_worse {
        return Err(format!(
            "golden: not regenerated: {} measured error(s) worse than at the last regeneration ({}); pass --accept-worse to regenerate all the same",
            worse.len(),
            worse.join("; ")
        ));
    }
    let json = serde_json::to_string_pretty(&now).map_err(|e| e.to_string())?;
    std::fs::write(&path, json + "\n").map_err(|e| e.to_string())?;
    Ok(())
}
