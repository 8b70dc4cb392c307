//! `cargo xtask sheets`: the pictures in the docs. Writes docs/preview-presets.png: sunrise
//! baked at `draft`, `default` and `high`, each sheet cut to its brute-force rows for the
//! dielectric and gold (the spheres by brute force from the source, and the split sum's
//! difference with each sphere's error), stacked; and prints the per-sphere errors, which
//! docs/accuracy.md and the README quote, and the sheet's render time with and without its
//! brute-force rows.

use crate::root;
use iblbake::bake::{self, Options};
use iblbake::preview::{self, sheet::Sheet, Products};
use iblbake::Quality;

pub fn run(args: &[String]) -> Result<(), String> {
    if !args.is_empty() {
        return Err("usage: cargo xtask sheets".into());
    }
    let env = iblbake::input::load(
        &root().join("fixtures/sunrise.exr"),
        iblbake::NonFinitePolicy::Refuse,
    )
    .map_err(|e| e.to_string())?
    .env;
    let mut parts = Vec::new();
    for q in [Quality::Draft, Quality::Default, Quality::High] {
        let o = Options {
            quality: q,
            ..Options::default()
        };
        let baked = bake::bake(&env, &o).map_err(|e| e.to_string())?;
        let name = format!(
            "fixtures/sunrise.exr at --quality {}",
            format!("{q:?}").to_lowercase()
        );
        let p = Products::from_baked(&baked, &name).with_reference(&env);
        let (ms, s) = crate::median_ms(3, || preview::render(&p));
        let plain = Products::from_baked(&baked, &name);
        let (plain_ms, _) = crate::median_ms(3, || preview::render(&plain));
        println!(
            "{name}: the sheet in {:.2} s with the brute-force rows, {:.2} s without (median of 3)",
            ms / 1e3,
            plain_ms / 1e3
        );
        for (m, e) in &s.differences {
            let cells: Vec<String> = e.iter().map(|v| format!("{:.1}", 100.0 * v)).collect();
            println!("{name}: {m}: {} %", cells.join(" / "));
        }
        parts.push(s.reference_excerpt(2));
    }
    let png = Sheet::stack(&parts).png().map_err(|e| e.to_string())?;
    let out = root().join("docs/preview-presets.png");
    std::fs::write(&out, &png).map_err(|e| format!("{}: {e}", out.display()))?;
    println!("wrote {} ({} KB)", out.display(), png.len() / 1024);
    Ok(())
}
