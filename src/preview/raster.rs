//! A deterministic CPU z-buffer rasteriser for triangle meshes.
//!
//! Coverage is decided on integer fixed-point coordinates (8 sub-pixel
//! bits) with exact edge functions and a top-left tie rule, so two
//! triangles sharing an edge never both cover, or both miss, a pixel on it,
//! and the same input gives the same pixels on every machine. Depth is the
//! inverse camera depth, interpolated linearly in screen space (where it is
//! exactly affine), in `f64` from the integer edge values. Triangles are
//! drawn from both sides (meshes from files are not always closed or
//! consistently wound) and lit flat, per triangle, by a fixed light.

use std::collections::BTreeMap;

use image::RgbImage;
use nalgebra::{Isometry3, Point3, Vector3};

use super::clip::arrayvec_lite::ArrayVec;
use super::clip::Clipper;
use super::view::View;
use crate::geometry::TriMesh;

/// How an item is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// Opaque, depth-tested, written to the instance-id buffer.
    Solid,
    /// A see-through overlay with an opaque outline, drawn over the solid
    /// image: where a part should have gone. Never written to the
    /// instance-id buffer and never hides a solid part.
    Ghost,
}

/// One posed mesh to draw.
#[derive(Debug, Clone, Copy)]
pub struct DrawItem<'a> {
    /// The mesh in the part's own frame.
    pub mesh: &'a TriMesh,
    /// Part frame to world.
    pub pose: Isometry3<f64>,
    pub color: [u8; 3],
    pub style: Style,
    /// Written to the instance-id buffer by solid items. 0 is the
    /// background: an item with id 0 is drawn but not identifiable.
    pub id: u32,
}

impl<'a> DrawItem<'a> {
    pub fn solid(mesh: &'a TriMesh, pose: Isometry3<f64>, color: [u8; 3], id: u32) -> Self {
        DrawItem {
            mesh,
            pose,
            color,
            style: Style::Solid,
            id,
        }
    }

    pub fn ghost(mesh: &'a TriMesh, pose: Isometry3<f64>, color: [u8; 3]) -> Self {
        DrawItem {
            mesh,
            pose,
            color,
            style: Style::Ghost,
            id: 0,
        }
    }
}

/// A rectangle of pixels, bounds inclusive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelBox {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

/// A rendered image and, per pixel, the id of the solid item seen there.
#[derive(Debug, Clone)]
pub struct Frame {
    image: RgbImage,
    ids: Vec<u32>,
}

impl Frame {
    pub fn width(&self) -> u32 {
        self.image.width()
    }

    pub fn height(&self) -> u32 {
        self.image.height()
    }

    pub fn image(&self) -> &RgbImage {
        &self.image
    }

    pub fn into_image(self) -> RgbImage {
        self.image
    }

    /// Row-major instance ids, `width · height` of them; 0 is background.
    pub fn ids(&self) -> &[u32] {
        &self.ids
    }

    /// The id seen at pixel `(x, y)`; `None` outside the image.
    pub fn id_at(&self, x: u32, y: u32) -> Option<u32> {
        (x < self.width() && y < self.height())
            .then(|| self.ids[y as usize * self.width() as usize + x as usize])
    }

    /// How many pixels show item `id` (for `id = 0`: the background).
    pub fn visible_pixels(&self, id: u32) -> usize {
        self.ids.iter().filter(|&&i| i == id).count()
    }

    /// Visible pixels of every id that shows, background (0) included.
    pub fn visible_counts(&self) -> BTreeMap<u32, usize> {
        let mut counts = BTreeMap::new();
        for &i in &self.ids {
            *counts.entry(i).or_insert(0) += 1;
        }
        counts
    }

    /// The smallest box holding every visible pixel of `id`.
    pub fn id_bounds(&self, id: u32) -> Option<PixelBox> {
        let w = self.width() as usize;
        let mut b: Option<PixelBox> = None;
        for (k, _) in self.ids.iter().enumerate().filter(|(_, &i)| i == id) {
            let (x, y) = ((k % w) as u32, (k / w) as u32);
            b = Some(match b {
                None => PixelBox {
                    x0: x,
                    y0: y,
                    x1: x,
                    y1: y,
                },
                Some(b) => PixelBox {
                    x0: b.x0.min(x),
                    y0: b.y0.min(y),
                    x1: b.x1.max(x),
                    y1: b.y1.max(y),
                },
            });
        }
        b
    }
}

