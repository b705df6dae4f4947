//! Mirror symmetry across axis-aligned planes: the planes through the
//! centre of a state's bounding box (docs/language.md#functions, `mirrored`) and any
//! `symmetry plane` an assembly declares.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use std::collections::HashMap;
use std::sync::Mutex;

use super::mesh::Aabb;
use super::spatial::PointIndex;
use super::surface::SurfaceModel;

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

/// One placed part: its prepared surface and its pose.
#[derive(Debug, Clone, Copy)]
pub struct Placed<'a> {
    pub surface: &'a SurfaceModel,
    pub pose: Isometry3<f64>,
}

/// Share of the surface samples that may lie off the mirrored surface in
/// [`mirror_images`]: room for tessellation and small mesh defects, while a
/// feature that covers more of the surface (a notch, a second hole) counts.
pub const MIRROR_OFF_SHARE: f64 = 0.01;

/// Whether `b` is the mirror image of `a` across `plane`, within
/// `tolerance` (metres): of the surface samples of `a`, mirrored, and those
/// of `b`, mirrored, at most [`MIRROR_OFF_SHARE`] lie farther than
/// `tolerance` from the other part's surface. Closest points are exact (on
/// the mesh, not on samples), so a symmetric part scores 0 whatever its
/// triangles. With `a` and `b` one part it says whether that part is
/// symmetric across `plane`. The count stops once too many samples are
/// off, so an asymmetric pair costs a few dozen queries and a symmetric
/// one every sample, twice.
pub fn mirror_images(a: Placed<'_>, b: Placed<'_>, plane: &Plane, tolerance: f64) -> bool {
    let total = a.surface.samples().len() + b.surface.samples().len();
    let allowed = (MIRROR_OFF_SHARE * total as f64).floor() as usize;
    let off = count_off(a, b, plane, tolerance, allowed);
    off <= allowed && off + count_off(b, a, plane, tolerance, allowed - off) <= allowed
}

/// [`mirror_images`] remembered by part and exact pose: a build asks about
/// the same two mounts of the same parts in every state that holds them,
/// and the answer depends on nothing else. Keys are the exact bits of the
/// inputs, so a remembered answer is the one computing it again would
/// give, in whatever order the threads ask.
#[derive(Default)]
pub struct MirrorMemo {
    known: Mutex<HashMap<MirrorKey, bool>>,
}

/// Both parts (an id the caller gives each surface) with their poses, the
/// plane and the tolerance, as bits.
type MirrorKey = ([usize; 2], [[u64; 7]; 2], usize, [u64; 2]);

impl MirrorMemo {
    pub fn mirror_images(
        &self,
        ids: [usize; 2],
        a: Placed<'_>,
        b: Placed<'_>,
        plane: &Plane,
        tolerance: f64,
    ) -> bool {
        let key = (
            ids,
            [pose_bits(&a.pose), pose_bits(&b.pose)],
            plane.axis.index(),
            [plane.coord.to_bits(), tolerance.to_bits()],
        );
        if let Some(&known) = self.lock().get(&key) {
            return known;
        }
        let answer = mirror_images(a, b, plane, tolerance);
        self.lock().insert(key, answer);
        answer
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<MirrorKey, bool>> {
        // Poisoned only by a panic on another thread, which fails the build.
        self.known.lock().unwrap_or_else(|p| p.into_inner())
    }
}

fn pose_bits(pose: &Isometry3<f64>) -> [u64; 7] {
    let (q, t) = (pose.rotation.coords, pose.translation.vector);
    [q.x, q.y, q.z, q.w, t.x, t.y, t.z].map(f64::to_bits)
}

/// How many samples of `from`, mirrored, lie farther than `tolerance` from
/// `onto`'s surface, counted up to one past `limit`.
fn count_off(
    from: Placed<'_>,
    onto: Placed<'_>,
    plane: &Plane,
    tolerance: f64,
    limit: usize,
) -> usize {
    let into = onto.pose.inverse();
    from.surface
        .samples()
        .iter()
        .filter(|s| {
            let mirrored = mirror_across(plane, &(from.pose * *s));
            onto.surface.distance_to_surface(&(into * mirrored)) > tolerance
        })
        .take(limit + 1)
        .count()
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

    fn placed(surface: &SurfaceModel, x: f64) -> Placed<'_> {
        Placed {
            surface,
            pose: Isometry3::translation(x, 0.0, 0.0),
        }
    }

    /// A board 200 × 20 × 100 with a 30 × 10 × 100 notch cut from its left
    /// end, as a closed mesh: the outline in the x-y plane extruded in z.
    fn notched_board() -> SurfaceModel {
        use crate::geometry::TriMesh;
        let outline = [
            (-0.1, -0.01),
            (0.1, -0.01),
            (0.1, 0.01),
            (-0.07, 0.01),
            (-0.07, 0.0),
            (-0.1, 0.0),
        ];
        let n = outline.len() as u32;
        let mut vertices = Vec::new();
        for z in [-0.05, 0.05] {
            vertices.extend(outline.iter().map(|&(x, y)| Point3::new(x, y, z)));
        }
        let mut triangles = Vec::new();
        for i in 0..n {
            let j = (i + 1) % n;
            triangles.push([i, j, n + j]);
            triangles.push([i, n + j, n + i]);
        }
        // The two caps, fanned from the corner at (0.1, -0.01): the outline
        // is star-shaped from there.
        for k in 2..n {
            let next = (k + 1) % n;
            triangles.push([1, next, k]);
            triangles.push([n + 1, n + k, n + next]);
        }
        SurfaceModel::new(&TriMesh {
            vertices,
            triangles,
        })
        .unwrap()
    }

    #[test]
    fn a_box_is_its_own_mirror_image_and_a_notched_board_is_not() {
        use crate::geometry::box_mesh;
        let board = SurfaceModel::new(&box_mesh(0.2, 0.02, 0.1).unwrap()).unwrap();
        let through_x = Plane {
            axis: Axis::X,
            coord: 0.0,
        };
        let tolerance = 0.004;
        assert!(mirror_images(
            placed(&board, 0.0),
            placed(&board, 0.0),
            &through_x,
            tolerance
        ));
        // Off the plane, its image is elsewhere.
        assert!(!mirror_images(
            placed(&board, 0.05),
            placed(&board, 0.05),
            &through_x,
            tolerance
        ));
        // Two boards either side of the plane are each other's image.
        assert!(mirror_images(
            placed(&board, -0.3),
            placed(&board, 0.3),
            &through_x,
            tolerance
        ));
        let notched = notched_board();
        assert!(!mirror_images(
            placed(&notched, 0.0),
            placed(&notched, 0.0),
            &through_x,
            tolerance
        ));
        // Across z = 0 the notch maps onto itself.
        let through_z = Plane {
            axis: Axis::Z,
            coord: 0.0,
        };
        assert!(mirror_images(
            placed(&notched, 0.0),
            placed(&notched, 0.0),
            &through_z,
            tolerance
        ));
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
