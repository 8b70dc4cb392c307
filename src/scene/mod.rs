//! Reading a glTF 2.0 scene (`.gltf` JSON or `.glb`) down to what lighting needs: for every
//! material the scene uses, the range of each shading property that changes which IBL
//! products are needed (roughness, metalness, clearcoat, sheen, transmission, ...).
//!
//! A property modulated by a texture spans `factor * [min, max]` of the texture's channel
//! (decoded from PNG or JPEG, embedded in the GLB, a data URI, or a file beside the scene).
//! A texture that cannot be decoded (KTX2/Basis, WebP, missing file) is taken to span the
//! whole `[0, 1]` and says so: the plan stays conservative, never optimistic.
//!
//! - this file: the document, its materials and textures;
//! - [`lights`]: `KHR_lights_punctual` lights placed by the scene's nodes;
//! - [`plan`]: what the scene calls for, with reasons.

pub mod lights;
pub mod plan;

use crate::error::{Error, Result};
use base64::Engine as _;
use serde::Deserialize;
use serde_json::Value;
use std::collections::{BTreeSet, HashMap};
use std::path::{Path, PathBuf};

/// A closed range `[min, max]` a property takes over a material.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Span {
    /// Smallest value.
    pub min: f32,
    /// Largest value.
    pub max: f32,
}

impl Span {
    /// The single value `v`.
    pub fn at(v: f32) -> Span {
        Span { min: v, max: v }
    }
    /// `factor` times a channel spanning `channel` (clamped to `[0, 1]`).
    pub fn scaled(factor: f32, channel: Span) -> Span {
        let (a, b) = (factor * channel.min, factor * channel.max);
        Span {
            min: a.min(b).clamp(0.0, 1.0),
            max: a.max(b).clamp(0.0, 1.0),
        }
    }
    /// Whether the span is exactly 0.
    pub fn is_zero(self) -> bool {
        self.max <= 0.0
    }
}

/// One material property's value range and where it came from.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Property {
    /// The range over the material.
    pub span: Span,
    /// `factor 0.5` or `factor 0.5 x texture 3 (G: 0.2..0.9)`, for plans and errors.
    pub source: String,
}

/// A material layer that the lighting may need (clearcoat, sheen).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Layer {
    /// Strength (clearcoat factor, or the largest sheen colour channel).
    pub strength: Property,
    /// The layer's perceptual roughness.
    pub roughness: Property,
}

/// What a material needs from the lighting.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Material {
    /// Index in the glTF `materials` array (`None`: glTF's default material).
    pub index: Option<usize>,
    /// The material's name (or `#index`, or `default material`).
    pub name: String,
    /// `KHR_materials_unlit`.
    pub unlit: bool,
    /// Perceptual roughness (`roughnessFactor`, texture G).
    pub roughness: Property,
    /// Metalness (`metallicFactor`, texture B).
    pub metallic: Property,
    /// `KHR_materials_clearcoat`, when its factor is not 0.
    pub clearcoat: Option<Layer>,
    /// `KHR_materials_sheen`, when its colour is not black.
    pub sheen: Option<Layer>,
    /// `KHR_materials_transmission` factor, when not 0.
    pub transmission: Option<Property>,
    /// `KHR_materials_volume` thickness, when the extension is present.
    pub volume: Option<Property>,
    /// `KHR_materials_ior` (1.5 without it).
    pub ior: f32,
    /// `KHR_materials_specular`: the specular strength (factor x texture A x colour), when the
    /// extension is present.
    pub specular: Option<Property>,
    /// `KHR_materials_anisotropy` strength, when present and not 0.
    pub anisotropy: Option<Property>,
    /// `KHR_materials_iridescence` factor, when present and not 0.
    pub iridescence: Option<Property>,
    /// `KHR_materials_diffuse_transmission` factor, when present and not 0.
    pub diffuse_transmission: Option<Property>,
    /// `KHR_materials_dispersion` is present.
    pub dispersion: bool,
    /// `KHR_materials_emissive_strength`, when present.
    pub emissive_strength: Option<f32>,
    /// Extensions on the material that this reader does not interpret.
    pub other_extensions: Vec<String>,
}

