//! `cargo xtask renders [--json FILE]` (part of `cargo xtask test`; one line says it was
//! skipped where Chromium cannot be installed): engines render a bake. Today: Babylon.js
//! (npm `@babylonjs/core`, in headless Chromium on SwiftShader's WebGL2) draws a grid of
//! spheres lit only by a `--profile babylon` bake of `fixtures/sunrise.exr`
//! (`engines/web/babylon-render.html`), and hands back, per pixel, the shaded colour and the
//! normal and position it shaded with. The CPU then renders Babylon's own lookup at those
//! normals from the bake's files: the reflected direction `reflect(p - eye, n)` in Babylon's
//! world, the cube read there through the GL face table, trilinearly at
//! `lod = 0.8 log2(N (r^2 + 0.0005))` (metal rows), and the spherical polynomial at `n`
//! (diffuse rows).
//!
//! The materials isolate those terms: a white metal (`metallic` 1, F0 = F90 = 1, where
//! Babylon's `(F90 - F0) A + F0 B` times its energy-conservation factor `1 + F0 (1/B - 1)` is
//! exactly 1, so the sphere shows the prefiltered radiance), and a white diffuse surface
//! (`metallic` 0, `metallicF0Factor` 0: no specular at all), both with radiance and horizon
//! occlusion off, lit at `EXPOSURE` (environmentIntensity), image processing left to a
//! post-process that is never attached (linear output, no clamp), into float render targets.
//!
//! The same render from a mirrored file (x flipped) and from one turned 90 degrees about +Y
//! must fail the match: that proves the orientation in Babylon's real shader.

use crate::root;
use base64::Engine as _;
use glam::Vec3;
use iblbake::cube::{Cube, SeamlessChain};
use iblbake::encode::env;
use iblbake::profile::babylon;
use std::path::{Path, PathBuf};

/// Pixels per sphere cell (one sample at each pixel centre: the CPU render shades the same
/// pixel centres, at the normals the GPU interpolated there, so no supersampling is needed
/// for this match).
const CELL: usize = 64;
/// environmentIntensity: keeps the clamped sun (255 in RGBD) well inside float range.
const EXPOSURE: f32 = 0.1;
const COLUMNS: usize = 11;
/// (name, metallic, metallicF0Factor).
const ROWS: [(&str, f32, f32); 2] = [("metal", 1.0, 1.0), ("diffuse", 0.0, 0.0)];

/// A sphere's relative RMS difference per pixel from the CPU render (RMS of the luminance
/// difference over the sphere's pixels, over the CPU render's mean luminance). The GPU holds
/// the expanded cube in half floats (2^-11 relative rounding, at most 4.9e-4) and filters with
/// its own fixed-point weights (8 bits of sub-texel position allowed by GL, up to 1/512 of a
/// texel step of contrast); the polynomial is evaluated per vertex and interpolated (128
/// segments). Measured on a correct file: up to MEASURED in the note of docs/engines.md; the
/// bound is what a wrong orientation must exceed by far.
const MATCH_RMS: f64 = 0.02;
/// A sphere's relative mean difference from the CPU render.
const MATCH_MEAN: f64 = 0.005;

struct Image {
    width: usize,
    height: usize,
    eye: Vec3,
    shaded: Vec<[f32; 4]>,
    normal: Vec<[f32; 4]>,
    position: Vec<[f32; 4]>,
}

fn floats(b64: &serde_json::Value) -> Result<Vec<[f32; 4]>, String> {
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(b64.as_str().ok_or("an image is not a string")?)
        .map_err(|e| format!("base64: {e}"))?;
    Ok(bytes
        .chunks_exact(16)
        .map(|c| {
            let f =
                |k: usize| f32::from_le_bytes([c[4 * k], c[4 * k + 1], c[4 * k + 2], c[4 * k + 3]]);
            [f(0), f(1), f(2), f(3)]
        })
        .collect())
}

