//! `iblbake preview`: Render a bake's contact sheet (PNG): every level as a lat-long strip and a sphere grid shaded from the baked files as an engine shades them.

use super::common::write_file;
use std::path::PathBuf;

/// The arguments of `iblbake preview`.
#[derive(clap::Args)]
pub struct PreviewArgs {
    /// The bake directory (any profile; KTX2, KTX1 or .env).
    pub dir: PathBuf,
    /// The PNG to write (default: sheet.png, unless --html or --json alone is given).
    #[arg(short, long)]
    pub out: Option<PathBuf>,
    /// Also (or only) write a self-contained WebGL2 viewer page of the bake.
    #[arg(long)]
    pub html: Option<PathBuf>,
    /// Also write the sheet's numbers as JSON: each brute-force sphere's material, r,
    /// split-sum and brute-force mean luminance, per-pixel RMS and error of the mean.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// Runs `iblbake preview`.
pub fn run(args: PreviewArgs) -> Result<(), String> {
    let PreviewArgs {
        dir,
        out,
        html,
        json,
    } = args;
    let t = std::time::Instant::now();
    if let Some(page) = &html {
        let products = iblbake::preview::Products::read(&dir).map_err(|e| e.to_string())?;
        let text = iblbake::preview::viewer::html(&products)
            .map_err(|e| format!("{}: {e}", dir.display()))?;
        write_file(page, text.as_bytes())?;
        println!("wrote {} ({} KB)", page.display(), text.len() / 1024);
    }
    let out = match (out, &html, &json) {
        (Some(o), _, _) => Some(o),
        (None, None, None) => Some(PathBuf::from("sheet.png")),
        (None, _, _) => None,
    };
    if out.is_some() || json.is_some() {
        let products = iblbake::preview::Products::read(&dir).map_err(|e| e.to_string())?;
        let sheet = iblbake::preview::render(&products);
        if let Some(path) = &json {
            let text = serde_json::to_string_pretty(&sheet.spheres).map_err(|e| e.to_string())?;
            write_file(path, text.as_bytes())?;
            println!("wrote {} ({} spheres)", path.display(), sheet.spheres.len());
        }
        let Some(out) = out else { return Ok(()) };
        let png = sheet.png().map_err(|e| e.to_string())?;
        write_file(&out, &png)?;
        let (w, h) = (sheet.width, sheet.height);
        println!(
            "wrote {} ({w}x{h}) in {:.2} s",
            out.display(),
            t.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
