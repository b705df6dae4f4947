//! Writing meshes as binary STL, the format every renderer reads.

use std::io::{self, Write};

use nalgebra::Vector3;

use super::mesh::TriMesh;

/// The fixed 80-byte header; deliberately not starting with "solid", which
/// some readers take for ascii STL.
const HEADER: &[u8] = b"binary STL written by asmc";

/// Writes `mesh` as binary STL (little-endian f32, unit face normals, zero
/// for degenerate faces). The bytes depend only on the mesh.
pub fn write_binary_stl(mesh: &TriMesh, w: &mut impl Write) -> io::Result<()> {
    let count = u32::try_from(mesh.triangles.len()).map_err(|_| {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            "more than 2^32 triangles for STL",
        )
    })?;
    let mut header = [0u8; 80];
    header[..HEADER.len()].copy_from_slice(HEADER);
    w.write_all(&header)?;
    w.write_all(&count.to_le_bytes())?;
    let mut record = Vec::with_capacity(50);
    for (i, t) in mesh.triangles.iter().enumerate() {
        let mut corners = [Vector3::zeros(); 3];
        for (k, &v) in t.iter().enumerate() {
            let p = mesh.vertices.get(v as usize).ok_or_else(|| {
                io::Error::new(
                    io::ErrorKind::InvalidInput,
                    format!(
                        "triangle {i} refers to vertex {v}, but there are only {} vertices",
                        mesh.vertices.len()
                    ),
                )
            })?;
            corners[k] = p.coords;
        }
        let n = (corners[1] - corners[0]).cross(&(corners[2] - corners[0]));
        let len = n.norm();
        let n = if len > 0.0 && len.is_finite() {
            n / len
        } else {
            Vector3::zeros()
        };
        record.clear();
        for v in std::iter::once(&n).chain(corners.iter()) {
            for c in v.iter() {
                record.extend_from_slice(&(*c as f32).to_le_bytes());
            }
        }
        record.extend_from_slice(&0u16.to_le_bytes());
        w.write_all(&record)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::primitives::cylinder_mesh;

    #[test]
    fn layout_and_determinism() {
        let m = cylinder_mesh(0.01, 0.05).unwrap();
        let mut a = Vec::new();
        let mut b = Vec::new();
        write_binary_stl(&m, &mut a).unwrap();
        write_binary_stl(&m, &mut b).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.len(), 84 + 50 * m.triangles.len());
        assert_eq!(
            u32::from_le_bytes([a[80], a[81], a[82], a[83]]) as usize,
            m.triangles.len()
        );
        assert!(!a.starts_with(b"solid"));
    }

    #[test]
    fn bad_index_is_an_error() {
        let mut m = cylinder_mesh(0.01, 0.05).unwrap();
        m.triangles[3][1] = 10_000;
        assert!(write_binary_stl(&m, &mut Vec::new()).is_err());
    }
}
