//! COCO detection JSON of a labelled image folder (docs/formats.md#coco-export):
//! the ground truth as an annotations file, and optionally predictions as
//! a results file, so that pycocotools, Detectron2, MMDetection or FiftyOne
//! read a rendered dataset and asmc's predictions without glue code.
//!
//! Categories are the build's states: id = class index + 1 (COCO's ids
//! start at 1; several tools keep 0 for the background), name = the state's
//! id. Boxes go from YOLO's normalised centre form to pixels of each image.

use crate::eval::{Dataset, EvalError, NormBox};
use crate::runtime::tables::{ClassKind, RuntimeTables};
use serde::Serialize;
use std::path::Path;

/// An image file beside its labels, and its size in pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageFile {
    pub stem: String,
    /// As written into `file_name`: relative to the folder the user names.
    pub file_name: String,
    pub width: u32,
    pub height: u32,
}

#[derive(Serialize)]
struct Info<'a> {
    description: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    asmc_build_id: Option<&'a str>,
}

#[derive(Serialize)]
struct CocoImage<'a> {
    id: usize,
    file_name: &'a str,
    width: u32,
    height: u32,
}

#[derive(Serialize)]
struct Annotation {
    id: usize,
    image_id: usize,
    category_id: usize,
    bbox: [f64; 4],
    area: f64,
    iscrowd: u8,
}

#[derive(Serialize)]
struct Category<'a> {
    id: usize,
    name: &'a str,
    supercategory: &'static str,
    /// The state's descriptive name (`left+right`, `omission(bottom)#1`).
    asmc_name: &'a str,
}

#[derive(Serialize)]
struct Annotations<'a> {
    info: Info<'a>,
    images: Vec<CocoImage<'a>>,
    annotations: Vec<Annotation>,
    categories: Vec<Category<'a>>,
}

#[derive(Serialize)]
struct Detection {
    image_id: usize,
    category_id: usize,
    bbox: [f64; 4],
    score: f64,
}

/// The category id of a class.
pub fn category_id(class: usize) -> usize {
    class + 1
}

/// `[x, y, w, h]` in pixels of the top-left corner and size.
fn pixels(b: &NormBox, im: &ImageFile) -> [f64; 4] {
    let (w, h) = (f64::from(im.width), f64::from(im.height));
    [
        (b.cx - b.w / 2.0) * w,
        (b.cy - b.h / 2.0) * h,
        b.w * w,
        b.h * h,
    ]
}

/// The image files of `dir` (PNG, JPEG) by stem, with their sizes read
/// from their headers; `prefix` goes before each name in `file_name`.
pub fn image_files(dir: &Path, prefix: &str) -> Result<Vec<ImageFile>, EvalError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| EvalError::Io { path, source }
    };
    let paths = crate::input::files_under(dir, &["png", "jpg", "jpeg"]).map_err(io(dir))?;
    let mut out = Vec::new();
    // The folder's own images: labels are one flat folder too.
    for path in paths.into_iter().filter(|p| p.parent() == Some(dir)) {
        let (width, height) = image::image_dimensions(&path).map_err(|e| EvalError::Parse {
            path: path.clone(),
            line: 0,
            message: format!("not an image this can read: {e}"),
        })?;
        let name = path
            .strip_prefix(dir)
            .unwrap_or(&path)
            .to_string_lossy()
            .into_owned();
        let stem = Path::new(&name)
            .with_extension("")
            .to_string_lossy()
            .into_owned();
        out.push(ImageFile {
            stem,
            file_name: format!("{prefix}{name}"),
            width,
            height,
        });
    }
    out.sort_by(|a, b| a.stem.cmp(&b.stem));
    if let Some(pair) = out.windows(2).find(|p| p[0].stem == p[1].stem) {
        return Err(EvalError::Parse {
            path: dir.join(&pair[1].file_name),
            line: 0,
            message: format!(
                "two images are named {} (one PNG, one JPEG?): labels could not tell them apart",
                pair[0].stem
            ),
        });
    }
    Ok(out)
}

/// A label or prediction file whose image is not there: its boxes would be
/// lost.
fn check_every_stem_has_an_image(
    dataset: &Dataset,
    images: &[ImageFile],
    labels_dir: &Path,
) -> Result<(), EvalError> {
    for im in &dataset.images {
        if images.binary_search_by(|f| f.stem.cmp(&im.name)).is_err() {
            return Err(EvalError::Parse {
                path: labels_dir.join(format!("{}.txt", im.name)),
                line: 0,
                message: format!("no image {}.png or .jpg beside these labels", im.name),
            });
        }
    }
    Ok(())
}

/// The two COCO files' text: annotations, and results when the dataset
/// holds predictions (`with_results`). Image ids are 1, 2, … in stem order.
pub fn export(
    dataset: &Dataset,
    images: &[ImageFile],
    tables: &RuntimeTables,
    labels_dir: &Path,
    description: String,
    with_results: bool,
) -> Result<(String, Option<String>), EvalError> {
    check_every_stem_has_an_image(dataset, images, labels_dir)?;
    let mut annotations = Vec::new();
    let mut results = Vec::new();
    for (k, file) in images.iter().enumerate() {
        let image_id = k + 1;
        // Both are sorted by stem (read_folders sorts its images).
        let Ok(at) = dataset.images.binary_search_by(|i| i.name.cmp(&file.stem)) else {
            continue;
        };
        let im = &dataset.images[at];
        for l in &im.labels {
            let bbox = pixels(&l.bbox, file);
            annotations.push(Annotation {
                id: annotations.len() + 1,
                image_id,
                category_id: category_id(l.class),
                area: bbox[2] * bbox[3],
                bbox,
                iscrowd: 0,
            });
        }
        for p in &im.predictions {
            results.push(Detection {
                image_id,
                category_id: category_id(p.class),
                bbox: pixels(&p.bbox, file),
                score: p.confidence,
            });
        }
    }
    let doc = Annotations {
        info: Info {
            description,
            asmc_build_id: tables.build_id.as_deref(),
        },
        images: images
            .iter()
            .enumerate()
            .map(|(k, f)| CocoImage {
                id: k + 1,
                file_name: &f.file_name,
                width: f.width,
                height: f.height,
            })
            .collect(),
        annotations,
        categories: tables
            .classes
            .iter()
            .map(|c| Category {
                id: category_id(c.index),
                name: &c.state,
                supercategory: match c.kind {
                    ClassKind::Correct => "correct",
                    ClassKind::Error => "error",
                },
                asmc_name: &c.name,
            })
            .collect(),
    };
    Ok((pretty(&doc), with_results.then(|| pretty(&results))))
}

fn pretty<T: Serialize>(v: &T) -> String {
    let mut s = serde_json::to_string_pretty(v)
        .unwrap_or_else(|e| unreachable!("COCO files always serialise: {e}"));
    s.push('\n');
    s
}
