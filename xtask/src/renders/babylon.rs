//! Babylon.js (npm `@babylonjs/core`, in headless Chromium on SwiftShader's WebGL2) draws a grid of
//! spheres lit only by the environment (`engines/web/babylon-render.html`) three ways:
//! - (a) from a `--profile babylon` bake of `fixtures/sunrise.exr` (its `.env`);
//! - (b) from Babylon's own route: `HDRCubeTexture` prefiltering the same HDRI on the GPU at
//!   load (256 px, with its harmonics);
//! - (c) the truth: the brute force of the same spheres from the source
//!   (`iblbake::preview::reference`, single scattering), at the normals and view directions
//!   Babylon shaded with.
//!
//! The page hands back, per pixel, the shaded colour, the normal and position it shaded with,
//! and Babylon's own BRDF lookup there. The CPU then renders Babylon's lookup from the bake's
//! files at those pixels: the reflected direction `reflect(p - eye, n)` in Babylon's world,
//! the cube read there through the GL face table, trilinearly at
//! `lod = 0.8 log2(N (r^2 + 0.0005))`, times Babylon's BRDF term (metal rows), and the
//! spherical polynomial as Babylon evaluates it at `n` (diffuse rows). Route (a) must match
//! it; the same render from a file whose cube is mirrored (x flipped) or turned 90 degrees
//! about +Y must not. That proves the cube's orientation and the lod in Babylon's real
//! shader, and the diffuse rows' match that Babylon reads the polynomial in the cube's frame
//! (tests/profiles.rs holds that the profile writes it in that frame).
//!
//! The materials isolate those terms: a white metal (`metallic` 1, F0 = F90 = 1, so Babylon's
//! `(F90 - F0) A + F0 B` is its LUT's `B` channel), and a white diffuse surface (`metallic`
//! 0, `metallicF0Factor` 0: no specular at all), lit at `EXPOSURE` (environmentIntensity),
//! image processing left to a post-process that is never attached (linear output, no clamp),
//! into float render targets. Turned off, as terms the CPU render and the truth lack: radiance
//! and horizon occlusion, `mixIblRadianceWithIrradiance`, and the multiple-scattering energy
//! compensation. The match uses one sample at each pixel centre: the CPU render shades the
//! same pixel centres at the normals the GPU interpolated there. The means against the truth
//! are supersampled `SS x SS`: routes (a) and (b) rendered that much larger and box-averaged,
//! the truth at the same sub-pixels on the analytic sphere.

use super::common::{lum, median, save_png, write_hdr, Grid, Page, Sums, CELL, COLUMNS, SPACING};
use crate::root;
use glam::Vec3;
use iblbake::cube::{Cube, SeamlessChain};
use iblbake::encode::env;
use iblbake::preview::reference::Source;
use iblbake::profile::babylon;
use rayon::prelude::*;
use std::path::Path;

/// environmentIntensity: keeps the clamped sun (255 in RGBD) well inside float range.
const EXPOSURE: f32 = 0.1;
/// A row of spheres: its name, Babylon's `metallic` and `metallicF0Factor`, and its linear
/// albedo.
struct Row {
    name: &'static str,
    metallic: f32,
    f0_factor: f32,
    albedo: [f32; 3],
}

/// The white metal's row (its r = 0 sphere is a mirror).
const METAL_ROW: usize = 2;

/// The issue's three materials, and a diffuse-only one that isolates the polynomial.
const ROWS: [Row; 4] = [
    Row {
        name: "dielectric",
        metallic: 0.0,
        f0_factor: 1.0,
        albedo: [1.0; 3],
    },
    Row {
        name: "gold",
        metallic: 1.0,
        f0_factor: 1.0,
        albedo: [1.0, 0.766, 0.336],
    },
    Row {
        name: "metal",
        metallic: 1.0,
        f0_factor: 1.0,
        albedo: [1.0; 3],
    },
    Row {
        name: "diffuse",
        metallic: 0.0,
        f0_factor: 0.0,
        albedo: [1.0; 3],
    },
];

impl Row {
    /// Babylon's F0 and F90 (metallic workflow, glTF specular model, `specularWeight` the
    /// F0 factor, F90 scale 1) and its diffuse albedo `albedo (1 - 0.04 F0factor)
    /// (1 - metallic)`.
    fn terms(&self) -> ([f32; 3], f32, [f32; 3]) {
        let dielectric = 0.04 * self.f0_factor;
        let f0 = self
            .albedo
            .map(|a| dielectric + (a - dielectric) * self.metallic);
        let f90 = self.f0_factor;
        let diffuse = self
            .albedo
            .map(|a| a * (1.0 - dielectric) * (1.0 - self.metallic));
        (f0, f90, diffuse)
    }
}

