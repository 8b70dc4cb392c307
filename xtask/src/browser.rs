//! `cargo xtask browser` (part of `cargo xtask test`; one line says it was skipped where
//! Chromium cannot be installed): the viewer page in a real browser. Installs Debian's
//! `chromium` when it is missing, writes `iblbake preview --html` of a sunrise bake (default
//! profile, then Babylon's, whose chain the page reads at Babylon's log2 lod),
//! loads it headless with software WebGL2 (SwiftShader), checks the page reports `ok` (its
//! errors and shader logs land in `#status`), takes a screenshot and compares every sphere of
//! the grid with the CPU render of the contact sheet, pixel for pixel.

use crate::root;
use iblbake::preview::{self, sheet};
use std::path::Path;
use std::process::Command;

/// Largest mean difference per sphere, in 8-bit sRGB levels (half-float textures in both;
/// the GPU's bilinear weights and transcendental functions round differently). Measured
/// 0.002 to 0.005 levels across runs (SwiftShader, 44 spheres): the bound is 2x the largest.
const MEAN_LEVELS: f64 = 0.01;
/// The same for a Babylon bake, whose chain ends at 1 px: from r = 0.8 up Babylon's lod reads
/// its 1- and 2-px levels, where the GPU's seamless filter weighs a face's few texels unlike
/// the CPU's seamless chain. Measured 0.004 to 0.08 levels (the largest at r = 1); the bound
/// is 2.5x that. The page reading the same chain by roughness instead (the lookup before
/// Babylon's lod was in it) is measured 0.13 to 3.7 levels off from r = 0.1 up.
const MEAN_LEVELS_BABYLON: f64 = 0.2;
/// Largest share of a sphere's pixels more than 8 levels apart: none were measured; 0.2 %
/// allows a few pixels of a sphere (a silhouette pixel whose centre falls the other way).
const FAR_SHARE: f64 = 0.002;

fn chromium() -> Option<String> {
    for c in ["chromium", "chromium-browser"] {
        if Command::new(c)
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success())
        {
            return Some(c.to_string());
        }
    }
    None
}

/// Chromium's command, installing Debian's `chromium` when it is missing.
pub fn install() -> Result<String, String> {
    if let Some(c) = chromium() {
        return Ok(c);
    }
    let o = Command::new("apt-get")
        .args(["install", "-y", "--no-install-recommends", "chromium"])
        .env("DEBIAN_FRONTEND", "noninteractive")
        .output()
        .map_err(|e| format!("apt-get: {e}"))?;
    if !o.status.success() {
        return Err(format!(
            "apt-get install chromium failed: {}",
            String::from_utf8_lossy(&o.stderr)
                .lines()
                .last()
                .unwrap_or("")
        ));
    }
    chromium().ok_or_else(|| "chromium is still not on PATH".into())
}

/// Chromium's command for check `what`, or `None` once the check is recorded as skipped (in
/// one line, where Chromium cannot be installed; an error under CI).
pub fn chromium_or_skip(what: &str) -> Result<Option<String>, String> {
    match install() {
        Ok(exe) => Ok(Some(exe)),
        Err(why) => {
            crate::skip(what, &format!("Chromium cannot be installed here: {why}")).map(|()| None)
        }
    }
}

/// Runs Chromium headless on `page` with software WebGL2 (SwiftShader), until the page has
/// been idle for `budget_ms` of virtual time; returns its stdout.
pub fn headless(exe: &str, page: &Path, budget_ms: u64, extra: &[&str]) -> Result<Vec<u8>, String> {
    headless_url(exe, &format!("file://{}", page.display()), budget_ms, extra)
}

/// [`headless`] on a URL.
pub fn headless_url(
    exe: &str,
    url: &str,
    budget_ms: u64,
    extra: &[&str],
) -> Result<Vec<u8>, String> {
    let o = Command::new(exe)
        .args([
            "--headless",
            "--no-sandbox",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--window-size=800,700",
            "--hide-scrollbars",
        ])
        .arg(format!("--virtual-time-budget={budget_ms}"))
        .args(extra)
        .arg(url)
        .output()
        .map_err(|e| format!("{exe}: {e}"))?;
    if !o.status.success() {
        return Err(format!(
            "{exe} failed: {}",
            String::from_utf8_lossy(&o.stderr)
        ));
    }
    Ok(o.stdout)
}

