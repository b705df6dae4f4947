//! Every part's mesh as binary STL in metres under `meshes/`, so that a
//! renderer needs nothing but the build directory.

use crate::geometry::write_binary_stl;
use crate::graph::ExtendedGraph;
use crate::model::Model;

/// The mesh file of part `index`, relative to the build directory.
pub fn path(model: &Model, index: usize) -> String {
    format!("meshes/{}.stl", model.parts[index].name)
}

/// (relative path, STL bytes) of every part.
pub fn emit(model: &Model, g: &ExtendedGraph) -> Vec<(String, Vec<u8>)> {
    g.meshes
        .iter()
        .enumerate()
        .map(|(i, mesh)| {
            let mut bytes = Vec::new();
            write_binary_stl(mesh, &mut bytes).expect("writing to memory cannot fail");
            (path(model, i), bytes)
        })
        .collect()
}