impl Material {
    /// How plans refer to the material.
    pub fn label(&self) -> String {
        match self.index {
            Some(i) if self.name.is_empty() => format!("#{i}"),
            Some(i) => format!("#{i} '{}'", self.name),
            None => "the default material".into(),
        }
    }
}

/// The materials a scene uses, read for lighting.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Scene {
    /// The scene file.
    pub path: PathBuf,
    /// Materials referenced by a mesh primitive (every material when the file has no
    /// meshes), plus glTF's default material when a primitive has none.
    pub materials: Vec<Material>,
    /// Textures that could not be decoded and were taken to span `[0, 1]`.
    pub warnings: Vec<String>,
    /// `KHR_lights_punctual` lights the scene places.
    pub lights: Vec<lights::Light>,
}

#[derive(Deserialize, Default)]
#[serde(rename_all = "camelCase")]
struct Doc {
    #[serde(default)]
    asset: Option<Value>,
    #[serde(default)]
    materials: Vec<MaterialJson>,
    #[serde(default)]
    meshes: Vec<MeshJson>,
    #[serde(default)]
    textures: Vec<TextureJson>,
    #[serde(default)]
    images: Vec<ImageJson>,
    #[serde(default)]
    buffer_views: Vec<BufferViewJson>,
    #[serde(default)]
    buffers: Vec<BufferJson>,
}

#[derive(Deserialize, Default)]
#[serde(rename_all = "camelCase")]
struct MaterialJson {
    #[serde(default)]
    name: String,
    #[serde(default)]
    pbr_metallic_roughness: Option<PbrJson>,
    #[serde(default)]
    extensions: HashMap<String, Value>,
}

#[derive(Deserialize, Default)]
#[serde(rename_all = "camelCase")]
struct PbrJson {
    metallic_factor: Option<f32>,
    roughness_factor: Option<f32>,
    metallic_roughness_texture: Option<TexRef>,
}

#[derive(Deserialize, Clone, Copy)]
struct TexRef {
    index: usize,
}

#[derive(Deserialize, Default)]
struct MeshJson {
    #[serde(default)]
    primitives: Vec<PrimitiveJson>,
}

#[derive(Deserialize, Default)]
struct PrimitiveJson {
    material: Option<usize>,
    #[serde(default)]
    extensions: HashMap<String, Value>,
}

#[derive(Deserialize, Default)]
struct TextureJson {
    source: Option<usize>,
}

#[derive(Deserialize, Default)]
#[serde(rename_all = "camelCase")]
struct ImageJson {
    uri: Option<String>,
    buffer_view: Option<usize>,
    mime_type: Option<String>,
}

#[derive(Deserialize, Default)]
#[serde(rename_all = "camelCase")]
struct BufferViewJson {
    buffer: usize,
    #[serde(default)]
    byte_offset: usize,
    byte_length: usize,
}

#[derive(Deserialize, Default)]
#[serde(rename_all = "camelCase")]
struct BufferJson {
    uri: Option<String>,
}

/// Channel ranges of one decoded texture: `[R, G, B, A]`.
type Channels = [Span; 4];

/// What a scene file needs while its materials are read: the document, the GLB's BIN
/// chunk, the directory external files live in, and textures already decoded.
struct Reader<'a> {
    path: &'a Path,
    doc: Doc,
    bin: Option<&'a [u8]>,
    /// External buffers read so far (several images may share one `.bin`).
    buffers: HashMap<usize, std::result::Result<Vec<u8>, String>>,
    decoded: HashMap<usize, Option<Channels>>,
    warnings: BTreeSet<String>,
}

/// Reads `path` (`.gltf` or `.glb`, told apart by content).
pub fn load(path: &Path) -> Result<Scene> {
    let bytes = std::fs::read(path).map_err(|source| Error::Read {
        path: path.to_path_buf(),
        source,
    })?;
    from_bytes(path, &bytes)
}

