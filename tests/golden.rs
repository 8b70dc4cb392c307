//! Fresh bakes against the golden statistics OpenImageIO measured (`cargo xtask golden`
//! writes `fixtures/expected/*.json`), so a change that moves an output is seen even where
//! OpenImageIO is not installed; and against each file's tile means
//! (`fixtures/expected/*.regions.json`, read back from the written EXRs), which a swapped
//! face, a mirrored level or a turned cube moves though every statistic stays.

mod common;
use common::fixture;
use iblbake::stats::{of_values, ImageStats};
use iblbake::{bake, input, Options};
use std::collections::BTreeMap;

/// Tolerance on every statistic: relative, plus an absolute floor for values near 0. The
/// bake is deterministic and OIIO's numbers are read at full precision, so what is left is
/// summation order and float formatting (~1e-12); 1e-6 leaves room for another libm.
const REL: f64 = 1e-6;
const ABS: f64 = 1e-9;

fn expected(stem: &str) -> BTreeMap<String, ImageStats> {
    let path = fixture("expected").join(format!("{stem}.json"));
    serde_json::from_slice(
        &std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display())),
    )
    .unwrap()
}

/// Statistics of every EXR a default bake writes, computed from the in-memory products
/// after `tamper` (which a broken writer would be).
fn fresh(name: &str, tamper: impl Fn(&mut bake::Baked)) -> BTreeMap<String, ImageStats> {
    fresh_with(name, &Options::default(), tamper)
}

/// [`fresh`] with `opts`: the products baked are whatever `opts` asks for.
fn fresh_with(
    name: &str,
    opts: &Options,
    tamper: impl Fn(&mut bake::Baked),
) -> BTreeMap<String, ImageStats> {
    let env = input::load(&fixture(name), Default::default()).unwrap().env;
    let mut b = bake::bake(&env, opts).unwrap();
    tamper(&mut b);
    let mut out = BTreeMap::new();
    let mut add = |file: String, c: &iblbake::cube::Cube| {
        let flat: Vec<f32> = c.data.iter().flatten().copied().collect();
        out.insert(
            file.clone(),
            of_values(&file, c.size, 6 * c.size, &["R", "G", "B"], &flat),
        );
    };
    for (k, c) in b.skybox.iter().flatten().enumerate() {
        add(format!("skybox_mip{k}.exr"), c);
    }
    for (k, c) in b.specular.iter().flat_map(|s| &s.1).enumerate() {
        add(format!("specular_mip{k}.exr"), c);
    }
    for (k, c) in b.sheen.iter().flat_map(|s| &s.1).enumerate() {
        add(format!("sheen_mip{k}.exr"), c);
    }
    if let Some(c) = &b.irradiance {
        add("irradiance.exr".into(), c);
    }
    if let Some(lut) = b.lut {
        let (flat, channels): (Vec<f32>, &[&str]) = match &lut.sheen {
            None => (lut.data.iter().flatten().copied().collect(), &["R", "G"]),
            Some(e) => (
                lut.data
                    .iter()
                    .zip(e)
                    .flat_map(|(t, e)| [t[0], t[1], *e])
                    .collect(),
                &["R", "G", "B"],
            ),
        };
        out.insert(
            "brdf_lut.exr".into(),
            of_values("brdf_lut.exr", lut.width, lut.height, channels, &flat),
        );
    }
    out
}

/// Tiles per side of a face (or of the LUT) in the region means.
const TILES: usize = 4;

/// Means per channel of `width x height` values cut into `tx x ty` tiles (row-major), where
/// `value(x, y, channel)` reads one. A cube level (`N x 6N`, faces stacked) takes
/// `T x 6T` tiles so that each face holds `T x T` of them.
fn tile_means(
    (width, height): (usize, usize),
    (tx, ty): (usize, usize),
    channels: usize,
    value: impl Fn(usize, usize, usize) -> f64,
) -> Vec<Vec<f64>> {
    let mut out = Vec::new();
    for j in 0..ty {
        for i in 0..tx {
            let (x0, x1) = (i * width / tx, (i + 1) * width / tx);
            let (y0, y1) = (j * height / ty, (j + 1) * height / ty);
            let n = ((x1 - x0) * (y1 - y0)) as f64;
            out.push(
                (0..channels)
                    .map(|c| {
                        let mut s = 0.0;
                        for y in y0..y1 {
                            for x in x0..x1 {
                                s += value(x, y, c);
                            }
                        }
                        s / n
                    })
                    .collect(),
            );
        }
    }
    out
}

