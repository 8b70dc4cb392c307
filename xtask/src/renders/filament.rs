//! Filament (npm `filament`, WebGL2, in headless Chromium on SwiftShader) draws a grid of
//! spheres lit only by an `IndirectLight` made from a `--profile filament` bake of
//! `fixtures/sunrise.exr` (`engines/web/filament-render.html`): the KTX1 chain as its
//! reflections, `sh.txt`'s nine coefficients as its irradiance. The spheres are a GLB made here
//! (`glb.rs`; glTF metallic-roughness, gltfio's ubershaders: white dielectric, gold, white metal;
//! r = 0, 0.1, .., 1), and a second GLB of the same spheres in gltfio's unlit material with
//! each vertex's normal as its colour gives the normal each pixel was shaded with.
//!
//! The page serves over http (`python3 -m http.server` on loopback: Filament fetches its wasm
//! and assets, which Chromium does not allow from file://) and hands back float images read
//! from RGBA32F render targets (post-processing off: no tone curve, no dithering; exposure 1,
//! the IndirectLight's intensity `EXPOSURE`).
//!
//! Routes: (a) iblbake's files, matched against the CPU render of Filament's own lookup and
//! measured against the truth; (b), cmgen's deploy bake, is not run: cmgen is in no package
//! registry (one printed line says so); (c) the truth, the brute force of the same spheres
//! from the source, supersampled as Babylon's.
//!
//! The CPU render of Filament's lookup (its shaders' `evaluateIBL`, read in
//! google/filament `shaders/src/surface_light_indirect.fs` and `surface_shading_*.fs`):
//! - the perceptual roughness clamped below at `MIN_PERCEPTUAL_ROUGHNESS`;
//! - the reflected vector bent to the normal, `mix(reflect(-v, n), n, alpha^2)`, alpha = r^2;
//! - the chain read trilinearly at `lod = (levels - 1) r (2 - r)`, in the profile's frame;
//! - `E = mix(dfg.x, dfg.y, f0)` from the DFG LUT `(B, A + B)` at `(n.v, r)` (ours; Filament's
//!   is its own quadrature of the same integrals), times the multiple-scattering compensation
//!   `1 + f0 (1 / dfg.y - 1)`, which Filament's materials always apply (for the white metal,
//!   F0 = 1, the two cancel: its spheres are the chain alone);
//! - the diffuse `base (1 - metallic) max(SH(n), 0) (1 - E)`.

use super::common::{lum, median, save_png, Grid, Page, Sums, CELL, COLUMNS, SPACING};
use crate::root;
use glam::Vec3;
use iblbake::cube::{Cube, SeamlessChain};
use iblbake::preview::reference::Source;
use iblbake::profile::filament;
use rayon::prelude::*;
use std::path::Path;

/// The IndirectLight's intensity: keeps the sun's mirror image well inside float range.
const EXPOSURE: f32 = 0.1;
/// Sub-pixels a side of the supersampled render the truth is compared with.
const SS: usize = 4;
/// The direction to the eye at every pixel: Filament's shaders take an orthographic camera's
/// backward axis as the view vector (`shading_view`), not the direction to its position.
const VIEW: Vec3 = Vec3::Z;
/// Filament's floor on perceptual roughness in its WebGL (mobile, fp16) shaders.
const MIN_PERCEPTUAL_ROUGHNESS: f32 = 0.089;

/// A row of spheres: its name, linear base colour and metallic.
struct Row {
    name: &'static str,
    base: [f32; 3],
    metallic: f32,
}

const ROWS: [Row; 3] = [
    Row {
        name: "dielectric",
        base: [1.0; 3],
        metallic: 0.0,
    },
    Row {
        name: "gold",
        base: [1.0, 0.766, 0.336],
        metallic: 1.0,
    },
    Row {
        name: "metal",
        base: [1.0; 3],
        metallic: 1.0,
    },
];
const METAL_ROW: usize = 2;

