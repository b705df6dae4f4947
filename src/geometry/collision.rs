//! Interpenetration of two posed parts, so that a generated placement that
//! would pass through a placed part can be dropped. Touching is allowed:
//! parts mated face to face share a plane and must not count.
//!
//! Measure: every probe point of one part (its surface samples plus its
//! vertices) is tested against the other part's closed mesh; a probe that
//! lies inside it, farther than `tolerance` from its surface, is a
//! penetration. Both directions are tested. A mesh that is not closed has
//! no inside and so is never penetrated (its probes still test the other).

use nalgebra::Isometry3;

use super::bounds::transform_aabb;
use super::error::MeshError;
use super::mesh::TriMesh;
use super::surface::SurfaceModel;

/// Penetration deeper than this (1 mm) counts as passing through.
pub const DEFAULT_TOLERANCE: f64 = 0.001;

/// Whether `a` at `pose_a` and `b` at `pose_b` interpenetrate by more than
/// `tolerance`. Prepares both meshes; use [`models_interpenetrate`] when
/// the same parts are tested many times.
pub fn interpenetrates(
    a: &TriMesh,
    pose_a: &Isometry3<f64>,
    b: &TriMesh,
    pose_b: &Isometry3<f64>,
    tolerance: f64,
) -> Result<bool, MeshError> {
    let (ma, mb) = (SurfaceModel::new(a)?, SurfaceModel::new(b)?);
    Ok(models_interpenetrate(&ma, pose_a, &mb, pose_b, tolerance))
}

/// [`interpenetrates`] on prepared parts.
pub fn models_interpenetrate(
    a: &SurfaceModel,
    pose_a: &Isometry3<f64>,
    b: &SurfaceModel,
    pose_b: &Isometry3<f64>,
    tolerance: f64,
) -> bool {
    let wa = transform_aabb(a.bounds(), pose_a);
    let wb = transform_aabb(b.bounds(), pose_b);
    // A probe deeper than tolerance > 0 inside the other part lies inside
    // both boxes, so boxes that share no volume cannot interpenetrate.
    if !wa.overlaps(&wb, 0.0) {
        return false;
    }
    probes_inside(a, pose_a, b, pose_b, tolerance, true) > tolerance
        || probes_inside(b, pose_b, a, pose_a, tolerance, true) > tolerance
}

/// The deepest any probe of either part lies inside the other (0 when
/// none does): how far they would have to be pulled apart, roughly.
pub fn penetration_depth(
    a: &SurfaceModel,
    pose_a: &Isometry3<f64>,
    b: &SurfaceModel,
    pose_b: &Isometry3<f64>,
) -> f64 {
    probes_inside(a, pose_a, b, pose_b, f64::INFINITY, false).max(probes_inside(
        b,
        pose_b,
        a,
        pose_a,
        f64::INFINITY,
        false,
    ))
}

