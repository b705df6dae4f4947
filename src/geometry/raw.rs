//! What every mesh loader shares: the size limits, reading a file within
//! them, and building a validated [`TriMesh`] from the vertices and faces
//! a parser produced. Apart from the loaders so that the glTF loader and
//! the STL/OBJ/PLY one, which hands glTF files to it, do not import each
//! other.

use std::path::Path;

use nalgebra::Point3;

use super::error::MeshError;
use super::mesh::TriMesh;

/// Mesh files larger than this are refused before they are read: a part
/// of an AR instruction is a few MB at most, and the parsers hold several
/// times the file in memory.
pub const MAX_MESH_BYTES: u64 = 256 << 20;
/// More triangles than this (after polygons are split) is refused: the
/// collision, similarity and rendering stages all scale with it. A binary
/// STL of this many triangles is 250 MB, just under [`MAX_MESH_BYTES`].
pub const MAX_TRIANGLES: usize = 5_000_000;
/// Vertices a file may list: three per triangle, as unindexed formats do.
pub(super) const MAX_FILE_VERTICES: usize = 3 * MAX_TRIANGLES;

/// A parse error of contents read from `path`, with the path in it.
pub(super) fn naming(e: MeshError, path: &Path) -> MeshError {
    match e {
        MeshError::Parse {
            format, message, ..
        } => MeshError::Parse {
            path: path.to_path_buf(),
            format,
            message,
        },
        other => other,
    }
}

pub(super) fn read_limited(path: &Path) -> Result<Vec<u8>, MeshError> {
    crate::input::read_capped(path, MAX_MESH_BYTES).map_err(|e| match e {
        crate::input::ReadError::TooLarge { size, .. } => too_large_file(path, size),
        crate::input::ReadError::Io(source) => MeshError::Unreadable {
            path: path.to_path_buf(),
            source,
        },
    })
}

fn too_large_file(path: &Path, size: u64) -> MeshError {
    MeshError::TooLarge {
        name: format!("mesh file `{}`", path.display()),
        what: format!("{} MiB", size >> 20),
        max: format!("{} MiB", MAX_MESH_BYTES >> 20),
    }
}

pub(super) fn too_many_triangles(name: &str, count: u64) -> MeshError {
    MeshError::TooLarge {
        name: name.into(),
        what: format!("{count} triangles"),
        max: format!("{MAX_TRIANGLES} triangles"),
    }
}

/// Vertex positions as read, and faces as lists of (possibly bad) indices.
pub(super) type Raw = (Vec<[f64; 3]>, Vec<Vec<i64>>);

/// Scales, triangulates (fans) and validates what a parser produced.
pub(super) fn build(
    raw: Vec<[f64; 3]>,
    polygons: Vec<Vec<i64>>,
    scale: f64,
    name: &str,
) -> Result<TriMesh, MeshError> {
    let count = raw.len();
    if count > MAX_FILE_VERTICES {
        return Err(MeshError::TooLarge {
            name: name.into(),
            what: format!("{count} vertices"),
            max: format!("{MAX_FILE_VERTICES} vertices"),
        });
    }
    let fan_triangles: u64 = polygons
        .iter()
        .map(|p| p.len().saturating_sub(2) as u64)
        .sum();
    if fan_triangles > MAX_TRIANGLES as u64 {
        return Err(too_many_triangles(name, fan_triangles));
    }
    let vertices: Vec<Point3<f64>> = raw
        .iter()
        .map(|v| Point3::new(v[0] * scale, v[1] * scale, v[2] * scale))
        .collect();
    let mut triangles = Vec::new();
    for polygon in &polygons {
        let tri = triangles.len();
        let mut idx = Vec::with_capacity(polygon.len());
        for &i in polygon {
            if i < 0 || i as u64 >= count as u64 {
                return Err(MeshError::IndexOutOfRange {
                    name: name.into(),
                    triangle: tri,
                    vertex: i,
                    count,
                });
            }
            idx.push(i as u32);
        }
        for k in 1..idx.len().saturating_sub(1) {
            triangles.push([idx[0], idx[k], idx[k + 1]]);
        }
    }
    let mesh = TriMesh {
        vertices,
        triangles,
    };
    mesh.validate_named(name)?;
    Ok(mesh)
}
