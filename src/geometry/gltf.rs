//! Reading part meshes from glTF 2.0: `.gltf` (JSON, with buffers in
//! `.bin` files beside it or in `data:` URIs) and `.glb` (binary, the
//! buffer in the file). The `gltf` crate parses and validates the JSON;
//! the GLB chunks, the buffers and the accessors are read here, with
//! checked arithmetic, so that no file can make the loader panic or read
//! outside the project (the crate's own importer would open any path or
//! URI a file names).
//!
//! glTF is y-up and in metres: positions are taken in metres whatever the
//! assembly's `units`, and turned into asmc's z-up frame by a quarter turn
//! about +x (glTF `(x, y, z)` is asmc `(x, -z, y)`), after the world
//! transform of the node that holds the mesh.

use std::path::{Path, PathBuf};

use base64::Engine as _;
use gltf::accessor::{DataType, Dimensions};
use gltf::mesh::Mode;
use nalgebra::{Matrix4, Point3};

use super::error::MeshError;
use super::mesh::TriMesh;
use super::raw::{MAX_MESH_BYTES, MAX_TRIANGLES};

/// A glTF file read and validated, its buffers loaded: the meshes of its
/// nodes are taken from it by [`GltfFile::mesh`], so that parts naming
/// several nodes of one file read and parse it once.
#[derive(Debug)]
pub struct GltfFile {
    document: gltf::Document,
    buffers: Vec<Vec<u8>>,
    /// The external buffer files read (inputs of a build, as the file is).
    pub buffer_files: Vec<PathBuf>,
    /// The file, for messages; empty for one parsed from memory.
    path: PathBuf,
    /// `mesh file `PATH``, how messages name the file.
    name: String,
}

/// Where an external buffer's URI leads, given the decoded relative path
/// and the folder of the `.gltf` file: `None` when it leaves the project.
pub type Confine<'a> = &'a dyn Fn(&Path, &str) -> Option<PathBuf>;

/// Reads the glTF file at `path` and the mesh of `node`, or of its only
/// mesh node when `node` is `None`.
pub fn load_gltf(
    path: &Path,
    node: Option<&str>,
    confine: Confine<'_>,
) -> Result<(TriMesh, Vec<PathBuf>), MeshError> {
    let file = GltfFile::open(path, confine)?;
    Ok((file.mesh(node)?, file.buffer_files))
}

impl GltfFile {
    /// Reads the glTF file at `path` (either kind, told apart by the
    /// content) with its buffers; external ones are looked up through
    /// `confine`.
    pub fn open(path: &Path, confine: Confine<'_>) -> Result<GltfFile, MeshError> {
        if !path.exists() {
            return Err(MeshError::NotFound {
                path: path.to_path_buf(),
            });
        }
        let bytes = super::raw::read_limited(path)?;
        let dir = path.parent().unwrap_or(Path::new(""));
        let mut files = Vec::new();
        // External buffers together may not pass the size limit either: the
        // limit is on what one mesh makes the loader hold.
        let mut budget = MAX_MESH_BYTES.saturating_sub(bytes.len() as u64);
        let mut external = |uri: &str| -> Result<Vec<u8>, MeshError> {
            let unreadable = |m: String| parse_error(Path::new(""), m);
            let decoded = percent_decode(uri).map_err(unreadable)?;
            let file = confine(dir, &decoded).ok_or_else(|| {
                unreadable(format!(
                    "buffer `{uri}` leaves the project directory; keep it beside the .gltf file"
                ))
            })?;
            let data = crate::input::read_capped(&file, budget).map_err(|e| match e {
                crate::input::ReadError::TooLarge { .. } => MeshError::TooLarge {
                    name: format!("mesh file `{}` with its buffers", path.display()),
                    what: format!("more than {} MiB", MAX_MESH_BYTES >> 20),
                    max: format!("{} MiB", MAX_MESH_BYTES >> 20),
                },
                crate::input::ReadError::Io(e) => {
                    unreadable(format!("cannot read buffer file `{}`: {e}", file.display()))
                }
            })?;
            budget -= data.len() as u64;
            files.push(file);
            Ok(data)
        };
        let name = format!("mesh file `{}`", path.display());
        let mut file = GltfFile::parse(&bytes, &name, &mut external)
            .map_err(|e| super::raw::naming(e, path))?;
        file.path = path.to_path_buf();
        file.buffer_files = files;
        Ok(file)
    }