impl Row {
    /// Filament's F0 (`0.16 reflectance^2 (1 - metallic) + base metallic`, reflectance 0.5 as
    /// glTF's IOR 1.5 gives) and diffuse colour `base (1 - metallic)`.
    fn terms(&self) -> ([f32; 3], [f32; 3]) {
        let m = self.metallic;
        (
            self.base.map(|b| 0.04 * (1.0 - m) + b * m),
            self.base.map(|b| b * (1.0 - m)),
        )
    }
}

/// A sphere's relative RMS difference per pixel from the CPU render. Sources of a difference
/// on a correct file: the GPU filters with fixed-point weights and Filament shades at mediump
/// (fp16), and where a sphere reflects the sun's image a few texels wide (r <= 0.2, levels 0
/// and 1) a weight's or a direction's rounding moves a steep edge. Measured on a correct file:
/// at most 2.2 % there (white metal and gold, r = 0.1) and 0.6 % beyond (gold, r = 0.6, where
/// our DFG table stands in for Filament's); the bounds are about 2.3x and 3x those, and a
/// mirrored or turned file is measured far above them.
const MATCH_RMS_SHARP: f64 = 0.05;
const MATCH_RMS: f64 = 0.02;
/// A sphere's relative mean difference from the CPU render: measured at most 0.36 % (gold,
/// r = 0.7 and 0.8: our DFG table against Filament's own; the white metal, whose spheres are
/// the chain alone, is within 0.06 %), bound 1.4x that.
const MATCH_MEAN: f64 = 0.005;

/// The per-pixel bound at roughness `r`.
fn match_rms(r: f64) -> f64 {
    if r <= 0.2 + 1e-9 {
        MATCH_RMS_SHARP
    } else {
        MATCH_RMS
    }
}

struct Image {
    width: usize,
    height: usize,
    eye: Vec3,
    shaded: Vec<[f32; 4]>,
    normal: Vec<[f32; 4]>,
    shaded_ss: Option<Vec<[f32; 4]>>,
}

/// The page's grid of spheres.
const GRID: Grid = Grid { rows: ROWS.len() };

/// Pixel `i` of `img`, when a sphere was drawn there: its (row, column), the normal it was
/// shaded with, and the point on the unit sphere there.
fn sphere_pixel(img: &Image, i: usize) -> Option<(usize, usize, Vec3, Vec3)> {
    let c = img.normal[i];
    if c[3] < 0.5 {
        return None;
    }
    let n = (Vec3::new(c[0], c[1], c[2]) * 2.0 - Vec3::ONE).normalize();
    let (x0, y0, px) = GRID.origin(img.width, img.height);
    let (x, y) = ((i % img.width) as f32 + 0.5, (i / img.width) as f32 + 0.5);
    let (row, col) = GRID.sphere_of(x0 + x * px, y0 + y * px)?;
    let centre = Vec3::new(col as f32 * SPACING, -(row as f32) * SPACING, 0.0);
    Some((row, col, n, centre + n))
}

/// `python3 -m http.server` on a free loopback port, serving the repository; stopped on drop.
struct Server {
    child: std::process::Child,
    port: u16,
}

