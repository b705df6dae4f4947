use nalgebra::{Isometry3, Point3, Vector3};
use sha2::{Digest, Sha256};

use super::error::MeshError;

/// Axis-aligned bounding box. `min <= max` component-wise for any box built
/// from at least one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    pub min: Point3<f64>,
    pub max: Point3<f64>,
}

impl Aabb {
    /// The box of a single point.
    pub fn from_point(p: Point3<f64>) -> Aabb {
        Aabb { min: p, max: p }
    }

    /// The smallest box holding every point; `None` for no points.
    pub fn from_points<'a, I>(points: I) -> Option<Aabb>
    where
        I: IntoIterator<Item = &'a Point3<f64>>,
    {
        let mut it = points.into_iter();
        let first = it.next()?;
        let mut b = Aabb::from_point(*first);
        for p in it {
            b.include(p);
        }
        Some(b)
    }

    pub fn include(&mut self, p: &Point3<f64>) {
        self.min = self.min.inf(p);
        self.max = self.max.sup(p);
    }

    pub fn merged(&self, other: &Aabb) -> Aabb {
        Aabb {
            min: self.min.inf(&other.min),
            max: self.max.sup(&other.max),
        }
    }

    /// Side lengths along x, y and z.
    pub fn sides(&self) -> Vector3<f64> {
        self.max - self.min
    }

    /// The longest side: the `extent` of docs/language.md#names-in-a-rule.
    pub fn extent(&self) -> f64 {
        self.sides().max()
    }

    pub fn centre(&self) -> Point3<f64> {
        nalgebra::center(&self.min, &self.max)
    }

    pub fn diagonal(&self) -> f64 {
        self.sides().norm()
    }

    /// Whether the two boxes overlap by more than `margin` along every axis
    /// (a negative margin also accepts boxes that are apart by less than it).
    pub fn overlaps(&self, other: &Aabb, margin: f64) -> bool {
        (0..3).all(|i| {
            let lo = self.min[i].max(other.min[i]);
            let hi = self.max[i].min(other.max[i]);
            hi - lo > margin
        })
    }
}

/// A triangle mesh in a part's own frame, in metres. Triangles wind
/// counter-clockwise seen from outside.
#[derive(Debug, Clone, PartialEq)]
pub struct TriMesh {
    pub vertices: Vec<Point3<f64>>,
    pub triangles: Vec<[u32; 3]>,
}

/// parry indexes vertices with `u32`, and so do we.
pub const MAX_VERTICES: usize = u32::MAX as usize;

impl TriMesh {
    /// Builds a mesh and checks it (see [`TriMesh::validate`]).
    pub fn new(vertices: Vec<Point3<f64>>, triangles: Vec<[u32; 3]>) -> Result<TriMesh, MeshError> {
        let mesh = TriMesh {
            vertices,
            triangles,
        };
        mesh.validate()?;
        Ok(mesh)
    }

    /// Checks what every query of this module relies on: at least one
    /// triangle, finite coordinates, indices in range, non-zero area.
    pub fn validate(&self) -> Result<(), MeshError> {
        self.validate_named("mesh")
    }

    /// [`TriMesh::validate`], naming the mesh (e.g. its file) in errors.
    pub fn validate_named(&self, name: &str) -> Result<(), MeshError> {
        let name = name.to_string();
        if self.triangles.is_empty() {
            return Err(MeshError::Empty { name });
        }
        if self.vertices.len() > MAX_VERTICES {
            return Err(MeshError::TooManyVertices {
                name,
                count: self.vertices.len(),
                max: MAX_VERTICES,
            });
        }
        if let Some(index) = self
            .vertices
            .iter()
            .position(|v| !v.iter().all(|c| c.is_finite()))
        {
            return Err(MeshError::NonFinite { name, index });
        }
        let count = self.vertices.len();
        for (triangle, t) in self.triangles.iter().enumerate() {
            if let Some(&vertex) = t.iter().find(|&&i| i as usize >= count) {
                return Err(MeshError::IndexOutOfRange {
                    name,
                    triangle,
                    vertex: i64::from(vertex),
                    count,
                });
            }
        }
        if self.area() <= 0.0 {
            return Err(MeshError::ZeroArea { name });
        }
        Ok(())
    }

    /// The corners of triangle `i`. Panics on an index out of range, so
    /// call it on validated meshes only.
    pub fn corners(&self, i: usize) -> [Point3<f64>; 3] {
        let [a, b, c] = self.triangles[i];
        [
            self.vertices[a as usize],
            self.vertices[b as usize],
            self.vertices[c as usize],
        ]
    }

    /// Area of triangle `i` (0 for a triangle with an index out of range).
    pub fn triangle_area(&self, i: usize) -> f64 {
        let [a, b, c] = self.triangles[i];
        let get = |k: u32| self.vertices.get(k as usize);
        match (get(a), get(b), get(c)) {
            (Some(a), Some(b), Some(c)) => 0.5 * (b - a).cross(&(c - a)).norm(),
            _ => 0.0,
        }
    }

    /// Box of the vertices. A mesh without vertices (which no validated
    /// mesh is) gets the empty box at the origin.
    pub fn bounds(&self) -> Aabb {
        Aabb::from_points(&self.vertices).unwrap_or(Aabb::from_point(Point3::origin()))
    }

    /// The same mesh with every vertex moved by `pose`. An isometry keeps
    /// the winding, so the triangles are unchanged.
    pub fn transformed(&self, pose: &Isometry3<f64>) -> TriMesh {
        TriMesh {
            vertices: self.vertices.iter().map(|v| pose * v).collect(),
            triangles: self.triangles.clone(),
        }
    }

