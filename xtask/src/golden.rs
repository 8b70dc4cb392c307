//! `cargo xtask golden`: regenerates `fixtures/expected/<fixture>.json`, OpenImageIO's
//! statistics of every EXR of each fixture's default bake. `tests/golden.rs` compares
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
    for f in FIXTURES {
        let out = work.join(f.trim_end_matches(".exr"));
        let opts = Options {
            format: OutputFormat::Exr,
            ..Options::default()
        };
        let res = Bake::new(root().join("fixtures").join(f))
            .out_dir(&out)
            .options(opts)
            .run()
            .map_err(|e| e.to_string())?;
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
        let path = dir.join(format!("{}.json", f.trim_end_matches(".exr")));
        let json = serde_json::to_string_pretty(&stats).map_err(|e| e.to_string())?;
        std::fs::write(&path, json + "\n").map_err(|e| e.to_string())?;
        println!("wrote {} ({} files)", path.display(), stats.len());
    }
    Ok(())
}
