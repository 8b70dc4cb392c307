//! `cargo xtask accuracy`: what accuracy costs in time. Bakes two fixtures (one with a
//! very bright sun) across sample counts and methods, compares every run with the
//! brute-force reference (`iblbake::reference`), and writes docs/accuracy.md and
//! docs/accuracy.svg.

use crate::{machine, median, root, time};
use iblbake::metrics::{compare_luts, compare_sh, compare_texels, texel_subset, LevelMetrics};
use iblbake::reference::{self, Cells};
use iblbake::sampling::Sequence;
use iblbake::{bake, cube, input, Environment, Options, Products, Quality};
use std::fmt::Write;

const FIXTURES: [&str; 2] = ["sunrise.exr", "interior.exr"];
const SCALES: [f64; 6] = [0.125, 0.25, 0.5, 1.0, 2.0, 4.0];
/// The sample-count presets the report compares, with their names.
const PRESETS: [(Quality, &str); 3] = [
    (Quality::Draft, "draft"),
    (Quality::Default, "default"),
    (Quality::High, "high"),
];
/// Texels per level compared with the reference (all of a smaller level).
const SUBSET: usize = 1024;

struct Method {
    name: &'static str,
    apply: fn(&mut Options),
}

const METHODS: [Method; 7] = [
    Method {
        name: "FIS + exact bright (default)",
        apply: |_| {},
    },
    Method {
        name: "FIS + exact, every texel sampled (no node grid)",
        apply: |o| o.node_grid = false,
    },
    Method {
        name: "FIS only (no exact bright)",
        apply: |o| o.bright_factor = 0.0,
    },
    Method {
        name: "plain IS + exact bright",
        apply: |o| o.filtered = false,
    },
    Method {
        name: "FIS + exact, lod bias +1",
        apply: |o| o.lod_bias = 1.0,
    },
    Method {
        name: "FIS + exact, Sobol'",
        apply: |o| o.sequence = Sequence::Sobol,
    },
    Method {
        name: "FIS + exact, per-texel rotation",
        apply: |o| o.per_texel_rotation = true,
    },
];

/// Texel indices of a level and the reference values there.
type LevelReference = (Vec<usize>, Vec<[f64; 3]>);

struct Reference {
    levels: Vec<Option<LevelReference>>,
    irradiance: cube::Cube,
    sh: [[f64; 3]; 9],
    mean: [f64; 3],
}

/// The reference values `f(d)` on the texel subset (seeded by `seed`) of a level `n` wide.
fn level_reference(n: usize, seed: u64, f: impl Fn(glam::DVec3) -> glam::DVec3) -> LevelReference {
    let idx = texel_subset(n, SUBSET, seed);
    let vals = idx
        .iter()
        .map(|&i| {
            let d = cube::texel_dir(i / (n * n), n, i % n, (i / n) % n).as_dvec3();
            f(d).to_array()
        })
        .collect();
    (idx, vals)
}

fn reference_for(env: &Environment) -> Reference {
    let cells = Cells::new(env);
    let plan = Options::default().specular_plan();
    let levels = plan
        .iter()
        .enumerate()
        .map(|(k, l)| {
            (l.roughness >= 0.2 - 1e-6).then(|| {
                level_reference(l.size, k as u64, |d| {
                    cells.specular_at(d, l.roughness as f64)
                })
            })
        })
        .collect();
    Reference {
        levels,
        irradiance: reference::cube_of(32, |d| cells.irradiance_at(d)),
        sh: cells.sh9(),
        mean: env.mean(),
    }
}

/// One specular run: time (median ms of the specular step) and per-level metrics.
struct SpecRun {
    ms: f64,
    wall: f64,
    samples: Vec<u32>,
    levels: Vec<Option<(LevelMetrics, f64, f64)>>, // metrics, energy vs source, estimate
}

impl SpecRun {
    /// The largest of the levels' own error estimates.
    fn worst_estimate(&self) -> f64 {
        self.levels
            .iter()
            .flatten()
            .map(|(_, _, e)| *e)
            .fold(0.0, f64::max)
    }

