//! Reading part meshes from STL (ascii and binary), OBJ and PLY (ascii and
//! binary) files, and glTF through [`super::gltf`]. Garbage input gives a
//! [`MeshError`], never a panic.

use std::io::{BufReader, Cursor};
use std::path::Path;

use ply_rs::parser::Parser;
use ply_rs::ply::Property;

pub use super::error::MeshError;
use super::mesh::TriMesh;
use super::raw::{build, naming, read_limited, too_many_triangles, Raw, MAX_FILE_VERTICES};
pub use super::raw::{MAX_MESH_BYTES, MAX_TRIANGLES};

/// The extensions [`load_mesh`] reads, lower case.
pub const SUPPORTED_EXTENSIONS: [&str; 5] = ["stl", "obj", "ply", "gltf", "glb"];

/// Whether `path` names a glTF file (`.gltf` or `.glb`, any case), which
/// has nodes to pick from and its own units.
pub fn is_gltf(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("gltf") || e.eq_ignore_ascii_case("glb"))
}

/// Reads the mesh at `path` and multiplies every coordinate by `scale`
/// (e.g. 0.001 for a file in millimetres), then validates it. Polygons are
/// split into triangle fans. The format is chosen by the extension, in any
/// case. A glTF file is in metres by its spec, so `scale` does not apply
/// to it; its only mesh node is read, its buffers from wherever they
/// point (the resolver confines them with [`super::gltf::load_gltf`]).
pub fn load_mesh(path: &Path, scale: f64) -> Result<TriMesh, MeshError> {
    if !(scale.is_finite() && scale > 0.0) {
        return Err(MeshError::InvalidScale { scale });
    }
    if is_gltf(path) {
        let anywhere = |dir: &Path, rel: &str| Some(dir.join(rel));
        return super::gltf::load_gltf(path, None, &anywhere).map(|(mesh, _)| mesh);
    }
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    let Some(format) = MeshFormat::from_extension(&ext) else {
        return Err(MeshError::UnsupportedFormat {
            path: path.to_path_buf(),
            ext: if ext.is_empty() { "(none)".into() } else { ext },
        });
    };
    if !path.exists() {
        return Err(MeshError::NotFound {
            path: path.to_path_buf(),
        });
    }
    let bytes = read_limited(path)?;
    let name = format!("mesh file `{}`", path.display());
    parse_mesh(&bytes, format, scale, &name).map_err(|e| naming(e, path))
}

/// The formats [`parse_mesh`] reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshFormat {
    Stl,
    Obj,
    Ply,
}

impl MeshFormat {
    /// The format of a lower-case STL, OBJ or PLY extension (glTF has its
    /// own loader, [`super::gltf`]).
    pub fn from_extension(ext: &str) -> Option<MeshFormat> {
        match ext {
            "stl" => Some(MeshFormat::Stl),
            "obj" => Some(MeshFormat::Obj),
            "ply" => Some(MeshFormat::Ply),
            _ => None,
        }
    }
}

/// Parses mesh file contents held in memory; `name` says in errors what
/// they came from. As [`load_mesh`] after the file is read; a parse error
/// names no path.
pub fn parse_mesh(
    bytes: &[u8],
    format: MeshFormat,
    scale: f64,
    name: &str,
) -> Result<TriMesh, MeshError> {
    if !(scale.is_finite() && scale > 0.0) {
        return Err(MeshError::InvalidScale { scale });
    }
    let parse_error = |format: &'static str| {
        move |message: String| MeshError::Parse {
            path: std::path::PathBuf::new(),
            format,
            message,
        }
    };
    let (vertices, polygons) = match format {
        MeshFormat::Stl => parse_stl(bytes, name)?.map_err(parse_error("STL"))?,
        MeshFormat::Obj => parse_obj(bytes).map_err(parse_error("OBJ"))?,
        MeshFormat::Ply => parse_ply(bytes, name)?.map_err(parse_error("PLY"))?,
    };
    build(vertices, polygons, scale, name)
}