/// A sphere's relative RMS difference per pixel from the CPU render (RMS of the luminance
/// difference over the sphere's pixels, over the CPU render's mean luminance). Sources of a
/// difference on a correct file: the GPU holds the expanded cube in half floats (2^-11
/// relative rounding) and filters with its own fixed-point weights, which at the 1- and 2-px
/// levels a rough sphere reads are a large share of a texel; the polynomial is evaluated per
/// vertex and interpolated (128 segments). Measured on a correct file: at most 0.60 % (the
/// diffuse-only row, the per-vertex polynomial) and 0.27 % (white metal, r = 1); the bound is
/// about 3x that, and a mirrored or turned file is measured above 4000 %.
const MATCH_RMS: f64 = 0.02;
/// A sphere's relative mean difference from the CPU render: measured at most 0.08 % (the
/// per-vertex polynomial), bound about 6x that.
const MATCH_MEAN: f64 = 0.005;

struct Image {
    width: usize,
    height: usize,
    eye: Vec3,
    shaded: Vec<[f32; 4]>,
    normal: Vec<[f32; 4]>,
    position: Vec<[f32; 4]>,
    brdf: Vec<[f32; 4]>,
    /// The shaded image rendered `SS x SS` times larger and box-averaged back.
    shaded_ss: Option<Vec<[f32; 4]>>,
}

/// Sub-pixels a side of the supersampled renders the truth is compared with (each sub-pixel
/// takes its own sixteenth of the brute force's quadrature, as the contact sheet does).
const SS: usize = 4;

/// The page's grid of spheres.
const GRID: Grid = Grid { rows: ROWS.len() };

/// The sphere (row, column) a pixel shaded at `p` belongs to.
fn sphere_of(p: Vec3) -> Option<(usize, usize)> {
    GRID.sphere_of(p.x, p.y)
}

/// Renders the grid in Babylon from `file` (`route`: "env" for a `.env`, "hdr" for Babylon's
/// own prefiltering of an `.hdr`).
fn render(
    exe: &str,
    work: &Path,
    file: &Path,
    route: &str,
    tag: &str,
    ss: usize,
) -> Result<Image, String> {
    let node = crate::engines::node_engines()?;
    let rows: Vec<String> = ROWS
        .iter()
        .map(|r| {
            let [a, b, c] = r.albedo;
            format!(
                "[\"{}\",{},{},{a},{b},{c}]",
                r.name, r.metallic, r.f0_factor
            )
        })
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
        .replace("{{ENV}}", &format!("file://{}", file.display()))
        .replace("{{ROUTE}}", route)
        .replace("{{ROWS}}", &format!("[{}]", rows.join(",")))
        .replace("{{CELL}}", &CELL.to_string())
        .replace("{{EXPOSURE}}", &EXPOSURE.to_string())
        .replace("{{SS}}", &ss.to_string());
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
    let page = Page::read(&dom, "Babylon", tag)?;
    let img = Image {
        width: page.width,
        height: page.height,
        eye: page.eye,
        shaded: page.image("shaded")?,
        normal: page.image("normal")?,
        position: page.image("position")?,
        brdf: page.image("brdf")?,
        shaded_ss: if ss > 1 {
            Some(page.image("shadedss")?)
        } else {
            None
        },
    };
    Ok(img)
}

/// The `.env`'s chain (in the file's frame, decoded as Babylon decodes RGBD) and polynomial.
fn read_env(path: &Path) -> Result<(Vec<Cube>, [[f64; 3]; 9]), String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let (file, chain) = env::decode_chain(&bytes)?;
    let poly = env::polynomial(&file.manifest).ok_or("the .env has no polynomial")?;
    Ok((chain, poly))
}

/// The same chain with `C'(s) = C(turn(s))`, written as a `.env`.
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

/// Pixel `i` of `img`, when Babylon shaded a sphere there: its sphere's (row, column), and
/// the position and normal it shaded with.
fn sphere_pixel(img: &Image, i: usize) -> Option<(usize, usize, Vec3, Vec3)> {
    let p = Vec3::from_slice(&img.position[i][..3]);
    let n = Vec3::from_slice(&img.normal[i][..3]);
    let (row, col) = sphere_of(p).filter(|_| img.normal[i][3] > 0.5)?;
    Some((row, col, p, n))
}

