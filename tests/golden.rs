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

/// A golden file of `fixtures/expected/`, parsed.
fn read_expected<T: serde::de::DeserializeOwned>(file: &str) -> T {
    let path = fixture("expected").join(file);
    serde_json::from_slice(
        &std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display())),
    )
    .unwrap()
}

fn expected(stem: &str) -> BTreeMap<String, ImageStats> {
    read_expected(&format!("{stem}.json"))
}

fn expected_regions(stem: &str) -> BTreeMap<String, Vec<Vec<f64>>> {
    read_expected(&format!("{stem}.regions.json"))
}

/// One EXR a bake writes, laid out as the writer lays it: `width x height` pixels of
/// interleaved `channels` (a cube level is `N x 6N`, faces stacked).
struct Image {
    width: usize,
    height: usize,
    channels: &'static [&'static str],
    values: Vec<f32>,
}

/// Every EXR a bake of fixture `name` with `opts` writes, made from the in-memory products
/// after `tamper` (which a broken writer would be).
fn images(
    name: &str,
    opts: &Options,
    tamper: impl Fn(&mut bake::Baked),
) -> BTreeMap<String, Image> {
    let env = input::load(&fixture(name), Default::default()).unwrap().env;
    let mut b = bake::bake(&env, opts).unwrap();
    tamper(&mut b);
    let mut out = BTreeMap::new();
    let mut add = |file: String, c: &iblbake::cube::Cube| {
        let image = Image {
            width: c.size,
            height: 6 * c.size,
            channels: &["R", "G", "B"],
            values: c.data.iter().flatten().copied().collect(),
        };
        out.insert(file, image);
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
        let (values, channels): (Vec<f32>, &[&str]) = match &lut.sheen {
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
        let image = Image {
            width: lut.width,
            height: lut.height,
            channels,
            values,
        };
        out.insert("brdf_lut.exr".into(), image);
    }
    out
}

/// The statistics of each image, as OpenImageIO measures them.
fn stats(images: &BTreeMap<String, Image>) -> BTreeMap<String, ImageStats> {
    images
        .iter()
        .map(|(file, i)| {
            let s = of_values(file, i.width, i.height, i.channels, &i.values);
            (file.clone(), s)
        })
        .collect()
}

/// Statistics of every EXR a default bake of `name` writes, after `tamper`.
fn fresh(name: &str, tamper: impl Fn(&mut bake::Baked)) -> BTreeMap<String, ImageStats> {
    fresh_with(name, &Options::default(), tamper)
}

/// [`fresh`] with `opts`: the products baked are whatever `opts` asks for.
fn fresh_with(
    name: &str,
    opts: &Options,
    tamper: impl Fn(&mut bake::Baked),
) -> BTreeMap<String, ImageStats> {
    stats(&images(name, opts, tamper))
}

/// Tiles per side of a face (or of the LUT) in the region means.
const TILES: usize = 4;

/// Means per channel of each image cut into tiles (row-major): `T x 6T` for a cube level, so
/// that each face holds `T x T` of them (`T = min(4, N)`), `4 x 4` for the LUT.
fn regions(images: &BTreeMap<String, Image>) -> BTreeMap<String, Vec<Vec<f64>>> {
    let tile_means = |i: &Image| {
        let (w, h, nc) = (i.width, i.height, i.channels.len());
        let (tx, ty) = if h == 6 * w {
            (TILES.min(w), 6 * TILES.min(w))
        } else {
            (TILES, TILES)
        };
        let mut out = Vec::new();
        for j in 0..ty {
            for t in 0..tx {
                let (x0, x1) = (t * w / tx, (t + 1) * w / tx);
                let (y0, y1) = (j * h / ty, (j + 1) * h / ty);
                let n = ((x1 - x0) * (y1 - y0)) as f64;
                let mean = |c: usize| {
                    let mut s = 0.0;
                    for y in y0..y1 {
                        for x in x0..x1 {
                            s += i.values[(y * w + x) * nc + c] as f64;
                        }
                    }
                    s / n
                };
                out.push((0..nc).map(mean).collect());
            }
        }
        out
    };
    images
        .iter()
        .map(|(file, i)| (file.clone(), tile_means(i)))
        .collect()
}

/// Tile means of every EXR a bake of `name` with `opts` writes, after `tamper`.
fn fresh_regions(
    name: &str,
    opts: &Options,
    tamper: impl Fn(&mut bake::Baked),
) -> BTreeMap<String, Vec<Vec<f64>>> {
    regions(&images(name, opts, tamper))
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
        let tampered = images("sunrise.exr", &Options::default(), tamper);
        let by_stats = mismatches(&stats(&tampered), &expected("sunrise"));
        assert!(
            by_stats.is_empty(),
            "{what}: the statistics should not see it, yet {by_stats:?}"
        );
        let by_tiles = region_mismatches(&regions(&tampered), &expected_regions("sunrise"));
        assert!(
            !by_tiles.is_empty() && by_tiles.iter().all(|m| m.contains(file)),
            "{what}: {by_tiles:?}"
        );
    }
}