    /// Parses glTF held in memory; `external` reads a buffer that is not
    /// in the file (its URI as written); `name` says in errors what it is.
    pub fn parse(
        bytes: &[u8],
        name: &str,
        external: &mut dyn FnMut(&str) -> Result<Vec<u8>, MeshError>,
    ) -> Result<GltfFile, MeshError> {
        let parse = |message: String| parse_error(Path::new(""), message);
        let (json, bin) = if bytes.starts_with(b"glTF") {
            split_glb(bytes).map_err(parse)?
        } else {
            (bytes, None)
        };
        let root: gltf::json::Root =
            gltf::json::deserialize::from_slice(json).map_err(|e| parse(e.to_string()))?;
        // gltf-json 1.4.1's validation indexes a primitive's POSITION
        // accessor before it checks that the accessor exists (a panic on a
        // file that names one too many): checked here first.
        primitive_accessors_exist(&root).map_err(parse)?;
        let document = gltf::Document::from_json(root).map_err(|e| parse(e.to_string()))?;
        let buffers = document
            .buffers()
            .map(|b| buffer_data(&b, bin, external))
            .collect::<Result<Vec<_>, MeshError>>()?;
        Ok(GltfFile {
            document,
            buffers,
            buffer_files: Vec::new(),
            path: PathBuf::new(),
            name: name.into(),
        })
    }

    /// The mesh of `node` and the mesh nodes below it, or of the file's
    /// only mesh node when `node` is `None`, in asmc's frame.
    pub fn mesh(&self, node: Option<&str>) -> Result<TriMesh, MeshError> {
        let parse = |message: String| parse_error(&self.path, message);
        let pieces = select(&self.document, node, &self.name)
            .map_err(|e| super::raw::naming(e, &self.path))?;
        let mut raw = Vec::new();
        let mut faces = Vec::new();
        for (n, world) in pieces {
            let label = node_label(&n);
            let mesh = n.mesh().expect("select keeps nodes with a mesh");
            for primitive in mesh.primitives() {
                read_primitive(
                    &primitive,
                    &world,
                    &self.buffers,
                    &label,
                    &mut raw,
                    &mut faces,
                )
                .map_err(parse)?;
            }
        }
        // Three corners a face: the fan of each is itself.
        super::raw::build(raw, faces, 1.0, &self.name)
    }
}

fn parse_error(path: &Path, message: String) -> MeshError {
    MeshError::Parse {
        path: path.to_path_buf(),
        format: "glTF",
        message,
    }
}

/// The JSON chunk and the BIN chunk of a GLB file, lengths checked.
fn split_glb(bytes: &[u8]) -> Result<(&[u8], Option<&[u8]>), String> {
    let word = |at: usize| -> Option<usize> {
        let b = bytes.get(at..at + 4)?;
        Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
    };
    let truncated = || "the GLB file is truncated".to_string();
    let version = word(4).ok_or_else(truncated)?;
    if version != 2 {
        return Err(format!("GLB version {version}; asmc reads glTF 2.0"));
    }
    let length = word(8).ok_or_else(truncated)?;
    if length > bytes.len() {
        return Err(format!(
            "the GLB header gives {length} bytes but the file has {}: it is truncated",
            bytes.len()
        ));
    }
    let mut chunks = Vec::new();
    let mut at = 12;
    while at < length {
        let (size, kind) = (
            word(at).ok_or_else(truncated)?,
            word(at + 4).ok_or_else(truncated)?,
        );
        let body = bytes
            .get(at + 8..)
            .and_then(|rest| rest.get(..size))
            .filter(|_| at + 8 + size <= length)
            .ok_or_else(|| format!("a GLB chunk of {size} bytes runs past the end of the file"))?;
        chunks.push((kind, body));
        at += 8 + size;
    }
    const JSON: usize = 0x4E4F534A;
    const BIN: usize = 0x004E4942;
    match chunks.as_slice() {
        [(JSON, json), rest @ ..] => Ok((json, rest.iter().find(|c| c.0 == BIN).map(|c| c.1))),
        _ => Err("the GLB file does not start with a JSON chunk".into()),
    }
}

