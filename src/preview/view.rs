//! Cameras for the preview renderer, in the OpenCV convention: camera x
//! right, y down, z forward; pixel `(i, j)` has its centre at image
//! coordinates `(i, j)`, so `u = fx·x/z + cx` lands on column `i` when it
//! rounds to `i`. BlenderProc's `set_intrinsics_from_K_matrix` reads K the
//! same way, so a render job's camera sees what the preview shows.

use nalgebra::{Isometry3, Point2, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::error::PreviewError;
use crate::geometry::Aabb;

/// Neither side of an image may exceed this: it bounds the memory of a
/// frame and keeps fixed-point coordinates far from overflow.
pub const MAX_SIDE: u32 = 8192;

/// Pinhole intrinsics in pixels (no skew, no distortion).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    /// Reads a 3x3 row-major K matrix as written in render jobs:
    /// `[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`.
    pub fn from_matrix(k: &[[f64; 3]; 3]) -> Result<Intrinsics, PreviewError> {
        let expect_zero = [k[0][1], k[1][0], k[2][0], k[2][1]];
        if expect_zero.iter().any(|v| *v != 0.0) || k[2][2] != 1.0 {
            return Err(invalid(format!(
                "K must have the form [[fx, 0, cx], [0, fy, cy], [0, 0, 1]], got {k:?}"
            )));
        }
        Ok(Intrinsics {
            fx: k[0][0],
            fy: k[1][1],
            cx: k[0][2],
            cy: k[1][2],
        })
    }
}

/// A validated camera: intrinsics, pose and image size.
#[derive(Debug, Clone, PartialEq)]
pub struct View {
    width: u32,
    height: u32,
    k: Intrinsics,
    world_to_camera: Isometry3<f64>,
    near: f64,
}

/// Direction from the scene centre to the eye of [`View::three_quarter`]:
/// in front (-y), to the right (+x) and above (+z, the up axis). A fixed
/// vector rather than angles, because `sin`/`cos` may round differently
/// between platforms and thumbnails must be byte-identical everywhere.
const THREE_QUARTER_EYE: [f64; 3] = [0.7, -1.0, 0.75];

/// Share of the image the scene's projected box fills in a three-quarter view.
pub const FILL: f64 = 0.9;

/// Default near plane of a job camera: one millimetre.
pub const DEFAULT_NEAR: f64 = 1e-3;