/// Tile means of every EXR a fresh default bake writes (`opts`), as [`fresh_with`] bakes it.
fn fresh_regions(
    name: &str,
    opts: &Options,
    tamper: impl Fn(&mut bake::Baked),
) -> BTreeMap<String, Vec<Vec<f64>>> {
    let env = input::load(&fixture(name), Default::default()).unwrap().env;
    let mut b = bake::bake(&env, opts).unwrap();
    tamper(&mut b);
    let mut out = BTreeMap::new();
    let mut add = |file: String, c: &iblbake::cube::Cube| {
        let (n, t) = (c.size, TILES.min(c.size));
        let m = tile_means((n, 6 * n), (t, 6 * t), 3, |x, y, k| {
            c.data[y * n + x][k] as f64
        });
        out.insert(file, m);
    };
    for (k, c) in b.skybox.iter().flatten().enumerate() {
        add(format!("skybox_mip{k}.exr"), c);
    }
    for (k, c) in b.specular.iter().flat_map(|s| &s.1).enumerate() {
        add(format!("specular_mip{k}.exr"), c);
    }
    for (k, c) in b.sheen.iter().flat_map(|s| &s.1).enumerate() {
        add(format!("sheen_mip{k}.exr"), c);
    }
    if let Some(c) = &b.irradiance {
        add("irradiance.exr".into(), c);
    }
    if let Some(lut) = &b.lut {
        let channels = if lut.sheen.is_some() { 3 } else { 2 };
        let m = tile_means(
            (lut.width, lut.height),
            (TILES, TILES),
            channels,
            |x, y, k| {
                let i = y * lut.width + x;
                match k {
                    2 => lut.sheen.as_ref().unwrap()[i] as f64,
                    k => lut.data[i][k] as f64,
                }
            },
        );
        out.insert("brdf_lut.exr".into(), m);
    }
    out
}

fn expected_regions(stem: &str) -> BTreeMap<String, Vec<Vec<f64>>> {
    let path = fixture("expected").join(format!("{stem}.regions.json"));
    serde_json::from_slice(
        &std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display())),
    )
    .unwrap()
}

/// Every tile mean that differs from the golden one beyond [`REL`] and [`ABS`].
fn region_mismatches(
    got: &BTreeMap<String, Vec<Vec<f64>>>,
    want: &BTreeMap<String, Vec<Vec<f64>>>,
) -> Vec<String> {
    let mut bad = Vec::new();
    if got.keys().collect::<Vec<_>>() != want.keys().collect::<Vec<_>>() {
        bad.push(format!(
            "files differ: {:?} vs {:?}",
            got.keys(),
            want.keys()
        ));
    }
    for (file, w) in want {
        let Some(g) = got.get(file) else { continue };
        if g.len() != w.len() {
            bad.push(format!("{file}: {} tiles vs golden {}", g.len(), w.len()));
            continue;
        }
        for (t, (gt, wt)) in g.iter().zip(w).enumerate() {
            for (c, (a, b)) in gt.iter().zip(wt).enumerate() {
                if (a - b).abs() > REL * a.abs().max(b.abs()) + ABS {
                    bad.push(format!("{file} tile {t} channel {c}: {a} vs golden {b}"));
                }
            }
        }
    }
    bad
}

fn mismatches(
    got: &BTreeMap<String, ImageStats>,
    want: &BTreeMap<String, ImageStats>,
) -> Vec<String> {
    let mut bad = Vec::new();
    if got.keys().collect::<Vec<_>>() != want.keys().collect::<Vec<_>>() {
        bad.push(format!(
            "files differ: {:?} vs {:?}",
            got.keys(),
            want.keys()
        ));
    }
    for (file, w) in want {
        let Some(g) = got.get(file) else { continue };
        for (gc, wc) in g.channels.iter().zip(&w.channels) {
            for (what, a, b) in [
                ("min", gc.min, wc.min),
                ("max", gc.max, wc.max),
                ("avg", gc.avg, wc.avg),
                ("stddev", gc.stddev, wc.stddev),
            ] {
                if (a - b).abs() > REL * a.abs().max(b.abs()) + ABS {
                    bad.push(format!("{file} {} {what}: {a} vs golden {b}", gc.name));
                }
            }
            if (gc.nan, gc.inf, gc.finite) != (wc.nan, wc.inf, wc.finite) {
                bad.push(format!("{file} {}: counts differ", gc.name));
            }
        }
    }
    bad
}

