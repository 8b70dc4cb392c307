//! Fresh bakes against the golden statistics OpenImageIO measured (`cargo xtask golden`
//! writes `fixtures/expected/*.json`), so a change that moves an output is seen even where
//! OpenImageIO is not installed.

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
