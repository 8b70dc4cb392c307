//! From products to files: encode each, stage it in a directory of its own beside the target,
//! and swap that directory in once the whole bake succeeded ([`crate::commit`]). A failed,
//! stopped or killed bake leaves an earlier one untouched.

use crate::bake::{self, Baked, Options};
use crate::brdf::Lobe;
pub use crate::commit::write_file;
use crate::commit::StagedDir as Staging;
use crate::cube::Cube;
use crate::encode::{self, ImageData, Precision};
use crate::error::{Error, Result};
use crate::input;
use crate::manifest::*;
use crate::products::lut::Lut;
use crate::profile::{Container, CubeFile, Profile};
use crate::{OutputFormat, Outputs};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn hash(bytes: &[u8]) -> String {
    blake3::hash(bytes).to_hex().to_string()
}

/// The share of `chain`'s energy above `max` per channel, over its whole energy (RGB summed,
/// solid-angle weighted, every level counted once).
pub fn clamped_energy_share(chain: &[Cube], max: [f32; 3]) -> f64 {
    let (mut lost, mut total) = (0.0, 0.0);
    for c in chain {
        lost += c.integrate(|t| (0..3).map(|i| (t[i] - max[i]).max(0.0) as f64).sum());
        total += c.integrate(|t| (0..3).map(|i| t[i].max(0.0) as f64).sum());
    }
    if total > 0.0 {
        lost / total
    } else {
        0.0
    }
}

/// One chain's files, encoded: each record with its bytes, and what the format clamped.
type EncodedCube = (Vec<(FileInfo, Vec<u8>)>, Clamped);

/// Lat-long views of a chain: (width, height, how many levels from level 0).
type LatlongViews = Option<(usize, usize, usize)>;

/// Encodes one cube chain of `product` as the profile's `target` asks.
fn encode_cube(
    product: &str,
    chain: &[Cube],
    opts: &Options,
    target: &CubeFile,
    latlong: LatlongViews,
) -> Result<EncodedCube> {
    let (format, precision) = (opts.format, opts.precision);
    let chain = if target.first_level_only {
        &chain[..1]
    } else {
        chain
    };
    let mut files = Vec::new();
    let mut clamped = Clamped {
        format_max: if target.container == Container::Env {
            [255.0; 3]
        } else {
            precision.max_rgb()
        },
        ..Clamped::default()
    };
    let levels = chain.len();
    if format.ktx2() {
        let profile = opts.profile;
        let oriented: Vec<Cube>;
        let written = if profile == Profile::Default {
            chain
        } else {
            oriented = chain
                .iter()
                .map(|c| c.reoriented(|s| profile.world_dir(s)))
                .collect();
            &oriented
        };
        let (bytes, c, container, fmt) = match target.container {
            Container::Ktx2 => {
                let (bytes, c) = encode::ktx2::encode_cube_chain(written, precision, opts.zstd)?;
                let mut fmt = encode::ktx2::format_name(Some(encode::ktx2::format(4, precision)));
                if let Some(z) = opts.zstd {
                    fmt.push_str(&format!(", zstd level {z}"));
                }
                (bytes, c, "ktx2", fmt)
            }
            Container::Ktx1 => {
                let (bytes, c) = encode::ktx1::encode_cube(
                    chain[0].size,
                    &encode::cube_levels_rgba(written),
                    precision,
                    &target
                        .key_values
                        .iter()
                        .map(|(k, v)| (*k, v.as_str()))
                        .collect::<Vec<_>>(),
                )?;
                let gl = encode::ktx1::gl_format(precision).expect("checked by the profile");
                (
                    bytes,
                    c,
                    "ktx1",
                    format!("glInternalFormat {:#06x}, glType {:#06x}", gl[3], gl[0]),
                )
            }
            Container::Env => env_bytes(written, target)?,
        };
        clamped.values += c;
        if c > 0 {
            clamped.energy_share = clamped_energy_share(chain, clamped.format_max);
        }
        files.push((
            FileInfo {
                path: target.name.clone(),
                container,
                format: fmt,
                levels: format!("0..{}", levels - 1),
                blake3: hash(&bytes),
            },
            bytes,
        ));
    }
    if format.exr() {
        for (k, level) in chain.iter().enumerate() {
            let stem = if levels == 1 {
                product.to_string()
            } else {
                format!("{product}_mip{k}")
            };
            let n = level.size;
            let images: Vec<(String, Vec<u8>, String)> = match opts.layout {
                crate::ExrLayout::Strip => {
                    let file = format!("{stem}.exr");
                    let bytes = encode::exr::encode_cube_level(level, Path::new(&file))?;
                    vec![(file, bytes, "RGB float32, faces stacked N x 6N".into())]
                }
                crate::ExrLayout::Cross => {
                    let file = format!("{stem}.exr");
                    let bytes = encode::exr::encode_cube_cross(level, Path::new(&file))?;
                    vec![(
                        file,
                        bytes,
                        format!(
                            "RGB float32, horizontal cross {} x {} (+Y over -X +Z +X -Z over -Y)",
                            4 * n,
                            3 * n
                        ),
                    )]
                }
                crate::ExrLayout::Faces => crate::input::faces::NAMES[0]
                    .iter()
                    .enumerate()
                    .map(|(f, face)| {
                        let file = format!("{stem}_{face}.exr");
                        let bytes = encode::exr::encode_cube_face(level, f, Path::new(&file))?;
                        Ok((file, bytes, format!("RGB float32, face {face} {n} x {n}")))
                    })
                    .collect::<Result<_>>()?,
                crate::ExrLayout::Latlong => {
                    let file = format!("{stem}.exr");
                    // The energy-exact area resample (the one cube inputs are read with).
                    let ll = crate::input::layout::cube_to_latlong(level);
                    let bytes =
                        encode::exr::encode_rgb(ll.width, ll.height, &ll.pixels, Path::new(&file))?;
                    vec![(
                        file,
                        bytes,
                        format!(
                            "RGB float32, lat-long {} x {} (area-weighted, energy-exact)",
                            ll.width, ll.height
                        ),
                    )]
                }
            };
            for (file, bytes, what) in images {
                files.push((
                    FileInfo {
                        path: file.clone(),
                        container: "exr",
                        format: what,
                        levels: k.to_string(),
                        blake3: hash(&bytes),
                    },
                    bytes,
                ));
            }
            if let Some((w, h, _)) = latlong.filter(|l| k < l.2) {
                let file = format!("{product}_mip{k}_latlong.exr");
                let bytes = encode::exr::encode_latlong(level, w, h, Path::new(&file))?;
                files.push((
                    FileInfo {
                        path: file.clone(),
                        container: "exr",
                        format: format!("RGB float32, lat-long view {w} x {h}"),
                        levels: k.to_string(),
                        blake3: hash(&bytes),
                    },
                    bytes,
                ));
            }
        }
    }
    Ok((files, clamped))
}