/// Per pixel of `img`: Babylon's lookup of the bake on the CPU (zero off the spheres):
/// `radiance(R, lod) ((F90 - F0) x + F0 y) + polynomial(n) albedo'`, with Babylon's own
/// BRDF lookup `(x, y)` at the pixel.
fn cpu_render(img: &Image, chain: &SeamlessChain, poly: &[[f64; 3]; 9]) -> Vec<[f32; 3]> {
    let n0 = chain.base_size();
    (0..img.width * img.height)
        .into_par_iter()
        .map(|i| {
            let Some((row, col, p, n)) = sphere_pixel(img, i) else {
                return [0.0; 3];
            };
            let (f0, f90, diffuse) = ROWS[row].terms();
            let r = col as f64 / (COLUMNS - 1) as f64;
            let v = (p - img.eye).normalize();
            let s = v - 2.0 * v.dot(n) * n;
            let rad = chain.sample(s, babylon::lod(r, n0) as f32);
            let irr = babylon::evaluate(poly, n.as_dvec3());
            let [x, y] = [img.brdf[i][0], img.brdf[i][1]];
            std::array::from_fn(|c| {
                let spec = rad[c] * ((f90 - f0[c]) * x + f0[c] * y);
                (spec + irr[c] as f32 * diffuse[c]) * EXPOSURE
            })
        })
        .collect()
}

/// The brute-force truth of row `row`'s material at roughness column `col`, normal `n` and
/// view direction `v` (towards the eye) in Babylon's world, whose direction `d` shows the
/// source's `world(d)`: the full BRDF with Babylon's F0, F90 and diffuse albedo, single
/// scattering, from the `part`-th of `parts` interleaved subsets of the quadrature.
#[allow(clippy::too_many_arguments)]
fn truth_at(
    source: &Source,
    row: usize,
    col: usize,
    n: Vec3,
    v: Vec3,
    world: impl Fn(Vec3) -> Vec3,
    part: usize,
    parts: usize,
) -> [f32; 3] {
    let (f0, f90, diffuse) = ROWS[row].terms();
    let r = col as f32 / (COLUMNS - 1) as f32;
    // Schlick with Babylon's F90: F = F0 + (F90 - F0) (1 - v.h)^5.
    let (s1, s2) = if f90 > 0.0 || f0.iter().any(|f| *f > 0.0) {
        source.specular_terms_part(world(n), world(v), r, part, parts)
    } else {
        (Vec3::ZERO, Vec3::ZERO)
    };
    let e = if diffuse.iter().any(|d| *d > 0.0) {
        source.diffuse_part(world(n), part, parts)
    } else {
        Vec3::ZERO
    };
    std::array::from_fn(|c| (f0[c] * s1[c] + (f90 - f0[c]) * s2[c] + diffuse[c] * e[c]) * EXPOSURE)
}

/// Per pixel of `img`: the brute-force truth ([`truth_at`], the whole quadrature) at the
/// normal and position Babylon shaded with (zero off the spheres).
fn truth_render(
    img: &Image,
    source: &Source,
    world: impl Fn(Vec3) -> Vec3 + Sync,
) -> Vec<[f32; 3]> {
    (0..img.width * img.height)
        .into_par_iter()
        .map(|i| match sphere_pixel(img, i) {
            Some((row, col, p, n)) => {
                truth_at(source, row, col, n, (img.eye - p).normalize(), &world, 0, 1)
            }
            None => [0.0; 3],
        })
        .collect()
}

/// Per sphere: the mean luminance over its cell of the supersampled truth, from `SS x SS`
/// sub-pixels a pixel placed on the analytic sphere (orthographic camera, as the page sets
/// it up), where Babylon's direction `d` shows the source's `world(d)`.
fn truth_means_ss(img: &Image, source: &Source, world: impl Fn(Vec3) -> Vec3 + Sync) -> Vec<f64> {
    GRID.supersampled_means(
        (img.width, img.height),
        SS,
        |row, col, (dx, dy), s, subs| {
            // Babylon's camera looks along +z: the visible half is z < 0.
            let n = Vec3::new(dx, dy, -(1.0 - dx * dx - dy * dy).sqrt());
            let p = Vec3::new(col as f32 * SPACING, -(row as f32) * SPACING, 0.0) + n;
            let v = (img.eye - p).normalize();
            lum(truth_at(source, row, col, n, v, &world, s, subs))
        },
    )
}

