//! The built-in preview renderer and its HTML report (`asmc preview`).
//!
//! [`raster`] draws posed meshes into an RGB image and an instance-id
//! buffer (also what `--check-visibility` and, through [`pixel_counts`],
//! the renderer's pre-screen count pixels with); [`view`]
//! holds the cameras; [`report`] makes the page of a [`PreviewGraph`]
//! (from [`report_graph`]) with the graph laid out by [`graph_layout`], and
//! [`write_preview`] writes it with the thumbnails. Nothing here knows the `.asm` language or the
//! graph stage: callers pass meshes, poses, colours and plain state data.
//! Every output is deterministic: the same input gives the same bytes.

pub(crate) mod clip;
pub mod error;
pub mod graph_layout;
pub mod html;
pub mod pixel_counts;
pub mod raster;
pub mod report;
pub mod report_graph;
pub mod svg;
mod thumbnails;
pub mod view;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ImageEncoder, RgbImage};

pub use error::PreviewError;
pub use graph_layout::{layout_graph, Layout, NodeBox};
pub use raster::{render, DrawItem, Frame, PixelBox, Style};
pub use report::{report_html, write_report};
pub use report_graph::{ArrowKind, CardKind, PreviewEdge, PreviewGraph, PreviewState};
pub use thumbnails::{render_thumbnail, render_thumbnails, THUMBNAIL_SUPERSAMPLE};
pub use view::{look_at, Intrinsics, View};

/// The colours a preview uses: the newest or wrong part, its expected
/// placement, the other parts, the background.
pub mod palette {
    pub const WRONG: [u8; 3] = [214, 39, 40];
    pub const EXPECTED: [u8; 3] = [44, 160, 44];
    pub const NEWEST: [u8; 3] = [31, 119, 180];
    pub const PART: [u8; 3] = [190, 190, 190];
    pub const BACKGROUND: [u8; 3] = [255, 255, 255];
}

/// The PNG encoding of `img`. Fixed compression and filter settings, and
/// no metadata, so the bytes depend on the pixels only.
pub fn encode_png(img: &RgbImage) -> Result<Vec<u8>, image::ImageError> {
    let mut bytes = Vec::new();
    PngEncoder::new_with_quality(&mut bytes, CompressionType::Default, FilterType::Adaptive)
        .write_image(
            img.as_raw(),
            img.width(),
            img.height(),
            image::ExtendedColorType::Rgb8,
        )?;
    Ok(bytes)
}