/// Deepest probe of `a` inside `b`; with `stop_early`, returns as soon as
/// one is deeper than `stop_above`.
fn probes_inside(
    a: &SurfaceModel,
    pose_a: &Isometry3<f64>,
    b: &SurfaceModel,
    pose_b: &Isometry3<f64>,
    stop_above: f64,
    stop_early: bool,
) -> f64 {
    if !b.is_closed() {
        return 0.0;
    }
    let a_to_b = pose_b.inverse() * pose_a;
    let bounds = b.bounds();
    let mut deepest = 0.0f64;
    for p in a.probes() {
        let q = a_to_b * p;
        // Cheap reject: outside b's box shrunk by the current best depth.
        let margin = if stop_early { stop_above } else { deepest };
        if (0..3).any(|i| q[i] <= bounds.min[i] + margin || q[i] >= bounds.max[i] - margin) {
            continue;
        }
        let depth = b.depth_inside(&q);
        if depth > deepest {
            deepest = depth;
            if stop_early && deepest > stop_above {
                return deepest;
            }
        }
    }
    deepest
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::frames::{mate, mount_frame};
    use crate::geometry::primitives::{box_mesh, cylinder_mesh};
    use nalgebra::{Point3, Vector3};

    fn at(x: f64, y: f64, z: f64) -> Isometry3<f64> {
        Isometry3::translation(x, y, z)
    }

    #[test]
    fn box_inside_box() {
        let big = box_mesh(0.2, 0.2, 0.2).unwrap();
        let small = box_mesh(0.05, 0.05, 0.05).unwrap();
        assert!(interpenetrates(
            &big,
            &at(0.0, 0.0, 0.0),
            &small,
            &at(0.01, 0.0, 0.0),
            DEFAULT_TOLERANCE
        )
        .unwrap());
        assert!(interpenetrates(
            &small,
            &at(0.01, 0.0, 0.0),
            &big,
            &at(0.0, 0.0, 0.0),
            DEFAULT_TOLERANCE
        )
        .unwrap());
    }

    #[test]
    fn side_by_side_and_overlaps() {
        let a = box_mesh(0.1, 0.1, 0.1).unwrap();
        let id = at(0.0, 0.0, 0.0);
        assert!(!interpenetrates(&a, &id, &a, &at(0.1, 0.0, 0.0), DEFAULT_TOLERANCE).unwrap());
        assert!(!interpenetrates(&a, &id, &a, &at(0.1, 0.03, -0.02), DEFAULT_TOLERANCE).unwrap());
        assert!(interpenetrates(&a, &id, &a, &at(0.095, 0.0, 0.0), DEFAULT_TOLERANCE).unwrap());
        assert!(!interpenetrates(&a, &id, &a, &at(0.0995, 0.0, 0.0), DEFAULT_TOLERANCE).unwrap());
        assert!(!interpenetrates(&a, &id, &a, &at(0.3, 0.0, 0.0), DEFAULT_TOLERANCE).unwrap());
    }

    #[test]
    fn crossing_panels_collide() {
        let a = box_mesh(0.3, 0.012, 0.1).unwrap();
        let b = box_mesh(0.012, 0.3, 0.1).unwrap();
        let id = at(0.0, 0.0, 0.0);
        assert!(interpenetrates(&a, &id, &b, &id, DEFAULT_TOLERANCE).unwrap());
    }

    /// The drawer's side mated onto the back touches it face to face; the
    /// side turned by 180° about the mount swings through empty space.
    #[test]
    fn drawer_side_touches_back() {
        let back = SurfaceModel::new(&box_mesh(0.3, 0.012, 0.1).unwrap()).unwrap();
        let side = SurfaceModel::new(&box_mesh(0.012, 0.25, 0.1).unwrap()).unwrap();
        let l1 = mount_frame(Point3::new(-0.144, 0.006, -0.025), Vector3::y(), 0.0).unwrap();
        let p1 = mount_frame(Point3::new(0.0, -0.125, -0.025), -Vector3::y(), 0.0).unwrap();
        let id = Isometry3::identity();
        for turned in [0.0, std::f64::consts::PI] {
            let pose = mate(&id, &l1, &p1, turned);
            assert!(!models_interpenetrate(
                &back,
                &id,
                &side,
                &pose,
                DEFAULT_TOLERANCE
            ));
            assert!(penetration_depth(&back, &id, &side, &pose) < 1e-9);
        }
        // Pushed 5 mm into the back it collides, and the depth says so.
        let pushed = at(0.0, -0.005, 0.0) * mate(&id, &l1, &p1, 0.0);
        assert!(models_interpenetrate(
            &back,
            &id,
            &side,
            &pushed,
            DEFAULT_TOLERANCE
        ));
        let depth = penetration_depth(&back, &id, &side, &pushed);
        assert!((depth - 0.005).abs() < 1e-3, "{depth}");
    }

    #[test]
    fn screw_tip_on_panel_face() {
        let panel = box_mesh(0.012, 0.25, 0.1).unwrap();
        let screw = cylinder_mesh(0.002, 0.02).unwrap();
        let s1 = mount_frame(Point3::new(0.006, 0.0, 0.0), Vector3::x(), 0.0).unwrap();
        let tip = mount_frame(Point3::new(0.0, 0.0, -0.01), -Vector3::z(), 0.0).unwrap();
        let id = Isometry3::identity();
        let pose = mate(&id, &s1, &tip, 0.0);
        assert!(!interpenetrates(&panel, &id, &screw, &pose, DEFAULT_TOLERANCE).unwrap());
        // Driven 10 mm into the panel it passes through.
        let driven = at(-0.01, 0.0, 0.0) * pose;
        assert!(interpenetrates(&panel, &id, &screw, &driven, DEFAULT_TOLERANCE).unwrap());
    }
}