fn buffer_data(
    buffer: &gltf::Buffer<'_>,
    bin: Option<&[u8]>,
    external: &mut dyn FnMut(&str) -> Result<Vec<u8>, MeshError>,
) -> Result<Vec<u8>, MeshError> {
    let index = buffer.index();
    let parse = |message: String| parse_error(Path::new(""), message);
    let data = match buffer.source() {
        gltf::buffer::Source::Bin => bin
            .ok_or_else(|| {
                parse(format!(
                    "buffer {index} is the GLB's BIN chunk, which the file lacks"
                ))
            })?
            .to_vec(),
        gltf::buffer::Source::Uri(uri) => {
            if let Some(rest) = uri.strip_prefix("data:") {
                let (_, payload) = rest
                    .split_once(";base64,")
                    .ok_or_else(|| parse(format!("buffer {index}: a data: URI must be base64")))?;
                base64::engine::general_purpose::STANDARD
                    .decode(payload)
                    .map_err(|e| {
                        parse(format!("buffer {index}: bad base64 in its data: URI: {e}"))
                    })?
            } else if has_scheme(uri) || uri.starts_with('/') || uri.starts_with('\\') {
                // http: and file: URIs included: a build reads only files of
                // the project, and nothing from the network.
                return Err(parse(format!(
                    "buffer {index} has URI `{uri}`; asmc reads buffers from data: URIs \
                     and relative paths only"
                )));
            } else {
                external(uri)?
            }
        }
    };
    if data.len() < buffer.length() {
        return Err(parse(format!(
            "buffer {index} has {} bytes, but its byteLength is {}",
            data.len(),
            buffer.length()
        )));
    }
    Ok(data)
}

/// `http:`, `file:`, `C:`: a scheme (or a drive) before any slash.
fn has_scheme(uri: &str) -> bool {
    uri.split(['/', '\\'])
        .next()
        .is_some_and(|first| first.contains(':'))
}

/// A URI's `%XX` escapes decoded (a space is `%20` in a glTF URI).
fn percent_decode(uri: &str) -> Result<String, String> {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let byte = uri
                .get(i + 1..i + 3)
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| format!("buffer URI `{uri}` has a bad % escape"))?;
            out.push(byte);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).map_err(|_| format!("buffer URI `{uri}` is not UTF-8"))
}

fn node_label(node: &gltf::Node<'_>) -> String {
    match node.name() {
        Some(n) => format!("node `{n}`"),
        None => format!("node {}", node.index()),
    }
}

/// The nodes whose meshes make the part, each with its world transform:
/// the named node and the mesh nodes below it, or the file's only mesh
/// node.
fn select<'a>(
    document: &'a gltf::Document,
    node: Option<&str>,
    name: &str,
) -> Result<Vec<(gltf::Node<'a>, Matrix4<f64>)>, MeshError> {
    let names = || -> Vec<String> {
        let mut v: Vec<String> = document
            .nodes()
            .filter_map(|n| n.name().map(str::to_string))
            .collect();
        v.sort();
        v.dedup();
        v
    };
    let roots: Vec<gltf::Node<'a>> = match node {
        Some(wanted) => {
            let found: Vec<_> = document
                .nodes()
                .filter(|n| n.name() == Some(wanted))
                .collect();
            match found.len() {
                0 => {
                    return Err(MeshError::NodeNotFound {
                        name: name.into(),
                        node: wanted.into(),
                        names: names(),
                    })
                }
                1 => found,
                count => {
                    return Err(MeshError::NodeAmbiguous {
                        name: name.into(),
                        node: wanted.into(),
                        count,
                    })
                }
            }
        }
        None => {
            let with_mesh: Vec<_> = document.nodes().filter(|n| n.mesh().is_some()).collect();
            if with_mesh.len() > 1 {
                return Err(MeshError::SeveralMeshes {
                    name: name.into(),
                    count: with_mesh.len(),
                    names: names(),
                });
            }
            with_mesh
        }
    };
    let parents = parents(document)?;
    let mut out = Vec::new();
    let mut stack = roots;
    while let Some(n) = stack.pop() {
        if n.mesh().is_some() {
            out.push((n.clone(), world_transform(document, &parents, n.index())));
        }
        stack.extend(n.children());
    }
    if out.is_empty() {
        return Err(match node {
            Some(wanted) => parse_error(
                Path::new(""),
                format!("node `{wanted}` holds no mesh, nor do the nodes below it"),
            ),
            None => MeshError::Empty { name: name.into() },
        });
    }
    out.sort_by_key(|(n, _)| n.index());
    Ok(out)
}

