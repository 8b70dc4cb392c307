//! Each plan rule: the plan changes when, and only when, the material feature is present.

use iblbake::plan::{self, Plan, Settings};
use iblbake::{scene, Products};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/scenes")
        .join(name)
}

/// Plans a glTF document holding `materials` (a file without meshes: every material counts).
fn plan_of(materials: Value, background: bool) -> Plan {
    let doc = json!({"asset": {"version": "2.0"}, "materials": materials});
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scene.gltf");
    std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
    let s = scene::load(&path).unwrap();
    plan::plan(
        &s,
        Settings {
            background,
            ..Settings::default()
        },
    )
}

fn material(metallic: f64, roughness: f64, extensions: Value) -> Value {
    json!({
        "pbrMetallicRoughness": {"metallicFactor": metallic, "roughnessFactor": roughness},
        "extensions": extensions
    })
}

fn products(p: &Plan) -> Products {
    p.product_set()
}

/// The plan's bake decisions, without the explanatory text.
fn decisions(
    p: &Plan,
) -> (
    Vec<&'static str>,
    Option<plan::ChainPlan>,
    Option<plan::ChainPlan>,
    bool,
    Vec<&'static str>,
) {
    (
        p.products.clone(),
        p.specular.clone(),
        p.sheen.clone(),
        p.specular_from_irradiance,
        p.lut_channels.clone(),
    )
}

#[test]
fn unlit_materials_need_nothing_and_their_lit_twin_needs_lighting() {
    let unlit = plan_of(
        json!([material(0.0, 0.5, json!({"KHR_materials_unlit": {}}))]),
        false,
    );
    assert!(unlit.products.is_empty(), "{:?}", unlit.products);
    let lit = plan_of(json!([material(0.0, 0.5, json!({}))]), false);
    assert!(products(&lit).contains(Products::SPECULAR | Products::IRRADIANCE | Products::BRDF_LUT));
}

#[test]
fn background_flag_adds_the_skybox_and_nothing_else() {
    let m = json!([material(1.0, 0.5, json!({}))]);
    let (a, b) = (plan_of(m.clone(), false), plan_of(m, true));
    assert!(!products(&a).contains(Products::SKYBOX));
    assert!(products(&b).contains(Products::SKYBOX));
    assert_eq!(products(&b).without(Products::SKYBOX), products(&a));
    assert_eq!(b.skybox_size, Some(256));
    // An unlit scene seen as a background still needs its skybox.
    let bg = plan_of(
        json!([material(0.0, 0.5, json!({"KHR_materials_unlit": {}}))]),
        true,
    );
    assert_eq!(products(&bg), Products::SKYBOX);
}

#[test]
fn roughness_range_sets_the_chain_size_and_the_filtered_levels() {
    let mirror = plan_of(json!([material(1.0, 0.0, json!({}))]), false);
    let s = mirror.specular.unwrap();
    assert_eq!(
        (s.size, s.filtered[0]),
        (256, 0),
        "a mirror needs level 0 at display size"
    );
    let rough = plan_of(json!([material(1.0, 0.6, json!({}))]), false);
    let r = rough.specular.unwrap();
    assert!(r.size < 256, "r = 0.6 needs no 256-px level 0: {r:?}");
    // Only the levels a lookup in [0.6, 0.6] reads are filtered, and they bracket 0.6.
    let (lo, hi) = (
        r.level_roughness[r.filtered[0]],
        r.level_roughness[r.filtered[1]],
    );
    assert!(
        lo <= 0.6 && hi >= 0.6 && r.filtered[1] - r.filtered[0] <= 1,
        "{r:?}"
    );
    assert!(r.resolution >= r.resolution_bound);
    // The rule itself: one size smaller would not resolve the sharpest filtered lobe.
    let smaller = plan::shape_at(
        iblbake::brdf::Lobe::Ggx,
        iblbake::scene::Span::at(0.6),
        r.size / 2,
        256,
        r.resolution_bound,
    );
    assert!(smaller.resolution < r.resolution_bound, "{smaller:?}");
}

#[test]
fn rougher_materials_never_need_a_larger_chain() {
    let mut last = usize::MAX;
    for r in [0.0, 0.1, 0.3, 0.5, 0.7, 0.9] {
        let p = plan_of(json!([material(1.0, r, json!({}))]), false);
        let size = p.specular.unwrap().size;
        assert!(size <= last, "r {r}: {size} > {last}");
        last = size;
    }
}