    fn worst(&self) -> f64 {
        self.levels
            .iter()
            .flatten()
            .map(|(m, _, _)| m.rel_rmse)
            .fold(0.0, f64::max)
    }
}

fn spec_run(
    env: &Environment,
    refs: &Reference,
    opts: &Options,
    runs: usize,
) -> Result<SpecRun, String> {
    let (mut times, mut walls) = (Vec::new(), Vec::new());
    let mut last = None;
    for _ in 0..runs {
        let (wall, b) = time(|| bake::bake(env, opts));
        let b = b.map_err(|e| e.to_string())?;
        times.push(b.timings.specular_ms);
        walls.push(wall);
        last = Some(b);
    }
    let b = last.ok_or("no run")?;
    let (plan, chain) = b.specular.ok_or("no specular")?;
    let levels = chain
        .iter()
        .zip(&refs.levels)
        .zip(&b.specular_reports)
        .map(|((c, r), rep)| {
            r.as_ref().map(|(idx, vals)| {
                let m = compare_texels(c, idx, vals);
                let mean = c.mean();
                let energy = (0..3)
                    .map(|ch| mean[ch] / refs.mean[ch] - 1.0)
                    .fold(0.0f64, |a, e| if e.abs() > a.abs() { e } else { a });
                (m, energy, rep.estimated_rel_rmse)
            })
        })
        .collect();
    Ok(SpecRun {
        ms: median(times),
        wall: median(walls),
        samples: plan.iter().map(|l| l.samples).collect(),
        levels,
    })
}

/// `--presets`: each preset's bake of each fixture, every specular level's error and
/// estimate, printed (docs untouched): the check a change to the presets' sampling needs.
fn print_presets(envs: &[(&str, Environment, Reference)]) -> Result<(), String> {
    for (q, name) in PRESETS {
        for (f, env, refs) in envs {
            let opts = Options {
                quality: q,
                products: Products::SPECULAR,
                ..Options::default()
            };
            let r = spec_run(env, refs, &opts, 1)?;
            let levels: Vec<String> = r
                .levels
                .iter()
                .flatten()
                .map(|(m, _, e)| format!("{} (est {})", pct(m.rel_rmse), pct(*e)))
                .collect();
            println!(
                "{name:7} {f:12} {:5.0} ms {:?}: {}; worst {} %",
                r.ms,
                &r.samples[1..],
                levels.join(", "),
                pct(r.worst())
            );
        }
    }
    Ok(())
}

fn pct(x: f64) -> String {
    format!("{:.3}", 100.0 * x)
}