/// Each node's parent. The spec makes the node graph a forest; a node
/// with two parents, or a cycle, is refused (a cycle would never end the
/// walk above).
fn parents(document: &gltf::Document) -> Result<Vec<Option<usize>>, MeshError> {
    let mut parent = vec![None; document.nodes().len()];
    for n in document.nodes() {
        for c in n.children() {
            if parent[c.index()].replace(n.index()).is_some() || c.index() == n.index() {
                return Err(not_a_forest(c.index()));
            }
        }
    }
    for start in 0..parent.len() {
        let mut at = start;
        for _ in 0..=parent.len() {
            match parent[at] {
                Some(p) => at = p,
                None => break,
            }
        }
        if parent[at].is_some() {
            return Err(not_a_forest(start));
        }
    }
    Ok(parent)
}

fn not_a_forest(node: usize) -> MeshError {
    parse_error(
        Path::new(""),
        format!("node {node} has two parents or is its own ancestor"),
    )
}

/// The node's transform with its ancestors' applied, then glTF's y-up
/// turned into asmc's z-up.
fn world_transform(
    document: &gltf::Document,
    parents: &[Option<usize>],
    index: usize,
) -> Matrix4<f64> {
    let local = |i: usize| -> Matrix4<f64> {
        let n = document.nodes().nth(i).expect("index of a node");
        // glTF matrices are column-major: m[column][row].
        let m = n.transform().matrix();
        Matrix4::from_fn(|r, c| f64::from(m[c][r]))
    };
    let mut world = local(index);
    let mut at = index;
    while let Some(p) = parents[at] {
        world = local(p) * world;
        at = p;
    }
    #[rustfmt::skip]
    let y_up_to_z_up = Matrix4::new(
        1.0, 0.0, 0.0, 0.0,
        0.0, 0.0, -1.0, 0.0,
        0.0, 1.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 1.0,
    );
    y_up_to_z_up * world
}

/// Appends a primitive's positions, transformed, and its triangles.
fn read_primitive(
    primitive: &gltf::Primitive<'_>,
    world: &Matrix4<f64>,
    buffers: &[Vec<u8>],
    label: &str,
    raw: &mut Vec<[f64; 3]>,
    faces: &mut Vec<Vec<i64>>,
) -> Result<(), String> {
    if primitive.mode() != Mode::Triangles {
        return Err(format!(
            "{label} has a primitive of mode {:?}; asmc reads only triangles (mode 4)",
            primitive.mode()
        ));
    }
    let positions = primitive
        .get(&gltf::Semantic::Positions)
        .ok_or_else(|| format!("{label} has a primitive without POSITION"))?;
    if positions.data_type() != DataType::F32 || positions.dimensions() != Dimensions::Vec3 {
        return Err(format!("{label}: POSITION must be float VEC3"));
    }
    let offset = raw.len() as i64;
    for bytes in elements(&positions, buffers, label)? {
        let c = |k: usize| {
            f64::from(f32::from_le_bytes([
                bytes[4 * k],
                bytes[4 * k + 1],
                bytes[4 * k + 2],
                bytes[4 * k + 3],
            ]))
        };
        let p = world.transform_point(&Point3::new(c(0), c(1), c(2)));
        raw.push([p.x, p.y, p.z]);
    }
    let indices: Vec<i64> = match primitive.indices() {
        None => (0..positions.count() as i64).collect(),
        Some(a) => {
            let width = match (a.data_type(), a.dimensions()) {
                (DataType::U8, Dimensions::Scalar) => 1,
                (DataType::U16, Dimensions::Scalar) => 2,
                (DataType::U32, Dimensions::Scalar) => 4,
                _ => return Err(format!("{label}: indices must be unsigned integer SCALAR")),
            };
            elements(&a, buffers, label)?
                .map(|b| {
                    let mut le = [0u8; 4];
                    le[..width].copy_from_slice(&b[..width]);
                    i64::from(u32::from_le_bytes(le))
                })
                .collect()
        }
    };
    if !indices.len().is_multiple_of(3) {
        return Err(format!(
            "{label}: {} indices is not a whole number of triangles",
            indices.len()
        ));
    }
    if (faces.len() + indices.len() / 3) > MAX_TRIANGLES {
        return Err(format!(
            "{label}: more than {MAX_TRIANGLES} triangles, the limit of a mesh"
        ));
    }
    // Out-of-range indices are left for `build`, which names them.
    faces.extend(
        indices
            .chunks_exact(3)
            .map(|t| t.iter().map(|&i| offset + i).collect()),
    );
    Ok(())
}