#[test]
fn textured_roughness_spans_the_green_channel_of_the_texture() {
    let external = scene::load(&fixture("textured.gltf")).unwrap();
    let m = &external.materials[0];
    // The fixture's green channel runs over 102..=230 of 255.
    assert!(
        (m.roughness.span.min - 102.0 / 255.0).abs() < 1e-6,
        "{:?}",
        m.roughness
    );
    assert!(
        (m.roughness.span.max - 230.0 / 255.0).abs() < 1e-6,
        "{:?}",
        m.roughness
    );
    // Blue is metalness: 0 and 255 in the fixture.
    assert_eq!((m.metallic.span.min, m.metallic.span.max), (0.0, 1.0));
    let p = plan::plan(&external, Settings::default());
    assert_eq!(
        p.specular.as_ref().unwrap().roughness,
        [m.roughness.span.min, m.roughness.span.max]
    );
    // Without the texture the factor alone (1.0) is the range: a different plan.
    let untextured = plan_of(json!([material(1.0, 1.0, json!({}))]), false);
    assert_ne!(
        untextured.specular.unwrap().roughness,
        p.specular.unwrap().roughness
    );
}

#[test]
fn embedded_glb_texture_reads_like_the_external_file_and_unused_materials_are_ignored() {
    let glb = scene::load(&fixture("textured.glb")).unwrap();
    // The GLB holds an unused mirror (material 0); only material 1 is on a mesh.
    assert_eq!(glb.materials.len(), 1);
    assert_eq!(glb.materials[0].index, Some(1));
    let gltf = scene::load(&fixture("textured.gltf")).unwrap();
    assert_eq!(
        glb.materials[0].roughness.span,
        gltf.materials[0].roughness.span
    );
    let (a, b) = (
        plan::plan(&glb, Settings::default()),
        plan::plan(&gltf, Settings::default()),
    );
    assert_eq!(decisions(&a), decisions(&b));
}

#[test]
fn a_primitive_without_material_brings_in_the_default_material() {
    let doc = json!({
        "asset": {"version": "2.0"},
        "materials": [material(0.0, 0.9, json!({"KHR_materials_unlit": {}}))],
        "meshes": [{"primitives": [{"attributes": {}, "material": 0}, {"attributes": {}}]}]
    });
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.gltf");
    std::fs::write(&path, doc.to_string()).unwrap();
    let s = scene::load(&path).unwrap();
    assert_eq!(s.materials.len(), 2);
    let p = plan::plan(&s, Settings::default());
    // glTF's default material: metallic 1, roughness 1 -> a GGX chain at r = 1, no diffuse.
    assert_eq!(p.specular.as_ref().unwrap().roughness, [1.0, 1.0]);
    assert!(!products(&p).contains(Products::IRRADIANCE));
}

#[test]
fn clearcoat_roughness_joins_the_specular_range_only_when_the_coat_is_there() {
    let base = plan_of(json!([material(0.0, 0.6, json!({}))]), false);
    let coat = json!({"KHR_materials_clearcoat": {"clearcoatFactor": 1.0, "clearcoatRoughnessFactor": 0.05}});
    let coated = plan_of(json!([material(0.0, 0.6, coat)]), false);
    assert_eq!(coated.specular.as_ref().unwrap().roughness, [0.05, 0.6]);
    assert!(coated.specular.as_ref().unwrap().size > base.specular.as_ref().unwrap().size);
    let zero = json!({"KHR_materials_clearcoat": {"clearcoatFactor": 0.0, "clearcoatRoughnessFactor": 0.05}});
    assert_eq!(
        decisions(&plan_of(json!([material(0.0, 0.6, zero)]), false)),
        decisions(&base)
    );
}