impl View {
    /// A camera with the given intrinsics and world-to-camera pose.
    pub fn from_intrinsics(
        k: Intrinsics,
        world_to_camera: Isometry3<f64>,
        width: u32,
        height: u32,
    ) -> Result<View, PreviewError> {
        check_size(width, height)?;
        for (name, v) in [("fx", k.fx), ("fy", k.fy)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(invalid(format!(
                    "{name} must be a finite focal length greater than zero, not {v}"
                )));
            }
        }
        for (name, v) in [("cx", k.cx), ("cy", k.cy)] {
            if !v.is_finite() {
                return Err(invalid(format!("{name} must be finite, not {v}")));
            }
        }
        check_pose(&world_to_camera)?;
        Ok(View {
            width,
            height,
            k,
            world_to_camera,
            near: DEFAULT_NEAR,
        })
    }

    /// The fixed preview camera: looks at the centre of `bounds` from the
    /// front, right and above, with +z up in the image, and frames the
    /// projected box to fill most of the image. The same bounds give the
    /// same camera, so every state of an assembly framed by the assembly's
    /// overall bounds is seen from the same place.
    pub fn three_quarter(bounds: &Aabb, width: u32, height: u32) -> Result<View, PreviewError> {
        check_size(width, height)?;
        let (centre, radius) = check_bounds(bounds)?;
        // Far enough that the bounding sphere lies in front of a camera with
        // a 90° field of view; the focal length below then frames it.
        let distance = radius * 3.0;
        let world_to_camera = three_quarter_pose(&centre, distance);

        let corners = box_corners(bounds).map(|p| world_to_camera * p);
        let (mut lo, mut hi) = (
            Point2::new(f64::MAX, f64::MAX),
            Point2::new(f64::MIN, f64::MIN),
        );
        for c in &corners {
            let q = Point2::new(c.x / c.z, c.y / c.z);
            lo = lo.inf(&q);
            hi = hi.sup(&q);
        }
        let span = (hi - lo).map(|s| s.max(1e-9));
        let f = (FILL * f64::from(width) / span.x).min(FILL * f64::from(height) / span.y);
        let mid = nalgebra::center(&lo, &hi);
        let k = Intrinsics {
            fx: f,
            fy: f,
            cx: (f64::from(width) - 1.0) / 2.0 - f * mid.x,
            cy: (f64::from(height) - 1.0) / 2.0 - f * mid.y,
        };
        let mut view = View::from_intrinsics(k, world_to_camera, width, height)?;
        view.near = (distance - radius) / 2.0;
        Ok(view)
    }

    /// The three-quarter direction of [`View::three_quarter`] with a given
    /// camera (a render job's intrinsics and image size): the camera looks
    /// at the centre of `bounds` from the distance at which the box's
    /// corners just fit the middle [`FILL`] of the image. What
    /// `--check-visibility` sees with the configured camera.
    pub fn three_quarter_with(
        k: Intrinsics,
        bounds: &Aabb,
        width: u32,
        height: u32,
    ) -> Result<View, PreviewError> {
        let probe = View::from_intrinsics(k, Isometry3::identity(), width, height)?;
        let (centre, radius) = check_bounds(bounds)?;
        let margin = (1.0 - FILL) / 2.0;
        let (w, h) = (f64::from(width), f64::from(height));
        let (u0, u1) = (margin * w - 0.5, (1.0 - margin) * w - 0.5);
        let (v0, v1) = (margin * h - 0.5, (1.0 - margin) * h - 0.5);
        let corners = box_corners(bounds);
        let fits = |distance: f64| {
            let pose = three_quarter_pose(&centre, distance);
            corners.iter().all(|p| {
                let c = pose * p;
                let q = probe.project_camera(&c);
                c.z > 0.0 && q.x >= u0 && q.x <= u1 && q.y >= v0 && q.y <= v1
            })
        };
        let (mut near, mut far) = (radius * 1.01, radius * 1e6);
        if !fits(far) {
            return Err(invalid(format!(
                "the scene cannot be framed: the principal point ({}, {}) is not in the middle {}% of the {width} x {height} image",
                k.cx,
                k.cy,
                FILL * 100.0
            )));
        }
        // Bisection with a fixed number of steps: the same answer everywhere.
        for _ in 0..64 {
            let mid = (near + far) / 2.0;
            if fits(mid) {
                far = mid;
            } else {
                near = mid;
            }
        }
        let mut view = View::from_intrinsics(k, three_quarter_pose(&centre, far), width, height)?;
        view.near = (far - radius) / 2.0;
        Ok(view)
    }

    /// The same camera with a different near plane (finite, > 0).
    pub fn with_near(mut self, near: f64) -> Result<View, PreviewError> {
        if !(near.is_finite() && near > 0.0) {
            return Err(invalid(format!(
                "the near plane must be a finite distance greater than zero, not {near}"
            )));
        }
        self.near = near;
        Ok(self)
    }

    /// The same camera on an image `factor` times larger in each direction:
    /// pixel `(i, j)` of this view covers the `factor x factor` block of
    /// pixels starting at `(factor·i, factor·j)` of the scaled one.
    pub fn scaled(&self, factor: u32) -> Result<View, PreviewError> {
        let too_big = || {
            invalid(format!(
                "a {factor}x supersampled image would exceed {MAX_SIDE} px"
            ))
        };
        let width = self.width.checked_mul(factor).ok_or_else(too_big)?;
        let height = self.height.checked_mul(factor).ok_or_else(too_big)?;
        check_size(width, height)?;
        let s = f64::from(factor);
        let shift = (s - 1.0) / 2.0;
        let k = Intrinsics {
            fx: self.k.fx * s,
            fy: self.k.fy * s,
            cx: self.k.cx * s + shift,
            cy: self.k.cy * s + shift,
        };
        Ok(View {
            width,
            height,
            k,
            world_to_camera: self.world_to_camera,
            near: self.near,
        })
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    pub fn intrinsics(&self) -> Intrinsics {
        self.k
    }

    pub fn world_to_camera(&self) -> &Isometry3<f64> {
        &self.world_to_camera
    }

    pub fn near(&self) -> f64 {
        self.near
    }

    /// Pixel coordinates of a world point, or `None` when it is not in
    /// front of the near plane.
    pub fn project(&self, p: &Point3<f64>) -> Option<Point2<f64>> {
        let c = self.world_to_camera * p;
        (c.z >= self.near).then(|| self.project_camera(&c))
    }

    /// Pixel coordinates of a point in camera coordinates (z > 0).
    pub(crate) fn project_camera(&self, c: &Point3<f64>) -> Point2<f64> {
        Point2::new(
            self.k.fx * c.x / c.z + self.k.cx,
            self.k.fy * c.y / c.z + self.k.cy,
        )
    }
}

