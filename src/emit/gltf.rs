//! `asmc export gltf` (docs/formats.md#gltf-export): states as glTF 2.0
//! binary files that Unity, three.js, Blender or an AR engine open as they
//! are. Every placed part is a node with its pose; a part's geometry is
//! stored once and shared by its nodes; the part the state's step placed
//! is marked by material (`newest`, or `wrong` in an error state), and an
//! error state also holds the correct pose of what went wrong as a
//! translucent `ghost` node.
//!
//! glTF is y-up and in metres; asmc's assembly frame is z-up: a point
//! `(x, y, z)` is written as `(x, z, -y)`, and poses are conjugated to
//! match, so that importers that turn glTF back to z-up (Blender's) give
//! asmc's poses.

use crate::graph::{ExtendedGraph, StateKind};
use crate::model::Model;
use nalgebra::{Isometry3, Matrix4, Point3};
use serde_json::{json, Value};
use std::collections::BTreeMap;

/// What a node shows, which decides its material.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Role {
    Assembly,
    Newest,
    Wrong,
    Ghost,
}

impl Role {
    fn name(self) -> &'static str {
        match self {
            Role::Assembly => "assembly",
            Role::Newest => "newest",
            Role::Wrong => "wrong",
            Role::Ghost => "ghost",
        }
    }
}

const FLOAT: u32 = 5126;
const UNSIGNED_INT: u32 = 5125;
const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const TRIANGLES: u32 = 4;

/// z-up to y-up: `(x, y, z)` → `(x, z, -y)`.
fn y_up(p: &Point3<f64>) -> [f64; 3] {
    [p.x, p.z, -p.y]
}

/// A pose in the y-up frame, column-major as glTF's `matrix`.
fn matrix(pose: &Isometry3<f64>) -> Vec<f64> {
    #[rustfmt::skip]
    let c = Matrix4::new(
        1.0, 0.0, 0.0, 0.0,
        0.0, 0.0, 1.0, 0.0,
        0.0, -1.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 1.0,
    );
    let m = c * pose.to_homogeneous() * c.transpose();
    // Rounded as graph.json's poses are (1e-9): the conjugation's 1e-17
    // residues would otherwise show as noise.
    m.as_slice()
        .iter()
        .map(|v| crate::emit::round(*v))
        .collect()
}

/// sRGB as written in a `material` block to glTF's linear factors.
fn linear(c: u8) -> f64 {
    let s = f64::from(c) / 255.0;
    let l = if s <= 0.04045 {
        s / 12.92
    } else {
        ((s + 0.055) / 1.055).powf(2.4)
    };
    crate::emit::round(l)
}

/// One glTF document being filled: the binary buffer, and the arrays that
/// point into it.
struct Document<'a> {
    model: &'a Model,
    g: &'a ExtendedGraph,
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
    meshes: Vec<Value>,
    nodes: Vec<Value>,
    scenes: Vec<Value>,
    /// (POSITION, indices) accessors of each part, made on first use.
    geometry: BTreeMap<usize, (usize, usize)>,
    mesh_of: BTreeMap<(usize, Role), usize>,
    materials: Vec<Value>,
    material_of: BTreeMap<(Option<usize>, Role), usize>,
}

impl<'a> Document<'a> {
    fn new(model: &'a Model, g: &'a ExtendedGraph) -> Self {
        Document {
            model,
            g,
            bin: Vec::new(),
            views: Vec::new(),
            accessors: Vec::new(),
            meshes: Vec::new(),
            nodes: Vec::new(),
            scenes: Vec::new(),
            geometry: BTreeMap::new(),
            mesh_of: BTreeMap::new(),
            materials: Vec::new(),
            material_of: BTreeMap::new(),
        }
    }

    fn view(&mut self, bytes: &[u8], target: u32) -> usize {
        self.views.push(json!({
            "buffer": 0,
            "byteOffset": self.bin.len(),
            "byteLength": bytes.len(),
            "target": target,
        }));
        self.bin.extend_from_slice(bytes);
        // Every accessor here is 4-byte aligned.
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        self.views.len() - 1
    }