    /// Total surface area.
    pub fn area(&self) -> f64 {
        (0..self.triangles.len())
            .map(|i| self.triangle_area(i))
            .sum()
    }

    /// Area-weighted centroid of the surface; `None` when the area is 0.
    pub fn surface_centroid(&self) -> Option<Point3<f64>> {
        let mut total = 0.0;
        let mut acc = Vector3::zeros();
        for i in 0..self.triangles.len() {
            let w = self.triangle_area(i);
            if w > 0.0 {
                let [a, b, c] = self.corners(i);
                acc += w * (a.coords + b.coords + c.coords) / 3.0;
                total += w;
            }
        }
        (total > 0.0).then(|| Point3::from(acc / total))
    }

    /// SHA-256 (lower-case hex) of a canonical encoding: a version tag,
    /// the vertex count, every coordinate as little-endian f64 bits (with
    /// -0.0 written as 0.0, so that equal meshes hash equally), the triangle
    /// count and every index as little-endian u32.
    pub fn content_hash(&self) -> String {
        let mut h = Sha256::new();
        h.update(b"asmc-trimesh-v1\0");
        h.update((self.vertices.len() as u64).to_le_bytes());
        for v in &self.vertices {
            for c in v.iter() {
                let c = if *c == 0.0 { 0.0f64 } else { *c };
                h.update(c.to_bits().to_le_bytes());
            }
        }
        h.update((self.triangles.len() as u64).to_le_bytes());
        for t in &self.triangles {
            for i in t {
                h.update(i.to_le_bytes());
            }
        }
        h.finalize().iter().map(|b| format!("{b:02x}")).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn tetra() -> TriMesh {
        TriMesh::new(
            vec![
                Point3::new(0.0, 0.0, 0.0),
                Point3::new(1.0, 0.0, 0.0),
                Point3::new(0.0, 1.0, 0.0),
                Point3::new(0.0, 0.0, 1.0),
            ],
            vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        )
        .unwrap()
    }

    #[test]
    fn bounds_and_area_of_a_tetrahedron() {
        let m = tetra();
        let b = m.bounds();
        assert_eq!(b.min, Point3::origin());
        assert_eq!(b.max, Point3::new(1.0, 1.0, 1.0));
        assert_eq!(b.extent(), 1.0);
        let expected = 1.5 + 3f64.sqrt() / 2.0;
        assert!((m.area() - expected).abs() < 1e-12);
    }

    #[test]
    fn validation_names_the_problem() {
        let empty = TriMesh {
            vertices: vec![Point3::origin()],
            triangles: vec![],
        };
        assert!(matches!(empty.validate(), Err(MeshError::Empty { .. })));
        let mut m = tetra();
        m.triangles[1] = [0, 1, 7];
        let e = m.validate().unwrap_err();
        assert!(matches!(
            e,
            MeshError::IndexOutOfRange {
                triangle: 1,
                vertex: 7,
                count: 4,
                ..
            }
        ));
        assert!(e.to_string().contains("only 4 vertices"));
        let mut m = tetra();
        m.vertices[2].y = f64::NAN;
        assert!(matches!(
            m.validate(),
            Err(MeshError::NonFinite { index: 2, .. })
        ));
        let flat = TriMesh {
            vertices: vec![
                Point3::origin(),
                Point3::new(1.0, 0.0, 0.0),
                Point3::new(2.0, 0.0, 0.0),
            ],
            triangles: vec![[0, 1, 2]],
        };
        assert!(matches!(flat.validate(), Err(MeshError::ZeroArea { .. })));
    }

    #[test]
    fn transform_keeps_area_and_moves_bounds() {
        let m = tetra();
        let pose = Isometry3::from_parts(
            Translation3::new(1.0, 2.0, 3.0),
            UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1),
        );
        let t = m.transformed(&pose);
        assert!((t.area() - m.area()).abs() < 1e-12);
        let c0 = m.surface_centroid().unwrap();
        let c1 = t.surface_centroid().unwrap();
        assert!((pose * c0 - c1).norm() < 1e-12);
    }

    #[test]
    fn hash_is_stable_and_sensitive() {
        let a = tetra();
        let b = tetra();
        assert_eq!(a.content_hash(), b.content_hash());
        assert_eq!(a.content_hash().len(), 64);
        let mut c = tetra();
        c.vertices[3].z = 1.0 + 1e-12;
        assert_ne!(a.content_hash(), c.content_hash());
        let mut d = tetra();
        d.triangles.swap(0, 1);
        assert_ne!(a.content_hash(), d.content_hash());
        let mut z = tetra();
        z.vertices[0].x = -0.0;
        assert_eq!(a.content_hash(), z.content_hash());
    }

    #[test]
    fn aabb_overlap_margin() {
        let a = Aabb {
            min: Point3::new(0.0, 0.0, 0.0),
            max: Point3::new(1.0, 1.0, 1.0),
        };
        let b = Aabb {
            min: Point3::new(1.0, 0.0, 0.0),
            max: Point3::new(2.0, 1.0, 1.0),
        };
        assert!(!a.overlaps(&b, 0.0));
        assert!(a.overlaps(&b, -0.001));
        assert_eq!(a.merged(&b).extent(), 2.0);
        assert_eq!(a.centre(), Point3::new(0.5, 0.5, 0.5));
    }
}