#[test]
fn bakes_of_every_fixture_match_their_golden_statistics() {
    for name in ["sunrise.exr", "interior.exr", "studio.exr"] {
        let stem = name.trim_end_matches(".exr");
        let bad = mismatches(&fresh(name, |_| {}), &expected(stem));
        assert!(bad.is_empty(), "{name}:\n{}", bad.join("\n"));
    }
}

#[test]
fn a_scene_planned_bake_with_sheen_matches_its_golden_statistics() {
    let scene = iblbake::scene::load(&fixture("scenes").join("cloth.gltf")).unwrap();
    let plan = iblbake::plan::plan(&scene, iblbake::plan::Settings::default());
    let opts = plan.apply(&Options::default());
    let got = fresh_with("interior.exr", &opts, |_| {});
    assert!(got.contains_key("sheen_mip1.exr") && !got.contains_key("skybox_mip0.exr"));
    let bad = mismatches(&got, &expected("interior_cloth"));
    assert!(bad.is_empty(), "cloth plan:\n{}", bad.join("\n"));
}

#[test]
fn one_changed_value_breaks_the_golden_comparison() {
    // One value of one level written twice as large: what a broken writer could do.
    let got = fresh("studio.exr", |b| {
        let t = &mut b.specular.as_mut().unwrap().1[2].data[777];
        t[1] *= 2.0;
    });
    let bad = mismatches(&got, &expected("studio"));
    assert!(
        !bad.is_empty() && bad.iter().all(|m| m.contains("specular_mip2.exr")),
        "{bad:?}"
    );
}

#[test]
fn bakes_of_every_fixture_match_their_golden_tile_means() {
    for name in ["sunrise.exr", "interior.exr", "studio.exr"] {
        let stem = name.trim_end_matches(".exr");
        let got = fresh_regions(name, &Options::default(), |_| {});
        let bad = region_mismatches(&got, &expected_regions(stem));
        assert!(bad.is_empty(), "{name}:\n{}", bad.join("\n"));
    }
    let scene = iblbake::scene::load(&fixture("scenes").join("cloth.gltf")).unwrap();
    let opts =
        iblbake::plan::plan(&scene, iblbake::plan::Settings::default()).apply(&Options::default());
    let got = fresh_regions("interior.exr", &opts, |_| {});
    let bad = region_mismatches(&got, &expected_regions("interior_cloth"));
    assert!(bad.is_empty(), "cloth plan:\n{}", bad.join("\n"));
}

/// A change made to a bake before its files would be written.
type Tamper = fn(&mut bake::Baked);

/// Swaps faces `a` and `b` of a cube level in place.
fn swap_faces(c: &mut iblbake::cube::Cube, a: usize, b: usize) {
    let f = c.size * c.size;
    for i in 0..f {
        c.data.swap(a * f + i, b * f + i);
    }
}

/// Mirrors every face of a cube level left to right in place.
fn mirror(c: &mut iblbake::cube::Cube) {
    let n = c.size;
    for row in c.data.chunks_mut(n) {
        row.reverse();
    }
}

#[test]
fn a_swapped_face_or_a_mirrored_level_passes_the_statistics_but_fails_the_tile_means() {
    // Both keep every min, max, mean and deviation of the level: only where texels are shows.
    let cases: [(&str, &str, Tamper); 3] = [
        ("skybox +X and -Z swapped", "skybox_mip0.exr", |b| {
            swap_faces(&mut b.skybox.as_mut().unwrap()[0], 0, 5)
        }),
        ("specular level 2 mirrored", "specular_mip2.exr", |b| {
            mirror(&mut b.specular.as_mut().unwrap().1[2])
        }),
        ("irradiance +Y and -Y swapped", "irradiance.exr", |b| {
            swap_faces(b.irradiance.as_mut().unwrap(), 2, 3)
        }),
    ];
    for (what, file, tamper) in cases {
        let stats = mismatches(&fresh("sunrise.exr", tamper), &expected("sunrise"));
        assert!(
            stats.is_empty(),
            "{what}: the statistics should not see it, yet {stats:?}"
        );
        let regions = region_mismatches(
            &fresh_regions("sunrise.exr", &Options::default(), tamper),
            &expected_regions("sunrise"),
        );
        assert!(
            !regions.is_empty() && regions.iter().all(|m| m.contains(file)),
            "{what}: {regions:?}"
        );
    }
}