/// Per sphere: the mean luminance over its cell of `img`'s supersampled shaded image.
fn means_ss(img: &Image) -> Vec<f64> {
    match &img.shaded_ss {
        Some(ss) => GRID.cell_means(img.width, img.height, ss),
        None => vec![0.0; ROWS.len() * COLUMNS],
    }
}

/// The eight turns about +Y by multiples of 90 degrees, with and without a mirror in x:
/// Babylon's lookup `d` shows the source's direction `f(d)`.
type Frame = fn(Vec3) -> Vec3;
const FRAMES: [(&str, Frame); 8] = [
    ("(d.x, d.y, d.z)", |d| d),
    ("(-d.z, d.y, d.x)", |d| Vec3::new(-d.z, d.y, d.x)),
    ("(-d.x, d.y, -d.z)", |d| Vec3::new(-d.x, d.y, -d.z)),
    ("(d.z, d.y, -d.x)", |d| Vec3::new(d.z, d.y, -d.x)),
    ("(-d.x, d.y, d.z)", |d| Vec3::new(-d.x, d.y, d.z)),
    ("(d.z, d.y, d.x)", |d| Vec3::new(d.z, d.y, d.x)),
    ("(d.x, d.y, -d.z)", |d| Vec3::new(d.x, d.y, -d.z)),
    ("(-d.z, d.y, -d.x)", |d| Vec3::new(-d.z, d.y, -d.x)),
];

/// The frame (of [`FRAMES`]) in which `img`'s mirror sphere (metal, r = 0) best fits the
/// bake's level 0 (`chain`, in the profile's frame: source direction `w` at
/// [`babylon::engine_dir`]`(w)`), with its relative RMS per pixel (luminance clamped at 100).
fn orientation_of(img: &Image, chain: &SeamlessChain) -> (&'static str, Frame, f64) {
    let mut best = (FRAMES[0].0, FRAMES[0].1, f64::MAX);
    for (name, f) in FRAMES {
        let mut sums = Sums::default();
        for i in 0..img.width * img.height {
            let p = Vec3::from_slice(&img.position[i][..3]);
            if sphere_of(p) != Some((METAL_ROW, 0)) || img.normal[i][3] < 0.5 {
                continue;
            }
            let n = Vec3::from_slice(&img.normal[i][..3]);
            let v = (p - img.eye).normalize();
            let w = f(v - 2.0 * v.dot(n) * n);
            let want = chain.sample(babylon::engine_dir(w.as_dvec3()).as_vec3(), 0.0) * EXPOSURE;
            let got = [img.shaded[i][0], img.shaded[i][1], img.shaded[i][2]];
            // The sun is clamped at 255 in the bake and not in Babylon's route: both are
            // clamped at 100 (10 at this exposure) so the fit weighs the whole image.
            let cap = 100.0 * EXPOSURE as f64;
            sums.add(lum(got).min(cap), lum(want.to_array()).min(cap));
        }
        let rms = sums.errors().1;
        if rms < best.2 {
            best = (name, f, rms);
        }
    }
    best
}

/// Per sphere, `img`'s shaded luminance against `want`'s.
fn per_sphere(img: &Image, want: &[[f32; 3]]) -> Vec<Sums> {
    let mut sums = vec![Sums::default(); ROWS.len() * COLUMNS];
    for i in 0..img.width * img.height {
        let p = Vec3::from_slice(&img.position[i][..3]);
        if let Some((row, col)) = sphere_of(p).filter(|_| img.normal[i][3] > 0.5) {
            let got = [img.shaded[i][0], img.shaded[i][1], img.shaded[i][2]];
            sums[row * COLUMNS + col].add(lum(got), lum(want[i]));
        }
    }
    sums
}

fn shaded_rgb(img: &Image) -> Vec<[f32; 3]> {
    img.shaded.iter().map(|p| [p[0], p[1], p[2]]).collect()
}