#[test]
fn sheen_adds_the_charlie_chain_and_the_lut_channel_only_when_present() {
    let base = plan_of(json!([material(0.0, 0.8, json!({}))]), false);
    assert!(base.sheen.is_none() && base.lut_channels.len() == 2);
    let cloth = json!({"KHR_materials_sheen": {"sheenColorFactor": [0.9, 0.6, 0.8], "sheenRoughnessFactor": 0.5}});
    let p = plan_of(json!([material(0.0, 0.8, cloth)]), false);
    assert!(products(&p).contains(Products::SHEEN));
    assert_eq!(p.sheen.as_ref().unwrap().roughness, [0.5, 0.5]);
    assert_eq!(p.lut_channels.len(), 3);
    assert_eq!(
        p.specular, base.specular,
        "sheen leaves the GGX chain alone"
    );
    // A black sheen colour disables the layer (KHR_materials_sheen): no change.
    let black = json!({"KHR_materials_sheen": {"sheenColorFactor": [0.0, 0.0, 0.0], "sheenRoughnessFactor": 0.5}});
    assert_eq!(
        decisions(&plan_of(json!([material(0.0, 0.8, black)]), false)),
        decisions(&base)
    );
}

#[test]
fn transmission_adds_the_refraction_levels_scaled_by_ior() {
    let base = plan_of(json!([material(0.0, 0.6, json!({}))]), false);
    let glass = |ior: f64| {
        plan_of(
            json!([material(
                0.0,
                0.6,
                json!({
                    "KHR_materials_transmission": {"transmissionFactor": 1.0},
                    "KHR_materials_ior": {"ior": ior}
                })
            )]),
            false,
        )
    };
    // ior 1.25: refraction at r * clamp(2 * 1.25 - 2, 0, 1) = 0.3.
    let g = glass(1.25);
    assert!((g.specular.as_ref().unwrap().roughness[0] - 0.3).abs() < 1e-6);
    // Fully transmissive: no diffuse lobe left, so no irradiance.
    assert!(!products(&g).contains(Products::IRRADIANCE));
    assert!(products(&base).contains(Products::IRRADIANCE));
    // ior 1.5 refracts at the material roughness: the range is the base one.
    assert_eq!(
        glass(1.5).specular.unwrap().roughness,
        base.specular.unwrap().roughness
    );
}

#[test]
fn volume_anisotropy_iridescence_specular_and_ior_alone_change_nothing() {
    let base = plan_of(json!([material(0.5, 0.4, json!({}))]), false);
    for ext in [
        json!({"KHR_materials_volume": {"thicknessFactor": 0.1}}),
        json!({"KHR_materials_anisotropy": {"anisotropyStrength": 0.8}}),
        json!({"KHR_materials_iridescence": {"iridescenceFactor": 1.0}}),
        json!({"KHR_materials_specular": {"specularFactor": 0.5, "specularColorFactor": [1.0, 0.8, 0.8]}}),
        json!({"KHR_materials_ior": {"ior": 1.7}}),
        json!({"KHR_materials_dispersion": {"dispersion": 0.5}}),
        json!({"KHR_materials_emissive_strength": {"emissiveStrength": 5.0}}),
    ] {
        let p = plan_of(json!([material(0.5, 0.4, ext.clone())]), false);
        assert_eq!(decisions(&p), decisions(&base), "{ext}");
        assert!(
            p.notes.len() > base.notes.len(),
            "{ext}: the plan says why nothing changed"
        );
        assert!(p.warnings.is_empty(), "{ext}: {:?}", p.warnings);
    }
}

#[test]
fn zero_specular_dielectrics_drop_the_ggx_chain_and_the_lut() {
    let no_spec = json!({"KHR_materials_specular": {"specularFactor": 0.0}});
    let p = plan_of(json!([material(0.0, 0.3, no_spec.clone())]), false);
    assert_eq!(products(&p), Products::IRRADIANCE | Products::SH9);
    // A metal keeps its lobe whatever KHR_materials_specular says.
    let metal = plan_of(json!([material(1.0, 0.3, no_spec)]), false);
    assert!(products(&metal).contains(Products::SPECULAR | Products::BRDF_LUT));
}

#[test]
fn fully_rough_dielectrics_read_specular_from_irradiance_above_the_stated_threshold() {
    let t = plan::diffuse_only_roughness();
    // The threshold is where the GGX kernel comes within 5 % (total variation) of the cosine lobe.
    assert!(plan::ggx_cosine_distance(t) <= plan::DIFFUSE_ONLY_TV);
    assert!(plan::ggx_cosine_distance(t - 0.01) > plan::DIFFUSE_ONLY_TV);
    // At r = 1 the two lobes are one (up to the f32 kernel's rounding).
    assert!(plan::ggx_cosine_distance(1.0) < 1e-4);
    let matte = plan_of(json!([material(0.0, t + 0.01, json!({}))]), false);
    assert!(matte.specular_from_irradiance && matte.specular.is_none());
    assert_eq!(
        products(&matte),
        Products::IRRADIANCE | Products::SH9 | Products::BRDF_LUT
    );
    let glossier = plan_of(json!([material(0.0, t - 0.05, json!({}))]), false);
    assert!(!glossier.specular_from_irradiance && glossier.specular.is_some());
    let metal = plan_of(json!([material(1.0, t + 0.01, json!({}))]), false);
    assert!(!metal.specular_from_irradiance && metal.specular.is_some());
}