pub fn run(args: &[String]) -> Result<(), String> {
    let (runs, presets_only): (usize, bool) = match args {
        [flag, n] if flag == "--runs" => (n.parse().map_err(|_| format!("bad --runs {n}"))?, false),
        [flag] if flag == "--presets" => (1, true),
        [] => (3, false),
        _ => return Err("usage: cargo xtask accuracy [--runs N | --presets]".into()),
    };
    let mut md = String::new();
    let _ = writeln!(md, "# Accuracy and what it costs\n");
    let _ = writeln!(md, "Generated by `cargo xtask accuracy` on {} (release build; times are medians of {runs} runs on a shared machine; compare them as ratios within this page).\n", machine());
    let _ = writeln!(md, "Every error is measured against `iblbake::reference`: brute-force quadrature over every source pixel (1024x512) with exact solid angles, in f64, sharing no sampling code with the bake. Specular levels are compared on {SUBSET} pseudo-random texels per level (all texels of smaller levels). Metrics (`iblbake::metrics`): **rel RMSE** = solid-angle-weighted RMS difference over the reference's mean, worst channel; **max** = largest texel error relative to that texel's reference value; **energy** = level mean / source mean - 1; **est** = the bake's own error estimate, as written to bake.json.\n");
    let _ = writeln!(md, "The default chain is 256 px (r = 0) then 128, 64, 32, 16, 8 px at r = 0.2, 0.4, 0.6, 0.8, 1.0. The sample scale multiplies the default samples per level (384, 512, 1024, 2048, 2048); the presets are `draft` = 1/4, `default` = 1, `high` = 4.\n");
    let _ = writeln!(md, "Every method but one takes the sampled part of the r = 0.2, 0.4 and 0.6 levels at the nodes of a coarser grid (50, 13 and 12 nodes across a face, evenly spaced in angle) and interpolates it to the texels (`node_grid` in bake.json; the bright set is still integrated at every texel); *every texel sampled* takes the same samples at every texel instead, so its rows show what the grid saves in time and what it costs in error.\n");

    // (method, scale) -> (time summed over fixtures, worst error over fixtures)
    let mut curves: Vec<Vec<(f64, f64)>> = vec![Vec::new(); METHODS.len()];
    let mut irr_curve = Vec::new();
    let mut lut_curve = Vec::new();
    let mut preset_points = Vec::new();

    let mut envs = Vec::new();
    for f in FIXTURES {
        let path = root().join("fixtures").join(f);
        let env = input::load(&path, Default::default())
            .map_err(|e| e.to_string())?
            .env;
        eprintln!("{f}: computing the reference...");
        let (secs, refs) = time(|| reference_for(&env));
        eprintln!("{f}: reference in {secs:.1} s");
        envs.push((f, env, refs));
    }
    if presets_only {
        return print_presets(&envs);
    }

    let _ = writeln!(md, "## Specular chain\n");
    for (mi, m) in METHODS.iter().enumerate() {
        let _ = writeln!(md, "### {}\n", m.name);
        let _ = writeln!(md, "| fixture | scale | specular ms | samples per level | r 0.2 rel RMSE / max / energy % | r 0.4 | r 0.6 | r 0.8 | r 1.0 | worst rel RMSE % | worst est % |");
        let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|");
        for &scale in &SCALES {
            let (mut t_sum, mut worst) = (0.0, 0.0f64);
            for (f, env, refs) in &envs {
                let mut opts = Options {
                    products: Products::SPECULAR,
                    ..Options::default()
                };
                (m.apply)(&mut opts);
                let plan = opts.specular_plan();
                opts.samples = Some(
                    plan.iter()
                        .map(|l| {
                            ((l.samples as f64 * scale).round() as u32).max(if l.samples > 0 {
                                2
                            } else {
                                0
                            })
                        })
                        .collect(),
                );
                let r = spec_run(env, refs, &opts, runs)?;
                t_sum += r.ms;
                worst = worst.max(r.worst());
                let cells: Vec<String> = r
                    .levels
                    .iter()
                    .flatten()
                    .map(|(lm, e, _)| {
                        format!(
                            "{} / {} / {:+.3}",
                            pct(lm.rel_rmse),
                            pct(lm.max_rel),
                            100.0 * e
                        )
                    })
                    .collect();
                let est = r.worst_estimate();
                let _ = writeln!(
                    md,
                    "| {f} | {scale} | {:.0} | {:?} | {} | {} | {} |",
                    r.ms,
                    &r.samples[1..],
                    cells.join(" | "),
                    pct(r.worst()),
                    pct(est)
                );
                eprintln!(
                    "{} {f} x{scale}: {:.0} ms, worst {:.3} %",
                    m.name,
                    r.ms,
                    100.0 * r.worst()
                );
            }
            curves[mi].push((t_sum / envs.len() as f64, worst));
        }
        let _ = writeln!(md);
    }

    // Presets: the whole default bake (every product), end to end in memory.
    let _ = writeln!(md, "## Presets\n");
    let _ = writeln!(md, "`high` also resamples the source at twice the face size (512 px for a 1024-wide input), which lowers the resample floor that more samples alone cannot.\n");
    let _ = writeln!(md, "| preset | fixture | whole bake s (all products, in memory) | specular ms | samples per level | worst specular rel RMSE % (r >= 0.2) | worst est % |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    for (q, name) in PRESETS {
        for (f, env, refs) in &envs {
            let opts = Options {
                quality: q,
                ..Options::default()
            };
            let r = spec_run(env, refs, &opts, runs)?;
            let est = r.worst_estimate();
            let _ = writeln!(
                md,
                "| {name} | {f} | {:.2} | {:.0} | {:?} | {} | {} |",
                r.wall,
                r.ms,
                &r.samples[1..],
                pct(r.worst()),
                pct(est)
            );
            preset_points.push((name, *f, r.ms, r.worst()));
        }
    }
    let _ = writeln!(md);

    // The sheen (Charlie) chain, as a scene plan with sheen bakes it (64 px, 4 levels).
    let _ = writeln!(md, "## Sheen chain (Charlie, 64 px)\n");
    let _ = writeln!(md, "The chain `--products sheen` bakes at 64 px: levels at sheen roughness 0, 1/3, 2/3, 1 (64, 32, 16, 8 px), every level filtered. At r = 0 the Charlie lobe (alpha clamped at 1e-4) is a ring around the horizon thinner than a source pixel: both the bake and the reference integrate the bright pixels near it over 8x8 sub-cells, so their agreement there is the limit of either.\n");
    let _ = writeln!(md, "| preset | fixture | sheen ms | samples per level | r 0 rel RMSE / max % | r 1/3 | r 2/3 | r 1 | worst est % |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|");
    let sheen_opts = |q| Options {
        products: Products::SHEEN,
        sheen_size: Some(64),
        quality: q,
        ..Options::default()
    };
    for (f, env, _) in &envs {
        eprintln!("{f}: sheen reference...");
        let cells = Cells::new(env);
        let refs: Vec<LevelReference> = sheen_opts(Quality::Default)
            .sheen_plan()
            .iter()
            .enumerate()
            .map(|(k, l)| {
                level_reference(l.size, 100 + k as u64, |d| {
                    cells.sheen_at(d, l.roughness as f64)
                })
            })
            .collect();
        for (q, name) in PRESETS {
            let opts = sheen_opts(q);
            let mut times = Vec::new();
            let mut last = None;
            for _ in 0..runs {
                let b = bake::bake(env, &opts).map_err(|e| e.to_string())?;
                times.push(b.timings.sheen_ms);
                last = b.sheen;
            }
            let (plan, chain, reports) = last.ok_or("no sheen chain")?;
            let cells: Vec<String> = chain
                .iter()
                .zip(&refs)
                .map(|(c, (idx, vals))| {
                    let m = compare_texels(c, idx, vals);
                    format!("{} / {}", pct(m.rel_rmse), pct(m.max_rel))
                })
                .collect();
            let est = reports
                .iter()
                .map(|r| r.estimated_rel_rmse)
                .fold(0.0, f64::max);
            let _ = writeln!(
                md,
                "| {name} | {f} | {:.0} | {:?} | {} | {} |",
                median(times),
                plan.iter().map(|l| l.samples).collect::<Vec<_>>(),
                cells.join(" | "),
                pct(est)
            );
        }
    }
    let _ = writeln!(md);

    // Irradiance.
    let _ = writeln!(md, "## Irradiance (32 px)\n");
    let _ = writeln!(md, "| fixture | source level px | bright set exact | irradiance ms | rel RMSE % | max % | energy % |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    for src in [8usize, 16, 32] {
        for exact in [true, false] {
            let (mut t_sum, mut worst) = (0.0, 0.0f64);
            for (f, env, refs) in &envs {
                let opts = Options {
                    products: Products::IRRADIANCE,
                    irradiance_source_size: src,
                    bright_factor: if exact { 30.0 } else { 0.0 },
                    ..Options::default()
                };
                let mut times = Vec::new();
                let mut last = None;
                for _ in 0..runs {
                    let b = bake::bake(env, &opts).map_err(|e| e.to_string())?;
                    times.push(b.timings.irradiance_ms);
                    last = b.irradiance;
                }
                let irr = last.ok_or("no irradiance")?;
                let m = iblbake::metrics::compare_cubes(&irr, &refs.irradiance);
                let ms = median(times);
                t_sum += ms;
                worst = worst.max(m.rel_rmse);
                let _ = writeln!(
                    md,
                    "| {f} | {src} | {exact} | {ms:.1} | {} | {} | {:+.3} |",
                    pct(m.rel_rmse),
                    pct(m.max_rel),
                    100.0 * m.energy
                );
            }
            if exact {
                irr_curve.push((t_sum / envs.len() as f64, worst));
            }
        }
    }
    let _ = writeln!(md);

    // SH9.
    let _ = writeln!(md, "## SH9\n");
    let _ = writeln!(md, "| fixture | sh9 ms | coefficient error vs reference projection (of L0) | SH9 irradiance reconstruction vs true irradiance, rel RMSE % | unwindowed min | windowed min (gamma) |");
    let _ = writeln!(md, "|---|---|---|---|---|---|");
    for (f, env, refs) in &envs {
        let b = bake::bake(
            env,
            &Options {
                products: Products::SH9,
                ..Options::default()
            },
        )
        .map_err(|e| e.to_string())?;
        let sh = b.sh9.ok_or("no sh9")?;
        let coeff = compare_sh(&sh.radiance, &refs.sh);
        let recon = reference::cube_of(32, |d| {
            glam::DVec3::from_array(iblbake::sh::evaluate(&sh.irradiance, d))
        });
        let m = iblbake::metrics::compare_cubes(&recon, &refs.irradiance);
        let _ = writeln!(
            md,
            "| {f} | {:.1} | {:.2e} | {} | {:.4} | {:.4} ({:.4}) |",
            b.timings.sh9_ms,
            coeff,
            pct(m.rel_rmse),
            sh.irradiance_min
                .iter()
                .cloned()
                .fold(f64::INFINITY, f64::min),
            sh.windowed
                .irradiance_min
                .iter()
                .cloned()
                .fold(f64::INFINITY, f64::min),
            sh.windowed.gamma
        );
    }
    let _ = writeln!(md, "\nSH9 is exact as a projection; as an irradiance approximation it cannot meet a 1 % floor with a sun, which is why the irradiance cube is a direct convolution.\n");

    // LUT.
    let _ = writeln!(md, "## BRDF LUT (smith-ggx-correlated)\n");
    let _ = writeln!(
        md,
        "Reference: tensor quadrature in half-vector space, 256 x 512 cells per texel.\n"
    );
    let _ = writeln!(md, "| size | samples | lut ms | max abs error (A or B) |");
    let _ = writeln!(md, "|---|---|---|---|");
    for size in [32usize, 64, 128] {
        let lut_ref = reference::lut(size, size, iblbake::GeometryTerm::SmithGgxCorrelated, 256);
        for samples in [64u32, 128, 256, 512, 1024] {
            let (ms, lut) = crate::median_ms(runs, || {
                iblbake::products::lut::bake(
                    size,
                    size,
                    samples,
                    iblbake::GeometryTerm::SmithGgxCorrelated,
                )
            });
            let err = compare_luts(&lut, &lut_ref);
            let _ = writeln!(md, "| {size} | {samples} | {ms:.1} | {err:.2e} |");
            if size == 128 {
                lut_curve.push((ms, err));
            }
        }
        // The default: the deterministic quadrature.
        let (ms, lut) = crate::median_ms(runs, || {
            iblbake::products::lut::bake_quadrature(
                size,
                size,
                iblbake::GeometryTerm::SmithGgxCorrelated,
            )
        });
        let err = compare_luts(&lut, &lut_ref);
        let _ = writeln!(
            md,
            "| {size} | quadrature (default) | {ms:.1} | {err:.2e} |"
        );
    }
    let _ = writeln!(md, "\nThe reference's own error at this grid is up to ~8e-5 at grazing n.v and r near 1 (it converges towards the quadrature as its grid refines: `tests/brdf_lut.rs` compares against a 768-cell grid).");
    let _ = writeln!(md);
    let _ = writeln!(md, "![error vs time](accuracy.svg)\n");
    let _ = writeln!(md, "The peers (forge-ibl-bake, gltf-ibl-sampler) on the same error-against-time axes, whole bakes against iblbake's presets: [peers.md](peers.md), ![peers](peers.svg) (`cargo xtask peers`).\n");
    md.push_str(&crate::formats::marked_section()?);

    let path = root().join("docs").join("accuracy.md");
    std::fs::write(&path, md).map_err(|e| format!("{}: {e}", path.display()))?;
    plot(&curves, &irr_curve, &lut_curve, &preset_points)?;
    println!("wrote {} and docs/accuracy.svg", path.display());
    Ok(())
}