/// A Babylon `.env` of `chain` (already in the engine's frame) with the target's polynomial.
#[cfg(feature = "ldr")]
fn env_bytes(chain: &[Cube], target: &CubeFile) -> Result<(Vec<u8>, u64, &'static str, String)> {
    let poly = target.polynomial.unwrap_or([[0.0; 3]; 9]);
    let scale = crate::profile::babylon::LOD_GENERATION_SCALE;
    let (bytes, c) = encode::env::encode(chain, &poly, scale)?;
    Ok((
        bytes,
        c,
        "env",
        format!("Babylon .env v2: RGBD PNG faces, lodGenerationScale {scale}"),
    ))
}

#[cfg(not(feature = "ldr"))]
fn env_bytes(_: &[Cube], _: &CubeFile) -> Result<(Vec<u8>, u64, &'static str, String)> {
    Err(Error::Option(
        "a .env has PNG faces, which needs the `ldr` feature".into(),
    ))
}

/// Encodes a LUT as KTX2 bytes: `R16G16`/`R32G32` float, or RGBA (A = 1) with the sheen
/// channel in B.
pub fn lut_ktx2(lut: &Lut, precision: Precision) -> Result<(Vec<u8>, u64)> {
    let (flat, channels): (Vec<f32>, usize) = match &lut.sheen {
        None => (lut.data.iter().flat_map(|t| [t[0], t[1]]).collect(), 2),
        Some(e) => (
            lut.data
                .iter()
                .zip(e)
                .flat_map(|(t, e)| [t[0], t[1], *e, 1.0])
                .collect(),
            4,
        ),
    };
    encode::ktx2::encode(
        &ImageData {
            width: lut.width,
            height: lut.height,
            faces: 1,
            channels,
            levels: &[flat],
        },
        precision.for_two_channels(),
        None,
    )
}

