//! Pictures of many states seen from one view (`asmc build`'s state
//! pictures, `asmc preview`'s thumbnails), drawn from the pixels each
//! posed part wins on its own.
//!
//! The states of an assembly share most of their parts in the same poses,
//! so drawing every state from its triangles repeats the same work once
//! per state: with 800 parts of 5,000 triangles it was hours for the 7,912
//! states of the benchmark assembly. Here each distinct item (mesh, pose,
//! colour, style, id) is rasterised once into the list of pixels it covers
//! with their depth, and a state's picture merges the lists of its items
//! in order. A pixel keeps the nearest surface, the earlier one on equal
//! depth, which is what drawing the items one after another into one
//! depth buffer keeps, so the pictures are the same bytes as
//! [`render_thumbnail`]'s.

use std::collections::HashMap;

use image::RgbImage;
use rayon::prelude::*;

use super::clip::Clipper;
use super::error::PreviewError;
use super::raster::{self, compose, draw_item, DrawItem, Layer, Style};
use super::view::View;

/// Thumbnails are rendered this many times larger in each direction and
/// averaged down, which smooths edges without making ids ambiguous (the
/// id buffer of a thumbnail is not kept).
pub const THUMBNAIL_SUPERSAMPLE: u32 = 2;

/// An anti-aliased picture of `items` seen by `view`: rendered at
/// [`THUMBNAIL_SUPERSAMPLE`] times the size and box-filtered down.
pub fn render_thumbnail(
    items: &[DrawItem<'_>],
    view: &View,
    background: [u8; 3],
) -> Result<RgbImage, PreviewError> {
    let s = THUMBNAIL_SUPERSAMPLE;
    let big = raster::render_with_outline(items, &view.scaled(s)?, background, s);
    Ok(downsample(big.image(), s))
}

/// Averages each `factor x factor` block, rounding to nearest.
fn downsample(img: &RgbImage, factor: u32) -> RgbImage {
    let (w, h) = (img.width() / factor, img.height() / factor);
    let n = factor * factor;
    RgbImage::from_fn(w, h, |x, y| {
        let mut sum = [0u32; 3];
        for dy in 0..factor {
            for dx in 0..factor {
                let p = img.get_pixel(x * factor + dx, y * factor + dy);
                for (acc, v) in sum.iter_mut().zip(p.0) {
                    *acc += u32::from(v);
                }
            }
        }
        image::Rgb(sum.map(|s| ((s + n / 2) / n) as u8))
    })
}

/// A pixel one item wins when drawn alone.
#[derive(Clone, Copy)]
struct Fragment {
    k: u32,
    inv_depth: f64,
    color: [u8; 3],
    base: [u8; 3],
    id: u32,
}

/// The pixels one item covers, in pixel order.
struct Fragments {
    style: Style,
    pixels: Vec<Fragment>,
}

/// Rasterises `item` into `scratch` (an empty layer of the view's size)
/// and takes its pixels back out, leaving `scratch` empty again.
fn rasterise(
    item: &DrawItem<'_>,
    view: &View,
    clipper: &Clipper,
    scratch: &mut Layer,
) -> Fragments {
    draw_item(scratch, item, view, clipper);
    let mut pixels = Vec::new();
    if let Some([x0, x1, y0, y1]) = scratch.touched.take() {
        for y in y0..=y1 {
            for k in y * scratch.width + x0..=y * scratch.width + x1 {
                if scratch.covered(k) {
                    pixels.push(Fragment {
                        k: k as u32,
                        inv_depth: scratch.inv_depth[k],
                        color: scratch.color[k],
                        base: scratch.base[k],
                        id: scratch.ids[k],
                    });
                    scratch.inv_depth[k] = 0.0;
                }
            }
        }
    }
    Fragments {
        style: item.style,
        pixels,
    }
}

/// What makes two items draw the same pixels.
#[derive(PartialEq, Eq, Hash)]
struct Key {
    mesh: usize,
    pose: [u64; 7],
    color: [u8; 3],
    ghost: bool,
    id: u32,
}

fn key(item: &DrawItem<'_>) -> Key {
    let (t, r) = (item.pose.translation.vector, item.pose.rotation.coords);
    Key {
        mesh: std::ptr::from_ref(item.mesh) as usize,
        pose: [t.x, t.y, t.z, r.x, r.y, r.z, r.w].map(f64::to_bits),
        color: item.color,
        ghost: item.style == Style::Ghost,
        id: item.id,
    }
}

/// One anti-aliased picture per entry of `frames` (the items of a state),
/// all seen by `view`, equal to [`render_thumbnail`]
/// of each, handed to `finish` (a PNG encoder, say) as it is drawn: in
/// parallel, the results in the order given. Only the distinct items are
/// kept, not every frame's items, nor every picture.
pub fn render_thumbnails<'a, T: Send>(
    frames: impl IntoIterator<Item = Vec<DrawItem<'a>>>,
    view: &View,
    background: [u8; 3],
    finish: impl Fn(RgbImage) -> T + Sync,
) -> Result<Vec<T>, PreviewError> {
    let s = THUMBNAIL_SUPERSAMPLE;
    let big = view.scaled(s)?;
    let mut index: HashMap<Key, u32> = HashMap::new();
    let mut distinct: Vec<DrawItem<'a>> = Vec::new();
    let refs: Vec<Vec<u32>> = frames
        .into_iter()
        .map(|items| {
            items
                .into_iter()
                .map(|item| {
                    *index.entry(key(&item)).or_insert_with(|| {
                        distinct.push(item);
                        distinct.len() as u32 - 1
                    })
                })
                .collect()
        })
        .collect();
    let clipper = Clipper::new(&big);
    let layers = || Layer::new(big.width(), big.height());
    let fragments: Vec<Fragments> = distinct
        .par_iter()
        .map_init(layers, |scratch, item| {
            rasterise(item, &big, &clipper, scratch)
        })
        .collect();
    Ok(refs
        .par_iter()
        .map(|items| {
            let mut solid = layers();
            let mut ghost: Option<Layer> = None;
            for f in items.iter().map(|&i| &fragments[i as usize]) {
                let layer = match f.style {
                    Style::Solid => &mut solid,
                    Style::Ghost => ghost.get_or_insert_with(layers),
                };
                for p in &f.pixels {
                    layer.offer(p.k as usize, p.inv_depth, p.color, p.base, p.id);
                }
            }
            finish(downsample(
                compose(solid, ghost.as_ref(), background, s).image(),
                s,
            ))
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{box_mesh, world_bounds};
    use crate::preview::palette;
    use nalgebra::{Isometry3, Vector3};

    #[test]
    fn the_pictures_equal_drawing_each_frame_from_its_triangles() {
        let board = box_mesh(0.4, 0.3, 0.02).unwrap();
        let peg = box_mesh(0.05, 0.05, 0.2).unwrap();
        let at = |x: f64, y: f64, z: f64| Isometry3::translation(x, y, z);
        let tilted = Isometry3::new(Vector3::new(0.1, 0.0, 0.1), Vector3::new(0.0, 0.6, 0.2));
        let b = world_bounds([(&board, &at(0.0, 0.0, 0.0)), (&peg, &at(0.1, 0.1, 0.1))]).unwrap();
        let view = View::three_quarter(&b, 80, 60).unwrap();
        let base = DrawItem::solid(&board, at(0.0, 0.0, 0.0), palette::PART, 1);
        let frames = vec![
            vec![base],
            vec![
                base,
                DrawItem::solid(&peg, at(0.1, 0.1, 0.1), palette::NEWEST, 2),
            ],
            // The same surface twice at equal depth: the earlier colour stays.
            vec![
                base,
                DrawItem::solid(&peg, tilted, palette::WRONG, 2),
                DrawItem::solid(&peg, tilted, palette::NEWEST, 3),
                DrawItem::ghost(&peg, at(0.1, 0.1, 0.1), palette::EXPECTED),
            ],
            // A part in front of the board drawn before it, and one out of view.
            vec![
                DrawItem::solid(&peg, at(-0.1, -0.05, 0.1), palette::NEWEST, 2),
                base,
                DrawItem::solid(&peg, at(50.0, 0.0, 0.0), palette::PART, 3),
            ],
            vec![],
        ];
        let many =
            render_thumbnails(frames.clone(), &view, palette::BACKGROUND, |img| img).unwrap();
        assert_eq!(many.len(), frames.len());
        for (i, (items, got)) in frames.iter().zip(&many).enumerate() {
            let one = render_thumbnail(items, &view, palette::BACKGROUND).unwrap();
            assert!(one == *got, "frame {i} differs from its own rendering");
        }
        assert!(
            many[1] != many[0] && many[2] != many[1],
            "the frames differ"
        );
    }
}
