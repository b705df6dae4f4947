//! Mesh files named by parts: opened and validated while checking, so a
//! broken file is a diagnostic on the `mesh` line, not a build failure.

use super::confine::Reach;
use crate::diagnostics::{codes, Diagnostic, Diagnostics};
use crate::geometry::{load_mesh, MeshError};
use crate::model::Geometry;
use crate::syntax::ast::Spanned;
use std::path::Path;
use std::sync::Arc;

pub fn mesh(
    m: &Spanned<String>,
    dir: &Path,
    reach: &Reach,
    scale: f64,
    diags: &mut Diagnostics,
) -> Option<Geometry> {
    let path = match reach.resolve(dir, &m.node) {
        Ok(p) => p,
        Err(why) => {
            diags.push(why.diagnostic("mesh", &m.node, m.span));
            return None;
        }
    };
    match load_mesh(&path, scale) {
        Ok(mesh) => Some(Geometry::Mesh {
            path,
            mesh: Arc::new(mesh),
        }),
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