/// Renders the grid in Babylon with `env_file`.
fn render(exe: &str, work: &Path, env_file: &Path, tag: &str) -> Result<Image, String> {
    let node = crate::engines::node_engines()?;
    let rows: Vec<String> = ROWS
        .iter()
        .map(|(n, m, f)| format!("[\"{n}\",{m},{f}]"))
        .collect();
    let page = std::fs::read_to_string(root().join("engines/web/babylon-render.html"))
        .map_err(|e| format!("engines/web/babylon-render.html: {e}"))?
        .replace(
            "{{BABYLON}}",
            &format!(
                "file://{}",
                node.join("node_modules/@babylonjs/core").display()
            ),
        )
        .replace("{{ENV}}", &format!("file://{}", env_file.display()))
        .replace("{{ROWS}}", &format!("[{}]", rows.join(",")))
        .replace("{{CELL}}", &CELL.to_string())
        .replace("{{EXPOSURE}}", &EXPOSURE.to_string());
    let html = work.join(format!("{tag}.html"));
    std::fs::write(&html, page).map_err(|e| e.to_string())?;
    // The page polls until Babylon is ready, a virtual 20 ms a poll while shaders compile in
    // real time: the budget is virtual time, so a large one costs nothing once the page is done.
    let dom = crate::browser::headless(
        exe,
        &html,
        3_600_000,
        &["--allow-file-access-from-files", "--dump-dom"],
    )?;
    let dom = String::from_utf8_lossy(&dom);
    let text = dom
        .split("<pre id=\"out\">")
        .nth(1)
        .and_then(|s| s.split("</pre>").next())
        .ok_or("the render page wrote no #out")?;
    if !text.starts_with('{') {
        return Err(format!(
            "Babylon's render of {tag} failed: {}",
            text.chars().take(300).collect::<String>()
        ));
    }
    let j: serde_json::Value = serde_json::from_str(text).map_err(|e| e.to_string())?;
    let eye = &j["eye"];
    let e = |k: usize| eye[k].as_f64().unwrap_or(0.0) as f32;
    let img = Image {
        width: j["width"].as_u64().unwrap_or(0) as usize,
        height: j["height"].as_u64().unwrap_or(0) as usize,
        eye: Vec3::new(e(0), e(1), e(2)),
        shaded: floats(&j["images"]["shaded"])?,
        normal: floats(&j["images"]["normal"])?,
        position: floats(&j["images"]["position"])?,
    };
    let n = img.width * img.height;
    if n == 0
        || [&img.shaded, &img.normal, &img.position]
            .iter()
            .any(|v| v.len() != n)
    {
        return Err(format!(
            "Babylon's render of {tag} has images of the wrong size"
        ));
    }
    Ok(img)
}

/// The `.env`'s chain (in the file's frame, decoded as Babylon decodes RGBD) and polynomial.
fn read_env(path: &Path) -> Result<(Vec<Cube>, [[f64; 3]; 9]), String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let file = env::read(&bytes)?;
    let mut chain = Vec::new();
    for (k, faces) in file.levels.iter().enumerate() {
        let n = file.width >> k;
        let mut data = Vec::with_capacity(6 * n * n);
        for png in faces {
            data.extend(env::decode_face(png, n)?);
        }
        chain.push(Cube { size: n, data });
    }
    let names = ["x", "y", "z", "xx", "yy", "zz", "yz", "zx", "xy"];
    let mut poly = [[0.0; 3]; 9];
    for (p, name) in poly.iter_mut().zip(names) {
        for c in 0..3 {
            p[c] = file.manifest["irradiance"][name][c]
                .as_f64()
                .ok_or("no polynomial")?;
        }
    }
    Ok((chain, poly))
}

/// The same chain with `C'(s) = C(turn(s))`, written as a `.env` beside the others.
fn variant(
    chain: &[Cube],
    poly: &[[f64; 3]; 9],
    turn: impl Fn(Vec3) -> Vec3 + Sync + Copy,
    path: &Path,
) -> Result<(), String> {
    let turned: Vec<Cube> = chain.iter().map(|c| c.reoriented(turn)).collect();
    let (bytes, _) =
        env::encode(&turned, poly, babylon::LOD_GENERATION_SCALE).map_err(|e| e.to_string())?;
    std::fs::write(path, bytes).map_err(|e| e.to_string())
}