/// Reads a scene from its bytes; `path` names it in errors and locates external files.
pub fn from_bytes(path: &Path, bytes: &[u8]) -> Result<Scene> {
    let bad = |reason: String| Error::Decode {
        path: path.to_path_buf(),
        reason,
    };
    let (json, bin) = if bytes.starts_with(b"glTF") {
        split_glb(bytes).map_err(bad)?
    } else {
        (bytes, None)
    };
    let value: Value =
        serde_json::from_slice(json).map_err(|e| bad(format!("not a glTF 2.0 document: {e}")))?;
    let doc: Doc =
        Doc::deserialize(&value).map_err(|e| bad(format!("not a glTF 2.0 document: {e}")))?;
    if doc.asset.is_none() {
        return Err(bad(
            "not a glTF 2.0 document: it has no \"asset\" object".into()
        ));
    }
    let mut reader = Reader {
        path,
        doc,
        bin,
        buffers: HashMap::new(),
        decoded: HashMap::new(),
        warnings: BTreeSet::new(),
    };
    let (used, default_used) = reader.used_materials()?;
    let mut materials = Vec::new();
    if default_used {
        materials.push(default_material());
    }
    for i in used {
        materials.push(reader.material(i)?);
    }
    Ok(Scene {
        path: path.to_path_buf(),
        materials,
        warnings: reader.warnings.into_iter().collect(),
        lights: lights::read(path, &value)?,
    })
}

