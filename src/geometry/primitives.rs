//! The primitive shapes of the language as triangle meshes, centred on the
//! origin, with outward counter-clockwise winding. Round shapes use a ring
//! of [`SEGMENTS`] vertices whose coordinates are exactly symmetric under
//! quarter turns about z, so a turn by 90° or 180° maps the mesh onto itself
//! bit for bit (what the distinguishability check relies on).

use std::f64::consts::PI;

use nalgebra::{Point3, Vector3};

use super::error::MeshError;
use super::mesh::TriMesh;

/// Vertices around a cylinder or a sphere's latitude (a multiple of 4).
pub const SEGMENTS: usize = 32;
/// Latitude bands of a sphere, pole to pole.
pub const SPHERE_BANDS: usize = 16;

fn check(shape: &'static str, name: &str, v: f64) -> Result<(), MeshError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(MeshError::InvalidPrimitive {
            shape,
            message: format!("{name} must be a finite length greater than zero, not {v}"),
        })
    }
}

/// A box with sides `x`, `y`, `z`, centred on the origin.
pub fn box_mesh(x: f64, y: f64, z: f64) -> Result<TriMesh, MeshError> {
    check("box", "x", x)?;
    check("box", "y", y)?;
    check("box", "z", z)?;
    let h = Vector3::new(x, y, z) / 2.0;
    // Corner k has +x when bit 0 is set, +y for bit 1, +z for bit 2.
    let vertices: Vec<Point3<f64>> = (0..8u32)
        .map(|k| {
            let s = |bit: u32| if k & bit != 0 { 1.0 } else { -1.0 };
            Point3::new(s(1) * h.x, s(2) * h.y, s(4) * h.z)
        })
        .collect();
    let quads: [[u32; 4]; 6] = [
        [0, 2, 6, 4], // -x
        [1, 5, 7, 3], // +x
        [0, 4, 5, 1], // -y
        [2, 3, 7, 6], // +y
        [0, 1, 3, 2], // -z
        [4, 6, 7, 5], // +z
    ];
    let mut triangles = Vec::with_capacity(12);
    for [a, b, c, d] in quads {
        triangles.push([a, b, c]);
        triangles.push([a, c, d]);
    }
    Ok(orient_outward(vertices, triangles))
}

/// A cylinder of radius `r` and height `h`, axis +z, centred on the origin.
pub fn cylinder_mesh(r: f64, h: f64) -> Result<TriMesh, MeshError> {
    check("cylinder", "r", r)?;
    check("cylinder", "h", h)?;
    let ring = unit_ring();
    let n = SEGMENTS as u32;
    let mut vertices = Vec::with_capacity(2 * SEGMENTS + 2);
    for z in [-h / 2.0, h / 2.0] {
        vertices.extend(ring.iter().map(|(c, s)| Point3::new(r * c, r * s, z)));
    }
    let (bottom, top) = (2 * n, 2 * n + 1);
    vertices.push(Point3::new(0.0, 0.0, -h / 2.0));
    vertices.push(Point3::new(0.0, 0.0, h / 2.0));
    let mut triangles = Vec::with_capacity(4 * SEGMENTS);
    for i in 0..n {
        let j = (i + 1) % n;
        let (b0, b1, t0, t1) = (i, j, n + i, n + j);
        triangles.push([b0, b1, t1]);
        triangles.push([b0, t1, t0]);
        triangles.push([bottom, b1, b0]);
        triangles.push([top, t0, t1]);
    }
    Ok(orient_outward(vertices, triangles))
}

/// A UV sphere of radius `r` centred on the origin, poles on ±z.
pub fn sphere_mesh(r: f64) -> Result<TriMesh, MeshError> {
    check("sphere", "r", r)?;
    let ring = unit_ring();
    let n = SEGMENTS as u32;
    let mut vertices = vec![Point3::new(0.0, 0.0, r)];
    for band in 1..SPHERE_BANDS {
        let phi = PI * band as f64 / SPHERE_BANDS as f64;
        let (rho, z) = (r * phi.sin(), r * phi.cos());
        vertices.extend(ring.iter().map(|(c, s)| Point3::new(rho * c, rho * s, z)));
    }
    let south = vertices.len() as u32;
    vertices.push(Point3::new(0.0, 0.0, -r));
    let ring_start = |band: u32| 1 + (band - 1) * n;
    let mut triangles = Vec::new();
    let last = SPHERE_BANDS as u32 - 1;
    for i in 0..n {
        let j = (i + 1) % n;
        triangles.push([0, ring_start(1) + i, ring_start(1) + j]);
        for band in 1..last {
            let (a, b) = (ring_start(band), ring_start(band + 1));
            triangles.push([a + i, b + i, b + j]);
            triangles.push([a + i, b + j, a + j]);
        }
        triangles.push([south, ring_start(last) + j, ring_start(last) + i]);
    }
    Ok(orient_outward(vertices, triangles))
}