impl Server {
    fn start() -> Result<Server, String> {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .map_err(|e| format!("a loopback port: {e}"))?
            .port();
        let child = std::process::Command::new("python3")
            .args(["-m", "http.server", "--bind", "127.0.0.1"])
            .arg(port.to_string())
            .arg("--directory")
            .arg(root())
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .map_err(|e| format!("python3 -m http.server: {e}"))?;
        let server = Server { child, port };
        for _ in 0..100 {
            if std::net::TcpStream::connect(("127.0.0.1", port)).is_ok() {
                return Ok(server);
            }
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
        Err("python3 -m http.server did not start listening".into())
    }

    /// The URL of `path`, a file under the repository.
    fn url(&self, path: &Path) -> String {
        let rel = path.strip_prefix(root()).unwrap_or(path);
        format!("http://127.0.0.1:{}/{}", self.port, rel.display())
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// `sh.txt`'s nine RGB coefficients, in order.
fn read_sh(path: &Path) -> Result<[[f64; 3]; 9], String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut sh = [[0.0f64; 3]; 9];
    let mut k = 0;
    for line in text.lines() {
        let Some(inner) = line.split('(').nth(1).and_then(|s| s.split(')').next()) else {
            continue;
        };
        let v: Vec<f64> = inner
            .split(',')
            .filter_map(|x| x.trim().parse().ok())
            .collect();
        if v.len() == 3 && k < 9 {
            sh[k] = [v[0], v[1], v[2]];
            k += 1;
        }
    }
    if k != 9 {
        return Err(format!("{}: {k} coefficients, not 9", path.display()));
    }
    Ok(sh)
}

/// Bilinear lookup of the LUT `(A, B)` at `(n.v, r)`, texel centres at `(i + 0.5) / w`.
fn lut_at(lut: &iblbake::products::lut::Lut, u: f32, v: f32) -> [f32; 2] {
    let (w, h) = (lut.width, lut.height);
    let x = (u * w as f32 - 0.5).clamp(0.0, (w - 1) as f32);
    let y = (v * h as f32 - 0.5).clamp(0.0, (h - 1) as f32);
    let (x0, y0) = (x as usize, y as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (tx, ty) = (x - x0 as f32, y - y0 as f32);
    let t = |xx: usize, yy: usize| lut.data[yy * w + xx];
    std::array::from_fn(|i| {
        (t(x0, y0)[i] * (1.0 - tx) + t(x1, y0)[i] * tx) * (1.0 - ty)
            + (t(x0, y1)[i] * (1.0 - tx) + t(x1, y1)[i] * tx) * ty
    })
}

/// The bake's files as the CPU render reads them: the chain in the world frame with its
/// level count, the LUT, and the SH.
struct Files {
    chain: SeamlessChain,
    levels: usize,
    lut: iblbake::products::lut::Lut,
    sh: [[f64; 3]; 9],
}

/// Per pixel of `img`: Filament's lookup of the bake on the CPU (zero off the spheres).
fn cpu_render(img: &Image, f: &Files) -> Vec<[f32; 3]> {
    (0..img.width * img.height)
        .into_par_iter()
        .map(|i| {
            let Some((row, col, n, _)) = sphere_pixel(img, i) else {
                return [0.0; 3];
            };
            let (f0, diffuse) = ROWS[row].terms();
            let r = (col as f32 / (COLUMNS - 1) as f32).clamp(MIN_PERCEPTUAL_ROUGHNESS, 1.0);
            let v = VIEW;
            let nv = n.dot(v).max(1e-4);
            let refl = 2.0 * n.dot(v) * n - v;
            // getSpecularDominantDirection(n, r, roughness): mix(r, n, roughness^2) with
            // roughness = alpha = r^2.
            let dir = refl.lerp(n, (r * r) * (r * r)).normalize();
            let lod = (f.levels - 1) as f32 * r * (2.0 - r);
            let rad = f.chain.sample(filament::world_dir(dir), lod);
            let [a, b] = lut_at(&f.lut, nv, r);
            // Filament's Irradiance_SphericalHarmonics, clamped at 0.
            let irr = filament::evaluate_prescaled(&f.sh, n.as_dvec3());
            std::array::from_fn(|c| {
                let e = b + f0[c] * a;
                let compensation = 1.0 + f0[c] * (1.0 / (a + b).max(1e-6) - 1.0);
                (rad[c] * e * compensation + diffuse[c] * irr[c] as f32 * (1.0 - e)) * EXPOSURE
            })
        })
        .collect()
}

fn per_sphere(img: &Image, want: &[[f32; 3]]) -> Vec<Sums> {
    let mut sums = vec![Sums::default(); ROWS.len() * COLUMNS];
    for i in 0..img.width * img.height {
        if let Some((row, col, _, _)) = sphere_pixel(img, i) {
            let got = [img.shaded[i][0], img.shaded[i][1], img.shaded[i][2]];
            sums[row * COLUMNS + col].add(lum(got), lum(want[i]));
        }
    }
    sums
}

/// The brute-force truth of row `row` at column `col`, normal `n` and view direction `v` in
/// Filament's world, whose lookup `d` shows the source's `filament::world_dir(d)`: GGX with
/// Schlick (F90 = 1) and Lambert, single scattering, from the `part`-th of `parts` subsets.
#[allow(clippy::too_many_arguments)]
fn truth_at(
    source: &Source,
    row: usize,
    col: usize,
    n: Vec3,
    v: Vec3,
    part: usize,
    parts: usize,
) -> [f32; 3] {
    let (f0, diffuse) = ROWS[row].terms();
    let r = col as f32 / (COLUMNS - 1) as f32;
    let (w, wv) = (filament::world_dir(n), filament::world_dir(v));
    let (s1, s2) = source.specular_terms_part(w, wv, r, part, parts);
    let e = if diffuse.iter().any(|d| *d > 0.0) {
        source.diffuse_part(w, part, parts)
    } else {
        Vec3::ZERO
    };
    std::array::from_fn(|c| (f0[c] * s1[c] + (1.0 - f0[c]) * s2[c] + diffuse[c] * e[c]) * EXPOSURE)
}

/// Per pixel: the truth at the normal Filament shaded with (zero off the spheres).
fn truth_render(img: &Image, source: &Source) -> Vec<[f32; 3]> {
    (0..img.width * img.height)
        .into_par_iter()
        .map(|i| match sphere_pixel(img, i) {
            Some((row, col, n, p)) => {
                truth_at(source, row, col, n, (img.eye - p).normalize(), 0, 1)
            }
            None => [0.0; 3],
        })
        .collect()
}

/// Per sphere: the mean luminance over its cell of the supersampled truth, `SS x SS`
/// sub-pixels a pixel on the analytic sphere.
fn truth_means_ss(img: &Image, source: &Source) -> Vec<f64> {
    GRID.supersampled_means(
        (img.width, img.height),
        SS,
        |row, col, (dx, dy), s, subs| {
            // Filament's camera looks along -z: the visible half is z > 0.
            let n = Vec3::new(dx, dy, (1.0 - dx * dx - dy * dy).sqrt());
            lum(truth_at(source, row, col, n, VIEW, s, subs))
        },
    )
}

/// Per sphere: the mean luminance over its cell of the supersampled render.
fn means_ss(img: &Image) -> Vec<f64> {
    match &img.shaded_ss {
        Some(ss) => GRID.cell_means(img.width, img.height, ss),
        None => vec![0.0; ROWS.len() * COLUMNS],
    }
}

/// Renders the grid in Filament from the KTX1 chain `ibl` and the SH `sh`.
fn render(
    exe: &str,
    server: &Server,
    work: &Path,
    ibl: &Path,
    sh: &[[f64; 3]; 9],
    tag: &str,
    ss: usize,
) -> Result<Image, String> {
    let node = crate::engines::node_engines()?;
    let page = std::fs::read_to_string(root().join("engines/web/filament-render.html"))
        .map_err(|e| format!("engines/web/filament-render.html: {e}"))?
        .replace(
            "{{FILAMENT}}",
            &server.url(&node.join("node_modules/filament")),
        )
        .replace("{{IBL}}", &server.url(ibl))
        .replace(
            "{{SH}}",
            &format!("{:?}", sh.iter().flatten().collect::<Vec<_>>()),
        )
        .replace("{{LIT}}", &server.url(&work.join("lit.glb")))
        .replace("{{NORMALS}}", &server.url(&work.join("normals.glb")))
        .replace("{{ROWS}}", &ROWS.len().to_string())
        .replace("{{CELL}}", &CELL.to_string())
        .replace("{{SPACING}}", &SPACING.to_string())
        .replace("{{EXPOSURE}}", &EXPOSURE.to_string())
        .replace("{{SS}}", &ss.to_string());
    let html = work.join(format!("{tag}.html"));
    std::fs::write(&html, page).map_err(|e| e.to_string())?;
    let dom = crate::browser::headless_url(exe, &server.url(&html), 3_600_000, &["--dump-dom"])?;
    let page = Page::read(&dom, "Filament", tag)?;
    let img = Image {
        width: page.width,
        height: page.height,
        eye: page.eye,
        shaded: page.image("shaded")?,
        normal: page.image("normal")?,
        shaded_ss: if ss > 1 {
            Some(page.image("shadedss")?)
        } else {
            None
        },
    };
    Ok(img)
}

/// The KTX1 chain at `path` in its file's frame, as `Cube`s.
fn read_ktx1(path: &Path) -> Result<Vec<Cube>, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    iblbake::input::containers::ktx1_cube_levels(&bytes)
        .map_err(|e| format!("{}: {e}", path.display()))
}

/// The same chain with `C'(s) = C(turn(s))`, written as a half-float KTX1.
fn variant(
    chain: &[Cube],
    turn: impl Fn(Vec3) -> Vec3 + Sync + Copy,
    path: &Path,
) -> Result<(), String> {
    let levels: Vec<Vec<f32>> = chain
        .iter()
        .map(|c| {
            c.reoriented(turn)
                .data
                .iter()
                .flat_map(|t| [t[0], t[1], t[2], 1.0])
                .collect()
        })
        .collect();
    let (bytes, _) =
        iblbake::encode::ktx1::encode_cube(chain[0].size, &levels, iblbake::Precision::Half, &[])
            .map_err(|e| e.to_string())?;
    std::fs::write(path, bytes).map_err(|e| e.to_string())
}

fn shaded_rgb(img: &Image) -> Vec<[f32; 3]> {
    img.shaded.iter().map(|c| [c[0], c[1], c[2]]).collect()
}

/// Filament's renders, checked; returns the per-sphere report.
pub(super) fn run(exe: &str) -> Result<Vec<serde_json::Value>, String> {
    let work = root().join("target/renders/filament");
    let _ = std::fs::remove_dir_all(&work);
    std::fs::create_dir_all(&work).map_err(|e| e.to_string())?;
    let input = root().join("fixtures/sunrise.exr");
    let bake = work.join("sunrise");
    iblbake::Bake::new(&input)
        .out_dir(&bake)
        .profile(iblbake::Profile::Filament)
        .force(true)
        .run()
        .map_err(|e| e.to_string())?;
    let ibl = bake.join("sunrise_ibl.ktx");
    let sh = read_sh(&bake.join("sh.txt"))?;
    let products = iblbake::preview::Products::read(&bake).map_err(|e| e.to_string())?;
    let (chain, _) = products
        .specular
        .ok_or("the filament bake has no specular chain")?;
    let files = Files {
        levels: chain.len(),
        chain: SeamlessChain::new(&chain),
        lut: products.lut.ok_or("the filament bake has no LUT")?,
        sh,
    };
    let rows: Vec<(&str, [f32; 3], f32)> =
        ROWS.iter().map(|r| (r.name, r.base, r.metallic)).collect();
    for (file, normals) in [("lit.glb", false), ("normals.glb", true)] {
        std::fs::write(
            work.join(file),
            super::glb::glb(&rows, COLUMNS, SPACING, normals),
        )
        .map_err(|e| e.to_string())?;
    }
    let raw = read_ktx1(&ibl)?;
    let mirrored = work.join("mirrored_ibl.ktx");
    variant(&raw, |s| Vec3::new(-s.x, s.y, s.z), &mirrored)?;
    let turned = work.join("turned_ibl.ktx");
    variant(&raw, |s| Vec3::new(s.z, s.y, -s.x), &turned)?;
    let env = iblbake::input::load(&input, iblbake::NonFinitePolicy::Refuse)
        .map_err(|e| e.to_string())?
        .env;
    let source = Source::new(&env);
    let server = Server::start()?;

    // (a), and its match with the CPU render of Filament's lookup.
    let a = render(exe, &server, &work, &ibl, &sh, "bake", SS)?;
    let cpu = cpu_render(&a, &files);
    let truth = truth_render(&a, &source);
    let a_cpu = per_sphere(&a, &cpu);
    let a_truth = per_sphere(&a, &truth);
    save_png(
        a.width,
        a.height,
        &[&shaded_rgb(&a), &cpu, &truth],
        &work.join("bake.png"),
    )?;
    let (mut worst_rms, mut worst_mean) = (0.0f64, 0.0f64);
    let mut failed = Vec::new();
    for (k, s) in a_cpu.iter().enumerate() {
        let (mean, rms) = s.errors();
        let (name, r) = (
            ROWS[k / COLUMNS].name,
            (k % COLUMNS) as f64 / (COLUMNS - 1) as f64,
        );
        println!(
            "  filament {name:10} r {r:.1}: vs CPU {:+.3} % mean, {:.2} % RMS",
            100.0 * mean,
            100.0 * rms
        );
        if rms > match_rms(r) || mean.abs() > MATCH_MEAN {
            failed.push(format!(
                "{name} r {r:.1}: {:.2} % RMS, {:+.2} % mean",
                100.0 * rms,
                100.0 * mean
            ));
        }
        (worst_rms, worst_mean) = (worst_rms.max(rms), worst_mean.max(mean.abs()));
    }
    if !failed.is_empty() {
        return Err(format!(
            "Filament's spheres differ from the CPU render of Filament's lookup (bounds {} % RMS, {} % at r <= 0.2, {} % mean): {}; images in {}",
            100.0 * MATCH_RMS,
            100.0 * MATCH_RMS_SHARP,
            100.0 * MATCH_MEAN,
            failed.join("; "),
            work.display()
        ));
    }
    println!(
        "renders: filament (Chromium SwiftShader WebGL2) drew {} spheres from a --profile filament bake within {:.2} % RMS per pixel and {:.3} % in the mean of the CPU render of its lookup (bounds {} % RMS, {} % at r <= 0.2, and {} % mean)",
        a_cpu.len(),
        100.0 * worst_rms,
        100.0 * worst_mean,
        100.0 * MATCH_RMS,
        100.0 * MATCH_RMS_SHARP,
        100.0 * MATCH_MEAN
    );
    for (tag, file) in [("mirrored", &mirrored), ("turned", &turned)] {
        let img = render(exe, &server, &work, file, &sh, tag, 1)?;
        let worst = per_sphere(&img, &cpu)
            .iter()
            .skip(METAL_ROW * COLUMNS)
            .take(COLUMNS)
            .map(|s| s.errors().1)
            .fold(0.0, f64::max);
        if worst <= MATCH_RMS_SHARP {
            return Err(format!(
                "Filament's render of the {tag} file matches the CPU render of the bake (worst metal sphere {:.2} % RMS): the match cannot tell orientations apart",
                100.0 * worst
            ));
        }
        println!(
            "renders: filament, {tag} file: metal spheres up to {:.0} % RMS per pixel from the CPU render, so it fails the match",
            100.0 * worst
        );
    }
    println!("renders: filament, route (b), cmgen's deploy bake: not run (cmgen is in no package registry; no cmgen binary was given)");

    let truth_ss = truth_means_ss(&a, &source);
    let mean_a = means_ss(&a);
    let mut report = Vec::new();
    let mut err_a = Vec::new();
    println!("renders: filament, mean luminance error against the brute force (c), {SS} x {SS} sub-pixels a pixel: iblbake's files (a)");
    for k in 0..a_cpu.len() {
        let (name, r) = (
            ROWS[k / COLUMNS].name,
            (k % COLUMNS) as f64 / (COLUMNS - 1) as f64,
        );
        let ea = (mean_a[k] - truth_ss[k]) / truth_ss[k].max(1e-12);
        let (cpu_mean, cpu_rms) = a_cpu[k].errors();
        println!("  {name:10} r {r:.1}: (a) {:+7.2} %", 100.0 * ea);
        err_a.push(ea.abs());
        report.push(serde_json::json!({
            "engine": "filament", "route": "iblbake", "material": name, "r": r,
            "samples_per_pixel": SS * SS,
            "cell_mean_luminance": mean_a[k], "truth_cell_mean_luminance": truth_ss[k],
            "rel_mean_vs_truth": ea,
            "rel_rms_per_pixel_vs_truth_one_sample": a_truth[k].errors().1,
            "rel_mean_vs_cpu": cpu_mean, "rel_rms_vs_cpu": cpu_rms,
        }));
    }
    println!(
        "renders: filament, median sphere {:.2} % from the truth with iblbake's files; images in {}",
        100.0 * median(err_a),
        work.display()
    );
    Ok(report)
}
