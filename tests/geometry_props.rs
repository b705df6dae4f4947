//! Property tests of the geometry module (issue 3, "Done means").

use std::f64::consts::PI;

use asmc::geometry::{mate, mount_frame};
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