/// Writes the source as Radiance `.hdr`, the format Babylon's `HDRCubeTexture` reads.
/// Babylon's renders, checked; returns the per-sphere report.
pub(super) fn run(exe: &str) -> Result<Vec<serde_json::Value>, String> {
    let work = root().join("target/renders/babylon");
    let _ = std::fs::remove_dir_all(&work);
    let input = root().join("fixtures/sunrise.exr");
    let bake = work.join("bake");
    iblbake::Bake::new(&input)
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
    let env = iblbake::input::load(&input, iblbake::NonFinitePolicy::Refuse)
        .map_err(|e| e.to_string())?
        .env;
    let hdr = work.join("sunrise.hdr");
    write_hdr(&env, &hdr)?;
    let source = Source::new(&env);

    // (a), and its match with the CPU render of Babylon's lookup.
    let a = render(exe, &work, &good, "env", "bake", SS)?;
    let cpu = cpu_render(&a, &seamless, &poly);
    let truth = truth_render(&a, &source, babylon::world_dir);
    let a_cpu = per_sphere(&a, &cpu);
    let a_truth = per_sphere(&a, &truth);
    let (mut worst_rms, mut worst_mean) = (0.0f64, 0.0f64);
    for (k, s) in a_cpu.iter().enumerate() {
        let (mean, rms) = s.errors();
        let (name, r) = (
            ROWS[k / COLUMNS].name,
            (k % COLUMNS) as f64 / (COLUMNS - 1) as f64,
        );
        if rms > MATCH_RMS || mean.abs() > MATCH_MEAN {
            return Err(format!(
                "Babylon's {name} sphere at r {r:.1} is {:.2} % RMS per pixel and {:+.2} % in its mean from the CPU render of Babylon's lookup (bounds {} % and {} %)",
                100.0 * rms, 100.0 * mean, 100.0 * MATCH_RMS, 100.0 * MATCH_MEAN
            ));
        }
        (worst_rms, worst_mean) = (worst_rms.max(rms), worst_mean.max(mean.abs()));
    }
    save_png(
        a.width,
        a.height,
        &[&shaded_rgb(&a), &cpu, &truth],
        &work.join("bake.png"),
    )?;
    println!(
        "renders: babylon (Chromium SwiftShader WebGL2) drew {} spheres from a --profile babylon bake within {:.2} % RMS per pixel and {:.3} % in the mean of the CPU render of its lookup (bounds {} % and {} %)",
        a_cpu.len(),
        100.0 * worst_rms,
        100.0 * worst_mean,
        100.0 * MATCH_RMS,
        100.0 * MATCH_MEAN
    );
    // A mirrored or turned file must fail that match.
    for (tag, file) in [("mirrored", &mirrored), ("turned", &turned)] {
        let img = render(exe, &work, file, "env", tag, 1)?;
        let worst = per_sphere(&img, &cpu)
            .iter()
            .skip(METAL_ROW * COLUMNS)
            .take(COLUMNS)
            .map(|s| s.errors().1)
            .fold(0.0, f64::max);
        if worst <= MATCH_RMS {
            return Err(format!(
                "Babylon's render of the {tag} file matches the CPU render of the bake (worst metal sphere {:.2} % RMS): the match cannot tell orientations apart",
                100.0 * worst
            ));
        }
        println!(
            "renders: babylon, {tag} file: metal spheres up to {:.0} % RMS per pixel from the CPU render, so it fails the match",
            100.0 * worst
        );
    }

    // (b): Babylon's own prefiltering of the HDRI. Which way it turns the HDRI is found from its
    // mirror sphere (the frame among the eight turns and mirrors about +Y that fits it best),
    // and its truth is the brute force in that frame.
    let b = render(exe, &work, &hdr, "hdr", "babylon-prefilter", SS)?;
    let (frame_name, frame, frame_rms) = orientation_of(&b, &seamless);
    println!(
        "renders: babylon's own route shows the source's direction {frame_name} at its lookup d (mirror sphere {:.1} % RMS from that; the babylon profile shows (d.z, d.y, d.x))",
        100.0 * frame_rms
    );
    if frame_name != "(d.z, d.y, d.x)" {
        return Err(format!(
            "Babylon's own route shows the HDRI at {frame_name}, not where the babylon profile puts it (d.z, d.y, d.x)"
        ));
    }
    // Past that check (b)'s frame is the profile's, so where Babylon shaded the same pixels
    // with the same normals (one scene, one camera) its truth is (a)'s, not computed again.
    let same_pixels = b.normal == a.normal && b.position == a.position;
    let truth_b = if same_pixels {
        truth.clone()
    } else {
        truth_render(&b, &source, frame)
    };
    let b_truth = per_sphere(&b, &truth_b);
    save_png(
        b.width,
        b.height,
        &[&shaded_rgb(&b), &truth_b],
        &work.join("babylon-prefilter.png"),
    )?;

    // The means against the truth, all supersampled SS x SS.
    // The supersampled truth depends on the grid and the eye alone (the analytic sphere).
    let truth_a = truth_means_ss(&a, &source, babylon::world_dir);
    let truth_b = if (b.width, b.height, b.eye) == (a.width, a.height, a.eye) {
        truth_a.clone()
    } else {
        truth_means_ss(&b, &source, frame)
    };
    let (mean_a, mean_b) = (means_ss(&a), means_ss(&b));
    println!("renders: babylon, mean luminance error against the brute force (c), {SS} x {SS} sub-pixels a pixel: iblbake's .env (a), Babylon's own prefiltering (b)");
    let mut report = Vec::new();
    let (mut err_a, mut err_b) = (Vec::new(), Vec::new());
    for k in 0..a_cpu.len() {
        let (name, r) = (
            ROWS[k / COLUMNS].name,
            (k % COLUMNS) as f64 / (COLUMNS - 1) as f64,
        );
        let rel = |g: f64, t: f64| (g - t) / t.max(1e-12);
        let (ea, eb) = (rel(mean_a[k], truth_a[k]), rel(mean_b[k], truth_b[k]));
        let (cpu_mean, cpu_rms) = a_cpu[k].errors();
        println!(
            "  {name:8} r {r:.1}: (a) {:+7.2} %  (b) {:+7.2} %   (a) vs CPU {:+.3} % mean, {:.2} % RMS",
            100.0 * ea,
            100.0 * eb,
            100.0 * cpu_mean,
            100.0 * cpu_rms
        );
        err_a.push(ea.abs());
        err_b.push(eb.abs());
        for (route, sums, (mean, truth_mean), vs_cpu) in [
            (
                "iblbake",
                &a_truth[k],
                (mean_a[k], truth_a[k]),
                Some((cpu_mean, cpu_rms)),
            ),
            (
                "babylon-prefilter",
                &b_truth[k],
                (mean_b[k], truth_b[k]),
                None,
            ),
        ] {
            report.push(serde_json::json!({
                "engine": "babylon", "route": route, "material": name, "r": r,
                "samples_per_pixel": SS * SS,
                "cell_mean_luminance": mean, "truth_cell_mean_luminance": truth_mean,
                "rel_mean_vs_truth": rel(mean, truth_mean),
                "rel_rms_per_pixel_vs_truth_one_sample": sums.errors().1,
                "rel_mean_vs_cpu": vs_cpu.map(|v| v.0), "rel_rms_vs_cpu": vs_cpu.map(|v| v.1),
            }));
        }
    }
    let (ma, mb) = (median(err_a.clone()), median(err_b.clone()));
    println!(
        "renders: babylon, median sphere {:.2} % from the truth with iblbake's .env, {:.2} % with Babylon's own prefiltering",
        100.0 * ma,
        100.0 * mb
    );
    if ma > mb {
        return Err(format!(
            "on the median sphere iblbake's .env is further from the truth ({:.2} %) than Babylon's own prefiltering ({:.2} %)",
            100.0 * ma,
            100.0 * mb
        ));
    }
    // The diffuse-only spheres compare the bake's irradiance with Babylon's own harmonics: the
    // bake's must be the nearer to the truth on every one. The dielectric spheres are
    // reported, not held (see docs/engines.md): at one sample a pixel their means at low
    // roughness are dominated by which pixel centres hit the sun's mirror image.
    let (mut nearer, mut dielectrics) = (0, 0);
    for k in 0..a_cpu.len() {
        let row = &ROWS[k / COLUMNS];
        let r = (k % COLUMNS) as f64 / (COLUMNS - 1) as f64;
        if row.metallic > 0.0 {
            continue;
        }
        if row.f0_factor > 0.0 {
            dielectrics += 1;
            nearer += usize::from(err_a[k] <= err_b[k]);
        } else if err_a[k] > err_b[k] {
            return Err(format!(
                "the diffuse sphere at r {r:.1} is further from the truth with iblbake's .env ({:.2} %) than with Babylon's own harmonics ({:.2} %)",
                100.0 * err_a[k],
                100.0 * err_b[k]
            ));
        }
    }
    println!(
        "renders: babylon, iblbake's .env is the nearer to the truth on every diffuse sphere, and on {nearer} of {dielectrics} dielectric spheres"
    );
    println!("renders: babylon's images in {}", work.display());
    Ok(report)
}