fn stage_lut(
    st: &mut Staging,
    lut: &Lut,
    format: OutputFormat,
    precision: Precision,
) -> Result<(Vec<FileInfo>, u64)> {
    let mut files = Vec::new();
    let mut clamped = 0;
    if format.ktx2() {
        let (bytes, c) = lut_ktx2(lut, precision)?;
        clamped += c;
        files.push(FileInfo {
            path: "brdf_lut.ktx2".into(),
            container: "ktx2",
            format: format!(
                "{:?}",
                encode::ktx2::format(
                    if lut.sheen.is_some() { 4 } else { 2 },
                    precision.for_two_channels()
                )
            ),
            levels: "0".into(),
            blake3: hash(&bytes),
        });
        st.add("brdf_lut.ktx2", &bytes)?;
    }
    if format.exr() {
        let name = Path::new("brdf_lut.exr");
        let (bytes, what) = match &lut.sheen {
            None => (
                encode::exr::encode_rg(lut.width, lut.height, &lut.data, name)?,
                "RG float32",
            ),
            Some(e) => {
                let px: Vec<[f32; 3]> = lut
                    .data
                    .iter()
                    .zip(e)
                    .map(|(t, e)| [t[0], t[1], *e])
                    .collect();
                (
                    encode::exr::encode_rgb(lut.width, lut.height, &px, name)?,
                    "RGB float32 (B: charlie sheen albedo)",
                )
            }
        };
        files.push(FileInfo {
            path: "brdf_lut.exr".into(),
            container: "exr",
            format: what.into(),
            levels: "0".into(),
            blake3: hash(&bytes),
        });
        st.add("brdf_lut.exr", &bytes)?;
    }
    Ok((files, clamped))
}

/// Loads `input`, bakes it with `opts` and writes every product and bake.json into `out_dir`,
/// unless (without `force`) `out_dir` already holds this very bake.
pub fn run(input_path: &Path, out_dir: &Path, opts: &Options, force: bool) -> Result<Outputs> {
    opts.validate()?;
    let input_hash = input::hash_input(input_path)?;
    let key = crate::cache::key(&input_hash, opts);
    if !force {
        if let Some((files, m)) = crate::cache::lookup(out_dir, &key) {
            return Ok(cached_outputs(files, &m));
        }
    }
    // The LUT needs no environment: it is made while the input is read and decoded.
    let (loaded, baked) = bake::with_threads(opts.threads, || {
        let (loaded, lut) = rayon::join(
            || input::load_hashed(input_path, opts.nonfinite, opts.input_layout, input_hash),
            || bake::lut_product(opts),
        );
        let loaded = loaded?;
        crate::interrupt::check()?;
        let baked = bake::bake_in_pool(&loaded.env, loaded.cube.as_ref(), opts, Some(lut))?;
        Ok((loaded, baked))
    })
    .map_err(|e| match e {
        Error::NoSun { reason, .. } => Error::NoSun {
            path: input_path.to_path_buf(),
            reason,
        },
        e => e,
    })?;
    let mut loaded = loaded;
    if loaded.cube.is_some() {
        loaded.report.layout += if baked.skybox_from_cube {
            "; the skybox resampled from the cube's own texels (exact overlaps)"
        } else {
            "; the skybox from the lat-long (the bake turned it by other than whole quarter turns, or removed its sun)"
        };
    }
    write(input_path, &loaded, &baked, out_dir, opts, key)
}

pub(crate) fn cached_outputs(files: Vec<PathBuf>, m: &serde_json::Value) -> Outputs {
    let p = &m["products"];
    let sh9 = sh9_irradiance(m).map(|c| c.map(|row| row.map(|v| v as f32)));
    let specular_levels = p["specular"]["levels"]
        .as_array()
        .map(|ls| {
            ls.iter()
                .map(|l| {
                    (
                        l["size"].as_u64().unwrap_or(0) as usize,
                        l["roughness"].as_f64().unwrap_or(0.0) as f32,
                    )
                })
                .collect()
        })
        .unwrap_or_default();
    Outputs {
        files,
        sh9,
        specular_levels,
        manifest: None,
        cached: true,
    }
}