#[test]
fn bad_scenes_get_one_line_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, &[u8], &str); 5] = [
        ("junk.gltf", b"not json", "not a glTF 2.0 document"),
        ("noasset.gltf", b"{\"materials\": []}", "no \"asset\""),
        ("v1.glb", b"glTF\x01\x00\x00\x00\x0c\x00\x00\x00", "GLB version 1"),
        ("short.glb", b"glTF\x02\x00\x00\x00\x40\x00\x00\x00\x10\x00\x00\x00JSON{}", "runs past the end"),
        (
            "badtex.gltf",
            b"{\"asset\":{\"version\":\"2.0\"},\"materials\":[{\"pbrMetallicRoughness\":{\"metallicRoughnessTexture\":{\"index\":4}}}]}",
            "texture 4",
        ),
    ];
    for (name, bytes, want) in cases {
        let path = dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        let e = scene::load(&path).unwrap_err().to_string();
        assert!(
            e.contains(name) && e.contains(want) && !e.contains('\n'),
            "{name}: {e}"
        );
    }
}

#[test]
fn an_undecodable_texture_is_taken_as_the_full_range_with_a_warning() {
    let doc = json!({
        "asset": {"version": "2.0"},
        "materials": [{"pbrMetallicRoughness": {"metallicRoughnessTexture": {"index": 0}}}],
        "textures": [{"source": 0}],
        "images": [{"uri": "missing.png"}]
    });
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.gltf");
    std::fs::write(&path, doc.to_string()).unwrap();
    let s = scene::load(&path).unwrap();
    assert_eq!(
        (
            s.materials[0].roughness.span.min,
            s.materials[0].roughness.span.max
        ),
        (0.0, 1.0)
    );
    assert!(
        s.warnings.iter().any(|w| w.contains("missing.png")),
        "{:?}",
        s.warnings
    );
}

#[test]
fn diffuse_transmission_on_a_metal_brings_in_irradiance() {
    let metal = plan_of(json!([material(1.0, 0.4, json!({}))]), false);
    assert!(!products(&metal).contains(Products::IRRADIANCE));
    let leaf = plan_of(
        json!([material(
            0.99,
            0.4,
            json!({"KHR_materials_diffuse_transmission": {"diffuseTransmissionFactor": 0.5}})
        )]),
        false,
    );
    assert!(products(&leaf).contains(Products::IRRADIANCE));
    assert!(leaf
        .reasons
        .iter()
        .any(|r| r.property == "KHR_materials_diffuse_transmission"));
}

#[test]
fn an_unknown_material_extension_is_a_warning_not_a_change() {
    let base = plan_of(json!([material(1.0, 0.4, json!({}))]), false);
    let p = plan_of(
        json!([material(1.0, 0.4, json!({"VENDOR_materials_glitter": {}}))]),
        false,
    );
    assert_eq!(decisions(&p), decisions(&base));
    assert!(
        p.warnings
            .iter()
            .any(|w| w.contains("VENDOR_materials_glitter")),
        "{:?}",
        p.warnings
    );
}

/// A data URI holding `img` encoded as PNG or JPEG.
fn data_uri(img: &image::DynamicImage, format: image::ImageFormat) -> String {
    use base64::Engine as _;
    let mut bytes = std::io::Cursor::new(Vec::new());
    img.write_to(&mut bytes, format).unwrap();
    let mime = if format == image::ImageFormat::Png {
        "image/png"
    } else {
        "image/jpeg"
    };
    format!(
        "data:{mime};base64,{}",
        base64::engine::general_purpose::STANDARD.encode(bytes.into_inner())
    )
}

fn textured_doc(material: Value, uri: String) -> Plan {
    plan_of_doc(json!({
        "asset": {"version": "2.0"},
        "materials": [material],
        "textures": [{"source": 0}],
        "images": [{"uri": uri}]
    }))
}

