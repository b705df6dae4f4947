//! Property tests of the geometry module (issue 3, "Done means").

use std::f64::consts::PI;

use asmc::geometry::symmetry::{mirror_frame, mirror_vector};
use asmc::geometry::{
    box_mesh, cylinder_mesh, mate, mirror_across, mirror_point, mount_frame, size_difference,
    surface_distance, Axis, Plane, PointIndex, SimilarityCache, TriMesh,
};
use nalgebra::{Isometry3, Point3, Vector3};
use proptest::prelude::*;

fn coord() -> impl Strategy<Value = f64> {
    -1.0f64..1.0
}

fn point() -> impl Strategy<Value = Point3<f64>> {
    (coord(), coord(), coord()).prop_map(|(x, y, z)| Point3::new(x, y, z))
}

fn direction() -> impl Strategy<Value = Vector3<f64>> {
    (coord(), coord(), coord())
        .prop_map(|(x, y, z)| Vector3::new(x, y, z))
        .prop_filter("needs a length", |v| v.norm() > 1e-3)
}

fn angle() -> impl Strategy<Value = f64> {
    -2.0 * PI..2.0 * PI
}

fn frame() -> impl Strategy<Value = Isometry3<f64>> {
    (point(), direction(), angle()).prop_map(|(o, f, r)| mount_frame(o, f, r).unwrap())
}

fn pose() -> impl Strategy<Value = Isometry3<f64>> {
    (point(), direction(), angle())
        .prop_map(|(t, axis, a)| Isometry3::new(t.coords, axis.normalize() * a))
}

proptest! {
    #[test]
    fn mount_frame_is_orthonormal_with_z_along_facing(o in point(), f in direction(), roll in angle()) {
        let frame = mount_frame(o, f, roll).unwrap();
        let r = frame.rotation.to_rotation_matrix();
        let m = r.matrix();
        prop_assert!((m.transpose() * m - nalgebra::Matrix3::identity()).norm() < 1e-12);
        prop_assert!((m.determinant() - 1.0).abs() < 1e-12);
        prop_assert!((frame.rotation * Vector3::z() - f.normalize()).norm() < 1e-12);
        prop_assert!((frame.translation.vector - o.coords).norm() < 1e-15);
        // Roll only turns about +z: the unrolled frame's +x, turned by roll.
        let base = mount_frame(o, f, 0.0).unwrap();
        let expected_x = base.rotation * Vector3::new(roll.cos(), roll.sin(), 0.0);
        prop_assert!((frame.rotation * Vector3::x() - expected_x).norm() < 1e-12);
    }

    #[test]
    fn mating_joins_origins_with_opposed_axes(
        t_q in pose(), f_n in frame(), f_m in frame(), turned in angle()
    ) {
        let t_p = mate(&t_q, &f_n, &f_m, turned);
        let n = t_q * f_n;
        let m = t_p * f_m;
        prop_assert!((n.translation.vector - m.translation.vector).norm() < 1e-12);
        let (zn, zm) = (n.rotation * Vector3::z(), m.rotation * Vector3::z());
        prop_assert!((zn + zm).norm() < 1e-12);
        let expected_x = n.rotation * Vector3::new(turned.cos(), -turned.sin(), 0.0);
        prop_assert!((m.rotation * Vector3::x() - expected_x).norm() < 1e-12);
    }
}

fn axis() -> impl Strategy<Value = Axis> {
    prop_oneof![Just(Axis::X), Just(Axis::Y), Just(Axis::Z)]
}

fn plane() -> impl Strategy<Value = Plane> {
    (axis(), coord()).prop_map(|(axis, coord)| Plane { axis, coord })
}

proptest! {
    #[test]
    fn mirror_of_a_mirror_is_identity(p in point(), c in point(), a in axis(), pl in plane(), f in frame()) {
        let twice = mirror_point(&mirror_point(&p, &c, a), &c, a);
        prop_assert!((twice - p).norm() < 1e-14);
        let twice = mirror_across(&pl, &mirror_across(&pl, &p));
        prop_assert!((twice - p).norm() < 1e-14);
        // One mirror moves only the coordinate along the axis, to the other side.
        let once = mirror_across(&pl, &p);
        let i = pl.axis.index();
        prop_assert!(((once[i] - pl.coord) + (p[i] - pl.coord)).abs() < 1e-14);
        prop_assert!((mirror_vector(a, &mirror_vector(a, &p.coords)) - p.coords).norm() == 0.0);
        let back = mirror_frame(&pl, &mirror_frame(&pl, &f));
        prop_assert!((back.translation.vector - f.translation.vector).norm() < 1e-14);
        prop_assert!(back.rotation.angle_to(&f.rotation) < 1e-7);
    }

    #[test]
    fn point_index_agrees_with_brute_force(
        pts in proptest::collection::vec(point(), 0..200), q in point(), r in 0.0f64..1.5
    ) {
        let index = PointIndex::new(pts.clone());
        let brute = pts
            .iter()
            .enumerate()
            .map(|(i, p)| (i, (p - q).norm()))
            .fold(None, |b: Option<(usize, f64)>, c| match b {
                Some(b) if b.1 <= c.1 => Some(b),
                _ => Some(c),
            });
        prop_assert_eq!(index.nearest(&q), brute);
        let want: Vec<usize> = (0..pts.len()).filter(|&i| (pts[i] - q).norm() <= r).collect();
        prop_assert_eq!(index.within(&q, r), want);
    }
}

/// A box or a cylinder with random proportions (registration costs about
/// a third of a second per pair in a debug build, so few cases).
fn part() -> impl Strategy<Value = TriMesh> {
    let len = || 0.01f64..0.3;
    prop_oneof![
        (len(), len(), len()).prop_map(|(x, y, z)| box_mesh(x, y, z).unwrap()),
        (len(), len()).prop_map(|(r, h)| cylinder_mesh(r / 2.0, h).unwrap()),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(8))]
    #[test]
    fn similarity_is_symmetric_and_zero_with_itself(a in part(), b in part(), pose in pose()) {
        prop_assert_eq!(size_difference(&a, &b), size_difference(&b, &a));
        prop_assert_eq!(size_difference(&a, &a), 0.0);
        let ab = surface_distance(&a, &b).unwrap();
        prop_assert!(ab >= 0.0);
        prop_assert_eq!(surface_distance(&a, &a).unwrap(), 0.0);
        // A moved copy has other bytes but the same shape.
        let moved = a.transformed(&pose);
        let d = surface_distance(&a, &moved).unwrap();
        prop_assert!(d < 0.005, "moved copy at {}", d);
        // Swapped arguments give the same bits (the cache computes anew).
        let mut cache = SimilarityCache::new();
        prop_assert_eq!(cache.surface_distance(&b, &a).unwrap(), ab);
        prop_assert_eq!(cache.surface_distance(&a, &b).unwrap(), ab);
        prop_assert_eq!(cache.len(), 1);
    }
}