/// Renders `items` seen by `view` over `background`. Solid items are
/// depth-tested against each other (on equal depth the earlier item
/// wins); ghosts are composited afterwards. Triangles with an index out of
/// range or a non-finite vertex are skipped.
pub fn render(items: &[DrawItem<'_>], view: &View, background: [u8; 3]) -> Frame {
    render_with_outline(items, view, background, 1)
}

/// [`render`] with ghost outlines `outline` pixels wide (a supersampled
/// render uses the factor, so that the outline survives downsampling).
pub(crate) fn render_with_outline(
    items: &[DrawItem<'_>],
    view: &View,
    background: [u8; 3],
    outline: u32,
) -> Frame {
    let mut solid = Layer::new(view.width(), view.height());
    // Most frames have no ghost: its layer is only allocated when needed.
    let mut ghost: Option<Layer> = None;
    let clipper = Clipper::new(view);
    for item in items {
        let layer = match item.style {
            Style::Solid => &mut solid,
            Style::Ghost => ghost.get_or_insert_with(|| Layer::new(view.width(), view.height())),
        };
        draw_item(layer, item, view, &clipper);
    }
    compose(solid, ghost.as_ref(), background, outline.max(1))
}

/// Per-pixel nearest surface: inverse depth (0 = nothing), colour, id.
pub(super) struct Layer {
    pub(super) width: usize,
    pub(super) height: usize,
    pub(super) inv_depth: Vec<f64>,
    pub(super) color: Vec<[u8; 3]>,
    pub(super) ids: Vec<u32>,
    /// The unlit colour of the nearest item, for ghost outlines.
    pub(super) base: Vec<[u8; 3]>,
    /// The pixels triangles were drawn over since it was last taken
    /// (`x0, x1, y0, y1`, inclusive): all a fragment list need look at.
    pub(super) touched: Option<[usize; 4]>,
}

impl Layer {
    pub(super) fn new(width: u32, height: u32) -> Layer {
        let n = width as usize * height as usize;
        Layer {
            width: width as usize,
            height: height as usize,
            inv_depth: vec![0.0; n],
            color: vec![[0; 3]; n],
            ids: vec![0; n],
            base: vec![[0; 3]; n],
            touched: None,
        }
    }

    pub(super) fn covered(&self, k: usize) -> bool {
        self.inv_depth[k] > 0.0
    }

    /// Pixel `k` gets this surface if it is nearer than what the pixel
    /// has (on equal depth the earlier surface stays).
    pub(super) fn offer(&mut self, k: usize, depth: f64, color: [u8; 3], base: [u8; 3], id: u32) {
        if depth > self.inv_depth[k] {
            self.inv_depth[k] = depth;
            self.color[k] = color;
            self.base[k] = base;
            self.ids[k] = id;
        }
    }

    fn touch(&mut self, x0: usize, x1: usize, y0: usize, y1: usize) {
        self.touched = Some(match self.touched {
            None => [x0, x1, y0, y1],
            Some([a, b, c, d]) => [a.min(x0), b.max(x1), c.min(y0), d.max(y1)],
        });
    }
}

const SUBPIXEL_BITS: u32 = 8;
const ONE: i64 = 1 << SUBPIXEL_BITS;

/// What one triangle writes to the pixels it wins.
#[derive(Clone, Copy)]
struct Paint {
    color: [u8; 3],
    base: [u8; 3],
    id: u32,
}

pub(super) fn draw_item(layer: &mut Layer, item: &DrawItem<'_>, view: &View, clipper: &Clipper) {
    let to_camera = view.world_to_camera() * item.pose;
    let camera: Vec<Point3<f64>> = item.mesh.vertices.iter().map(|v| to_camera * v).collect();
    for t in &item.mesh.triangles {
        let corner = |i: u32| camera.get(i as usize).copied();
        let (Some(a), Some(b), Some(c)) = (corner(t[0]), corner(t[1]), corner(t[2])) else {
            continue;
        };
        let tri = [a, b, c];
        if !tri.iter().all(|p| p.iter().all(|v| v.is_finite())) {
            continue;
        }
        let Some(intensity) = lambert(&tri) else {
            continue;
        };
        let paint = Paint {
            color: item.color.map(|c| shade(c, intensity)),
            base: item.color,
            id: item.id,
        };
        let poly = clipper.clip(&tri);
        let mut screen = ArrayVec::<Vertex, 8>::new();
        for p in poly.iter() {
            screen.push(Vertex::new(view, p));
        }
        for i in 1..screen.len().saturating_sub(1) {
            fill(layer, [screen[0], screen[i], screen[i + 1]], paint);
        }
    }
}

/// A projected vertex: fixed-point pixel position and inverse depth.
#[derive(Clone, Copy, Default)]
struct Vertex {
    x: i64,
    y: i64,
    inv_z: f64,
}

impl Vertex {
    fn new(view: &View, p: &Point3<f64>) -> Vertex {
        let q = view.project_camera(p);
        // Clipping bounds the coordinates to the guard band; the clamp only
        // absorbs rounding of the clipped vertices.
        let limit = f64::from(super::view::MAX_SIDE) * 4.0;
        let fixed = |v: f64| (v.clamp(-limit, limit) * ONE as f64).round() as i64;
        Vertex {
            x: fixed(q.x),
            y: fixed(q.y),
            inv_z: 1.0 / p.z,
        }
    }
}

/// `(b - a) × (p - a)`: positive on one side of the edge a→b.
fn edge(a: &Vertex, b: &Vertex, px: i64, py: i64) -> i64 {
    (b.x - a.x) * (py - a.y) - (b.y - a.y) * (px - a.x)
}

/// Whether a pixel centre exactly on edge a→b belongs to the triangle, for
/// a triangle whose interior is where [`edge`] is positive: the top edges
/// (interior below, y down) and left edges (interior to the right). Of the
/// two triangles sharing an edge, which run it in opposite directions,
/// exactly one takes it.
fn owns_edge(a: &Vertex, b: &Vertex) -> bool {
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    dy < 0 || (dy == 0 && dx > 0)
}

fn fill(layer: &mut Layer, tri: [Vertex; 3], paint: Paint) {
    let [v0, mut v1, mut v2] = tri;
    let mut area = edge(&v0, &v1, v2.x, v2.y);
    if area == 0 {
        return;
    }
    if area < 0 {
        std::mem::swap(&mut v1, &mut v2);
        area = -area;
    }
    // Edge k is the one opposite vertex k; its value over `area` is that
    // vertex's barycentric weight.
    let edges = [(v1, v2), (v2, v0), (v0, v1)];
    let bias = edges.map(|(a, b)| if owns_edge(&a, &b) { 0 } else { -1 });

    let min_x = v0.x.min(v1.x).min(v2.x);
    let max_x = v0.x.max(v1.x).max(v2.x);
    let min_y = v0.y.min(v1.y).min(v2.y);
    let max_y = v0.y.max(v1.y).max(v2.y);
    let ceil_px = |v: i64| -((-v).div_euclid(ONE));
    let x0 = ceil_px(min_x).max(0);
    let x1 = max_x.div_euclid(ONE).min(layer.width as i64 - 1);
    let y0 = ceil_px(min_y).max(0);
    let y1 = max_y.div_euclid(ONE).min(layer.height as i64 - 1);
    if x0 > x1 || y0 > y1 {
        return;
    }
    layer.touch(x0 as usize, x1 as usize, y0 as usize, y1 as usize);

    let step_x = edges.map(|(a, b)| -(b.y - a.y) * ONE);
    let inv_area = 1.0 / area as f64;
    let iz = [v0.inv_z, v1.inv_z, v2.inv_z];
    for y in y0..=y1 {
        let (px, py) = (x0 * ONE, y * ONE);
        let mut e = edges.map(|(a, b)| edge(&a, &b, px, py));
        let row = y as usize * layer.width;
        for x in x0..=x1 {
            if e[0] + bias[0] >= 0 && e[1] + bias[1] >= 0 && e[2] + bias[2] >= 0 {
                let depth =
                    (e[0] as f64 * iz[0] + e[1] as f64 * iz[1] + e[2] as f64 * iz[2]) * inv_area;
                layer.offer(row + x as usize, depth, paint.color, paint.base, paint.id);
            }
            for i in 0..3 {
                e[i] += step_x[i];
            }
        }
    }
}

/// Towards the light, in camera coordinates (x right, y down, z forward):
/// from above, a little to the left, behind the viewer, so the faces a
/// three-quarter view shows all get different shades.
const LIGHT: [f64; 3] = [-0.2, -0.55, -0.8];
const AMBIENT: f64 = 0.4;
const DIFFUSE: f64 = 0.6;

/// Lambert + ambient intensity of a camera-space triangle, lit on the side
/// facing the camera; `None` for a degenerate triangle.
fn lambert(tri: &[Point3<f64>; 3]) -> Option<f64> {
    let n = (tri[1] - tri[0]).cross(&(tri[2] - tri[0]));
    let len = n.norm();
    if !(len > 0.0 && len.is_finite()) {
        return None;
    }
    let mut n = n / len;
    // The camera is at the origin: a face towards it has n·a < 0.
    if n.dot(&tri[0].coords) > 0.0 {
        n = -n;
    }
    let light = Vector3::from(LIGHT).normalize();
    Some(AMBIENT + DIFFUSE * n.dot(&light).max(0.0))
}

fn shade(c: u8, intensity: f64) -> u8 {
    (f64::from(c) * intensity).round().clamp(0.0, 255.0) as u8
}

/// Opacity (of 255) of a ghost in front of the solid image, and behind it.
const GHOST_ALPHA: u32 = 140;
const HIDDEN_GHOST_ALPHA: u32 = 70;

fn blend(over: [u8; 3], under: [u8; 3], alpha: u32) -> [u8; 3] {
    std::array::from_fn(|i| {
        let v = u32::from(over[i]) * alpha + u32::from(under[i]) * (255 - alpha);
        ((v + 127) / 255) as u8
    })
}

pub(super) fn compose(
    solid: Layer,
    ghost: Option<&Layer>,
    background: [u8; 3],
    outline: u32,
) -> Frame {
    let (w, h) = (solid.width, solid.height);
    let mut image = RgbImage::new(w as u32, h as u32);
    for (k, px) in image.pixels_mut().enumerate() {
        let mut c = if solid.covered(k) {
            solid.color[k]
        } else {
            background
        };
        if let Some(ghost) = ghost.filter(|g| g.covered(k)) {
            c = if on_outline(ghost, k, outline as usize) {
                ghost.base[k]
            } else if ghost.inv_depth[k] >= solid.inv_depth[k] {
                blend(ghost.color[k], c, GHOST_ALPHA)
            } else {
                blend(ghost.color[k], c, HIDDEN_GHOST_ALPHA)
            };
        }
        px.0 = c;
    }
    Frame {
        image,
        ids: solid.ids,
    }
}

/// Whether covered pixel `k` is within `width` pixels (along a row or a
/// column) of an uncovered pixel or the image border.
fn on_outline(layer: &Layer, k: usize, width: usize) -> bool {
    let (x, y) = (k % layer.width, k / layer.width);
    (1..=width).any(|d| {
        let left = x < d || !layer.covered(k - d);
        let right = x + d >= layer.width || !layer.covered(k + d);
        let up = y < d || !layer.covered(k - d * layer.width);
        let down = y + d >= layer.height || !layer.covered(k + d * layer.width);
        left || right || up || down
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::box_mesh;
    use crate::preview::view::Intrinsics;
    use nalgebra::Point3;

    fn front_view(w: u32, h: u32) -> View {
        let k = Intrinsics {
            fx: 100.0,
            fy: 100.0,
            cx: (f64::from(w) - 1.0) / 2.0,
            cy: (f64::from(h) - 1.0) / 2.0,
        };
        View::from_intrinsics(k, Isometry3::identity(), w, h).unwrap()
    }

    /// Two triangles tiling a square in front of the camera.
    fn square(z: f64, half: f64) -> TriMesh {
        TriMesh::new(
            vec![
                Point3::new(-half, -half, z),
                Point3::new(half, -half, z),
                Point3::new(half, half, z),
                Point3::new(-half, half, z),
            ],
            vec![[0, 1, 2], [0, 2, 3]],
        )
        .unwrap()
    }

    #[test]
    fn shared_edges_are_covered_exactly_once() {
        // Many thin triangles in a fan: every pixel of the square exactly
        // once, counted through the depth test being passed once per pixel.
        let n = 37u32;
        let mut vertices = vec![Point3::new(0.013, -0.007, 1.0)];
        for i in 0..n {
            let a = std::f64::consts::TAU * f64::from(i) / f64::from(n);
            vertices.push(Point3::new(0.3 * a.cos(), 0.27 * a.sin(), 1.0));
        }
        let triangles = (0..n).map(|i| [0, 1 + i, 1 + (i + 1) % n]).collect();
        let fan = TriMesh::new(vertices, triangles).unwrap();
        let view = front_view(96, 96);
        let mut layer = Layer::new(96, 96);
        let mut hits = vec![0u32; 96 * 96];
        let clipper = Clipper::new(&view);
        for t in &fan.triangles {
            let tri = [0, 1, 2].map(|k| fan.vertices[t[k] as usize]);
            let poly = clipper.clip(&tri);
            let s: Vec<Vertex> = poly.iter().map(|p| Vertex::new(&view, p)).collect();
            let mut probe = Layer::new(96, 96);
            fill(
                &mut probe,
                [s[0], s[1], s[2]],
                Paint {
                    color: [1; 3],
                    base: [1; 3],
                    id: 1,
                },
            );
            for (k, h) in hits.iter_mut().enumerate() {
                if probe.covered(k) {
                    *h += 1;
                }
            }
            fill(
                &mut layer,
                [s[0], s[1], s[2]],
                Paint {
                    color: [1; 3],
                    base: [1; 3],
                    id: 1,
                },
            );
        }
        assert!(hits.iter().all(|&h| h <= 1), "a pixel was covered twice");
        // And no holes: every pixel well inside the polygon is covered.
        for (k, h) in hits.iter().enumerate() {
            let x = ((k % 96) as f64 - 47.5) / 100.0;
            let y = ((k / 96) as f64 - 47.5) / 100.0;
            if (x / 0.3).powi(2) + (y / 0.27).powi(2) < 0.9 {
                assert_eq!(*h, 1, "pixel {k} not covered");
            }
        }
    }

    #[test]
    fn nearer_surface_wins_regardless_of_order() {
        let near = square(1.0, 0.1);
        let far = square(2.0, 0.5);
        let view = front_view(64, 64);
        let id = Isometry3::identity();
        for order in [[0, 1], [1, 0]] {
            let all = [
                DrawItem::solid(&near, id, [255, 0, 0], 1),
                DrawItem::solid(&far, id, [0, 0, 255], 2),
            ];
            let items: Vec<_> = order.iter().map(|&i| all[i]).collect();
            let f = render(&items, &view, [0, 0, 0]);
            assert_eq!(f.id_at(32, 32), Some(1));
            assert_eq!(f.id_at(10, 32), Some(2));
            assert_eq!(f.id_at(0, 0), Some(0));
        }
    }

    #[test]
    fn faces_of_a_box_are_shaded_differently() {
        let m = box_mesh(0.2, 0.2, 0.2).unwrap();
        let eye = Point3::new(0.5, -0.7, 0.6);
        let pose = crate::preview::view::look_at(&eye, &Point3::origin(), &Vector3::z());
        let k = Intrinsics {
            fx: 200.0,
            fy: 200.0,
            cx: 63.5,
            cy: 63.5,
        };
        let view = View::from_intrinsics(k, pose, 128, 128).unwrap();
        let f = render(
            &[DrawItem::solid(
                &m,
                Isometry3::identity(),
                [200, 200, 200],
                7,
            )],
            &view,
            [0; 3],
        );
        let mut shades: Vec<[u8; 3]> = f
            .image()
            .pixels()
            .zip(f.ids())
            .filter(|(_, &i)| i == 7)
            .map(|(p, _)| p.0)
            .collect();
        shades.sort();
        shades.dedup();
        assert_eq!(
            shades.len(),
            3,
            "three visible faces, three shades: {shades:?}"
        );
    }

    #[test]
    fn broken_triangles_are_skipped() {
        let mut m = square(1.0, 0.1);
        m.triangles.push([0, 1, 99]);
        m.vertices.push(Point3::new(f64::NAN, 0.0, 1.0));
        m.triangles.push([0, 1, 4]);
        let f = render(
            &[DrawItem::solid(&m, Isometry3::identity(), [9; 3], 3)],
            &front_view(32, 32),
            [0; 3],
        );
        assert!(f.visible_pixels(3) > 0);
    }

    #[test]
    fn a_surface_through_the_camera_is_clipped_not_mirrored() {
        // A huge floor below the camera reaching behind it: only the lower
        // half of the image may show it.
        let floor = TriMesh::new(
            vec![
                Point3::new(-10.0, 0.5, -10.0),
                Point3::new(10.0, 0.5, -10.0),
                Point3::new(10.0, 0.5, 10.0),
                Point3::new(-10.0, 0.5, 10.0),
            ],
            vec![[0, 1, 2], [0, 2, 3]],
        )
        .unwrap();
        let f = render(
            &[DrawItem::solid(&floor, Isometry3::identity(), [9; 3], 1)],
            &front_view(64, 64),
            [0; 3],
        );
        for y in 0..32 {
            for x in 0..64 {
                assert_eq!(f.id_at(x, y), Some(0), "({x}, {y})");
            }
        }
        assert_eq!(f.id_at(32, 63), Some(1));
    }

    #[test]
    fn counts_and_bounds_agree() {
        let m = square(1.0, 0.1);
        let f = render(
            &[DrawItem::solid(&m, Isometry3::identity(), [9; 3], 5)],
            &front_view(64, 64),
            [0; 3],
        );
        let counts = f.visible_counts();
        assert_eq!(counts.values().sum::<usize>(), 64 * 64);
        assert_eq!(counts[&5], f.visible_pixels(5));
        let b = f.id_bounds(5).unwrap();
        let area = (b.x1 - b.x0 + 1) * (b.y1 - b.y0 + 1);
        assert_eq!(area as usize, f.visible_pixels(5));
        assert!(f.id_bounds(6).is_none());
    }
}
