//! A mesh prepared once for the surface queries of similarity, collision
//! and distinguishability: a BVH-backed parry mesh for exact closest-point
//! queries and inside tests, and a fixed set of surface samples.

use std::collections::BTreeMap;

use nalgebra::Point3;
use parry3d_f64::query::{PointQuery, PointQueryWithLocation};
use parry3d_f64::shape::{TriMesh as ParryMesh, TriMeshFlags};

use super::error::MeshError;
use super::mesh::{Aabb, TriMesh};
use super::sampling::sample_surface;

/// Samples per part: enough that a 1% change of a part's shape moves the
/// mean distance measurably, few enough that a pair costs milliseconds.
pub const DEFAULT_SAMPLES: usize = 1024;
/// Seed of every part's samples; one fixed seed makes samples a function
/// of the mesh alone.
pub const DEFAULT_SEED: u64 = 0x5EED_A5C0;
/// At most this many vertices are added to the samples as collision probes.
const MAX_VERTEX_PROBES: usize = 1024;

pub struct SurfaceModel {
    mesh: TriMesh,
    shape: ParryMesh,
    samples: Vec<Point3<f64>>,
    probes: Vec<Point3<f64>>,
    bounds: Aabb,
    area: f64,
    hash: String,
    closed: bool,
}

impl std::fmt::Debug for SurfaceModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SurfaceModel")
            .field("hash", &self.hash)
            .field("triangles", &self.mesh.triangles.len())
            .field("samples", &self.samples.len())
            .field("closed", &self.closed)
            .finish()
    }
}

impl SurfaceModel {
    pub fn new(mesh: &TriMesh) -> Result<SurfaceModel, MeshError> {
        SurfaceModel::with_samples(mesh, DEFAULT_SAMPLES, DEFAULT_SEED)
    }

    pub fn with_samples(
        mesh: &TriMesh,
        samples: usize,
        seed: u64,
    ) -> Result<SurfaceModel, MeshError> {
        mesh.validate()?;
        let closed = is_closed(mesh);
        let mut triangles = mesh.triangles.clone();
        // Inside tests use pseudo-normals, which need outward winding: a
        // closed mesh wound inward (negative volume) is flipped for them.
        if closed && signed_volume(mesh) < 0.0 {
            for t in &mut triangles {
                t.swap(1, 2);
            }
        }
        let shape = ParryMesh::with_flags(
            mesh.vertices.clone(),
            triangles,
            TriMeshFlags::ORIENTED | TriMeshFlags::MERGE_DUPLICATE_VERTICES,
        )
        .map_err(|_| MeshError::Empty {
            name: "mesh".into(),
        })?;
        let samples = sample_surface(mesh, samples.max(1), seed);
        let stride = mesh.vertices.len().div_ceil(MAX_VERTEX_PROBES).max(1);
        let probes = samples
            .iter()
            .copied()
            .chain(mesh.vertices.iter().step_by(stride).copied())
            .collect();
        Ok(SurfaceModel {
            shape,
            samples,
            probes,
            bounds: mesh.bounds(),
            area: mesh.area(),
            hash: mesh.content_hash(),
            closed,
            mesh: mesh.clone(),
        })
    }

    pub fn mesh(&self) -> &TriMesh {
        &self.mesh
    }

    /// Area-weighted surface samples, in the part's frame.
    pub fn samples(&self) -> &[Point3<f64>] {
        &self.samples
    }

    /// The samples plus (up to a cap) the vertices: the points tested
    /// against another part for interpenetration.
    pub fn probes(&self) -> &[Point3<f64>] {
        &self.probes
    }

    pub fn bounds(&self) -> &Aabb {
        &self.bounds
    }

    pub fn area(&self) -> f64 {
        self.area
    }

    pub fn hash(&self) -> &str {
        &self.hash
    }

    /// Whether every edge is shared by an even number of triangles (edges
    /// compared by vertex position), so that "inside" means something.
    pub fn is_closed(&self) -> bool {
        self.closed
    }

    /// Distance from `p` (part frame) to the closest point of the surface.
    pub fn distance_to_surface(&self, p: &Point3<f64>) -> f64 {
        let proj = self.shape.project_local_point(p, false);
        (p - proj.point).norm()
    }

    /// How deep `p` (part frame) lies inside the part: its distance to the
    /// surface when inside, 0 when outside or when the mesh is open.
    pub fn depth_inside(&self, p: &Point3<f64>) -> f64 {
        if !self.closed {
            return 0.0;
        }
        let (proj, _) = self.shape.project_local_point_and_get_location(p, false);
        if proj.is_inside {
            (p - proj.point).norm()
        } else {
            0.0
        }
    }
}

