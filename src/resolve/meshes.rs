//! Mesh files named by parts: opened and validated while checking, so a
//! broken file is a diagnostic on the `mesh` line, not a build failure.

use super::confine::Reach;
use crate::diagnostics::{codes, suggest, Diagnostic, Diagnostics};
use crate::geometry::gltf::GltfFile;
use crate::geometry::load::is_gltf;
use crate::geometry::TriMesh;
use crate::geometry::{load_mesh, MeshError};
use crate::model::Geometry;
use crate::source::Span;
use crate::syntax::ast::MeshSource;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A file's identity, the scale's bits and the glTF node: what makes two
/// `mesh` lines the same mesh.
type MeshKey = (PathBuf, u64, Option<String>);

/// Opens the meshes of one assembly, each file once: parts that name the
/// same file share its mesh (16 parts of one 25 MB mesh once took 835 MB),
/// and parts that name different nodes of one glTF file share its parse.
pub struct MeshLoader<'a> {
    reach: &'a Reach,
    loaded: BTreeMap<MeshKey, (Arc<TriMesh>, Vec<PathBuf>)>,
    /// glTF files by identity, or `None` once one failed (and was
    /// reported: the next part naming it reports nothing more).
    gltf: BTreeMap<PathBuf, Option<GltfFile>>,
}

impl<'a> MeshLoader<'a> {
    pub fn new(reach: &'a Reach) -> Self {
        MeshLoader {
            reach,
            loaded: BTreeMap::new(),
            gltf: BTreeMap::new(),
        }
    }

    /// The geometry of a `mesh "PATH"` line, in metres at `scale` (a glTF
    /// file is in metres whatever the scale).
    pub fn mesh(
        &mut self,
        m: &MeshSource,
        dir: &Path,
        scale: f64,
        diags: &mut Diagnostics,
    ) -> Option<Geometry> {
        let path = match self.reach.resolve(dir, &m.path.node) {
            Ok(p) => p,
            Err(why) => {
                diags.push(why.diagnostic("mesh", &m.path.node, m.path.span));
                return None;
            }
        };
        let identity = crate::source::identity(&path);
        let node = m.node.as_ref().map(|n| n.node.clone());
        let key = (identity.clone(), scale.to_bits(), node);
        if let Some((mesh, buffers)) = self.loaded.get(&key) {
            return Some(Geometry::Mesh {
                path,
                buffers: buffers.clone(),
                mesh: Arc::clone(mesh),
            });
        }
        let (mesh, buffers) = if is_gltf(&path) {
            self.gltf_mesh(m, &path, identity, diags)?
        } else if let Some(node) = &m.node {
            diags.push(
                Diagnostic::error(
                    codes::MESH_NODE,
                    node.span,
                    "only a glTF file has nodes to pick from",
                )
                .label("not a glTF file")
                .help("remove `node`, or use the .gltf or .glb export of the model"),
            );
            return None;
        } else {
            let mesh = load_mesh(&path, scale)
                .map_err(|e| report(&e, m, diags))
                .ok()?;
            (mesh, Vec::new())
        };
        let mesh = Arc::new(mesh);
        self.loaded
            .insert(key, (Arc::clone(&mesh), buffers.clone()));
        Some(Geometry::Mesh {
            path,
            buffers,
            mesh,
        })
    }

    fn gltf_mesh(
        &mut self,
        m: &MeshSource,
        path: &Path,
        identity: PathBuf,
        diags: &mut Diagnostics,
    ) -> Option<(TriMesh, Vec<PathBuf>)> {
        let reach = self.reach;
        let file = self.gltf.entry(identity).or_insert_with(|| {
            let confine = |dir: &Path, rel: &str| reach.resolve(dir, rel).ok();
            GltfFile::open(path, &confine)
                .map_err(|e| report(&e, m, diags))
                .ok()
        });
        let file = file.as_ref()?;
        let mesh = file
            .mesh(m.node.as_ref().map(|n| n.node.as_str()))
            .map_err(|e| report(&e, m, diags))
            .ok()?;
        Some((mesh, file.buffer_files.clone()))
    }
}