/// The outer error is a limit, the inner one a parse failure (which gets
/// the file's path added).
fn parse_stl(bytes: &[u8], name: &str) -> Result<Result<Raw, String>, MeshError> {
    let mut data = bytes.to_vec();
    // Many binary STL files start their 80-byte header with "solid", which
    // stl_io takes for ascii. A size that matches the binary layout exactly
    // settles it: blank the header (binary readers ignore it).
    if data.len() >= 84 {
        let n = u32::from_le_bytes([data[80], data[81], data[82], data[83]]) as u64;
        if 84 + 50 * n == data.len() as u64 {
            if n > MAX_TRIANGLES as u64 {
                return Err(too_many_triangles(name, n));
            }
            data[..80].fill(0);
        }
    }
    Ok(read_stl(data))
}

fn read_stl(data: Vec<u8>) -> Result<Raw, String> {
    let mesh = stl_io::read_stl(&mut Cursor::new(data)).map_err(|e| e.to_string())?;
    let vertices = mesh
        .vertices
        .iter()
        .map(|v| [f64::from(v[0]), f64::from(v[1]), f64::from(v[2])])
        .collect();
    let faces = mesh
        .faces
        .iter()
        .map(|f| f.vertices.iter().map(|&i| i as i64).collect())
        .collect();
    Ok((vertices, faces))
}

/// The OBJ file without its texture coordinates (`vt`) and normals
/// (`vn`): the loader does not use them, and tobj 4.0 multiplies their
/// indices unchecked, so a huge negative one overflows (found by fuzzing).
fn positions_and_faces(bytes: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(bytes.len());
    for line in bytes.split_inclusive(|&b| b == b'\n') {
        let keyword = std::str::from_utf8(line)
            .ok()
            .and_then(|l| l.split_whitespace().next());
        if !matches!(keyword, Some("vt" | "vn")) {
            out.extend_from_slice(line);
        }
    }
    out
}

fn parse_obj(bytes: &[u8]) -> Result<Raw, String> {
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ..Default::default()
    };
    // Materials do not matter for geometry; an `mtllib` line must not make
    // loading fail, so every material file "loads" as empty.
    let geometry = positions_and_faces(bytes);
    let (models, _materials) =
        tobj::load_obj_buf(&mut BufReader::new(&geometry[..]), &options, |_| {
            Ok((Vec::new(), Default::default()))
        })
        .map_err(|e| e.to_string())?;
    let mut vertices = Vec::new();
    let mut faces = Vec::new();
    for model in &models {
        let offset = vertices.len() as i64;
        let m = &model.mesh;
        if m.positions.len() % 3 != 0 {
            return Err(format!(
                "object `{}` has a truncated vertex list",
                model.name
            ));
        }
        vertices.extend(
            m.positions
                .chunks_exact(3)
                .map(|p| [f64::from(p[0]), f64::from(p[1]), f64::from(p[2])]),
        );
        if m.indices.len() % 3 != 0 {
            return Err(format!("object `{}` has a truncated face list", model.name));
        }
        faces.extend(
            m.indices
                .chunks_exact(3)
                .map(|t| t.iter().map(|&i| offset + i64::from(i)).collect()),
        );
    }
    Ok((vertices, faces))
}