/// Writes a finished bake into `out_dir` (atomically, bake.json last).
pub fn write(
    input_path: &Path,
    loaded: &input::Loaded,
    baked: &Baked,
    out_dir: &Path,
    opts: &Options,
    cache_key: String,
) -> Result<Outputs> {
    let encode_start = std::time::Instant::now();
    let mut st = Staging::new(out_dir)?.protect(&input::input_files(input_path));
    let views =
        (opts.latlong && opts.format.exr()).then_some((loaded.env.width, loaded.env.height));
    let mut products = ProductsInfo::default();
    let mut clamped = 0;
    let name = opts
        .profile
        .base_name(opts.name.as_deref(), input_path, out_dir);
    let sh = baked.sh9.as_ref();
    // The cube chains are most of the bytes: encoded in parallel, staged in this order.
    let cube_chains: Vec<(&str, &[Cube], LatlongViews)> = [
        baked
            .skybox
            .as_deref()
            .map(|c| ("skybox", c, views.map(|(w, h)| (w, h, 1)))),
        baked
            .specular
            .as_ref()
            .map(|(_, c)| ("specular", &c[..], views.map(|(w, h)| (w, h, usize::MAX)))),
        baked
            .sheen
            .as_ref()
            .map(|(_, c, _)| ("sheen", &c[..], views.map(|(w, h)| (w, h, usize::MAX)))),
        baked
            .irradiance
            .as_ref()
            .map(|c| ("irradiance", std::slice::from_ref(c), None)),
    ]
    .into_iter()
    .flatten()
    .collect();
    let encoded: Vec<(CubeFile, Result<EncodedCube>)> = cube_chains
        .par_iter()
        .map(|&(product, chain, latlong)| {
            let target = opts
                .profile
                .cube_file(product, &name, (opts.precision, opts.zstd), sh);
            let e = encode_cube(product, chain, opts, &target, latlong);
            (target, e)
        })
        .collect();
    // The first failure in this order is the one reported.
    let encoded = encoded
        .into_iter()
        .map(|(t, e)| e.map(|e| (t, e)))
        .collect::<Result<Vec<_>>>()?;
    let mut infos = BTreeMap::new();
    let mut staged = Vec::new();
    for (&(product, chain, _), (target, (files, c))) in cube_chains.iter().zip(&encoded) {
        clamped += c.values;
        staged.extend(files.iter().map(|(f, b)| (f.path.as_str(), &b[..])));
        let info = CubeInfo {
            face_size: chain[0].size,
            level_count: if target.first_level_only {
                1
            } else {
                chain.len()
            },
            files: files.iter().map(|(f, _)| f.clone()).collect(),
            clamped: *c,
        };
        infos.insert(product, info);
    }
    st.add_all(&staged)?;
    let mut cube = |product: &str| infos.remove(product).expect("encoded above");

    if baked.skybox.is_some() {
        products.skybox = Some(cube("skybox"));
    }
    let method = |lobe: &str| {
        if opts.quality == crate::Quality::Reference {
            "filtered levels: brute-force quadrature over every source pixel (reference); others: the skybox".to_string()
        } else {
            format!(
                "filtered levels: {} importance sampling ({:?}, {lobe}) of the environment without its bright set{}, plus the bright set integrated exactly at every texel; others: the skybox",
                if opts.filtered { "filtered" } else { "plain" },
                opts.sequence,
                if lobe == "GGX" && opts.method().uses_node_grids() {
                    " at the nodes of each level's node_grid, interpolated to its texels"
                } else {
                    " at every texel"
                }
            )
        }
    };
    let chains = [
        (
            "specular",
            Lobe::Ggx,
            baked
                .specular
                .as_ref()
                .map(|(p, c)| (p, c, &baked.specular_reports)),
        ),
        (
            "sheen",
            Lobe::Charlie,
            baked.sheen.as_ref().map(|(p, c, r)| (p, c, r)),
        ),
    ];
    for (product, lobe, chain) in chains {
        let Some((plan, _, reports)) = chain else {
            continue;
        };
        let info = SpecularInfo {
            error_target: opts.error_target(lobe),
            cube: cube(product),
            levels: plan
                .iter()
                .enumerate()
                .map(|(k, l)| LevelInfo {
                    level: k,
                    size: l.size,
                    roughness: l.roughness,
                    alpha: match lobe {
                        Lobe::Ggx => l.roughness * l.roughness,
                        Lobe::Charlie => crate::brdf::charlie_alpha(l.roughness as f64) as f32,
                    },
                    samples: l.samples,
                    node_grid: reports.get(k).map_or(0, |r| r.grid),
                    estimated_rel_rmse: reports.get(k).map_or(0.0, |r| r.estimated_rel_rmse),
                    filtered: opts.filters_level(lobe, k),
                })
                .collect(),
            method: method(match lobe {
                Lobe::Ggx => "GGX",
                Lobe::Charlie => "Charlie",
            }),
        };
        match lobe {
            Lobe::Ggx => products.specular = Some(info),
            Lobe::Charlie => products.sheen = Some(info),
        }
    }
    if baked.irradiance.is_some() {
        products.irradiance = Some(cube("irradiance"));
    }
    if let Some(sh) = &baked.sh9 {
        let code = encode::code::sh9_rust(sh, baked.sun.as_ref()).into_bytes();
        st.add("sh9.rs", &code)?;
        products.sh9 = Some(Sh9Info {
            sh: sh.clone(),
            method: "exact projection of every source pixel (piecewise-constant cells), f64",
            files: vec![FileInfo {
                path: "sh9.rs".into(),
                container: "rust",
                format: "Rust constants SH9_RADIANCE, SH9_IRRADIANCE, SH9_IRRADIANCE_WINDOWED"
                    .into(),
                levels: "-".into(),
                blake3: hash(&code),
            }],
        });
    }
    let mut sun_files = Vec::new();
    if let Some(sun) = &baked.sun {
        let code = encode::code::sun(sun, encode::code::Language::C).into_bytes();
        st.add("sun.h", &code)?;
        sun_files.push(FileInfo {
            path: "sun.h".into(),
            container: "c",
            format:
                "C constants sun_direction, sun_angular_radius, sun_irradiance, sun_mean_radiance"
                    .into(),
            levels: "-".into(),
            blake3: hash(&code),
        });
    }
    if let Some(lut) = &baked.lut {
        let (files, c) = stage_lut(&mut st, lut, opts.format, opts.precision)?;
        clamped += c;
        products.brdf_lut = Some(LutInfo {
            width: lut.width,
            height: lut.height,
            samples: opts.lut_samples,
            method: match (opts.quality, opts.lut_samples) {
                (crate::Quality::Reference, _) => {
                    "reference: tensor quadrature in half-vector space (iblbake::reference)"
                }
                (_, None) => crate::products::lut::QUADRATURE_METHOD,
                (_, Some(_)) => "Hammersley samples of GGX visible normals",
            },
            geometry_term: opts.geometry.name(),
            channels: if lut.sheen.is_some() {
                vec!["A", "B", "charlie-sheen-albedo", "1 (unused)"]
            } else {
                vec!["A", "B"]
            },
            files,
        });
    }

    let env = &loaded.env;
    let (min, max) = env.range();
    let mut profile_files = Vec::new();
    for f in opts.profile.extra_files(baked.sh9.as_ref()) {
        st.add(&f.name, &f.bytes)?;
        profile_files.push(FileInfo {
            path: f.name,
            container: "text",
            format: f.format.into(),
            levels: "-".into(),
            blake3: hash(&f.bytes),
        });
    }
    let mut timings = baked.timings.clone();
    timings.encode_ms = encode_start.elapsed().as_secs_f64() * 1e3;
    let manifest = Manifest {
        tool: Tool::default(),
        cache_key,
        conventions: Conventions::of(opts, baked.rotate_deg),
        input: Some(InputInfo {
            path: input_path.display().to_string(),
            width: env.width,
            height: env.height,
            blake3: loaded.blake3.clone(),
            min,
            max,
            mean: env.mean(),
            report: loaded.report.clone(),
            bright: baked.bright.as_ref().map(|b| BrightInfo {
                factor: opts.bright_factor,
                mean_luminance: b.mean_luminance,
                threshold: b.threshold,
                count: b.pixels.len(),
            }),
        }),
        options: opts.clone(),
        sun: (baked.sun.is_some() || baked.sun_not_found.is_some()).then(|| SunInfo {
            sun: baked.sun.clone(),
            not_found: baked.sun_not_found.clone(),
            engine_direction: baked
                .sun
                .as_ref()
                .map(|s| opts.profile.engine_dir(s.dir()).to_array()),
            files: sun_files,
        }),
        products,
        profile_files,
        overflow_clamped: clamped,
        timings_ms: timings,
    };
    let json = serde_json::to_vec_pretty(&manifest).map_err(|e| Error::Encode {
        path: out_dir.join("bake.json"),
        reason: e.to_string(),
    })?;
    st.add("bake.json", &json)?;
    let files = st.commit()?;
    Ok(Outputs {
        files,
        sh9: baked
            .sh9
            .as_ref()
            .map(|s| s.irradiance.map(|c| c.map(|v| v as f32))),
        specular_levels: baked
            .specular
            .as_ref()
            .map(|(p, _)| p.iter().map(|l| (l.size, l.roughness)).collect())
            .unwrap_or_default(),
        manifest: Some(manifest),
        cached: false,
    })
}