/// Writes `img` as a PNG file, atomically (temporary file, then rename).
pub fn write_png(path: &Path, img: &RgbImage) -> Result<(), PreviewError> {
    let bytes = encode_png(img).map_err(|e| PreviewError::Encode {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    crate::atomic::write_atomic(path, &bytes).map_err(|source| PreviewError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes a whole preview into `dir`: `images[i]` as the thumbnail of
/// `graph.states[i]`, and `index.html`, staged and swapped in whole (see
/// [`crate::atomic::StagedDir`]), so the folder always holds one complete
/// preview. Nothing is written when the graph or the image count is wrong.
pub fn write_preview(
    dir: &Path,
    graph: &PreviewGraph,
    images: &[RgbImage],
) -> Result<PathBuf, PreviewError> {
    let html = report_html(graph)?;
    if images.len() != graph.states.len() {
        return Err(PreviewError::ImageCount {
            images: images.len(),
            states: graph.states.len(),
        });
    }
    let mut seen: BTreeMap<&str, &str> = BTreeMap::new();
    for s in &graph.states {
        if let Some(first) = seen.insert(s.thumbnail.as_str(), s.id.as_str()) {
            return Err(PreviewError::SharedThumbnail {
                first: first.to_string(),
                second: s.id.clone(),
                path: s.thumbnail.clone(),
            });
        }
    }
    let failed = |path: PathBuf| move |source| PreviewError::Write { path, source };
    let mut staged = crate::atomic::StagedDir::create(
        dir,
        crate::atomic::Owned {
            list: preview_outputs,
            record: None,
        },
    )
    .map_err(failed(dir.into()))?;
    for (s, img) in graph.states.iter().zip(images) {
        let path = dir.join(&s.thumbnail);
        let bytes = encode_png(img).map_err(|e| PreviewError::Encode {
            path: path.clone(),
            message: e.to_string(),
        })?;
        staged.write(&s.thumbnail, &bytes).map_err(failed(path))?;
    }
    let index = dir.join("index.html");
    staged
        .write("index.html", html.as_bytes())
        .map_err(failed(index.clone()))?;
    staged.commit().map_err(failed(dir.into()))?;
    Ok(index)
}

/// What a previous preview in `dir` wrote: its page and its thumbnails.
fn preview_outputs(dir: &Path) -> std::collections::BTreeSet<String> {
    let thumbs = std::fs::read_dir(dir.join("thumbs"))
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.path().extension().is_some_and(|x| x == "png"))
        .map(|e| format!("thumbs/{}", e.file_name().to_string_lossy()));
    thumbs.chain(["index.html".to_string()]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{box_mesh, world_bounds};
    use nalgebra::Isometry3;

    #[test]
    fn thumbnail_is_smooth_and_deterministic() {
        let m = box_mesh(0.3, 0.2, 0.1).unwrap();
        let pose = Isometry3::identity();
        let b = world_bounds([(&m, &pose)]).unwrap();
        let view = View::three_quarter(&b, 96, 64).unwrap();
        let items = [DrawItem::solid(&m, pose, palette::PART, 1)];
        let a = render_thumbnail(&items, &view, palette::BACKGROUND).unwrap();
        let b2 = render_thumbnail(&items, &view, palette::BACKGROUND).unwrap();
        assert_eq!((a.width(), a.height()), (96, 64));
        assert_eq!(encode_png(&a).unwrap(), encode_png(&b2).unwrap());
        // Edge pixels mix part and background: more shades than faces.
        let mut shades: Vec<_> = a.pixels().map(|p| p.0).collect();
        shades.sort();
        shades.dedup();
        assert!(shades.len() > 5, "{}", shades.len());
    }

    #[test]
    fn a_preview_writes_every_thumbnail_then_the_page() {
        let dir = tempfile::tempdir().unwrap();
        let state = |id: &str, thumbnail: &str| PreviewState {
            id: id.into(),
            name: id.into(),
            kind: CardKind::Correct,
            message: None,
            repair: vec![],
            thumbnail: thumbnail.into(),
        };
        let mut graph = PreviewGraph {
            assembly: "a".into(),
            states: vec![state("S0", "t/S0.png"), state("S1", "t/deeper/S1.png")],
            edges: vec![PreviewEdge {
                from: "S0".into(),
                to: "S1".into(),
                kind: ArrowKind::Step,
                label: "one".into(),
            }],
        };
        let img = RgbImage::from_pixel(4, 4, image::Rgb([1, 2, 3]));
        let e = write_preview(dir.path(), &graph, std::slice::from_ref(&img)).unwrap_err();
        assert!(
            matches!(
                e,
                PreviewError::ImageCount {
                    images: 1,
                    states: 2
                }
            ),
            "{e}"
        );
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        let page = write_preview(dir.path(), &graph, &[img.clone(), img.clone()]).unwrap();
        assert!(page.exists());
        assert!(dir.path().join("t/deeper/S1.png").exists());
        graph.states[1].thumbnail = "t/S0.png".into();
        let e = write_preview(dir.path(), &graph, &[img.clone(), img]).unwrap_err();
        assert!(matches!(e, PreviewError::SharedThumbnail { .. }), "{e}");
    }

    #[test]
    fn png_round_trips_and_is_written_atomically() {
        let dir = tempfile::tempdir().unwrap();
        let img = RgbImage::from_fn(5, 3, |x, y| image::Rgb([x as u8 * 40, y as u8 * 80, 7]));
        let path = dir.path().join("t.png");
        write_png(&path, &img).unwrap();
        let back = image::open(&path).unwrap().to_rgb8();
        assert_eq!(back, img);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        let missing = dir.path().join("no/such/dir/t.png");
        assert!(matches!(
            write_png(&missing, &img),
            Err(PreviewError::Write { .. })
        ));
    }
}