    fn geometry(&mut self, part: usize) -> (usize, usize) {
        if let Some(&g) = self.geometry.get(&part) {
            return g;
        }
        let mesh = self.g.meshes[part].clone();
        let points: Vec<[f32; 3]> = mesh
            .vertices
            .iter()
            .map(|p| y_up(p).map(|v| v as f32))
            .collect();
        let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
        for p in &points {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let bytes: Vec<u8> = points
            .iter()
            .flatten()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let view = self.view(&bytes, ARRAY_BUFFER);
        self.accessors.push(json!({
            "bufferView": view,
            "componentType": FLOAT,
            "count": points.len(),
            "type": "VEC3",
            "min": lo,
            "max": hi,
        }));
        let position = self.accessors.len() - 1;
        let bytes: Vec<u8> = mesh
            .triangles
            .iter()
            .flatten()
            .flat_map(|i| i.to_le_bytes())
            .collect();
        let view = self.view(&bytes, ELEMENT_ARRAY_BUFFER);
        self.accessors.push(json!({
            "bufferView": view,
            "componentType": UNSIGNED_INT,
            "count": mesh.triangles.len() * 3,
            "type": "SCALAR",
        }));
        let g = (position, self.accessors.len() - 1);
        self.geometry.insert(part, g);
        g
    }

    /// The material of a role, made on first use: the part's own for the
    /// assembly, one shared by all parts for each marking role.
    fn material(&mut self, part: usize, role: Role) -> usize {
        let key = (role == Role::Assembly).then_some(part);
        if let Some(&m) = self.material_of.get(&(key, role)) {
            return m;
        }
        let pbr = |rgba: [f64; 4], roughness: f64| json!({"baseColorFactor": rgba, "metallicFactor": 0.0, "roughnessFactor": roughness});
        self.materials.push(match role {
            Role::Assembly => {
                let p = &self.model.parts[part];
                let [r, g, b] = p.material.colour.map_or([0.6, 0.6, 0.6], |c| c.map(linear));
                json!({"name": p.name, "pbrMetallicRoughness": pbr([r, g, b, 1.0], p.material.roughness.unwrap_or(0.6))})
            }
            Role::Newest => json!({"name": "newest", "pbrMetallicRoughness": pbr([0.1, 0.7, 0.2, 1.0], 0.5)}),
            Role::Wrong => json!({"name": "wrong", "pbrMetallicRoughness": pbr([0.85, 0.1, 0.1, 1.0], 0.5)}),
            Role::Ghost => json!({
                "name": "ghost",
                "pbrMetallicRoughness": pbr([0.2, 0.55, 1.0, 0.35], 0.5),
                "alphaMode": "BLEND",
                "doubleSided": true,
            }),
        });
        let m = self.materials.len() - 1;
        self.material_of.insert((key, role), m);
        m
    }

    fn mesh(&mut self, part: usize, role: Role) -> usize {
        if let Some(&m) = self.mesh_of.get(&(part, role)) {
            return m;
        }
        let (position, indices) = self.geometry(part);
        let material = self.material(part, role);
        let name = &self.model.parts[part].name;
        self.meshes.push(json!({
            "name": if role == Role::Assembly { name.clone() } else { format!("{name} ({})", role.name()) },
            "primitives": [{
                "attributes": {"POSITION": position},
                "indices": indices,
                "material": material,
                "mode": TRIANGLES,
            }],
        }));
        let m = self.meshes.len() - 1;
        self.mesh_of.insert((part, role), m);
        m
    }

    fn node(&mut self, instance: usize, pose: &Isometry3<f64>, role: Role) -> usize {
        let inst = &self.model.instances[instance];
        let mesh = self.mesh(inst.part, role);
        let name = match role {
            Role::Ghost => format!("{} (correct pose)", inst.name),
            _ => inst.name.clone(),
        };
        let mut node = json!({
            "name": name,
            "mesh": mesh,
            "extras": {"asmc_instance": inst.name, "asmc_role": role.name()},
        });
        // glTF's default transform is the identity, and validators ask that
        // it not be written.
        let m = matrix(pose);
        if m != Matrix4::<f64>::identity().as_slice() {
            node["matrix"] = json!(m);
        }
        self.nodes.push(node);
        self.nodes.len() - 1
    }

    /// A scene of state `index`: its placed parts, and for an error the
    /// correct poses of the parts the step should have placed where they
    /// are not.
    fn scene(&mut self, index: usize) {
        let g = self.g;
        let s = g.state(index);
        let newest = g.newest(index);
        let mut roots = Vec::new();
        for (i, pose) in s.config.poses.iter().enumerate() {
            let Some(pose) = pose else { continue };
            let role = match (newest.contains(&i), s.kind) {
                (false, _) => Role::Assembly,
                (true, StateKind::Correct) => Role::Newest,
                (true, StateKind::Error) => Role::Wrong,
            };
            roots.push(self.node(i, pose, role));
        }
        if let Some(cause) = s.causes.first() {
            let then = g.state(cause.to);
            for i in g.newest(cause.to) {
                let Some(correct) = &then.config.poses[i] else {
                    continue;
                };
                let same = s.config.poses[i].as_ref().is_some_and(|p| {
                    (p.to_homogeneous() - correct.to_homogeneous()).abs().max() < 1e-9
                });
                if !same {
                    roots.push(self.node(i, correct, Role::Ghost));
                }
            }
        }
        self.scenes.push(json!({
            "name": s.id,
            "nodes": roots,
            "extras": {"asmc_state": s.id, "asmc_name": s.name, "asmc_kind": s.kind.as_str(), "asmc_class": s.index},
        }));
    }

    /// The binary glTF: a 12-byte header, the JSON chunk, the BIN chunk.
    fn glb(self) -> Result<Vec<u8>, TooLarge> {
        let doc = json!({
            "asset": {"version": "2.0", "generator": concat!("asmc ", env!("CARGO_PKG_VERSION"))},
            "scene": 0,
            "scenes": self.scenes,
            "nodes": self.nodes,
            "meshes": self.meshes,
            "materials": self.materials,
            "accessors": self.accessors,
            "bufferViews": self.views,
            "buffers": [{"byteLength": self.bin.len()}],
        });
        let mut text = serde_json::to_vec(&doc)
            .unwrap_or_else(|e| unreachable!("glTF documents always serialise: {e}"));
        while !text.len().is_multiple_of(4) {
            text.push(b' ');
        }
        let total = 12 + 8 + text.len() + 8 + self.bin.len();
        if u32::try_from(total).is_err() {
            return Err(TooLarge { bytes: total });
        }
        let mut out = Vec::with_capacity(total);
        out.extend_from_slice(b"glTF");
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&(total as u32).to_le_bytes());
        out.extend_from_slice(&(text.len() as u32).to_le_bytes());
        out.extend_from_slice(b"JSON");
        out.extend_from_slice(&text);
        out.extend_from_slice(&(self.bin.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&self.bin);
        Ok(out)
    }
}

/// A `.glb` counts its length in 32 bits.
#[derive(Debug, thiserror::Error)]
#[error("the glTF file would be {bytes} bytes, over the 4 GiB a .glb can hold; export one state per file")]
pub struct TooLarge {
    pub bytes: usize,
}

/// One `.glb` of the given states, a scene each, in the order given (the
/// first is the default scene).
pub fn glb(model: &Model, g: &ExtendedGraph, states: &[usize]) -> Result<Vec<u8>, TooLarge> {
    let mut doc = Document::new(model, g);
    for &s in states {
        doc.scene(s);
    }
    doc.glb()
}