/// Per sphere: (row name, r, GPU mean luminance, CPU mean luminance, relative RMS).
type Sphere = (&'static str, f32, f64, f64, f64);

/// The CPU render of Babylon's lookup at the GPU's normals, sphere by sphere.
fn compare(
    img: &Image,
    chain: &SeamlessChain,
    poly: &[[f64; 3]; 9],
) -> (Vec<Sphere>, Vec<[f32; 3]>) {
    let spacing = 2.5f32;
    let n0 = chain.base_size();
    let mut sums = vec![(0.0f64, 0.0f64, 0.0f64, 0usize); ROWS.len() * COLUMNS];
    let mut cpu_img = vec![[0.0f32; 3]; img.width * img.height];
    for i in 0..img.width * img.height {
        if img.normal[i][3] < 0.5 {
            continue;
        }
        let p = Vec3::from_slice(&img.position[i][..3]);
        let n = Vec3::from_slice(&img.normal[i][..3]);
        let col = (p.x / spacing).round() as isize;
        let row = (-p.y / spacing).round() as isize;
        if !(0..COLUMNS as isize).contains(&col) || !(0..ROWS.len() as isize).contains(&row) {
            continue;
        }
        let (col, row) = (col as usize, row as usize);
        let r = col as f32 / (COLUMNS - 1) as f32;
        let want: [f32; 3] = if ROWS[row].1 > 0.5 {
            let v = (p - img.eye).normalize();
            let s = v - 2.0 * v.dot(n) * n;
            let lod = babylon::lod(r as f64, n0) as f32;
            (chain.sample(s, lod) * EXPOSURE).to_array()
        } else {
            babylon::evaluate(poly, n.as_dvec3()).map(|v| v as f32 * EXPOSURE)
        };
        cpu_img[i] = want;
        let got = [img.shaded[i][0], img.shaded[i][1], img.shaded[i][2]];
        let (g, w) = (
            iblbake::bright::luminance(got),
            iblbake::bright::luminance(want),
        );
        let s = &mut sums[row * COLUMNS + col];
        s.0 += g;
        s.1 += w;
        s.2 += (g - w) * (g - w);
        s.3 += 1;
    }
    let spheres = sums
        .iter()
        .enumerate()
        .map(|(k, &(g, w, d2, count))| {
            let c = count.max(1) as f64;
            let (g, w) = (g / c, w / c);
            (
                ROWS[k / COLUMNS].0,
                (k % COLUMNS) as f32 / (COLUMNS - 1) as f32,
                g,
                w,
                (d2 / c).sqrt() / w.max(1e-12),
            )
        })
        .collect();
    (spheres, cpu_img)
}

/// Writes the GPU and CPU renders one above the other, `x / (1 + x)` per channel then sRGB.
fn save_png(img: &Image, cpu: &[[f32; 3]], path: &Path) -> Result<(), String> {
    let (w, h) = (img.width, img.height);
    let mut out = image::RgbImage::new(w as u32, 2 * h as u32);
    let tone = |v: f32| {
        let v = (v * 4.0 / (1.0 + v * 4.0)).clamp(0.0, 1.0);
        (255.0
            * if v <= 0.0031308 {
                12.92 * v
            } else {
                1.055 * v.powf(1.0 / 2.4) - 0.055
            })
        .round() as u8
    };
    for y in 0..h {
        for x in 0..w {
            // Render targets are read bottom row first.
            let i = (h - 1 - y) * w + x;
            let g = img.shaded[i];
            out.put_pixel(
                x as u32,
                y as u32,
                image::Rgb([tone(g[0]), tone(g[1]), tone(g[2])]),
            );
            let c = cpu[i];
            out.put_pixel(
                x as u32,
                (y + h) as u32,
                image::Rgb([tone(c[0]), tone(c[1]), tone(c[2])]),
            );
        }
    }
    out.save(path)
        .map_err(|e| format!("{}: {e}", path.display()))
}

pub fn run(args: &[String]) -> Result<(), String> {
    let json_out: Option<PathBuf> = match args {
        [] => None,
        [flag, f] if flag == "--json" => Some(PathBuf::from(f)),
        _ => return Err("usage: cargo xtask renders [--json FILE]".into()),
    };
    let exe = match crate::browser::install() {
        Ok(e) => e,
        Err(why) => {
            return crate::skip(
                "renders",
                &format!("Chromium cannot be installed here: {why}"),
            )
        }
    };
    let work = root().join("target/renders/babylon");
    let _ = std::fs::remove_dir_all(&work);
    let bake = work.join("bake");
    iblbake::Bake::new(root().join("fixtures/sunrise.exr"))
        .out_dir(&bake)
        .profile(iblbake::Profile::Babylon)
        .force(true)
        .run()
        .map_err(|e| e.to_string())?;
    let good = bake.join("sunrise.env");
    let (chain, poly) = read_env(&good)?;
    let mirrored = work.join("mirrored.env");
    variant(&chain, &poly, |s| Vec3::new(-s.x, s.y, s.z), &mirrored)?;
    let turned = work.join("turned.env");
    variant(&chain, &poly, |s| Vec3::new(s.z, s.y, -s.x), &turned)?;
    let seamless = SeamlessChain::new(&chain);

    let mut report = Vec::new();
    let mut worst = (0.0f64, 0.0f64);
    for (tag, file) in [
        ("bake", &good),
        ("mirrored", &mirrored),
        ("turned", &turned),
    ] {
        let img = render(&exe, &work, file, tag)?;
        let (spheres, cpu) = compare(&img, &seamless, &poly);
        save_png(&img, &cpu, &work.join(format!("{tag}.png")))?;
        let metal_worst = spheres
            .iter()
            .filter(|s| s.0 == "metal")
            .map(|s| s.4)
            .fold(0.0, f64::max);
        if tag == "bake" {
            for s in &spheres {
                println!(
                    "  {:8} r {:.1}: GPU {:.5}  CPU {:.5}  mean {:+.3} %  RMS {:.3} %",
                    s.0,
                    s.1,
                    s.2,
                    s.3,
                    100.0 * (s.2 - s.3) / s.3.max(1e-12),
                    100.0 * s.4
                );
            }
        }
        for s in &spheres {
            let mean_err = (s.2 - s.3).abs() / s.3.max(1e-12);
            if tag == "bake" {
                worst = (worst.0.max(s.4), worst.1.max(mean_err));
                if s.4 > MATCH_RMS || mean_err > MATCH_MEAN {
                    return Err(format!(
                        "Babylon's {} sphere at r {:.1} is {:.2} % RMS per pixel and {:.2} % in its mean from the CPU render of Babylon's lookup (bounds {} % and {} %)",
                        s.0, s.1, 100.0 * s.4, 100.0 * mean_err, 100.0 * MATCH_RMS, 100.0 * MATCH_MEAN
                    ));
                }
            }
            report.push(serde_json::json!({
                "engine": "babylon", "route": "iblbake", "file": tag, "material": s.0, "r": s.1,
                "mean_luminance": s.2, "cpu_mean_luminance": s.3,
                "rel_rms_vs_cpu": s.4, "rel_mean_vs_cpu": mean_err,
            }));
        }
        if tag != "bake" && metal_worst <= MATCH_RMS {
            return Err(format!(
                "Babylon's render of the {tag} file matches the CPU render of the bake's orientation (worst metal sphere {:.2} % RMS): the match cannot tell orientations apart",
                100.0 * metal_worst
            ));
        }
        if tag != "bake" {
            println!(
                "renders: babylon, {tag} file: the metal spheres are up to {:.1} % RMS per pixel from the CPU render (bound {} %), so it fails the match",
                100.0 * metal_worst,
                100.0 * MATCH_RMS
            );
        }
    }
    println!(
        "renders: babylon (Chromium SwiftShader WebGL2) drew 22 spheres from a --profile babylon bake within {:.3} % RMS per pixel and {:.3} % in the mean of the CPU render of its lookup (bounds {} % and {} %); images in {}",
        100.0 * worst.0,
        100.0 * worst.1,
        100.0 * MATCH_RMS,
        100.0 * MATCH_MEAN,
        work.display()
    );
    if let Some(path) = json_out {
        std::fs::write(
            &path,
            serde_json::to_string_pretty(&report).unwrap_or_default(),
        )
        .map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(())
}
