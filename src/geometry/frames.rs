//! Mount frames and mating (docs/language.md#mounting-points, docs/language.md#mating).

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// Below this angle between `facing` and ±z of the part, the canonical +x
/// comes from the part's +x instead of its +z (which would be degenerate).
pub const NEAR_Z_DEGREES: f64 = 25.0;

/// The frame of a mount: origin at `origin`, +z along `facing`, +x the
/// part's +z projected onto the plane normal to `facing` (the part's +x
/// when `facing` is within 25° of ±z), then turned by `roll` radians about
/// the frame's +z. `None` when `facing` has zero or non-finite length.
pub fn mount_frame(origin: Point3<f64>, facing: Vector3<f64>, roll: f64) -> Option<Isometry3<f64>> {
    let len = facing.norm();
    let finite = len.is_finite() && roll.is_finite() && origin.iter().all(|c| c.is_finite());
    if !(finite && len > 0.0) {
        return None;
    }
    let z = facing / len;
    let reference = if z.z.abs() >= NEAR_Z_DEGREES.to_radians().cos() {
        Vector3::x()
    } else {
        Vector3::z()
    };
    let x = (reference - z * reference.dot(&z)).normalize();
    let y = z.cross(&x);
    let basis = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    let rotation = UnitQuaternion::from_rotation_matrix(&basis)
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), roll);
    Some(Isometry3::from_parts(
        Translation3::from(origin.coords),
        rotation,
    ))
}

/// Pose of part P when its mount M (frame `f_m` in P) goes on mount N
/// (frame `f_n` in Q) of part Q at pose `t_q`, turned by `turned` radians:
/// `T_P = T_Q * F_N * Rx(180°) * Rz(turned) * inverse(F_M)`.
pub fn mate(
    t_q: &Isometry3<f64>,
    f_n: &Isometry3<f64>,
    f_m: &Isometry3<f64>,
    turned: f64,
) -> Isometry3<f64> {
    let flip = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), turned);
    let opposed = Isometry3::from_parts(Translation3::identity(), flip * turn);
    t_q * f_n * opposed * f_m.inverse()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn close(a: Vector3<f64>, b: Vector3<f64>) -> bool {
        (a - b).norm() < 1e-12
    }

    #[test]
    fn canonical_x_is_part_z_projected() {
        let f = mount_frame(Point3::new(1.0, 2.0, 3.0), Vector3::new(0.0, 2.0, 0.0), 0.0).unwrap();
        let r = f.rotation;
        assert!(close(r * Vector3::z(), Vector3::y()));
        assert!(close(r * Vector3::x(), Vector3::z()));
        assert!(close(r * Vector3::y(), Vector3::x()));
        assert!(close(f.translation.vector, Vector3::new(1.0, 2.0, 3.0)));
    }

    #[test]
    fn near_z_uses_part_x() {
        let f = mount_frame(Point3::origin(), -Vector3::z(), 0.0).unwrap();
        assert!(close(f.rotation * Vector3::x(), Vector3::x()));
        assert!(close(f.rotation * Vector3::z(), -Vector3::z()));
        // 20° off +z: still part +x projected.
        let a = 20f64.to_radians();
        let facing = Vector3::new(0.0, a.sin(), a.cos());
        let f = mount_frame(Point3::origin(), facing, 0.0).unwrap();
        assert!(close(f.rotation * Vector3::x(), Vector3::x()));
        // 30° off +z: part +z projected, which has a positive z component.
        let a = 30f64.to_radians();
        let facing = Vector3::new(0.0, a.sin(), a.cos());
        let x = mount_frame(Point3::origin(), facing, 0.0).unwrap().rotation * Vector3::x();
        assert!(x.z > 0.0 && x.x.abs() < 1e-12);
    }

    #[test]
    fn roll_turns_about_facing() {
        let f = mount_frame(Point3::origin(), Vector3::y(), PI / 2.0).unwrap();
        // Unrolled +x is part +z, +y is part +x; a quarter roll maps +x to old +y.
        assert!(close(f.rotation * Vector3::x(), Vector3::x()));
        assert!(close(f.rotation * Vector3::z(), Vector3::y()));
    }

    #[test]
    fn zero_facing_is_refused() {
        assert!(mount_frame(Point3::origin(), Vector3::zeros(), 0.0).is_none());
        assert!(mount_frame(Point3::origin(), Vector3::new(f64::NAN, 0.0, 1.0), 0.0).is_none());
    }

    /// The drawer of docs/language.md#assemblies: side.p1 on back.l1, back at the origin.
    #[test]
    fn drawer_side_on_back() {
        let l1 = mount_frame(Point3::new(-0.144, 0.006, -0.025), Vector3::y(), 0.0).unwrap();
        let p1 = mount_frame(Point3::new(0.0, -0.125, -0.025), -Vector3::y(), 0.0).unwrap();
        let side = mate(&Isometry3::identity(), &l1, &p1, 0.0);
        assert!(
            side.rotation.angle() < 1e-12,
            "rotation {:?}",
            side.rotation
        );
        assert!(close(
            side.translation.vector,
            Vector3::new(-0.144, 0.131, 0.0)
        ));
        // Turned by 180° the side swings about the mount axis (world +y
        // through l1): its centre goes from z = 0 to z = -0.05.
        let turned = mate(&Isometry3::identity(), &l1, &p1, PI);
        let centre = turned * Point3::origin();
        assert!(close(centre.coords, Vector3::new(-0.144, 0.131, -0.05)));
    }

    #[test]
    fn mating_joins_origins_and_opposes_axes() {
        let t_q = Isometry3::new(Vector3::new(0.1, -0.2, 0.3), Vector3::new(0.4, 0.1, -0.7));
        let f_n = mount_frame(
            Point3::new(0.01, 0.02, 0.03),
            Vector3::new(1.0, 1.0, 0.2),
            0.3,
        )
        .unwrap();
        let f_m = mount_frame(
            Point3::new(-0.05, 0.0, 0.01),
            Vector3::new(0.0, -1.0, 1.0),
            -1.0,
        )
        .unwrap();
        let t_p = mate(&t_q, &f_n, &f_m, 0.7);
        let n_world = t_q * f_n;
        let m_world = t_p * f_m;
        assert!(close(
            n_world.translation.vector,
            m_world.translation.vector
        ));
        assert!(close(
            n_world.rotation * Vector3::z(),
            -(m_world.rotation * Vector3::z())
        ));
        let expect_x = n_world.rotation * Vector3::new(0.7f64.cos(), -(0.7f64.sin()), 0.0);
        assert!(close(m_world.rotation * Vector3::x(), expect_x));
    }
}