/// The bytes of each element of a (non-sparse) accessor, bounds checked
/// against its buffer view and the view against its buffer.
fn elements<'b>(
    accessor: &gltf::Accessor<'_>,
    buffers: &'b [Vec<u8>],
    label: &str,
) -> Result<impl Iterator<Item = &'b [u8]>, String> {
    let index = accessor.index();
    if accessor.sparse().is_some() {
        return Err(format!(
            "{label}: accessor {index} is sparse, which asmc does not read"
        ));
    }
    let view = accessor
        .view()
        .ok_or_else(|| format!("{label}: accessor {index} has no buffer view"))?;
    let buffer = &buffers[view.buffer().index()];
    let bad = || format!("{label}: accessor {index} reaches past the end of its buffer");
    let view_bytes = view
        .offset()
        .checked_add(view.length())
        .and_then(|end| buffer.get(view.offset()..end))
        .ok_or_else(bad)?;
    let size = accessor.size();
    let stride = view.stride().unwrap_or(size).max(size);
    let count = accessor.count();
    let needed = match count {
        0 => 0,
        n => (n - 1)
            .checked_mul(stride)
            .and_then(|b| b.checked_add(size))
            .ok_or_else(bad)?,
    };
    let data = accessor
        .offset()
        .checked_add(needed)
        .and_then(|end| view_bytes.get(accessor.offset()..end))
        .ok_or_else(bad)?;
    Ok((0..count).map(move |i| &data[i * stride..i * stride + size]))
}

