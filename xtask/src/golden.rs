//! `cargo xtask golden`: regenerates `fixtures/expected/<fixture>.json`, OpenImageIO's
//! statistics of every EXR of each fixture's default bake, and `interior_cloth.json`, those of
//! interior.exr baked with the `fixtures/scenes/cloth.gltf` plan (sheen chain, RGB LUT). `tests/golden.rs` compares
//! fresh bakes against them on any machine, without Python.

use crate::oiio::{oiio_stats, tools};
use crate::root;
use iblbake::{Bake, Options, OutputFormat};
use std::collections::BTreeMap;

pub const FIXTURES: [&str; 3] = ["sunrise.exr", "interior.exr", "studio.exr"];

pub fn run(args: &[String]) -> Result<(), String> {
    if !args.is_empty() {
        return Err("usage: cargo xtask golden".into());
    }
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
        let path = dir.join(format!("{stem}.json"));
        let json = serde_json::to_string_pretty(&stats).map_err(|e| e.to_string())?;
        std::fs::write(&path, json + "\n").map_err(|e| e.to_string())?;
        println!("wrote {} ({} files)", path.display(), stats.len());
    }
    Ok(())
}
