//! A grid of spheres as a binary glTF (GLB), for engines that load glTF scenes: row `i`,
//! column `c` at `(c spacing, -i spacing, 0)`, roughness `c / (columns - 1)`.

/// Latitude rings and longitude sectors of each sphere's mesh.
const SEGMENTS: (usize, usize) = (96, 192);

/// The spheres as a GLB, rows of `(name, linear base colour, metallic)`: one mesh per sphere
/// (a UV sphere of radius 1), either in glTF's metallic-roughness material or, with `normals`, in the unlit material with each vertex's
/// normal `n` as its colour `(n + 1) / 2`.
pub(super) fn glb(
    rows: &[(&str, [f32; 3], f32)],
    columns: usize,
    spacing: f32,
    normals: bool,
) -> Vec<u8> {
    let (rings, sectors) = SEGMENTS;
    let (mut pos, mut nor, mut col, mut idx) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for i in 0..=rings {
        let theta = std::f32::consts::PI * i as f32 / rings as f32;
        for j in 0..=sectors {
            let phi = 2.0 * std::f32::consts::PI * j as f32 / sectors as f32;
            let n = [
                theta.sin() * phi.cos(),
                theta.cos(),
                -theta.sin() * phi.sin(),
            ];
            pos.extend(n);
            nor.extend(n);
            col.extend(n.map(|v| 0.5 * v + 0.5));
        }
    }
    for i in 0..rings as u32 {
        for j in 0..sectors as u32 {
            let (a, b) = (
                i * (sectors as u32 + 1) + j,
                (i + 1) * (sectors as u32 + 1) + j,
            );
            idx.extend([a, b, a + 1, a + 1, b, b + 1]);
        }
    }
    let verts = pos.len() / 3;
    let mut bin: Vec<u8> = Vec::new();
    let mut views = Vec::new();
    for (data, target) in [(&pos, 34962), (&nor, 34962), (&col, 34962)] {
        views.push(serde_json::json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": data.len() * 4, "target": target}));
        bin.extend(data.iter().flat_map(|v| v.to_le_bytes()));
    }
    views.push(serde_json::json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": idx.len() * 4, "target": 34963}));
    bin.extend(idx.iter().flat_map(|v| v.to_le_bytes()));
    let accessors = serde_json::json!([
        {"bufferView": 0, "componentType": 5126, "count": verts, "type": "VEC3", "min": [-1.0, -1.0, -1.0], "max": [1.0, 1.0, 1.0]},
        {"bufferView": 1, "componentType": 5126, "count": verts, "type": "VEC3"},
        {"bufferView": 2, "componentType": 5126, "count": verts, "type": "VEC3"},
        {"bufferView": 3, "componentType": 5125, "count": idx.len(), "type": "SCALAR"},
    ]);
    let (mut nodes, mut meshes, mut materials) = (Vec::new(), Vec::new(), Vec::new());
    for (ri, (_, base, metallic)) in rows.iter().enumerate() {
        for c in 0..columns {
            let k = ri * columns + c;
            let mut attributes = serde_json::json!({"POSITION": 0, "NORMAL": 1});
            if normals {
                attributes["COLOR_0"] = 2.into();
                materials.push(serde_json::json!({"pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 1.0]}, "extensions": {"KHR_materials_unlit": {}}}));
            } else {
                let [r, g, b] = *base;
                materials.push(serde_json::json!({"pbrMetallicRoughness": {"baseColorFactor": [r, g, b, 1.0], "metallicFactor": metallic, "roughnessFactor": c as f32 / (columns - 1) as f32}}));
            }
            meshes.push(serde_json::json!({"primitives": [{"attributes": attributes, "indices": 3, "material": k}]}));
            nodes.push(serde_json::json!({"mesh": k, "translation": [c as f32 * spacing, -(ri as f32) * spacing, 0.0]}));
        }
    }
    let mut gltf = serde_json::json!({
        "asset": {"version": "2.0", "generator": "iblbake xtask renders"},
        "scene": 0, "scenes": [{"nodes": (0..nodes.len()).collect::<Vec<_>>()}],
        "nodes": nodes, "meshes": meshes, "materials": materials,
        "buffers": [{"byteLength": bin.len()}], "bufferViews": views, "accessors": accessors,
    });
    if normals {
        gltf["extensionsUsed"] = serde_json::json!(["KHR_materials_unlit"]);
    }
    let mut json = serde_json::to_vec(&gltf).unwrap_or_default();
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    for v in [
        0x4654_6C67u32,
        2,
        total as u32,
        json.len() as u32,
        0x4E4F_534A,
    ] {
        out.extend(v.to_le_bytes());
    }
    out.extend(&json);
    for v in [bin.len() as u32, 0x004E_4942] {
        out.extend(v.to_le_bytes());
    }
    out.extend(&bin);
    out
}