/// Every accessor a mesh primitive names is in the file.
fn primitive_accessors_exist(root: &gltf::json::Root) -> Result<(), String> {
    let count = root.accessors.len();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            let named = primitive
                .attributes
                .values()
                .chain(primitive.indices.as_ref())
                .map(|a| a.value());
            if let Some(missing) = named.into_iter().find(|&a| a >= count) {
                return Err(format!(
                    "mesh {m}, primitive {p} names accessor {missing}, but the file has {count} accessors"
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_primitive_naming_a_missing_accessor_is_an_error_not_a_panic() {
        // Found by the fuzzer: "accessors" misspelt, so there are none.
        let bytes = include_bytes!("../../tests/fixtures/gltf/fuzz-position-accessor-missing.gltf");
        let mut no_files = |uri: &str| -> Result<Vec<u8>, MeshError> {
            Err(MeshError::NotFound { path: uri.into() })
        };
        let Err(err) = GltfFile::parse(bytes, "fuzzed", &mut no_files) else {
            panic!("a primitive with no accessor loaded");
        };
        assert!(
            err.to_string()
                .contains("names accessor 0, but the file has 0 accessors"),
            "{err}"
        );
    }

    /// A glTF of one node holding a triangle, its buffer in a data: URI.
    fn triangle_gltf(extra_nodes: &str) -> String {
        let mut bin = Vec::new();
        for c in [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
            bin.extend(c.to_le_bytes());
        }
        for i in [0u16, 1, 2] {
            bin.extend(i.to_le_bytes());
        }
        let uri = base64::engine::general_purpose::STANDARD.encode(&bin);
        format!(
            r#"{{"asset":{{"version":"2.0"}},
            "buffers":[{{"byteLength":42,"uri":"data:application/octet-stream;base64,{uri}"}}],
            "bufferViews":[{{"buffer":0,"byteLength":36}},{{"buffer":0,"byteOffset":36,"byteLength":6}}],
            "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
                         {{"bufferView":1,"componentType":5123,"count":3,"type":"SCALAR"}}],
            "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1}}]}}],
            "nodes":[{{"name":"tri","mesh":0,"translation":[0,0,2]}}{extra_nodes}]}}"#
        )
    }

    fn no_files(uri: &str) -> Result<Vec<u8>, MeshError> {
        Err(parse_error(Path::new(""), format!("no file {uri}")))
    }

    fn parse_gltf(bytes: &[u8], node: Option<&str>) -> Result<TriMesh, MeshError> {
        GltfFile::parse(bytes, "m", &mut no_files)?.mesh(node)
    }

    #[test]
    fn data_uri_triangle_is_turned_z_up() {
        let m = parse_gltf(triangle_gltf("").as_bytes(), None).unwrap();
        assert_eq!(m.triangles, vec![[0, 1, 2]]);
        // glTF (x, y, z) + translation (0, 0, 2) is asmc (x, -z, y).
        let got: Vec<[f64; 3]> = m.vertices.iter().map(|p| [p.x, p.y, p.z]).collect();
        assert_eq!(
            got,
            vec![[0.0, -2.0, 0.0], [1.0, -2.0, 0.0], [0.0, -2.0, 1.0]]
        );
    }

    #[test]
    fn several_mesh_nodes_need_a_node_name() {
        let two = triangle_gltf(r#",{"name":"other","mesh":0}"#);
        let e = parse_gltf(two.as_bytes(), None).unwrap_err();
        assert!(
            matches!(&e, MeshError::SeveralMeshes { count: 2, names, .. } if names == &["other", "tri"]),
            "{e}"
        );
        let m = parse_gltf(two.as_bytes(), Some("other")).unwrap();
        assert_eq!(m.vertices[2], Point3::new(0.0, 0.0, 1.0));
        let e = parse_gltf(two.as_bytes(), Some("trj")).unwrap_err();
        assert!(matches!(e, MeshError::NodeNotFound { .. }), "{e}");
    }

    #[test]
    fn bad_files_are_errors_not_panics() {
        let good = triangle_gltf("");
        for (bad, says) in [
            (
                good.replace(r#""count":3,"type":"VEC3""#, r#""count":4,"type":"VEC3""#),
                "past the end",
            ),
            (
                good.replace(r#""indices":1"#, r#""indices":1,"mode":1"#),
                "mode",
            ),
            (
                good.replace(r#""byteLength":42"#, r#""byteLength":420"#),
                "byteLength",
            ),
            (
                good.replace(
                    "data:application/octet-stream;base64,",
                    "http://example.com/",
                ),
                "relative paths only",
            ),
            (
                good.replace("data:application/octet-stream;base64,", "x.bin#"),
                "no file",
            ),
            (
                good.replace(r#""translation":[0,0,2]"#, r#""children":[0]"#),
                "ancestor",
            ),
            (
                good.replace(r#""bufferView":1"#, r#""bufferView":7"#),
                "bufferView",
            ),
        ] {
            let e = parse_gltf(bad.as_bytes(), None).unwrap_err();
            assert!(e.to_string().contains(says), "{says}: {e}");
        }
        let e = parse_gltf(b"glTF\x02\0\0\0\xff\0\0\0", None).unwrap_err();
        assert!(e.to_string().contains("truncated"), "{e}");
    }

    #[test]
    fn an_index_out_of_range_is_named() {
        let mut bin = Vec::new();
        for c in [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
            bin.extend(c.to_le_bytes());
        }
        let good = triangle_gltf("");
        let patched = good.replace(
            &base64::engine::general_purpose::STANDARD.encode({
                let mut b = bin.clone();
                for i in [0u16, 1, 2] {
                    b.extend(i.to_le_bytes());
                }
                b
            }),
            &base64::engine::general_purpose::STANDARD.encode({
                for i in [0u16, 1, 9] {
                    bin.extend(i.to_le_bytes());
                }
                bin
            }),
        );
        let e = parse_gltf(patched.as_bytes(), None).unwrap_err();
        assert!(
            matches!(
                e,
                MeshError::IndexOutOfRange {
                    vertex: 9,
                    count: 3,
                    ..
                }
            ),
            "{e}"
        );
    }

    #[test]
    fn percent_escapes_and_schemes() {
        assert_eq!(percent_decode("a%20b.bin").unwrap(), "a b.bin");
        assert!(percent_decode("a%2").is_err());
        assert!(has_scheme("http://x/y.bin") && has_scheme("C:\\x.bin"));
        assert!(!has_scheme("sub/x:y.bin") && !has_scheme("x.bin"));
    }

    /// Deterministic random bytes, alone and after a GLB header, must never
    /// panic.
    #[test]
    fn garbage_never_panics() {
        let mut rng = crate::geometry::sampling::SplitMix64::new(7);
        let good = triangle_gltf("");
        for round in 0..400 {
            let mut data: Vec<u8> = match round % 3 {
                0 => b"glTF\x02\0\0\0".to_vec(),
                1 => good.as_bytes().to_vec(),
                _ => Vec::new(),
            };
            if round % 3 == 1 {
                // Flip a few bytes of a valid file.
                for _ in 0..3 {
                    let at = (rng.next_u64() % data.len() as u64) as usize;
                    data[at] = rng.next_u64() as u8;
                }
            } else {
                let len = (rng.next_u64() % 200) as usize;
                data.extend((0..len).map(|_| rng.next_u64() as u8));
            }
            let _ = parse_gltf(&data, None);
        }
    }
}