/// The JSON chunk and the optional BIN chunk of a GLB container.
fn split_glb(bytes: &[u8]) -> std::result::Result<(&[u8], Option<&[u8]>), String> {
    let u32_at = |o: usize| -> Option<u32> {
        bytes
            .get(o..o + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    };
    let version = u32_at(4).ok_or("GLB header is truncated")?;
    if version != 2 {
        return Err(format!("GLB version {version} (only 2 is glTF 2.0)"));
    }
    let (mut json, mut bin, mut at) = (None, None, 12usize);
    while at + 8 <= bytes.len() {
        let len = u32_at(at).ok_or("GLB chunk header is truncated")? as usize;
        let kind = u32_at(at + 4).ok_or("GLB chunk header is truncated")?;
        let data = bytes
            .get(at + 8..at + 8 + len)
            .ok_or_else(|| format!("GLB chunk at byte {at} runs past the end of the file"))?;
        match kind {
            0x4E4F_534A if json.is_none() => json = Some(data),
            0x004E_4942 if bin.is_none() => bin = Some(data),
            _ => {}
        }
        at += 8 + len;
    }
    Ok((json.ok_or("GLB has no JSON chunk")?, bin))
}

/// glTF's default material: lit, metallic 1, roughness 1.
fn default_material() -> Material {
    Material {
        index: None,
        name: String::new(),
        unlit: false,
        roughness: prop(1.0, "default 1"),
        metallic: prop(1.0, "default 1"),
        clearcoat: None,
        sheen: None,
        transmission: None,
        volume: None,
        ior: 1.5,
        specular: None,
        anisotropy: None,
        iridescence: None,
        diffuse_transmission: None,
        dispersion: false,
        emissive_strength: None,
        other_extensions: Vec::new(),
    }
}

fn prop(v: f32, source: &str) -> Property {
    Property {
        span: Span::at(v.clamp(0.0, 1.0)),
        source: source.into(),
    }
}

fn num(v: &Value, key: &str) -> Option<f32> {
    v.get(key).and_then(Value::as_f64).map(|x| x as f32)
}

fn tex(v: &Value, key: &str) -> Option<TexRef> {
    v.get(key)
        .and_then(|t| t.get("index"))
        .and_then(Value::as_u64)
        .map(|index| TexRef {
            index: index as usize,
        })
}

/// Channel names for sources.
const CHANNEL: [&str; 4] = ["R", "G", "B", "A"];

/// Extensions whose effect on the IBL this reader knows.
const KNOWN: [&str; 12] = [
    "KHR_materials_unlit",
    "KHR_materials_clearcoat",
    "KHR_materials_sheen",
    "KHR_materials_transmission",
    "KHR_materials_volume",
    "KHR_materials_ior",
    "KHR_materials_specular",
    "KHR_materials_anisotropy",
    "KHR_materials_iridescence",
    "KHR_materials_emissive_strength",
    "KHR_materials_diffuse_transmission",
    "KHR_materials_dispersion",
];

impl Reader<'_> {
    fn bad(&self, reason: String) -> Error {
        Error::Decode {
            path: self.path.to_path_buf(),
            reason,
        }
    }

    /// Material indices primitives use (or all, for a file without meshes), and whether a
    /// primitive falls back on the default material.
    fn used_materials(&self) -> Result<(BTreeSet<usize>, bool)> {
        let n = self.doc.materials.len();
        let mut used = BTreeSet::new();
        let mut default_used = false;
        let prims: Vec<&PrimitiveJson> = self
            .doc
            .meshes
            .iter()
            .flat_map(|m| m.primitives.iter())
            .collect();
        if prims.is_empty() {
            return Ok(((0..n).collect(), false));
        }
        for p in prims {
            let mut refs: Vec<usize> = p.material.into_iter().collect();
            if p.material.is_none() {
                default_used = true;
            }
            // KHR_materials_variants can switch a primitive to other materials.
            if let Some(maps) = p
                .extensions
                .get("KHR_materials_variants")
                .and_then(|v| v.get("mappings"))
                .and_then(Value::as_array)
            {
                refs.extend(
                    maps.iter()
                        .filter_map(|m| m.get("material").and_then(Value::as_u64))
                        .map(|m| m as usize),
                );
            }
            for m in refs {
                if m >= n {
                    return Err(self.bad(format!(
                        "a mesh primitive uses material {m}, but the file has {n} materials"
                    )));
                }
                used.insert(m);
            }
        }
        Ok((used, default_used))
    }

    /// `factor` times channel `ch` of texture `t` (if any).
    fn property(&mut self, factor: f32, t: Option<TexRef>, ch: usize) -> Result<Property> {
        let Some(t) = t else {
            return Ok(Property {
                span: Span::at(factor.clamp(0.0, 1.0)),
                source: format!("factor {factor}"),
            });
        };
        let channels = self.texture(t.index)?;
        let (span, what) = match channels {
            Some(c) => (
                c[ch],
                format!("{}: {:.3}..{:.3}", CHANNEL[ch], c[ch].min, c[ch].max),
            ),
            None => (
                Span { min: 0.0, max: 1.0 },
                format!("{}: not decoded, taken as 0..1", CHANNEL[ch]),
            ),
        };
        Ok(Property {
            span: Span::scaled(factor, span),
            source: format!("factor {factor} x texture {} ({what})", t.index),
        })
    }

    /// An extension's `factor_key` (default 0) times channel `ch` of its `tex_key` texture,
    /// when the extension is present and the product is not 0.
    fn nonzero(
        &mut self,
        ext: Option<&Value>,
        (factor_key, tex_key, ch): (&str, &str, usize),
    ) -> Result<Option<Property>> {
        let Some(v) = ext else { return Ok(None) };
        let p = self.property(num(v, factor_key).unwrap_or(0.0), tex(v, tex_key), ch)?;
        Ok((!p.span.is_zero()).then_some(p))
    }

    fn material(&mut self, i: usize) -> Result<Material> {
        let m = &self.doc.materials[i];
        let name = m.name.clone();
        let ext = m.extensions.clone();
        let (mf, rf, mrt) = match &m.pbr_metallic_roughness {
            Some(p) => (
                p.metallic_factor.unwrap_or(1.0),
                p.roughness_factor.unwrap_or(1.0),
                p.metallic_roughness_texture,
            ),
            None => (1.0, 1.0, None),
        };
        let roughness = self.property(rf, mrt, 1)?;
        let metallic = self.property(mf, mrt, 2)?;
        let e = |k: &str| ext.get(k);

        let coat = e("KHR_materials_clearcoat");
        let clearcoat = match self.nonzero(coat, ("clearcoatFactor", "clearcoatTexture", 0))? {
            Some(strength) => Some(Layer {
                strength,
                roughness: self.property(
                    coat.and_then(|c| num(c, "clearcoatRoughnessFactor"))
                        .unwrap_or(0.0),
                    coat.and_then(|c| tex(c, "clearcoatRoughnessTexture")),
                    1,
                )?,
            }),
            None => None,
        };
        let sheen = match e("KHR_materials_sheen") {
            Some(s) => {
                let color = s
                    .get("sheenColorFactor")
                    .and_then(Value::as_array)
                    .map(|a| a.iter().filter_map(Value::as_f64).fold(0.0f64, f64::max) as f32)
                    .unwrap_or(0.0);
                let color_tex = tex(s, "sheenColorTexture");
                let mut strength = self.property(color, color_tex, 0)?;
                if color_tex.is_some() {
                    // The brightest of R, G, B.
                    for ch in 1..3 {
                        let p = self.property(color, color_tex, ch)?;
                        strength.span.min = strength.span.min.min(p.span.min);
                        strength.span.max = strength.span.max.max(p.span.max);
                    }
                    strength.source = format!(
                        "max of sheenColorFactor x texture RGB ({})",
                        strength.source
                    );
                }
                let roughness = self.property(
                    num(s, "sheenRoughnessFactor").unwrap_or(0.0),
                    tex(s, "sheenRoughnessTexture"),
                    3,
                )?;
                (!strength.span.is_zero()).then_some(Layer {
                    strength,
                    roughness,
                })
            }
            None => None,
        };
        let transmission = self.nonzero(
            e("KHR_materials_transmission"),
            ("transmissionFactor", "transmissionTexture", 0),
        )?;
        let volume = match e("KHR_materials_volume") {
            Some(v) => {
                let f = num(v, "thicknessFactor").unwrap_or(0.0);
                // Thickness is in scene units, not [0, 1]: keep the factor's scale.
                let t = tex(v, "thicknessTexture");
                let mut p = self.property(1.0, t, 1)?;
                p.span = Span {
                    min: f * p.span.min,
                    max: f * p.span.max,
                };
                p.source = format!(
                    "thicknessFactor {f}{}",
                    if t.is_some() { " x texture G" } else { "" }
                );
                Some(p)
            }
            None => None,
        };
        let ior = e("KHR_materials_ior")
            .and_then(|v| num(v, "ior"))
            .unwrap_or(1.5);
        let specular = match e("KHR_materials_specular") {
            Some(s) => {
                let color = s
                    .get("specularColorFactor")
                    .and_then(Value::as_array)
                    .map(|a| a.iter().filter_map(Value::as_f64).fold(0.0f64, f64::max) as f32)
                    .unwrap_or(1.0);
                let f = num(s, "specularFactor").unwrap_or(1.0);
                let mut p = self.property(f, tex(s, "specularTexture"), 3)?;
                p.span.max *= color;
                p.span.min *= color;
                p.source = format!("{} x specularColorFactor max {color}", p.source);
                Some(p)
            }
            None => None,
        };
        let anisotropy = self.nonzero(
            e("KHR_materials_anisotropy"),
            ("anisotropyStrength", "anisotropyTexture", 2),
        )?;
        let iridescence = self.nonzero(
            e("KHR_materials_iridescence"),
            ("iridescenceFactor", "iridescenceTexture", 0),
        )?;
        let diffuse_transmission = self.nonzero(
            e("KHR_materials_diffuse_transmission"),
            ("diffuseTransmissionFactor", "diffuseTransmissionTexture", 3),
        )?;
        let mut other_extensions: Vec<String> = ext
            .keys()
            .filter(|k| !KNOWN.contains(&k.as_str()))
            .cloned()
            .collect();
        other_extensions.sort();
        Ok(Material {
            index: Some(i),
            name,
            unlit: ext.contains_key("KHR_materials_unlit"),
            roughness,
            metallic,
            clearcoat,
            sheen,
            transmission,
            volume,
            ior,
            specular,
            anisotropy,
            iridescence,
            diffuse_transmission,
            dispersion: ext.contains_key("KHR_materials_dispersion"),
            emissive_strength: e("KHR_materials_emissive_strength")
                .map(|v| num(v, "emissiveStrength").unwrap_or(1.0)),
            other_extensions,
        })
    }

    /// Channel ranges of texture `t`, decoded once; `None` when it cannot be decoded.
    fn texture(&mut self, t: usize) -> Result<Option<Channels>> {
        if let Some(c) = self.decoded.get(&t) {
            return Ok(*c);
        }
        let texture = self.doc.textures.get(t).ok_or_else(|| {
            self.bad(format!(
                "a material uses texture {t}, but the file has {} textures",
                self.doc.textures.len()
            ))
        })?;
        let result = match texture.source {
            None => {
                self.warnings.insert(format!(
                    "texture {t} has no PNG/JPEG source (an extension such as KHR_texture_basisu?): taken to span 0..1"
                ));
                None
            }
            Some(s) => match self.image_bytes(s)? {
                Ok(bytes) => match decode_channels(&bytes) {
                    Ok(c) => Some(c),
                    Err(e) => {
                        self.warnings
                            .insert(format!("texture {t} (image {s}): {e}: taken to span 0..1"));
                        None
                    }
                },
                Err(why) => {
                    self.warnings.insert(format!(
                        "texture {t} (image {s}): {why}: taken to span 0..1"
                    ));
                    None
                }
            },
        };
        self.decoded.insert(t, result);
        Ok(result)
    }

    /// The encoded bytes of image `s`, or why they are not available (a missing external
    /// file is a warning, a malformed document an error).
    fn image_bytes(&mut self, s: usize) -> Result<std::result::Result<Vec<u8>, String>> {
        let img = self.doc.images.get(s).ok_or_else(|| {
            self.bad(format!(
                "a texture uses image {s}, but the file has {} images",
                self.doc.images.len()
            ))
        })?;
        if let Some(mime) = &img.mime_type {
            if mime != "image/png" && mime != "image/jpeg" {
                return Ok(Err(format!("{mime} is not decoded")));
            }
        }
        if let Some(uri) = &img.uri {
            return Ok(self.uri_bytes(uri));
        }
        let Some(v) = img.buffer_view else {
            return Err(self.bad(format!("image {s} has neither a uri nor a bufferView")));
        };
        let view = self.doc.buffer_views.get(v).ok_or_else(|| {
            self.bad(format!(
                "image {s} uses bufferView {v}, which does not exist"
            ))
        })?;
        let (b, offset, length) = (view.buffer, view.byte_offset, view.byte_length);
        let buffer = self.doc.buffers.get(b).ok_or_else(|| {
            self.bad(format!(
                "bufferView {v} uses buffer {b}, which does not exist"
            ))
        })?;
        let data: &[u8] = match &buffer.uri {
            Some(uri) => {
                if !self.buffers.contains_key(&b) {
                    let read = self.uri_bytes(&uri.clone());
                    self.buffers.insert(b, read);
                }
                match &self.buffers[&b] {
                    Ok(d) => d,
                    Err(e) => return Ok(Err(e.clone())),
                }
            }
            None => match self.bin {
                Some(bin) => bin,
                None => {
                    return Err(self.bad(format!(
                        "buffer {b} has no uri and the file has no GLB BIN chunk"
                    )))
                }
            },
        };
        let end = offset.checked_add(length);
        match end.and_then(|e| data.get(offset..e)) {
            Some(d) => Ok(Ok(d.to_vec())),
            None => Err(self.bad(format!(
                "bufferView {v} (bytes {offset}..+{length}) runs past its buffer ({} bytes)",
                data.len()
            ))),
        }
    }

    /// Bytes of a `data:` URI or of a file relative to the scene.
    fn uri_bytes(&self, uri: &str) -> std::result::Result<Vec<u8>, String> {
        if let Some(rest) = uri.strip_prefix("data:") {
            let (_, payload) = rest
                .split_once(";base64,")
                .ok_or("data URI is not base64")?;
            return base64::engine::general_purpose::STANDARD
                .decode(payload)
                .map_err(|e| format!("data URI: {e}"));
        }
        let dir = match self.path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        let file = uri_file(dir, uri)?;
        std::fs::read(&file).map_err(|e| format!("{}: {e}", file.display()))
    }
}