/// The diagnostic for a mesh that cannot be used, on its path or, for a
/// node that is not there, on the node's name.
fn report(e: &MeshError, m: &MeshSource, diags: &mut Diagnostics) {
    let node_span = m.node.as_ref().map_or(m.path.span, |n| n.span);
    let diagnostic = match e {
        MeshError::NodeNotFound { node, names, .. } => {
            node_diagnostic(e, node_span, "no such node").help(
                suggest(node, names.iter().map(String::as_str))
                    .unwrap_or_else(|| format!("the file's nodes are {}", listed(names))),
            )
        }
        MeshError::NodeAmbiguous { .. } => {
            node_diagnostic(e, node_span, "several nodes of this name")
                .help("rename the nodes in the CAD tool, or export the part alone")
        }
        MeshError::SeveralMeshes { names, .. } => node_diagnostic(e, m.path.span, "which node?")
            .help(format!(
                "add `node \"NAME\"`; the file's nodes are {}",
                listed(names)
            )),
        _ => {
            let (code, label, help) = match e {
                MeshError::NotFound { .. } => (
                    codes::MESH_MISSING,
                    "no such file",
                    "mesh paths are relative to the .asm file",
                ),
                MeshError::TooLarge { .. } => (
                    codes::MESH_TOO_LARGE,
                    "mesh too large",
                    "simplify the mesh (decimate it) in your CAD or mesh tool",
                ),
                MeshError::UnsupportedFormat { .. } => (
                    codes::MESH_UNSUPPORTED,
                    "unsupported format",
                    "convert the mesh to STL, OBJ, PLY or glTF",
                ),
                _ => (
                    codes::MESH_UNREADABLE,
                    "cannot use this mesh",
                    "re-export the mesh from your CAD tool as STL, OBJ, PLY or glTF",
                ),
            };
            Diagnostic::error(code, m.path.span, e.to_string())
                .label(label)
                .help(help)
        }
    };
    diags.push(diagnostic);
}

fn node_diagnostic(e: &MeshError, span: Span, label: &str) -> Diagnostic {
    Diagnostic::error(codes::MESH_NODE, span, e.to_string()).label(label)
}

/// `` `a`, `b` and `c` ``, or "unnamed" when no node has a name.
fn listed(names: &[String]) -> String {
    let quoted: Vec<String> = names.iter().map(|n| format!("`{n}`")).collect();
    match quoted.as_slice() {
        [] => "all unnamed".into(),
        [one] => one.clone(),
        [rest @ .., last] => format!("{} and {last}", rest.join(", ")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::resolve::LoadOptions;
    use crate::syntax::ast::Spanned;

    fn source(path: &str, node: Option<&str>) -> MeshSource {
        let span = Span::default();
        MeshSource {
            path: Spanned::new(path.into(), span),
            node: node.map(|n| Spanned::new(n.into(), span)),
        }
    }

    /// Four parts, two nodes of one glTF file and one STL file twice: the
    /// glTF file is parsed once, each mesh built once and shared.
    #[test]
    fn each_file_is_read_once_and_each_mesh_shared() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/gltf");
        let stl = tempfile::Builder::new()
            .suffix(".stl")
            .tempfile_in(&root)
            .unwrap();
        let mut bytes = Vec::new();
        let cube = crate::geometry::box_mesh(0.01, 0.01, 0.01).unwrap();
        crate::geometry::write_binary_stl(&cube, &mut bytes).unwrap();
        std::fs::write(stl.path(), bytes).unwrap();
        let stl_name = stl.path().file_name().unwrap().to_str().unwrap();
        let reach = Reach::for_root(&root.join("x.asm"), &LoadOptions::default());
        let mut loader = MeshLoader::new(&reach);
        let mut diags = Diagnostics::default();
        let mut mesh = |m: MeshSource| match loader.mesh(&m, &root, 0.001, &mut diags) {
            Some(Geometry::Mesh { mesh, .. }) => mesh,
            other => panic!("{other:?}"),
        };
        let body = mesh(source("car.glb", Some("body")));
        let wheel = mesh(source("car.glb", Some("wheel")));
        let body_again = mesh(source("car.glb", Some("body")));
        let stl_a = mesh(source(stl_name, None));
        let stl_b = mesh(source(stl_name, None));
        assert!(Arc::ptr_eq(&body, &body_again) && Arc::ptr_eq(&stl_a, &stl_b));
        assert!(!Arc::ptr_eq(&body, &wheel));
        assert_eq!(loader.gltf.len(), 1, "car.glb parsed once");
        assert_eq!(loader.loaded.len(), 3);
        assert!(diags.items.is_empty());
    }
}
