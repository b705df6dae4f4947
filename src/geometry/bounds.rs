//! World-space bounding boxes of states (sets of posed parts).

use nalgebra::Isometry3;

use super::mesh::{Aabb, TriMesh};

/// Exact world box of one posed mesh (from its transformed vertices).
pub fn posed_bounds(mesh: &TriMesh, pose: &Isometry3<f64>) -> Aabb {
    let mut it = mesh.vertices.iter().map(|v| pose * v);
    let first = match it.next() {
        Some(p) => p,
        None => return Aabb::from_point(pose.translation.vector.into()),
    };
    let mut b = Aabb::from_point(first);
    for p in it {
        b.include(&p);
    }
    b
}

/// World box of every `(mesh, pose)`; `None` for no parts. Its
/// [`Aabb::extent`] is the `extent` of docs/language.md#names-in-a-rule and its
/// [`Aabb::centre`] the centre of the mirror planes.
pub fn world_bounds<'a, I>(parts: I) -> Option<Aabb>
where
    I: IntoIterator<Item = (&'a TriMesh, &'a Isometry3<f64>)>,
{
    parts
        .into_iter()
        .map(|(m, p)| posed_bounds(m, p))
        .reduce(|a, b| a.merged(&b))
}

/// A conservative world box of a posed local box: the box of its eight
/// transformed corners. Cheap (no mesh walk); never smaller than the exact
/// box of the mesh inside it.
pub fn transform_aabb(local: &Aabb, pose: &Isometry3<f64>) -> Aabb {
    let mut b: Option<Aabb> = None;
    for k in 0..8 {
        let pick = |bit: usize, i: usize| {
            if k & bit != 0 {
                local.max[i]
            } else {
                local.min[i]
            }
        };
        let p = pose * nalgebra::Point3::new(pick(1, 0), pick(2, 1), pick(4, 2));
        match &mut b {
            Some(b) => b.include(&p),
            None => b = Some(Aabb::from_point(p)),
        }
    }
    b.unwrap_or(*local)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::primitives::box_mesh;
    use nalgebra::{Point3, Vector3};
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn drawer_back_and_side() {
        let back = box_mesh(0.3, 0.012, 0.1).unwrap();
        let side = box_mesh(0.012, 0.25, 0.1).unwrap();
        let id = Isometry3::identity();
        let side_pose = Isometry3::translation(-0.144, 0.131, 0.0);
        let b = world_bounds([(&back, &id), (&side, &side_pose)]).unwrap();
        assert!((b.min - Point3::new(-0.15, -0.006, -0.05)).norm() < 1e-12);
        assert!((b.max - Point3::new(0.15, 0.256, 0.05)).norm() < 1e-12);
        assert!((b.extent() - 0.3).abs() < 1e-12);
        assert!((b.centre() - Point3::new(0.0, 0.125, 0.0)).norm() < 1e-12);
        assert!(world_bounds(std::iter::empty()).is_none());
    }

    #[test]
    fn rotation_is_exact_for_meshes_and_conservative_for_boxes() {
        let m = box_mesh(1.0, 2.0, 3.0).unwrap();
        let pose = Isometry3::new(Vector3::new(1.0, 0.0, 0.0), Vector3::z() * FRAC_PI_2);
        let b = posed_bounds(&m, &pose);
        assert!((b.sides() - Vector3::new(2.0, 1.0, 3.0)).norm() < 1e-12);
        let tilted = Isometry3::new(Vector3::zeros(), Vector3::new(0.3, 0.2, 0.1));
        let exact = posed_bounds(&m, &tilted);
        let loose = transform_aabb(&m.bounds(), &tilted);
        for i in 0..3 {
            assert!(loose.min[i] <= exact.min[i] + 1e-12 && loose.max[i] >= exact.max[i] - 1e-12);
        }
    }
}