/// The world-to-camera pose of an OpenCV camera at `eye` looking at
/// `target`, with world `up` pointing up in the image. `up` must not be
/// parallel to the viewing direction.
pub fn look_at(eye: &Point3<f64>, target: &Point3<f64>, up: &Vector3<f64>) -> Isometry3<f64> {
    let forward = (target - eye).normalize();
    let right = forward.cross(up).normalize();
    let down = forward.cross(&right);
    // Rows are the camera axes in world coordinates.
    let r =
        nalgebra::Matrix3::from_rows(&[right.transpose(), down.transpose(), forward.transpose()]);
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let translation = -(rotation * eye.coords);
    Isometry3::from_parts(Translation3::from(translation), rotation)
}

/// The camera of the three-quarter views, `distance` from `centre`.
fn three_quarter_pose(centre: &Point3<f64>, distance: f64) -> Isometry3<f64> {
    let eye = centre + Vector3::from(THREE_QUARTER_EYE).normalize() * distance;
    look_at(&eye, centre, &Vector3::z())
}

/// The centre and the radius of the bounding sphere of `bounds` (at least
/// a micrometre, so that a point-like scene still gets a usable camera).
fn check_bounds(bounds: &Aabb) -> Result<(Point3<f64>, f64), PreviewError> {
    let finite = bounds
        .min
        .iter()
        .chain(bounds.max.iter())
        .all(|c| c.is_finite());
    if !finite || (0..3).any(|i| bounds.min[i] > bounds.max[i]) {
        return Err(invalid(format!(
            "scene bounds must be finite with min <= max, got {:?} .. {:?}",
            bounds.min, bounds.max
        )));
    }
    Ok((bounds.centre(), (bounds.diagonal() / 2.0).max(1e-6)))
}

fn box_corners(b: &Aabb) -> [Point3<f64>; 8] {
    std::array::from_fn(|k| {
        let pick = |bit: usize, i: usize| if k & bit != 0 { b.max[i] } else { b.min[i] };
        Point3::new(pick(1, 0), pick(2, 1), pick(4, 2))
    })
}

fn check_size(width: u32, height: u32) -> Result<(), PreviewError> {
    if width == 0 || height == 0 || width > MAX_SIDE || height > MAX_SIDE {
        return Err(invalid(format!(
            "image size must be between 1 and {MAX_SIDE} px per side, got {width} x {height}"
        )));
    }
    Ok(())
}

fn check_pose(pose: &Isometry3<f64>) -> Result<(), PreviewError> {
    let finite = pose.translation.vector.iter().all(|c| c.is_finite())
        && pose.rotation.coords.iter().all(|c| c.is_finite());
    if finite {
        Ok(())
    } else {
        Err(invalid(
            "the camera pose has a non-finite entry".to_string(),
        ))
    }
}