/// Decodes `%xx` escapes of a relative URI (an escape that is not two hex digits stays as
/// written).
fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = b
                .get(i + 1..i + 3)
                .and_then(|h| std::str::from_utf8(h).ok());
            if let Some(v) = hex.and_then(|h| u8::from_str_radix(h, 16).ok()) {
                out.push(v);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// The largest file a scene's URI may name.
pub const MAX_URI_BYTES: u64 = 256 << 20;

/// The file a relative URI names under `dir`, if it is a regular file inside `dir` (no
/// scheme, no absolute path, no `..` or symlink leading out, no device or FIFO) of at most
/// [`MAX_URI_BYTES`]; else why not.
fn uri_file(dir: &Path, uri: &str) -> std::result::Result<PathBuf, String> {
    let rel = percent_decode(uri);
    let scheme = uri.split_once(':').is_some_and(|(s, _)| {
        s.len() > 1
            && s.chars()
                .all(|c| c.is_ascii_alphanumeric() || "+-.".contains(c))
    });
    if scheme || rel.starts_with('/') || rel.starts_with('\\') || rel.contains('\0') {
        return Err(format!(
            "uri {uri:?}: only data URIs and relative paths are read"
        ));
    }
    let file = dir.join(&rel);
    let (Ok(real_dir), Ok(real)) = (dir.canonicalize(), file.canonicalize()) else {
        return Err(format!("{}: not found", file.display()));
    };
    if !real.starts_with(&real_dir) {
        return Err(format!("uri {uri:?} leads out of the scene's folder"));
    }
    let meta = std::fs::metadata(&real).map_err(|e| format!("{}: {e}", file.display()))?;
    if !meta.is_file() {
        return Err(format!("{}: not a regular file", file.display()));
    }
    if meta.len() > MAX_URI_BYTES {
        return Err(format!(
            "{}: {} bytes, more than the {MAX_URI_BYTES} a scene's file may hold",
            file.display(),
            meta.len()
        ));
    }
    Ok(real)
}

/// Min and max of every channel of a PNG or JPEG, in `[0, 1]` (alpha 1 when absent).
fn decode_channels(bytes: &[u8]) -> std::result::Result<Channels, String> {
    let img = std::panic::catch_unwind(|| image::load_from_memory(bytes))
        .map_err(|_| "the image decoder failed".to_string())?
        .map_err(|e| e.to_string())?;
    // 16 bits a channel is exact for 8- and 16-bit images at half the memory of f32.
    let rgba = img.to_rgba16();
    if rgba.width() == 0 || rgba.height() == 0 {
        return Err("the image is empty".into());
    }
    let (mut lo, mut hi) = ([u16::MAX; 4], [0u16; 4]);
    for p in rgba.pixels() {
        for k in 0..4 {
            lo[k] = lo[k].min(p.0[k]);
            hi[k] = hi[k].max(p.0[k]);
        }
    }
    let c = std::array::from_fn(|k| Span {
        min: lo[k] as f32 / 65535.0,
        max: hi[k] as f32 / 65535.0,
    });
    Ok(c)
}