/// As [`parse_stl`]: the element counts of the header are checked
/// against the limits before the body is read.
fn parse_ply(bytes: &[u8], name: &str) -> Result<Result<Raw, String>, MeshError> {
    if let Err(e) = header_numbers_fit(bytes) {
        return Ok(Err(e));
    }
    let parser = Parser::<PlyElement>::new();
    let mut reader = BufReader::new(bytes);
    let header = match parser.read_header(&mut reader) {
        Ok(h) => h,
        Err(e) => return Ok(Err(e.to_string())),
    };
    for (element, max) in [("vertex", MAX_FILE_VERTICES), ("face", MAX_TRIANGLES)] {
        if let Some(def) = header.elements.get(element) {
            if def.count > max {
                return Err(MeshError::TooLarge {
                    name: name.into(),
                    what: format!("{} {element} elements", def.count),
                    max: format!("{max} {element} elements"),
                });
            }
        }
    }
    let mut total = 0usize;
    for (element, def) in &header.elements {
        // Such an element takes no bytes, so its count alone would
        // decide how long reading takes.
        if def.count > 0 && def.properties.is_empty() {
            return Ok(Err(format!(
                "element `{element}` has {} entries but no properties",
                def.count
            )));
        }
        total = total.saturating_add(def.count);
    }
    if total > MAX_FILE_VERTICES + MAX_TRIANGLES {
        return Err(MeshError::TooLarge {
            name: name.into(),
            what: format!("{total} elements"),
            max: format!("{} elements", MAX_FILE_VERTICES + MAX_TRIANGLES),
        });
    }
    Ok(read_ply_body(&parser, &mut reader, header))
}

/// ply-rs unwraps the numbers of `format` and `element` lines as `u64`
/// and panics on a longer one; such a header is refused here first.
fn header_numbers_fit(bytes: &[u8]) -> Result<(), String> {
    for (n, line) in bytes.split(|&b| b == b'\n').enumerate() {
        if line.starts_with(b"end_header") {
            break;
        }
        if !(line.starts_with(b"format") || line.starts_with(b"element")) {
            continue;
        }
        for digits in line.split(|b| !b.is_ascii_digit()) {
            let fits =
                std::str::from_utf8(digits).is_ok_and(|d| d.is_empty() || d.parse::<u64>().is_ok());
            if !fits {
                return Err(format!(
                    "line {}: a number in the header is too large",
                    n + 1
                ));
            }
        }
    }
    Ok(())
}

/// What the loader keeps of one PLY element: a vertex's coordinates and a
/// face's index list. ply-rs's default element is a map holding every
/// property under its name, several times the size.
#[derive(Debug, Default)]
struct PlyElement {
    xyz: [Option<f64>; 3],
    /// `Some(None)`: the list exists but does not hold integers.
    indices: Option<Option<Vec<i64>>>,
}

impl ply_rs::ply::PropertyAccess for PlyElement {
    fn new() -> Self {
        PlyElement::default()
    }

    fn set_property(&mut self, name: String, property: Property) {
        match name.as_str() {
            "x" => self.xyz[0] = scalar(&property),
            "y" => self.xyz[1] = scalar(&property),
            "z" => self.xyz[2] = scalar(&property),
            "vertex_indices" | "vertex_index" => self.indices = Some(index_list(&property)),
            _ => {}
        }
    }
}

fn read_ply_body(
    parser: &Parser<PlyElement>,
    reader: &mut BufReader<&[u8]>,
    header: ply_rs::ply::Header,
) -> Result<Raw, String> {
    let mut payload = parser
        .read_payload(reader, &header)
        .map_err(|e| e.to_string())?;
    let vertex_elements = payload
        .remove("vertex")
        .ok_or("the file has no `vertex` element")?;
    let mut vertices = Vec::with_capacity(vertex_elements.len());
    for (i, v) in vertex_elements.iter().enumerate() {
        let mut xyz = [0.0; 3];
        for ((c, value), axis) in xyz.iter_mut().zip(v.xyz).zip(["x", "y", "z"]) {
            *c = value.ok_or_else(|| format!("vertex {i} has no numeric `{axis}` property"))?;
        }
        vertices.push(xyz);
    }
    drop(vertex_elements);
    let face_elements = payload
        .remove("face")
        .ok_or("the file has no `face` element")?;
    let mut faces = Vec::with_capacity(face_elements.len());
    for (i, f) in face_elements.into_iter().enumerate() {
        let indices = f
            .indices
            .ok_or_else(|| format!("face {i} has no `vertex_indices` or `vertex_index` list"))?
            .ok_or_else(|| format!("face {i}: `vertex_indices` is not a list of integers"))?;
        if indices.len() < 3 {
            return Err(format!(
                "face {i} has {} vertices; a face needs at least 3",
                indices.len()
            ));
        }
        faces.push(indices);
    }
    Ok((vertices, faces))
}