fn signed_volume(mesh: &TriMesh) -> f64 {
    (0..mesh.triangles.len())
        .map(|i| {
            let [a, b, c] = mesh.corners(i);
            a.coords.dot(&b.coords.cross(&c.coords))
        })
        .sum::<f64>()
        / 6.0
}

fn is_closed(mesh: &TriMesh) -> bool {
    let key = |i: u32| {
        mesh.vertices[i as usize]
            .coords
            .map(|c| (c + 0.0).to_bits())
    };
    let mut edges: BTreeMap<([u64; 3], [u64; 3]), usize> = BTreeMap::new();
    for t in &mesh.triangles {
        for k in 0..3 {
            let (a, b) = (key(t[k]), key(t[(k + 1) % 3]));
            let (a, b) = ([a.x, a.y, a.z], [b.x, b.y, b.z]);
            if a == b {
                continue;
            }
            *edges
                .entry(if a < b { (a, b) } else { (b, a) })
                .or_insert(0) += 1;
        }
    }
    !edges.is_empty() && edges.values().all(|n| n % 2 == 0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::primitives::{box_mesh, sphere_mesh};

    #[test]
    fn distances_and_depths_of_a_box() {
        let m = SurfaceModel::new(&box_mesh(2.0, 2.0, 2.0).unwrap()).unwrap();
        assert!(m.is_closed());
        assert!((m.distance_to_surface(&Point3::new(0.0, 0.0, 3.0)) - 2.0).abs() < 1e-12);
        assert!((m.depth_inside(&Point3::new(0.0, 0.0, 0.5)) - 0.5).abs() < 1e-12);
        assert_eq!(m.depth_inside(&Point3::new(0.0, 0.0, 1.5)), 0.0);
        assert_eq!(m.samples().len(), DEFAULT_SAMPLES);
        assert_eq!(m.probes().len(), DEFAULT_SAMPLES + 8);
        for s in m.samples() {
            assert!(m.distance_to_surface(s) < 1e-12);
        }
    }

    #[test]
    fn inward_winding_is_fixed_for_inside_tests() {
        let mut b = box_mesh(2.0, 2.0, 2.0).unwrap();
        for t in &mut b.triangles {
            t.swap(1, 2);
        }
        let m = SurfaceModel::new(&b).unwrap();
        assert!((m.depth_inside(&Point3::origin()) - 1.0).abs() < 1e-12);
        assert_eq!(m.depth_inside(&Point3::new(5.0, 0.0, 0.0)), 0.0);
    }

    #[test]
    fn open_meshes_contain_nothing() {
        let mut s = sphere_mesh(1.0).unwrap();
        s.triangles.truncate(s.triangles.len() - 10);
        let m = SurfaceModel::new(&s).unwrap();
        assert!(!m.is_closed());
        assert_eq!(m.depth_inside(&Point3::origin()), 0.0);
    }

    #[test]
    fn invalid_meshes_are_refused() {
        let m = TriMesh {
            vertices: vec![],
            triangles: vec![],
        };
        assert!(SurfaceModel::new(&m).is_err());
    }

    /// Triangle soups with repeated and degenerate triangles go through
    /// every query without panicking.
    #[test]
    fn random_soups_are_handled() {
        use crate::geometry::sampling::SplitMix64;
        use crate::geometry::{collision, distinguish, similarity};
        use nalgebra::Isometry3;
        let mut rng = SplitMix64::new(11);
        let mut soup = |n: usize| {
            let vertices: Vec<Point3<f64>> = (0..n)
                .map(|_| {
                    Point3::new(
                        rng.next_f64(),
                        rng.next_f64(),
                        (rng.next_u64() % 3) as f64 * 0.1,
                    )
                })
                .collect();
            let triangles = (0..2 * n)
                .map(|_| [0, 1, 2].map(|_| (rng.next_u64() % n as u64) as u32))
                .collect();
            TriMesh {
                vertices,
                triangles,
            }
        };
        let box_ = box_mesh(0.5, 0.5, 0.5).unwrap();
        let mut checked = 0;
        for n in [4, 30] {
            let m = soup(n);
            if m.validate().is_err() {
                continue;
            }
            checked += 1;
            let model = SurfaceModel::new(&m).unwrap();
            let _ = model.depth_inside(&Point3::new(0.5, 0.5, 0.1));
            let pose = Isometry3::translation(0.1, 0.0, 0.0);
            let _ = collision::interpenetrates(&m, &Isometry3::identity(), &box_, &pose, 0.001)
                .unwrap();
            let _ =
                distinguish::indistinguishable(&m, &Isometry3::identity(), &pose, 0.01).unwrap();
            let d = similarity::surface_distance(&m, &box_).unwrap();
            assert!(d.is_finite() && d >= 0.0, "{d}");
        }
        assert_eq!(checked, 2);
    }
}
