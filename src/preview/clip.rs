//! Clipping of camera-space triangles to the part of space that projects
//! into a band around the image, in front of the near plane. After this
//! every projected coordinate is bounded, so the rasteriser's fixed-point
//! edge functions cannot overflow, and nothing behind the camera is drawn.

use nalgebra::{Point3, Vector3};

use super::view::View;

/// Extra pixels kept around the image, so that triangles reaching just past
/// the border are not cut (cheaper, and no new vertices near the border).
pub const GUARD_BAND: f64 = 64.0;

/// A clipped polygon: at most 3 + one vertex per clip plane.
pub type Polygon = arrayvec_lite::ArrayVec<Point3<f64>, 8>;

/// One clip plane `n·p + d >= 0` in camera coordinates.
#[derive(Debug, Clone, Copy)]
struct Plane {
    n: Vector3<f64>,
    d: f64,
}

/// The five planes of the view: near, and the four sides of the image
/// widened by [`GUARD_BAND`]. A side plane `u >= lo`, with
/// `u = fx·x/z + cx` and `z > 0`, is `fx·x + (cx - lo)·z >= 0`.
pub struct Clipper {
    planes: [Plane; 5],
}

impl Clipper {
    pub fn new(view: &View) -> Clipper {
        let k = view.intrinsics();
        let (lo_u, hi_u) = (
            -0.5 - GUARD_BAND,
            f64::from(view.width()) - 0.5 + GUARD_BAND,
        );
        let (lo_v, hi_v) = (
            -0.5 - GUARD_BAND,
            f64::from(view.height()) - 0.5 + GUARD_BAND,
        );
        let plane = |x: f64, y: f64, z: f64, d: f64| Plane {
            n: Vector3::new(x, y, z),
            d,
        };
        Clipper {
            planes: [
                plane(0.0, 0.0, 1.0, -view.near()),
                plane(k.fx, 0.0, k.cx - lo_u, 0.0),
                plane(-k.fx, 0.0, hi_u - k.cx, 0.0),
                plane(0.0, k.fy, k.cy - lo_v, 0.0),
                plane(0.0, -k.fy, hi_v - k.cy, 0.0),
            ],
        }
    }

    /// The part of triangle `tri` inside every plane, as a convex polygon
    /// in the same winding (empty when nothing is left).
    pub fn clip(&self, tri: &[Point3<f64>; 3]) -> Polygon {
        let mut poly = Polygon::new();
        for p in tri {
            poly.push(*p);
        }
        for plane in &self.planes {
            let dist = |p: &Point3<f64>| plane.n.dot(&p.coords) + plane.d;
            if poly.iter().all(|p| dist(p) >= 0.0) {
                continue;
            }
            let mut out = Polygon::new();
            for i in 0..poly.len() {
                let p = poly[i];
                let q = poly[(i + 1) % poly.len()];
                let (dp, dq) = (dist(&p), dist(&q));
                if dp >= 0.0 {
                    out.push(p);
                }
                if (dp >= 0.0) != (dq >= 0.0) {
                    let t = dp / (dp - dq);
                    out.push(p + (q - p) * t);
                }
            }
            poly = out;
            if poly.len() < 3 {
                return Polygon::new();
            }
        }
        poly
    }
}

/// A tiny fixed-capacity vector, so clipping never allocates. Pushing past
/// the capacity drops the vertex, which cannot happen here: clipping a
/// convex polygon by one plane adds at most one vertex, and a triangle
/// meets five planes. Thirty lines for one use do not justify the
/// `arrayvec` dependency.
pub mod arrayvec_lite {
    use std::ops::Deref;

    #[derive(Debug, Clone, Copy)]
    pub struct ArrayVec<T: Copy + Default, const N: usize> {
        items: [T; N],
        len: usize,
    }

    impl<T: Copy + Default, const N: usize> ArrayVec<T, N> {
        pub fn new() -> Self {
            ArrayVec {
                items: [T::default(); N],
                len: 0,
            }
        }

        pub fn push(&mut self, item: T) {
            if self.len < N {
                self.items[self.len] = item;
                self.len += 1;
            }
        }
    }

    impl<T: Copy + Default, const N: usize> Default for ArrayVec<T, N> {
        fn default() -> Self {
            Self::new()
        }
    }

    impl<T: Copy + Default, const N: usize> Deref for ArrayVec<T, N> {
        type Target = [T];
        fn deref(&self) -> &[T] {
            &self.items[..self.len]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preview::view::Intrinsics;
    use nalgebra::Isometry3;

    fn view() -> View {
        let k = Intrinsics {
            fx: 100.0,
            fy: 100.0,
            cx: 49.5,
            cy: 49.5,
        };
        View::from_intrinsics(k, Isometry3::identity(), 100, 100).unwrap()
    }

    #[test]
    fn inside_triangles_pass_unchanged() {
        let c = Clipper::new(&view());
        let t = [
            Point3::new(0.0, 0.0, 1.0),
            Point3::new(0.1, 0.0, 1.0),
            Point3::new(0.0, 0.1, 1.0),
        ];
        assert_eq!(&*c.clip(&t), &t[..]);
    }

    #[test]
    fn a_triangle_through_the_camera_plane_keeps_its_front_part() {
        let v = view();
        let c = Clipper::new(&v);
        let t = [
            Point3::new(0.0, 0.0, -1.0),
            Point3::new(0.0, 0.1, 2.0),
            Point3::new(0.1, 0.0, 2.0),
        ];
        let poly = c.clip(&t);
        assert!(poly.len() >= 4, "{}", poly.len());
        for p in poly.iter() {
            assert!(p.z >= v.near() - 1e-12);
            let q = v.project_camera(p);
            let band = GUARD_BAND + 0.5 + 1e-6;
            assert!(q.x >= -band && q.x <= 99.0 + band, "{q}");
            assert!(q.y >= -band && q.y <= 99.0 + band, "{q}");
        }
        let behind = [
            Point3::new(0.0, 0.0, -1.0),
            Point3::new(0.0, 1.0, -1.0),
            Point3::new(1.0, 0.0, -1.0),
        ];
        assert!(c.clip(&behind).is_empty());
    }

    #[test]
    fn a_huge_triangle_is_cut_to_the_guard_band() {
        let v = view();
        let c = Clipper::new(&v);
        let t = [
            Point3::new(-1e6, -1e6, 1.0),
            Point3::new(1e6, -1e6, 1.0),
            Point3::new(0.0, 1e6, 1.0),
        ];
        let poly = c.clip(&t);
        assert!(poly.len() >= 4);
        for p in poly.iter() {
            let q = v.project_camera(p);
            assert!(q.x.abs() < 200.0 && q.y.abs() < 200.0, "{q}");
        }
    }
}