fn scalar(p: &Property) -> Option<f64> {
    Some(match *p {
        Property::Char(v) => f64::from(v),
        Property::UChar(v) => f64::from(v),
        Property::Short(v) => f64::from(v),
        Property::UShort(v) => f64::from(v),
        Property::Int(v) => f64::from(v),
        Property::UInt(v) => f64::from(v),
        Property::Float(v) => f64::from(v),
        Property::Double(v) => v,
        _ => return None,
    })
}

fn index_list(p: &Property) -> Option<Vec<i64>> {
    Some(match p {
        Property::ListChar(v) => v.iter().map(|&i| i64::from(i)).collect(),
        Property::ListUChar(v) => v.iter().map(|&i| i64::from(i)).collect(),
        Property::ListShort(v) => v.iter().map(|&i| i64::from(i)).collect(),
        Property::ListUShort(v) => v.iter().map(|&i| i64::from(i)).collect(),
        Property::ListInt(v) => v.iter().map(|&i| i64::from(i)).collect(),
        Property::ListUInt(v) => v.iter().map(|&i| i64::from(i)).collect(),
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::primitives::box_mesh;
    use crate::geometry::write::write_binary_stl;
    use std::io::Write;

    fn write(dir: &tempfile::TempDir, name: &str, data: &[u8]) -> std::path::PathBuf {
        let p = dir.path().join(name);
        std::fs::File::create(&p).unwrap().write_all(data).unwrap();
        p
    }

    const ASCII_STL: &str = "solid t
facet normal 0 0 1
 outer loop
  vertex 0 0 0
  vertex 10 0 0
  vertex 0 10 0
 endloop
endfacet
facet normal 0 0 1
 outer loop
  vertex 10 0 0
  vertex 10 10 0
  vertex 0 10 0
 endloop
endfacet
endsolid t
";

    #[test]
    fn ascii_stl_with_scale() {
        let d = tempfile::tempdir().unwrap();
        let p = write(&d, "a.STL", ASCII_STL.as_bytes());
        let m = load_mesh(&p, 0.001).unwrap();
        assert_eq!(m.triangles.len(), 2);
        assert_eq!(m.vertices.len(), 4);
        assert!((m.area() - 1e-4).abs() < 1e-12);
    }

    #[test]
    fn binary_stl_round_trip_even_with_solid_header() {
        let d = tempfile::tempdir().unwrap();
        let b = box_mesh(0.25, 0.5, 1.0).unwrap();
        let mut bytes = Vec::new();
        write_binary_stl(&b, &mut bytes).unwrap();
        let p = write(&d, "b.stl", &bytes);
        let m = load_mesh(&p, 1.0).unwrap();
        assert_eq!(m.triangles.len(), 12);
        assert_eq!(m.vertices.len(), 8);
        assert!((m.area() - b.area()).abs() < 1e-6);
        bytes[..6].copy_from_slice(b"solid ");
        let p = write(&d, "c.stl", &bytes);
        assert_eq!(load_mesh(&p, 1.0).unwrap().triangles.len(), 12);
    }

    #[test]
    fn obj_with_quads_materials_and_negative_indices() {
        let d = tempfile::tempdir().unwrap();
        let obj = "mtllib nothing.mtl\no quad\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nusemtl red\nf 1 2 3 4\no tri\nv 0 0 1\nv 1 0 1\nv 0 1 1\nf -3 -2 -1\n";
        let p = write(&d, "q.obj", obj.as_bytes());
        let m = load_mesh(&p, 2.0).unwrap();
        assert_eq!(m.triangles.len(), 3);
        assert!((m.area() - (4.0 + 2.0)).abs() < 1e-12);
    }

    #[test]
    fn obj_index_out_of_range_is_an_error() {
        let d = tempfile::tempdir().unwrap();
        let p = write(&d, "bad.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
        assert!(load_mesh(&p, 1.0).is_err());
    }

    #[test]
    fn ascii_ply_with_polygon_and_either_index_name() {
        let d = tempfile::tempdir().unwrap();
        for prop in ["vertex_indices", "vertex_index"] {
            let ply = format!(
                "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int {prop}\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n"
            );
            let p = write(&d, "q.ply", ply.as_bytes());
            let m = load_mesh(&p, 1.0).unwrap();
            assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        }
    }

    #[test]
    fn binary_ply() {
        let d = tempfile::tempdir().unwrap();
        let mut data = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty double x\nproperty double y\nproperty double z\nelement face 1\nproperty list uchar uint vertex_indices\nend_header\n".to_vec();
        for v in [[0.0f64, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0]] {
            for c in v {
                data.extend(c.to_le_bytes());
            }
        }
        data.push(3);
        for i in [0u32, 1, 2] {
            data.extend(i.to_le_bytes());
        }
        let p = write(&d, "b.ply", &data);
        let m = load_mesh(&p, 1.0).unwrap();
        assert_eq!(m.triangles, vec![[0, 1, 2]]);
        assert!((m.area() - 2.0).abs() < 1e-12);
    }

    #[test]
    fn ply_index_out_of_range_and_missing_faces() {
        let d = tempfile::tempdir().unwrap();
        let head = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n";
        let bad = format!("{head}element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n");
        let e = load_mesh(&write(&d, "a.ply", bad.as_bytes()), 1.0).unwrap_err();
        assert!(
            matches!(
                e,
                MeshError::IndexOutOfRange {
                    vertex: 5,
                    count: 3,
                    ..
                }
            ),
            "{e}"
        );
        let none = format!("{head}end_header\n0 0 0\n1 0 0\n0 1 0\n");
        let e = load_mesh(&write(&d, "b.ply", none.as_bytes()), 1.0).unwrap_err();
        assert!(e.to_string().contains("no `face` element"), "{e}");
    }

    #[test]
    fn errors_are_specific() {
        let d = tempfile::tempdir().unwrap();
        let e = load_mesh(&d.path().join("missing.stl"), 1.0).unwrap_err();
        assert!(matches!(e, MeshError::NotFound { .. }));
        assert!(e.to_string().contains("does not exist"));
        let e = load_mesh(&write(&d, "x.step", b"{}"), 1.0).unwrap_err();
        assert!(
            e.to_string().contains(".stl, .obj, .ply, .gltf and .glb"),
            "{e}"
        );
        let dir = d.path().join("dir.stl");
        std::fs::create_dir(&dir).unwrap();
        assert!(matches!(
            load_mesh(&dir, 1.0),
            Err(MeshError::Unreadable { .. })
        ));
        let e = load_mesh(&write(&d, "e.obj", b"# nothing\nv 0 0 0\n"), 1.0).unwrap_err();
        assert!(matches!(e, MeshError::Empty { .. }), "{e}");
        let e = load_mesh(
            &write(&d, "n.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
            f64::NAN,
        )
        .unwrap_err();
        assert!(matches!(e, MeshError::InvalidScale { .. }));
        let e = load_mesh(
            &write(&d, "i.obj", b"v 0 0 inf\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
            1.0,
        );
        assert!(e.is_err());
        let e = load_mesh(&write(&d, "g.stl", b"solid x\nfacet banana\n"), 1.0).unwrap_err();
        assert!(matches!(e, MeshError::Parse { format: "STL", .. }), "{e}");
    }

    #[test]
    fn polygons_count_as_their_fan_triangles_against_the_limit() {
        // One face of MAX_TRIANGLES + 3 corners is MAX_TRIANGLES + 1
        // triangles, in a 20 MB file well under the size limit.
        let corners = MAX_TRIANGLES + 3;
        let mut data = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uint uint vertex_indices\nend_header\n".to_vec();
        for v in [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
            for c in v {
                data.extend(c.to_le_bytes());
            }
        }
        data.extend((corners as u32).to_le_bytes());
        for i in 0..corners {
            data.extend((i as u32 % 3).to_le_bytes());
        }
        let e = parse_mesh(&data, MeshFormat::Ply, 1.0, "big").unwrap_err();
        assert!(matches!(e, MeshError::TooLarge { .. }), "{e}");
        assert!(e.to_string().contains("5000001 triangles"), "{e}");
    }

    /// Found by fuzzing: tobj overflowed on a normal index far below zero.
    #[test]
    fn obj_normal_and_texture_indices_are_ignored() {
        let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nvt 0 0\nf 1/-99999999999999999/-9223372036854775807 2/1/1 3/1/1\n";
        let m = parse_mesh(obj.as_bytes(), MeshFormat::Obj, 1.0, "m").expect("loads");
        assert_eq!(m.triangles.len(), 1);
        let crlf = obj.replace('\n', "\r\n");
        assert!(parse_mesh(crlf.as_bytes(), MeshFormat::Obj, 1.0, "m").is_ok());
    }

    /// Found by fuzzing: ply-rs panicked on a header number beyond u64,
    /// and an element without properties would be "read" billions of
    /// times from no bytes at all.
    #[test]
    fn ply_headers_that_ply_rs_cannot_take_are_errors() {
        let long = "8".repeat(200);
        for header in [
            format!("ply\nformat binary_little_endian {long}\nend_header\n"),
            format!("ply\nformat ascii 1.{long}\nend_header\n"),
            format!("ply\nformat ascii 1.0\nelement vertex {long}\nproperty float x\nend_header\n"),
            "ply\nformat binary_little_endian 1.0\nelement nothing 4000000000\nend_header\n".into(),
        ] {
            let e = parse_mesh(header.as_bytes(), MeshFormat::Ply, 1.0, "m").unwrap_err();
            assert!(
                matches!(e, MeshError::Parse { .. } | MeshError::TooLarge { .. }),
                "{e}"
            );
        }
        // A long number in a comment is only text.
        let ply = "ply\nformat ascii 1.0\ncomment 99999999999999999999999\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
        assert!(parse_mesh(ply.as_bytes(), MeshFormat::Ply, 1.0, "m").is_ok());
    }

    /// Deterministic random bytes (and random bytes after a valid header)
    /// must never panic.
    #[test]
    fn garbage_never_panics() {
        let d = tempfile::tempdir().unwrap();
        let mut rng = crate::geometry::sampling::SplitMix64::new(99);
        let prefixes: [&[u8]; 6] = [
            b"",
            b"solid x\n",
            b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n",
            b"ply\nformat binary_little_endian 1.0\nelement vertex 300000000\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uint int vertex_indices\nend_header\n",
            b"v 1 2 3\nf ",
            b"\x00\x00\x00",
        ];
        for round in 0..300 {
            let len = (rng.next_u64() % 400) as usize;
            let mut data = prefixes[round % prefixes.len()].to_vec();
            data.extend((0..len).map(|_| rng.next_u64() as u8));
            // Binary STL with a face count that does not match the length.
            if round % 7 == 0 && data.len() >= 84 {
                data[80..84].copy_from_slice(&u32::MAX.to_le_bytes());
            }
            for ext in SUPPORTED_EXTENSIONS {
                let p = write(&d, &format!("g.{ext}"), &data);
                let _ = load_mesh(&p, 1.0);
            }
        }
    }
}