fn plot(
    curves: &[Vec<(f64, f64)>],
    irr: &[(f64, f64)],
    lut: &[(f64, f64)],
    presets: &[(&str, &str, f64, f64)],
) -> Result<(), String> {
    use plotters::prelude::*;
    let path = root().join("docs").join("accuracy.svg");
    let area = SVGBackend::new(&path, (960, 640)).into_drawing_area();
    area.fill(&WHITE).map_err(|e| e.to_string())?;
    let all: Vec<(f64, f64)> = curves
        .iter()
        .flatten()
        .chain(irr)
        .chain(lut)
        .cloned()
        .collect();
    let (xmin, xmax) = all.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
        (a.min(p.0), b.max(p.0))
    });
    let (ymin, ymax) = all.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
        (a.min(p.1), b.max(p.1))
    });
    let mut chart = ChartBuilder::on(&area)
        .caption(
            "Error vs time (worst level / texel over sunrise and interior; log-log)",
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(
            (xmin * 0.7..xmax * 1.4).log_scale(),
            (100.0 * ymin * 0.5..100.0 * ymax * 2.0).log_scale(),
        )
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("time of the step, ms (median, mean of the two fixtures)")
        .y_desc("error, % (rel RMSE; LUT: max abs x 100)")
        .draw()
        .map_err(|e| e.to_string())?;
    let palette = [
        RED,
        RGBColor(150, 150, 0),
        BLUE,
        GREEN,
        MAGENTA,
        CYAN,
        BLACK,
    ];
    for (i, (m, pts)) in METHODS.iter().zip(curves).enumerate() {
        let c = palette[i % palette.len()];
        let pts: Vec<(f64, f64)> = pts.iter().map(|&(x, y)| (x, 100.0 * y)).collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
            .map_err(|e| e.to_string())?
            .label(format!("specular: {}", m.name))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled())))
            .map_err(|e| e.to_string())?;
    }
    let orange = RGBColor(230, 120, 0);
    let brown = RGBColor(120, 70, 20);
    for (label, pts, c) in [
        ("irradiance: source 8/16/32 px + exact bright", irr, orange),
        ("LUT 128x128: 64..1024 samples", lut, brown),
    ] {
        let pts: Vec<(f64, f64)> = pts.iter().map(|&(x, y)| (x, 100.0 * y)).collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
            .map_err(|e| e.to_string())?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        chart
            .draw_series(pts.iter().map(|&p| TriangleMarker::new(p, 5, c.filled())))
            .map_err(|e| e.to_string())?;
    }
    // Presets on the default curve (mean time, worst error over the fixtures).
    for name in ["draft", "default", "high"] {
        let ps: Vec<_> = presets.iter().filter(|p| p.0 == name).collect();
        if ps.is_empty() {
            continue;
        }
        let t = ps.iter().map(|p| p.2).sum::<f64>() / ps.len() as f64;
        let e = 100.0 * ps.iter().map(|p| p.3).fold(0.0, f64::max);
        chart
            .draw_series([Cross::new((t, e), 8, BLACK.stroke_width(3))])
            .map_err(|e| e.to_string())?;
        chart
            .draw_series([Text::new(format!("  {name}"), (t, e), ("sans-serif", 16))])
            .map_err(|e| e.to_string())?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(|e| e.to_string())?;
    area.present().map_err(|e| e.to_string())?;
    Ok(())
}
