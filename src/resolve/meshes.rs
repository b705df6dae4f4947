//! Mesh files named by parts: opened and validated while checking, so a
//! broken file is a diagnostic on the `mesh` line, not a build failure.

use super::confine::Reach;
use crate::diagnostics::{codes, Diagnostic, Diagnostics};
use crate::geometry::TriMesh;
use crate::geometry::{load_mesh, MeshError};
use crate::model::Geometry;
use crate::syntax::ast::Spanned;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Opens the meshes of one assembly, each file once: parts that name the
/// same file share its mesh (16 parts of one 25 MB mesh once took 835 MB).
pub struct MeshLoader<'a> {
    reach: &'a Reach,
    loaded: BTreeMap<(PathBuf, u64), Arc<TriMesh>>,
}

impl<'a> MeshLoader<'a> {
    pub fn new(reach: &'a Reach) -> Self {
        MeshLoader {
            reach,
            loaded: BTreeMap::new(),
        }
    }

    /// The geometry of a `mesh "PATH"` line, in metres at `scale`.
    pub fn mesh(
        &mut self,
        m: &Spanned<String>,
        dir: &Path,
        scale: f64,
        diags: &mut Diagnostics,
    ) -> Option<Geometry> {
        let path = match self.reach.resolve(dir, &m.node) {
            Ok(p) => p,
            Err(why) => {
                diags.push(why.diagnostic("mesh", &m.node, m.span));
                return None;
            }
        };
        let key = (crate::source::identity(&path), scale.to_bits());
        if let Some(mesh) = self.loaded.get(&key) {
            return Some(Geometry::Mesh {
                path,
                mesh: Arc::clone(mesh),
            });
        }
        let mesh = Arc::new(load(m, &path, scale, diags)?);
        self.loaded.insert(key, Arc::clone(&mesh));
        Some(Geometry::Mesh { path, mesh })
    }
}

fn load(m: &Spanned<String>, path: &Path, scale: f64, diags: &mut Diagnostics) -> Option<TriMesh> {
    match load_mesh(path, scale) {
        Ok(mesh) => Some(mesh),
        Err(e) => {
            let (code, label, help) = match &e {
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
                    "convert the mesh to STL, OBJ or PLY",
                ),
                _ => (
                    codes::MESH_UNREADABLE,
                    "cannot use this mesh",
                    "re-export the mesh from your CAD tool as STL, OBJ or PLY",
                ),
            };
            diags.push(
                Diagnostic::error(code, m.span, e.to_string())
                    .label(label)
                    .help(help),
            );
            None
        }
    }
}