pub fn run(args: &[String]) -> Result<(), String> {
    if !args.is_empty() {
        return Err("usage: cargo xtask browser".into());
    }
    let Some(exe) = chromium_or_skip("browser")? else {
        return Ok(());
    };
    let work = root().join("target/browser-check");
    let _ = std::fs::remove_dir_all(&work);
    // The default profile, and Babylon's, whose chain the viewer reads at Babylon's log2 lod.
    for (profile, bound) in [
        (iblbake::Profile::Default, MEAN_LEVELS),
        (iblbake::Profile::Babylon, MEAN_LEVELS_BABYLON),
    ] {
        let (worst_mean, worst_far, spheres) = check_profile(&exe, &work, profile)?;
        println!(
            "browser: {exe} (SwiftShader WebGL2) loaded the viewer of a {profile:?} bake with no error; {spheres} spheres within {worst_mean:.3} levels of the CPU render on average (bound {bound}), at most {:.2} % of a sphere's pixels more than 8 levels apart (bound {:.1} %)",
            100.0 * worst_far,
            100.0 * FAR_SHARE
        );
    }
    Ok(())
}

/// Loads the viewer of a sunrise bake with `profile` and compares its spheres with the CPU
/// render: the worst mean difference in levels, the worst far share, and the sphere count.
fn check_profile(
    exe: &str,
    work: &Path,
    profile: iblbake::Profile,
) -> Result<(f64, f64, usize), String> {
    let bake = work.join(format!("sunrise-{profile:?}"));
    iblbake::Bake::new(root().join("fixtures/sunrise.exr"))
        .out_dir(&bake)
        .profile(profile)
        .force(true)
        .run()
        .map_err(|e| e.to_string())?;
    let products = preview::Products::read(&bake).map_err(|e| e.to_string())?;
    let page = work.join(format!("view-{profile:?}.html"));
    std::fs::write(&page, preview::viewer::html(&products)?).map_err(|e| e.to_string())?;
    let dom = String::from_utf8_lossy(&headless(exe, &page, 20_000, &["--dump-dom"])?).into_owned();
    let status = dom
        .split("<div id=\"status\">")
        .nth(1)
        .and_then(|s| s.split('<').next())
        .unwrap_or("(no #status)")
        .to_string();
    if status != "ok" {
        return Err(format!(
            "{profile:?}: the viewer page did not load cleanly: #status = {status}"
        ));
    }
    let shot = work.join(format!("view-{profile:?}.png"));
    headless(
        exe,
        &page,
        20_000,
        &[&format!("--screenshot={}", shot.display())],
    )?;
    let img = image::open(&shot)
        .map_err(|e| format!("{}: {e}", shot.display()))?
        .to_rgb8();
    let shader = preview::shade::Shader::new(&products);
    let exposure = sheet::exposure_of(&products);
    let rows: Vec<_> = sheet::materials(&products)
        .into_iter()
        .filter(|(n, _, _)| !n.starts_with("cloth"))
        .collect();
    let pad = (sheet::CELL - sheet::SPHERE) / 2;
    let bound = if profile == iblbake::Profile::Babylon {
        MEAN_LEVELS_BABYLON
    } else {
        MEAN_LEVELS
    };
    let (mut worst_mean, mut worst_far, mut spheres) = (0.0f64, 0.0f64, 0);
    for (ri, (name, m, from)) in rows.iter().enumerate() {
        let cpu = sheet::sphere_row(&shader, m, *from, exposure);
        for col in 0..sheet::COLUMNS {
            let (mut sum, mut far, mut count) = (0.0, 0usize, 0usize);
            for k in 0..sheet::SPHERE * sheet::SPHERE {
                let (x, y) = (k % sheet::SPHERE, k / sheet::SPHERE);
                if sheet::sphere_normal(x, y, sheet::SPHERE).is_none() {
                    continue;
                }
                let want = cpu[col * sheet::SPHERE * sheet::SPHERE + k];
                let got = img.get_pixel(
                    (col * sheet::CELL + pad + x) as u32,
                    (ri * sheet::CELL + pad + y) as u32,
                );
                let d = (0..3)
                    .map(|c| (got[c] as i32 - want[c] as i32).abs())
                    .max()
                    .unwrap_or(0);
                sum += d as f64;
                far += usize::from(d > 8);
                count += 1;
            }
            let (mean, share) = (sum / count as f64, far as f64 / count as f64);
            worst_mean = worst_mean.max(mean);
            worst_far = worst_far.max(share);
            spheres += 1;
            if mean > bound || share > FAR_SHARE {
                return Err(format!(
                    "{profile:?}: {name}, r {:.1}: the browser's sphere is {mean:.2} levels from the CPU render on average, {:.1} % of its pixels more than 8 apart",
                    col as f64 / (sheet::COLUMNS - 1) as f64,
                    100.0 * share
                ));
            }
        }
    }
    Ok((worst_mean, worst_far, spheres))
}