fn plan_of_doc(doc: Value) -> Plan {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scene.gltf");
    std::fs::write(&path, doc.to_string()).unwrap();
    plan::plan(&scene::load(&path).unwrap(), Settings::default())
}

#[test]
fn a_jpeg_roughness_texture_in_a_data_uri_is_read_on_its_green_channel() {
    // Green runs 0.5..0.75 left to right; red and blue are full range (must not matter).
    let img = image::RgbImage::from_fn(32, 8, |x, _| {
        image::Rgb([(x * 8) as u8, 128 + (x * 2) as u8, 255 - (x * 8) as u8])
    });
    let uri = data_uri(
        &image::DynamicImage::ImageRgb8(img),
        image::ImageFormat::Jpeg,
    );
    let p = textured_doc(
        json!({"pbrMetallicRoughness": {"metallicFactor": 1.0, "roughnessFactor": 1.0,
               "metallicRoughnessTexture": {"index": 0}}}),
        uri,
    );
    let [lo, hi] = p.specular.unwrap().roughness;
    // JPEG is lossy: within a few levels of 128/255 and 190/255.
    assert!(
        (lo - 128.0 / 255.0).abs() < 0.03 && (hi - 190.0 / 255.0).abs() < 0.03,
        "{lo}..{hi}"
    );
}

#[test]
fn sheen_roughness_comes_from_the_alpha_of_the_sheen_roughness_texture() {
    // Alpha 0.2..0.6; RGB held at 1 so that only alpha could move the range.
    let img = image::RgbaImage::from_fn(16, 1, |x, _| {
        image::Rgba([
            255,
            255,
            255,
            51 + (x as u8) * 6 + if x == 15 { 12 } else { 0 },
        ])
    });
    let uri = data_uri(
        &image::DynamicImage::ImageRgba8(img),
        image::ImageFormat::Png,
    );
    let p = textured_doc(
        json!({"pbrMetallicRoughness": {"metallicFactor": 0.0, "roughnessFactor": 0.8},
               "extensions": {"KHR_materials_sheen": {"sheenColorFactor": [1.0, 1.0, 1.0],
                   "sheenRoughnessFactor": 1.0, "sheenRoughnessTexture": {"index": 0}}}}),
        uri,
    );
    let [lo, hi] = p.sheen.unwrap().roughness;
    assert!(
        (lo - 0.2).abs() < 1e-6 && (hi - 153.0 / 255.0).abs() < 1e-6,
        "{lo}..{hi}"
    );
}

#[test]
fn the_khronos_clearcoat_test_asset_plans_its_coats_and_textures() {
    let s = scene::load(&fixture("ClearCoatTest/ClearCoatTest.gltf")).unwrap();
    assert_eq!(s.materials.len(), 19, "every material is on a mesh");
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    let by_name = |n: &str| s.materials.iter().find(|m| m.name == n).unwrap();
    // Clearcoat only on the six "Coated" materials.
    let coated: Vec<&str> = s
        .materials
        .iter()
        .filter(|m| m.clearcoat.is_some())
        .map(|m| m.name.as_str())
        .collect();
    assert_eq!(coated.len(), 6, "{coated:?}");
    assert!(coated.iter().all(|n| n.ends_with("_Coated")), "{coated:?}");
    // Roughness stripes: the clearcoat roughness comes from RoughnessStripes.png's green.
    let stripes = by_name("RoughVariations_Coated")
        .clearcoat
        .as_ref()
        .unwrap();
    assert!(
        stripes.roughness.source.contains("texture"),
        "{:?}",
        stripes.roughness
    );
    assert!(stripes.roughness.span.min < stripes.roughness.span.max);
    // Partial coating: the strength spans the red channel of PartialCoating.png, 0..1.
    let partial = by_name("Partial_Coated").clearcoat.as_ref().unwrap();
    assert_eq!(
        (partial.strength.span.min, partial.strength.span.max),
        (0.0, 1.0)
    );
    let p = plan::plan(&s, Settings::default());
    let spec = p.specular.as_ref().unwrap();
    // The sharpest lobe is the 0.03 coating: the full chain, every level filtered but 0.
    assert_eq!((spec.size, spec.filtered), (256, [0, 5]));
    assert_eq!(
        p.reasons
            .iter()
            .filter(|r| r.property == "KHR_materials_clearcoat.clearcoatRoughness")
            .count(),
        6
    );
}
