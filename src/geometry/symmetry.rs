//! Mirror symmetry across axis-aligned planes: the planes through the
//! centre of a state's bounding box (docs/language.md#functions, `mirrored`) and any
//! `symmetry plane` an assembly declares.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::mesh::Aabb;
use super::spatial::PointIndex;

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Axis {
    X,
    Y,
    Z,
}

impl Axis {
    pub const ALL: [Axis; 3] = [Axis::X, Axis::Y, Axis::Z];

    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }
}

/// The plane normal to `axis` at `coord` along it (`x = coord` for X).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    pub axis: Axis,
    pub coord: f64,
}

impl Plane {
    /// The plane normal to `axis` through `centre`.
    pub fn through(centre: &Point3<f64>, axis: Axis) -> Plane {
        Plane {
            axis,
            coord: centre[axis.index()],
        }
    }

    /// The three planes through the centre of `bounds`, in x, y, z order.
    pub fn through_centre(bounds: &Aabb) -> [Plane; 3] {
        let c = bounds.centre();
        Axis::ALL.map(|a| Plane::through(&c, a))
    }
}

/// `p` mirrored across the plane through `centre` normal to `axis`.
pub fn mirror_point(p: &Point3<f64>, centre: &Point3<f64>, axis: Axis) -> Point3<f64> {
    mirror_across(&Plane::through(centre, axis), p)
}

/// `p` mirrored across `plane`.
pub fn mirror_across(plane: &Plane, p: &Point3<f64>) -> Point3<f64> {
    let mut q = *p;
    let i = plane.axis.index();
    q[i] = plane.coord - (p[i] - plane.coord);
    q
}

/// A direction mirrored across any plane normal to `axis`.
pub fn mirror_vector(axis: Axis, v: &Vector3<f64>) -> Vector3<f64> {
    let mut w = *v;
    w[axis.index()] = -w[axis.index()];
    w
}

/// The mirror image of a frame as a proper (right-handed) frame: origin,
/// +z and +x are mirrored, and +y is rebuilt as z × x. A reflection itself
/// would make a left-handed frame, which no part pose can have. Mirroring
/// twice gives the frame back.
pub fn mirror_frame(plane: &Plane, frame: &Isometry3<f64>) -> Isometry3<f64> {
    let origin = mirror_across(plane, &Point3::from(frame.translation.vector));
    let z = mirror_vector(plane.axis, &(frame.rotation * Vector3::z()));
    let x = mirror_vector(plane.axis, &(frame.rotation * Vector3::x()));
    let y = z.cross(&x);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Isometry3::from_parts(
        Translation3::from(origin.coords),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

/// The sites (indices into `sites`, ascending, each once) that lie within
/// `tolerance` of the mirror image of `expected` across any of `planes`.
/// A plane through `expected` maps it onto itself, so the site at
/// `expected` can be among them; the caller drops it if it must.
pub fn mirrored_sites(
    sites: &PointIndex,
    expected: &Point3<f64>,
    planes: &[Plane],
    tolerance: f64,
) -> Vec<usize> {
    let mut out: Vec<usize> = planes
        .iter()
        .flat_map(|plane| sites.within(&mirror_across(plane, expected), tolerance))
        .collect();
    out.sort_unstable();
    out.dedup();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mirrors_one_coordinate() {
        let c = Point3::new(1.0, 2.0, 3.0);
        let p = Point3::new(1.5, 0.0, -1.0);
        assert_eq!(mirror_point(&p, &c, Axis::X), Point3::new(0.5, 0.0, -1.0));
        assert_eq!(mirror_point(&p, &c, Axis::Y), Point3::new(1.5, 4.0, -1.0));
        assert_eq!(mirror_point(&p, &c, Axis::Z), Point3::new(1.5, 0.0, 7.0));
        let plane = Plane {
            axis: Axis::Z,
            coord: 0.25,
        };
        assert_eq!(
            mirror_across(&plane, &Point3::new(0.0, 0.0, 1.0)),
            Point3::new(0.0, 0.0, -0.5)
        );
    }

    #[test]
    fn mirrored_frame_is_proper_and_involutive() {
        let f = Isometry3::new(Vector3::new(0.1, 0.2, 0.3), Vector3::new(0.4, -0.5, 0.6));
        let plane = Plane {
            axis: Axis::Y,
            coord: -0.05,
        };
        let m = mirror_frame(&plane, &f);
        let r = m.rotation.to_rotation_matrix();
        assert!((r.matrix().determinant() - 1.0).abs() < 1e-12);
        assert!(
            (m.rotation * Vector3::z() - mirror_vector(Axis::Y, &(f.rotation * Vector3::z())))
                .norm()
                < 1e-12
        );
        let back = mirror_frame(&plane, &m);
        assert!((back.translation.vector - f.translation.vector).norm() < 1e-12);
        assert!(back.rotation.angle_to(&f.rotation) < 1e-9);
    }

    /// The drawer's back: l1 mirrored in x is r1 and in z is l2.
    #[test]
    fn drawer_mirrored_sites() {
        let sites = vec![
            Point3::new(-0.144, 0.006, -0.025),
            Point3::new(-0.144, 0.006, 0.025),
            Point3::new(0.144, 0.006, -0.025),
            Point3::new(0.144, 0.006, 0.025),
        ];
        let bounds = Aabb {
            min: Point3::new(-0.15, -0.006, -0.05),
            max: Point3::new(0.15, 0.006, 0.05),
        };
        let planes = Plane::through_centre(&bounds);
        let index = PointIndex::new(sites.clone());
        let tolerance = 0.02 * bounds.extent();
        assert_eq!(
            mirrored_sites(&index, &sites[0], &planes, tolerance),
            vec![1, 2]
        );
        let x_only = [planes[0]];
        assert_eq!(
            mirrored_sites(&index, &sites[0], &x_only, tolerance),
            vec![2]
        );
    }
}