/// `(cos, sin)` of `SEGMENTS` evenly spaced angles from 0. Only the first
/// quadrant is computed; the others are copies with swapped signs, so that
/// the ring is exactly symmetric under quarter turns and mirrors in x and y.
fn unit_ring() -> Vec<(f64, f64)> {
    let q = SEGMENTS / 4;
    let first: Vec<(f64, f64)> = (0..q)
        .map(|i| {
            let a = 2.0 * PI * i as f64 / SEGMENTS as f64;
            if i == 0 {
                (1.0, 0.0)
            } else {
                (a.cos(), a.sin())
            }
        })
        .collect();
    let mut ring = Vec::with_capacity(SEGMENTS);
    ring.extend(first.iter().copied());
    ring.extend(first.iter().map(|&(c, s)| (-s, c)));
    ring.extend(first.iter().map(|&(c, s)| (-c, -s)));
    ring.extend(first.iter().map(|&(c, s)| (s, -c)));
    ring
}

/// Winds every triangle so that its normal points away from the origin,
/// which is outward for the convex shapes built here.
fn orient_outward(vertices: Vec<Point3<f64>>, mut triangles: Vec<[u32; 3]>) -> TriMesh {
    for t in &mut triangles {
        let [a, b, c] = t.map(|i| vertices[i as usize]);
        let normal = (b - a).cross(&(c - a));
        let centroid = (a.coords + b.coords + c.coords) / 3.0;
        if normal.dot(&centroid) < 0.0 {
            t.swap(1, 2);
        }
    }
    TriMesh {
        vertices,
        triangles,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    /// Closed and consistently wound: every directed edge appears once and
    /// its reverse once.
    fn assert_closed_oriented(m: &TriMesh) {
        let mut edges = BTreeMap::new();
        for t in &m.triangles {
            for k in 0..3 {
                *edges.entry((t[k], t[(k + 1) % 3])).or_insert(0) += 1;
            }
        }
        for (&(a, b), &n) in &edges {
            assert_eq!(n, 1, "edge {a}->{b} used {n} times");
            assert_eq!(edges.get(&(b, a)), Some(&1), "edge {a}->{b} has no twin");
        }
        // Divergence theorem: the signed volume is positive for outward winding.
        let vol: f64 = (0..m.triangles.len())
            .map(|i| {
                let [a, b, c] = m.corners(i);
                a.coords.dot(&b.coords.cross(&c.coords)) / 6.0
            })
            .sum();
        assert!(vol > 0.0);
    }

    fn volume(m: &TriMesh) -> f64 {
        (0..m.triangles.len())
            .map(|i| {
                let [a, b, c] = m.corners(i);
                a.coords.dot(&b.coords.cross(&c.coords)) / 6.0
            })
            .sum()
    }

    #[test]
    fn box_is_closed_centred_and_sized() {
        let m = box_mesh(0.3, 0.012, 0.1).unwrap();
        m.validate().unwrap();
        assert_closed_oriented(&m);
        let b = m.bounds();
        assert!((b.sides() - Vector3::new(0.3, 0.012, 0.1)).norm() < 1e-15);
        assert!(b.centre().coords.norm() < 1e-15);
        assert!((volume(&m) - 0.3 * 0.012 * 0.1).abs() < 1e-15);
        let area = 2.0 * (0.3 * 0.012 + 0.3 * 0.1 + 0.012 * 0.1);
        assert!((m.area() - area).abs() < 1e-15);
    }

    #[test]
    fn cylinder_is_closed_and_symmetric_under_half_turn() {
        let m = cylinder_mesh(0.002, 0.02).unwrap();
        m.validate().unwrap();
        assert_closed_oriented(&m);
        let b = m.bounds();
        assert!((b.sides() - Vector3::new(0.004, 0.004, 0.02)).norm() < 1e-15);
        // Half a turn about z maps vertex i of a ring onto vertex i + 16 exactly.
        for i in 0..SEGMENTS {
            let v = m.vertices[i];
            let w = m.vertices[(i + SEGMENTS / 2) % SEGMENTS];
            assert_eq!((-v.x, -v.y, v.z), (w.x, w.y, w.z));
        }
        let exact = PI * 0.002 * 0.002 * 0.02;
        assert!((volume(&m) - exact).abs() / exact < 0.01);
    }

    #[test]
    fn sphere_is_closed_and_round() {
        let m = sphere_mesh(0.05).unwrap();
        m.validate().unwrap();
        assert_closed_oriented(&m);
        for v in &m.vertices {
            assert!((v.coords.norm() - 0.05).abs() < 1e-15);
        }
        let exact = 4.0 / 3.0 * PI * 0.05f64.powi(3);
        assert!((volume(&m) - exact).abs() / exact < 0.03);
    }

    #[test]
    fn bad_dimensions_are_errors() {
        assert!(box_mesh(0.0, 1.0, 1.0).is_err());
        assert!(cylinder_mesh(1.0, f64::NAN).is_err());
        let e = sphere_mesh(-1.0).unwrap_err();
        assert!(e.to_string().contains("sphere"), "{e}");
    }

    #[test]
    fn primitives_are_deterministic() {
        assert_eq!(
            sphere_mesh(1.0).unwrap().content_hash(),
            sphere_mesh(1.0).unwrap().content_hash()
        );
    }
}
