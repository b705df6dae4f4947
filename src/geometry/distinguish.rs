//! Whether two placements of one part look the same, so that an error
//! state which only turns a symmetric part (a screw about its axis, say)
//! can be dropped as indistinguishable from the correct state.
//!
//! Measure: the part's surface is sampled ([`DEFAULT_SAMPLES`] points,
//! area-weighted, seeded). Put the samples in pose 1 and take the mean
//! distance from each to the closest point of the part's surface in pose 2
//! (an exact closest point on the mesh, not on other samples); do the same
//! from pose 2 to pose 1; average the two means and divide by the diagonal
//! of the part's own bounding box. The placements are indistinguishable
//! when this is below a threshold, by default 1% ([`DEFAULT_THRESHOLD`]).
//! The value is 0 exactly when the part in pose 2 covers the same surface
//! as in pose 1, whatever the triangles; a part moved by a distance `d`
//! without any symmetry scores about `d / diagonal`. Being a mean, it can
//! miss a small asymmetric feature (a notch on a symmetric plate) whose
//! area is a small share of the surface.
//!
//! [`DEFAULT_SAMPLES`]: super::surface::DEFAULT_SAMPLES

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use std::collections::HashMap;
use std::sync::Mutex;

use super::error::MeshError;
use super::mesh::TriMesh;
use super::surface::SurfaceModel;

/// Placements closer than 1% of the part's diagonal look the same.
pub const DEFAULT_THRESHOLD: f64 = 0.01;

/// One part of a group moved together, in its two placements.
#[derive(Debug, Clone, Copy)]
pub struct Placement<'a> {
    pub model: &'a SurfaceModel,
    pub pose1: Isometry3<f64>,
    pub pose2: Isometry3<f64>,
}

/// The measure of the module docs for a prepared part.
pub fn pose_difference(
    model: &SurfaceModel,
    pose1: &Isometry3<f64>,
    pose2: &Isometry3<f64>,
) -> f64 {
    group_pose_difference(&[Placement {
        model,
        pose1: *pose1,
        pose2: *pose2,
    }])
}

