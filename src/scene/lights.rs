//! `KHR_lights_punctual`: the lights a scene places, with their world directions.
//!
//! A light shines along its node's local -Z; its world direction is the node's world
//! transform (parents first, glTF's `matrix` or TRS) applied to that axis. Only lights placed
//! by a node of the displayed scene (`scene`, else the first of `scenes`, else every root
//! node) count: a light nothing places is not in the scene.

use crate::error::{Error, Result};
use glam::{DMat4, DQuat, DVec3};
use serde_json::Value;
use std::path::Path;

/// One placed light.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Light {
    /// The light's name (or `light <index>`).
    pub name: String,
    /// `directional`, `point` or `spot`.
    pub kind: String,
    /// The node that places it.
    pub node: usize,
    /// Unit world direction from the scene towards the light (the reverse of where it shines),
    /// for directional and spot lights.
    pub towards_light: Option<[f64; 3]>,
    /// Linear RGB colour.
    pub color: [f64; 3],
    /// Intensity (lux for directional lights).
    pub intensity: f64,
}

fn bad(path: &Path, reason: String) -> Error {
    Error::Decode {
        path: path.to_path_buf(),
        reason,
    }
}

fn numbers<const N: usize>(v: &Value) -> Option<[f64; N]> {
    let a = v.as_array()?;
    if a.len() != N {
        return None;
    }
    let mut out = [0.0; N];
    for (o, x) in out.iter_mut().zip(a) {
        *o = x.as_f64()?;
    }
    Some(out)
}

/// The node's local transform.
fn local(path: &Path, k: usize, node: &Value) -> Result<DMat4> {
    if let Some(m) = node.get("matrix") {
        let m: [f64; 16] = numbers(m)
            .ok_or_else(|| bad(path, format!("node {k}: \"matrix\" is not 16 numbers")))?;
        return Ok(DMat4::from_cols_array(&m));
    }
    let t = match node.get("translation") {
        Some(v) => numbers::<3>(v)
            .ok_or_else(|| bad(path, format!("node {k}: \"translation\" is not 3 numbers")))?,
        None => [0.0; 3],
    };
    let r = match node.get("rotation") {
        Some(v) => numbers::<4>(v)
            .ok_or_else(|| bad(path, format!("node {k}: \"rotation\" is not 4 numbers")))?,
        None => [0.0, 0.0, 0.0, 1.0],
    };
    let s = match node.get("scale") {
        Some(v) => numbers::<3>(v)
            .ok_or_else(|| bad(path, format!("node {k}: \"scale\" is not 3 numbers")))?,
        None => [1.0; 3],
    };
    let q = DQuat::from_array(r);
    if !q.is_finite() || q.length() <= 1e-9 {
        return Err(bad(
            path,
            format!("node {k}: \"rotation\" is not a rotation"),
        ));
    }
    Ok(DMat4::from_scale_rotation_translation(
        DVec3::from_array(s),
        q.normalize(),
        DVec3::from_array(t),
    ))
}

/// The lights the displayed scene of the glTF document `doc` places.
pub fn read(path: &Path, doc: &Value) -> Result<Vec<Light>> {
    let defs = doc
        .pointer("/extensions/KHR_lights_punctual/lights")
        .and_then(Value::as_array)
        .cloned()
        .unwrap_or_default();
    let nodes = doc
        .get("nodes")
        .and_then(Value::as_array)
        .cloned()
        .unwrap_or_default();
    if defs.is_empty() || nodes.is_empty() {
        return Ok(Vec::new());
    }
    // A list of node indices (`children`, a scene's `nodes`).
    let indices = |v: Option<&Value>| -> Vec<usize> {
        v.and_then(Value::as_array)
            .map(|c| {
                c.iter()
                    .filter_map(|x| x.as_u64())
                    .map(|x| x as usize)
                    .collect()
            })
            .unwrap_or_default()
    };
    let children = |n: &Value| indices(n.get("children"));
    let scenes = doc.get("scenes").and_then(Value::as_array);
    let roots: Vec<usize> = match scenes {
        Some(list) if !list.is_empty() => {
            let s = doc.get("scene").and_then(Value::as_u64).unwrap_or(0) as usize;
            let scene = list.get(s).ok_or_else(|| {
                bad(
                    path,
                    format!("\"scene\" is {s}, but there are {} scenes", list.len()),
                )
            })?;
            indices(scene.get("nodes"))
        }
        _ => {
            let mut child = vec![false; nodes.len()];
            for n in &nodes {
                for c in children(n) {
                    if let Some(x) = child.get_mut(c) {
                        *x = true;
                    }
                }
            }
            (0..nodes.len()).filter(|&k| !child[k]).collect()
        }
    };
    let mut lights = Vec::new();
    // Depth-first from every root; a node met twice on one path is a cycle.
    let mut stack: Vec<(usize, DMat4, usize)> = roots
        .iter()
        .rev()
        .map(|&k| (k, DMat4::IDENTITY, 0))
        .collect();
    let mut visits = 0usize;
    while let Some((k, parent, depth)) = stack.pop() {
        let node = nodes.get(k).ok_or_else(|| {
            bad(
                path,
                format!(
                    "node {k} is referenced, but there are {} nodes",
                    nodes.len()
                ),
            )
        })?;
        visits += 1;
        if depth > nodes.len() || visits > 64 * nodes.len() + 64 {
            return Err(bad(
                path,
                format!("node {k} is its own ancestor (the node graph has a cycle)"),
            ));
        }
        let world = parent * local(path, k, node)?;
        if let Some(index) = node
            .pointer("/extensions/KHR_lights_punctual/light")
            .and_then(Value::as_u64)
        {
            let def = defs.get(index as usize).ok_or_else(|| {
                bad(
                    path,
                    format!(
                        "node {k} places KHR_lights_punctual light {index}, but there are {} lights",
                        defs.len()
                    ),
                )
            })?;
            let kind = def
                .get("type")
                .and_then(Value::as_str)
                .unwrap_or("")
                .to_string();
            if !matches!(kind.as_str(), "directional" | "point" | "spot") {
                return Err(bad(
                    path,
                    format!("KHR_lights_punctual light {index} has type '{kind}' (directional, point or spot)"),
                ));
            }
            let towards_light = (kind != "point")
                .then(|| world.transform_vector3(DVec3::Z).try_normalize())
                .flatten()
                .map(|d| d.to_array());
            lights.push(Light {
                name: def
                    .get("name")
                    .and_then(Value::as_str)
                    .map_or_else(|| format!("light {index}"), str::to_string),
                kind,
                node: k,
                towards_light,
                color: def.get("color").and_then(numbers::<3>).unwrap_or([1.0; 3]),
                intensity: def.get("intensity").and_then(Value::as_f64).unwrap_or(1.0),
            });
        }
        for c in children(node).into_iter().rev() {
            stack.push((c, world, depth + 1));
        }
    }
    Ok(lights)
}