fn invalid(message: String) -> PreviewError {
    PreviewError::InvalidView { message }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn look_at_puts_the_target_on_the_optical_axis_and_up_up() {
        let eye = Point3::new(0.0, -2.0, 0.0);
        let pose = look_at(&eye, &Point3::origin(), &Vector3::z());
        let t = pose * Point3::origin();
        assert!((t - Point3::new(0.0, 0.0, 2.0)).norm() < 1e-12);
        // World +z (up) is camera -y (image up); world +x is camera +x.
        let up = pose * Point3::new(0.0, 0.0, 1.0);
        assert!(up.y < 0.0 && up.x.abs() < 1e-12);
        let right = pose * Point3::new(1.0, 0.0, 0.0);
        assert!(right.x > 0.0 && right.y.abs() < 1e-12);
    }

    #[test]
    fn three_quarter_frames_every_corner_inside_the_image() {
        let b = Aabb {
            min: Point3::new(-0.15, -0.006, -0.05),
            max: Point3::new(0.15, 0.256, 0.05),
        };
        let v = View::three_quarter(&b, 256, 192).unwrap();
        let mut lo = Point2::new(f64::MAX, f64::MAX);
        let mut hi = Point2::new(f64::MIN, f64::MIN);
        for c in box_corners(&b) {
            let p = v.project(&c).unwrap();
            lo = lo.inf(&p);
            hi = hi.sup(&p);
        }
        assert!(lo.x >= -0.5 && lo.y >= -0.5 && hi.x <= 255.5 && hi.y <= 191.5);
        // Filled to FILL along the tighter side, and centred.
        let fill = ((hi.x - lo.x) / 256.0).max((hi.y - lo.y) / 192.0);
        assert!((fill - FILL).abs() < 1e-9, "{fill}");
        assert!(((lo.x + hi.x) / 2.0 - 127.5).abs() < 1e-9);
        assert!(((lo.y + hi.y) / 2.0 - 95.5).abs() < 1e-9);
        // The top of the box is above its bottom in the image.
        let top = v.project(&Point3::new(0.0, 0.125, 0.05)).unwrap();
        let bottom = v.project(&Point3::new(0.0, 0.125, -0.05)).unwrap();
        assert!(top.y < bottom.y);
    }

    #[test]
    fn degenerate_input_is_an_error_or_still_usable() {
        let p = Aabb::from_point(Point3::new(1.0, 2.0, 3.0));
        let v = View::three_quarter(&p, 64, 64).unwrap();
        let c = v.project(&Point3::new(1.0, 2.0, 3.0)).unwrap();
        assert!((c.x - 31.5).abs() < 1e-6 && (c.y - 31.5).abs() < 1e-6);
        let nan = Aabb::from_point(Point3::new(f64::NAN, 0.0, 0.0));
        assert!(View::three_quarter(&nan, 64, 64).is_err());
        assert!(View::three_quarter(&p, 0, 64).is_err());
        assert!(View::three_quarter(&p, MAX_SIDE + 1, 64).is_err());
        let k = Intrinsics {
            fx: 0.0,
            fy: 1.0,
            cx: 0.0,
            cy: 0.0,
        };
        assert!(View::from_intrinsics(k, Isometry3::identity(), 8, 8).is_err());
        assert!(v.clone().with_near(-1.0).is_err());
        assert!(v.scaled(MAX_SIDE).is_err());
        let skewed = [[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert!(Intrinsics::from_matrix(&skewed).is_err());
    }

    #[test]
    fn intrinsics_from_a_render_job_matrix() {
        let k =
            Intrinsics::from_matrix(&[[1010.6, 0.0, 640.0], [0.0, 1010.6, 360.0], [0.0, 0.0, 1.0]])
                .unwrap();
        assert_eq!((k.fx, k.fy, k.cx, k.cy), (1010.6, 1010.6, 640.0, 360.0));
    }

    #[test]
    fn a_job_camera_frames_the_scene_from_the_same_direction() {
        let b = Aabb {
            min: Point3::new(-0.15, -0.006, -0.05),
            max: Point3::new(0.15, 0.256, 0.05),
        };
        let k =
            Intrinsics::from_matrix(&[[1010.6, 0.0, 640.0], [0.0, 1010.6, 360.0], [0.0, 0.0, 1.0]])
                .unwrap();
        let v = View::three_quarter_with(k, &b, 1280, 720).unwrap();
        assert_eq!(v.intrinsics(), k);
        let pts: Vec<Point2<f64>> = box_corners(&b)
            .iter()
            .map(|c| v.project(c).unwrap())
            .collect();
        let top = pts.iter().map(|p| p.y).fold(f64::MAX, f64::min);
        let bottom = pts.iter().map(|p| p.y).fold(f64::MIN, f64::max);
        // Tight along the height (the tighter side here): touches the margin.
        let margin = (1.0 - FILL) / 2.0 * 720.0;
        assert!((top - (margin - 0.5)).abs() < 0.5 || (bottom - (719.5 - margin)).abs() < 0.5);
        assert!(pts
            .iter()
            .all(|p| p.x > 0.0 && p.x < 1279.0 && p.y > 0.0 && p.y < 719.0));
        // Same viewing direction as the fixed preview camera.
        let q = View::three_quarter(&b, 256, 256).unwrap();
        let axis = |v: &View| v.world_to_camera().rotation.inverse() * Vector3::z();
        assert!((axis(&v) - axis(&q)).norm() < 1e-9);
        // A principal point far outside the image cannot frame anything.
        let off = Intrinsics { cx: -5000.0, ..k };
        assert!(View::three_quarter_with(off, &b, 1280, 720).is_err());
    }

    #[test]
    fn scaling_keeps_pixel_blocks_aligned() {
        let k = Intrinsics {
            fx: 100.0,
            fy: 100.0,
            cx: 10.0,
            cy: 20.0,
        };
        let v = View::from_intrinsics(k, Isometry3::identity(), 32, 48).unwrap();
        let s = v.scaled(2).unwrap();
        assert_eq!((s.width(), s.height()), (64, 96));
        let p = Point3::new(0.01, -0.02, 1.0);
        let a = v.project(&p).unwrap();
        let b = s.project(&p).unwrap();
        // Centre of pixel i spans sub-pixels 2i and 2i+1, centred at 2i + 0.5.
        assert!((b.x - (2.0 * a.x + 0.5)).abs() < 1e-9);
        assert!((b.y - (2.0 * a.y + 0.5)).abs() < 1e-9);
    }
}