/// The measure for a group of parts moved together (a partition): every
/// member's samples in its first pose against the union of the members'
/// surfaces in their second poses, and back, weighted by member area, over
/// the largest member's diagonal. For one member it is [`pose_difference`].
/// Two identical members that swap places score 0.
pub fn group_pose_difference(members: &[Placement<'_>]) -> f64 {
    measure(members, &|_| false).unwrap_or(f64::INFINITY)
}

/// [`group_pose_difference`] when it is below `threshold`, else `None`.
/// Distances are never negative and every step of the measure grows with
/// them, also in floating point, so the measure of the samples seen so far
/// is a lower bound of the whole: once it reaches `threshold` the rest is
/// not computed. Placements that differ at all (most candidates) are told
/// apart after a few dozen closest-point queries instead of thousands.
pub fn group_pose_difference_below(members: &[Placement<'_>], threshold: f64) -> Option<f64> {
    let difference = measure(members, &|lower_bound| lower_bound >= threshold)?;
    (difference < threshold).then_some(difference)
}

/// The measure, or `None` once `too_large` holds for a lower bound of it.
fn measure(members: &[Placement<'_>], too_large: &dyn Fn(f64) -> bool) -> Option<f64> {
    let scale = members
        .iter()
        .map(|m| m.model.bounds().diagonal())
        .fold(0.0, f64::max);
    let total_area: f64 = members.iter().map(|m| m.model.area()).sum();
    if scale.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
        || total_area.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
    {
        return Some(0.0);
    }
    let bound = |partial: f64| too_large(0.5 * partial / scale);
    let forward = one_way(members, total_area, 0.0, &bound, |m| (m.pose1, m.pose2))?;
    let backward = one_way(members, total_area, forward, &bound, |m| (m.pose2, m.pose1))?;
    Some(0.5 * (forward + backward) / scale)
}

/// Area-weighted mean distance from the members' samples in the first pose
/// that `poses` picks to the nearest member surface in the second; `None`
/// as soon as `reached(before + the sum so far)` says the measure is too
/// large.
fn one_way(
    members: &[Placement<'_>],
    total_area: f64,
    before: f64,
    reached: &dyn Fn(f64) -> bool,
    poses: impl Fn(&Placement<'_>) -> (Isometry3<f64>, Isometry3<f64>),
) -> Option<f64> {
    let inverse_second: Vec<Isometry3<f64>> =
        members.iter().map(|m| poses(m).1.inverse()).collect();
    let mut sum = 0.0;
    for member in members {
        let samples = member.model.samples();
        if samples.is_empty() {
            continue;
        }
        // From the member's own frame in its first pose into each member's
        // frame in its second: one transform per sample and member.
        let from = poses(member).0;
        let into: Vec<Isometry3<f64>> = inverse_second.iter().map(|inv| inv * from).collect();
        let n = samples.len() as f64;
        let weight = |total: f64| total / n * member.model.area() / total_area;
        let mut total = 0.0;
        for (k, s) in samples.iter().enumerate() {
            total += members
                .iter()
                .zip(&into)
                .map(|(other, into)| other.model.distance_to_surface(&(into * s)))
                .fold(f64::INFINITY, f64::min);
            // Checked every few samples: the bound costs little, but not
            // nothing.
            if k % 8 == 7 && reached(before + (sum + weight(total))) {
                return None;
            }
        }
        sum += weight(total);
    }
    Some(sum)
}

/// [`group_pose_difference_below`] of single parts, remembered by part and
/// by motion between the two placements (the measure depends on nothing
/// else): an assembly repeats the same error of the same part in many
/// places (a symmetric pin turned in each of a hundred holes), and the
/// measure of a symmetric part takes every sample.
///
/// The motion is rounded to 1e-12 (quaternion and metres) for the lookup,
/// and the measure is taken of the rounded motion, so a remembered value is
/// exactly the one computing it again would give, in whatever order the
/// threads ask.
pub struct DifferenceMemo {
    threshold: f64,
    known: Mutex<Known>,
}

/// Measures by part and rounded motion.
type Known = HashMap<(usize, [i64; 7]), Option<f64>>;

/// Quanta per unit of the rounded motion.
const MOTION_QUANTA: f64 = 1e12;

impl DifferenceMemo {
    pub fn new(threshold: f64) -> DifferenceMemo {
        DifferenceMemo {
            threshold,
            known: Mutex::new(HashMap::new()),
        }
    }

    /// The measure of part `part` (whose prepared surface is `model`)
    /// moved from `pose1` to `pose2`, when below the threshold.
    pub fn below(
        &self,
        part: usize,
        model: &SurfaceModel,
        pose1: &Isometry3<f64>,
        pose2: &Isometry3<f64>,
    ) -> Option<f64> {
        let motion = pose2.inverse() * pose1;
        let q = motion.rotation.coords;
        let t = motion.translation.vector;
        let parts = [q.x, q.y, q.z, q.w, t.x, t.y, t.z];
        // Beyond a million metres the quanta would not fit in an i64.
        if parts.iter().any(|v| v.is_nan() || v.abs() >= 1e6) {
            return self.measure(model, motion);
        }
        let key = parts.map(|v| (v * MOTION_QUANTA).round() as i64);
        if let Some(&known) = self.lock().get(&(part, key)) {
            return known;
        }
        let [x, y, z, w, tx, ty, tz] = key.map(|k| k as f64 / MOTION_QUANTA);
        let rounded = Isometry3::from_parts(
            Translation3::new(tx, ty, tz),
            UnitQuaternion::new_normalize(Quaternion::new(w, x, y, z)),
        );
        let value = self.measure(model, rounded);
        self.lock().insert((part, key), value);
        value
    }

    /// The measure of the part moved by `motion` from where it is.
    fn measure(&self, model: &SurfaceModel, motion: Isometry3<f64>) -> Option<f64> {
        let one = [Placement {
            model,
            pose1: motion,
            pose2: Isometry3::identity(),
        }];
        group_pose_difference_below(&one, self.threshold)
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Known> {
        // Poisoned only by a panic on another thread, which fails the build.
        self.known.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// Whether `mesh` looks the same in `pose1` and `pose2`: the measure of the
/// module docs below `threshold` (a fraction of the part's diagonal).
pub fn indistinguishable(
    mesh: &TriMesh,
    pose1: &Isometry3<f64>,
    pose2: &Isometry3<f64>,
    threshold: f64,
) -> Result<bool, MeshError> {
    let model = SurfaceModel::new(mesh)?;
    Ok(pose_difference(&model, pose1, pose2) < threshold)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::frames::{mate, mount_frame};
    use crate::geometry::primitives::{box_mesh, cylinder_mesh, sphere_mesh};
    use nalgebra::{Point3, Translation3, UnitQuaternion, Vector3};
    use std::f64::consts::{FRAC_PI_2, PI};

    fn about(axis: Vector3<f64>, through: Point3<f64>, angle: f64) -> Isometry3<f64> {
        let t = Translation3::from(through.coords);
        let r = UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle);
        Isometry3::from_parts(t, UnitQuaternion::identity())
            * Isometry3::from_parts(Translation3::identity(), r)
            * Isometry3::from_parts(t.inverse(), UnitQuaternion::identity())
    }

    #[test]
    fn cylinder_turned_about_its_axis_looks_the_same() {
        let screw = cylinder_mesh(0.002, 0.02).unwrap();
        let base = Isometry3::new(Vector3::new(0.1, 0.2, 0.3), Vector3::new(0.5, 0.0, 0.2));
        for angle in [PI, FRAC_PI_2] {
            let turned = base * about(Vector3::z(), Point3::origin(), angle);
            let m = SurfaceModel::new(&screw).unwrap();
            assert!(pose_difference(&m, &base, &turned) < 1e-9);
            assert!(indistinguishable(&screw, &base, &turned, DEFAULT_THRESHOLD).unwrap());
        }
        // Turned a little (not a symmetry of the mesh) it is still close:
        // the facets move by far less than 1% of the size.
        let slightly = base * about(Vector3::z(), Point3::origin(), 0.1);
        assert!(indistinguishable(&screw, &base, &slightly, DEFAULT_THRESHOLD).unwrap());
        // Flipped end over end about x it is symmetric too; moved 5 mm it is not.
        let flipped = base * about(Vector3::x(), Point3::origin(), PI);
        assert!(indistinguishable(&screw, &base, &flipped, DEFAULT_THRESHOLD).unwrap());
        let moved = base * Isometry3::translation(0.0, 0.0, 0.005);
        assert!(!indistinguishable(&screw, &base, &moved, DEFAULT_THRESHOLD).unwrap());
    }

    #[test]
    fn panel_turned_off_centre_is_distinguishable() {
        let panel = box_mesh(0.3, 0.012, 0.1).unwrap();
        let id = Isometry3::identity();
        let off = about(Vector3::y(), Point3::new(-0.144, 0.0, -0.025), PI);
        assert!(!indistinguishable(&panel, &id, &off, DEFAULT_THRESHOLD).unwrap());
        let centred = about(Vector3::y(), Point3::origin(), PI);
        assert!(indistinguishable(&panel, &id, &centred, DEFAULT_THRESHOLD).unwrap());
        let quarter = about(Vector3::y(), Point3::origin(), FRAC_PI_2);
        assert!(!indistinguishable(&panel, &id, &quarter, DEFAULT_THRESHOLD).unwrap());
    }

    /// Steps of the drawer: the side turned by 180° about its mount is an
    /// error state; the screw turned by 180° is not.
    #[test]
    fn drawer_cases() {
        let id = Isometry3::identity();
        let side = box_mesh(0.012, 0.25, 0.1).unwrap();
        let l1 = mount_frame(Point3::new(-0.144, 0.006, -0.025), Vector3::y(), 0.0).unwrap();
        let p1 = mount_frame(Point3::new(0.0, -0.125, -0.025), -Vector3::y(), 0.0).unwrap();
        let (right, wrong) = (mate(&id, &l1, &p1, 0.0), mate(&id, &l1, &p1, PI));
        assert!(!indistinguishable(&side, &right, &wrong, DEFAULT_THRESHOLD).unwrap());
        let screw = cylinder_mesh(0.002, 0.02).unwrap();
        let s1 = mount_frame(Point3::new(0.006, 0.0, 0.0), Vector3::x(), 0.0).unwrap();
        let tip = mount_frame(Point3::new(0.0, 0.0, -0.01), -Vector3::z(), 0.0).unwrap();
        let (right, wrong) = (mate(&right, &s1, &tip, 0.0), mate(&right, &s1, &tip, PI));
        assert!(indistinguishable(&screw, &right, &wrong, DEFAULT_THRESHOLD).unwrap());
    }

    /// The early exit gives the full measure below the threshold and
    /// nothing at or above it, for near and far placements alike.
    #[test]
    fn below_threshold_matches_the_full_measure() {
        let panel = SurfaceModel::new(&box_mesh(0.3, 0.012, 0.1).unwrap()).unwrap();
        let id = Isometry3::identity();
        for dx in [0.0, 1e-4, 1e-3, 3e-3, 0.01, 0.1] {
            let moved = Isometry3::translation(dx, 0.0, 0.0);
            let full = pose_difference(&panel, &id, &moved);
            let one = [Placement {
                model: &panel,
                pose1: id,
                pose2: moved,
            }];
            for threshold in [1e-3, DEFAULT_THRESHOLD, 0.1] {
                let below = group_pose_difference_below(&one, threshold);
                if full < threshold {
                    assert_eq!(below, Some(full), "dx {dx}, threshold {threshold}");
                } else {
                    assert_eq!(below, None, "dx {dx}, threshold {threshold}");
                }
            }
        }
    }

    /// The same error of the same part in two places, as an assembly makes
    /// it on every plate: one measure, the same as the direct one to far
    /// below the threshold, and a motion too large to round is measured.
    #[test]
    fn remembered_differences_are_the_measure_of_the_motion() {
        let panel = SurfaceModel::new(&box_mesh(0.3, 0.012, 0.1).unwrap()).unwrap();
        let memo = DifferenceMemo::new(DEFAULT_THRESHOLD);
        let turn = about(Vector3::y(), Point3::origin(), PI);
        let nudge = Isometry3::translation(1e-3, 0.0, 0.0);
        for place in [Vector3::new(0.0, 0.0, 0.0), Vector3::new(7.25, -3.0, 0.5)] {
            let at = Isometry3::new(place, Vector3::new(0.0, 0.0, 0.3));
            for change in [turn, nudge] {
                let direct = group_pose_difference_below(
                    &[Placement {
                        model: &panel,
                        pose1: at * change,
                        pose2: at,
                    }],
                    DEFAULT_THRESHOLD,
                );
                let remembered = memo.below(0, &panel, &(at * change), &at);
                assert_eq!(direct.is_some(), remembered.is_some());
                assert!((direct.unwrap() - remembered.unwrap()).abs() < 1e-9);
            }
        }
        assert_eq!(memo.lock().len(), 2, "one measure per motion");
        let far = Isometry3::translation(2e6, 0.0, 0.0);
        assert_eq!(memo.below(0, &panel, &far, &Isometry3::identity()), None);
        assert_eq!(memo.lock().len(), 2);
    }

    #[test]
    fn group_of_two_swapped_balls_looks_the_same() {
        let ball = SurfaceModel::new(&sphere_mesh(0.01).unwrap()).unwrap();
        let (l, r) = (
            Isometry3::translation(-0.05, 0.0, 0.0),
            Isometry3::translation(0.05, 0.0, 0.0),
        );
        let swap = [
            Placement {
                model: &ball,
                pose1: l,
                pose2: r,
            },
            Placement {
                model: &ball,
                pose1: r,
                pose2: l,
            },
        ];
        assert!(group_pose_difference(&swap) < 1e-9);
        assert!(group_pose_difference(&swap[..1]) > 1.0);
    }
}
