//! The IndustReal importer: every annotated frame of IndustReal's
//! recordings whose boxes all name a state of the build becomes a real
//! image of that state; the other frames are counted by why they were
//! left out (docs/formats.md#industreal-import).

pub mod codes;
pub mod recordings;

use crate::import::real_layout::{LabelBox, RealImage};
use crate::import::ImportError;
use crate::runtime::tables::RuntimeTables;
use codes::{Category, CodeMap};
use recordings::{CocoAnnotation, CocoImage, Recording};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Why a frame was left out.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Skip {
    /// No box in `OD_labels.json` (IndustReal's "background" frames).
    NoAnnotation,
    /// A box of IndustReal's single error class, which names no state.
    ErrorState,
    /// A box whose code is the presence vector of no correct state.
    NoState,
    /// A box whose category is neither a state code nor the error class.
    UnknownCategory,
    /// Boxes of two different states in one frame: a real image shows one
    /// state (`asmc-train --real` refuses anything else).
    MixedStates,
    /// A box that is not finite, not positive in size, or outside its image.
    BadBox,
    /// A frame whose size neither `OD_labels.json` nor the file gives.
    UnreadableImage,
}

impl Skip {
    pub fn describe(&self) -> &'static str {
        match self {
            Skip::NoAnnotation => "no annotation",
            Skip::ErrorState => "IndustReal's error class (error_state)",
            Skip::NoState => "code matches no correct state of the build",
            Skip::UnknownCategory => "category is neither a state code nor the error class",
            Skip::MixedStates => "boxes of two different states in one frame",
            Skip::BadBox => "box not finite, empty or outside the image",
            Skip::UnreadableImage => "image size unknown (not in OD_labels.json, file unreadable)",
        }
    }
}

/// How one IndustReal code, or its error class, was mapped.
#[derive(Debug, Clone, Serialize)]
pub struct CodeUse {
    /// The 11-bit code, or `error_state` for IndustReal's error class.
    pub code: String,
    /// The build's class, absent when the code matches no correct state.
    pub class: Option<usize>,
    pub state: Option<String>,
    /// The other states with these parts (error states that place a part
    /// wrongly, say): the code cannot tell them from `state`.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub same_parts: Vec<String>,
    /// Boxes with this code in imported frames and in skipped ones.
    pub boxes: usize,
}

#[derive(Debug, Default, Serialize)]
pub struct Summary {
    /// Imported frames per split.
    pub frames: BTreeMap<&'static str, usize>,
    /// Imported frames per class index of the build.
    pub classes: BTreeMap<usize, usize>,
    pub skipped: BTreeMap<Skip, usize>,
    /// The codes seen, in code order, then the error class if seen.
    pub codes: Vec<CodeUse>,
    /// Entries of `images` in OD_labels.json without their frame in rgb/.
    pub missing_frames: usize,
    /// Category ids seen that are neither a code nor the error class.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub unknown_categories: BTreeMap<i64, usize>,
}

pub struct Import {
    pub images: Vec<RealImage>,
    pub summary: Summary,
}

/// The real images of `recordings` with the classes of `tables`.
pub fn import(recordings: &[Recording], tables: &RuntimeTables) -> Result<Import, ImportError> {
    let codes = CodeMap::new(tables)?;
    let mut images = Vec::new();
    let mut summary = Summary::default();
    // Boxes per code, IndustReal's error class under its name.
    let mut code_boxes: BTreeMap<String, usize> = BTreeMap::new();
    for rec in recordings {
        let (by_name, boxes_of) = index(rec)?;
        let categories: BTreeMap<i64, &str> = rec
            .labels
            .categories
            .iter()
            .map(|c| (c.id, c.name.as_str()))
            .collect();
        let mut framed = 0;
        for frame in &rec.frames {
            let file = frame.file_name().unwrap_or_default().to_string_lossy();
            let entry = by_name.get(file.as_ref()).copied();
            framed += usize::from(entry.is_some());
            let boxes = entry
                .and_then(|e| boxes_of.get(&e.id))
                .map_or(&[][..], Vec::as_slice);
            let cats: Vec<Category> = boxes
                .iter()
                .map(|a| {
                    let name = categories.get(&a.category_id).copied().unwrap_or("");
                    codes::category(a.category_id, name)
                })
                .collect();
            for cat in &cats {
                match cat {
                    Category::Code(c) => *code_boxes.entry(c.clone()).or_default() += 1,
                    Category::ErrorState => {
                        *code_boxes.entry(codes::ERROR_NAME.into()).or_default() += 1
                    }
                    Category::Other(id, _) => {
                        *summary.unknown_categories.entry(*id).or_default() += 1
                    }
                }
            }
            match labelled(frame, entry, boxes, &cats, &codes) {
                Ok(labels) => {
                    *summary.frames.entry(rec.split).or_default() += 1;
                    *summary.classes.entry(labels[0].class).or_default() += 1;
                    images.push(RealImage {
                        split: rec.split,
                        name: format!("{}_{file}", rec.name),
                        source: frame.clone(),
                        labels,
                    });
                }
                Err(skip) => *summary.skipped.entry(skip).or_default() += 1,
            }
        }
        summary.missing_frames += by_name.len() - framed;
    }
    summary.codes = code_boxes
        .into_iter()
        .map(|(code, boxes)| {
            let class = codes.class_of(&code);
            CodeUse {
                state: class.map(|c| tables.classes[c].state.clone()),
                same_parts: codes
                    .states_of(&code)
                    .iter()
                    .filter(|&&c| Some(c) != class)
                    .map(|&c| tables.classes[c].state.clone())
                    .collect(),
                class,
                code,
                boxes,
            }
        })
        .collect();
    Ok(Import { images, summary })
}

type Index<'a> = (
    BTreeMap<&'a str, &'a CocoImage>,
    BTreeMap<i64, Vec<&'a CocoAnnotation>>,
);

/// The entries of `images` by file name (IndustReal's script pairs a frame
/// with its labels by the frame's file name), and the boxes of each image
/// id in file order; each id and name is listed once, and every box names
/// a listed image.
fn index(rec: &Recording) -> Result<Index<'_>, ImportError> {
    let malformed = |message: String| ImportError::Malformed {
        path: rec.labels_path.clone(),
        message,
    };
    let mut by_name: BTreeMap<&str, &CocoImage> = BTreeMap::new();
    let mut boxes_of: BTreeMap<i64, Vec<&CocoAnnotation>> = BTreeMap::new();
    for im in &rec.labels.images {
        if boxes_of.insert(im.id, Vec::new()).is_some() {
            return Err(malformed(format!(
                "two entries of `images` have id {}; annotations name their image by id, so each id is listed once",
                im.id
            )));
        }
        let name = im.file_name.rsplit(['/', '\\']).next().unwrap_or_default();
        if let Some(first) = by_name.insert(name, im) {
            return Err(malformed(format!(
                "images {} and {} both name the frame `{name}`; each frame is listed once",
                first.id, im.id
            )));
        }
    }
    for (i, a) in rec.labels.annotations.iter().enumerate() {
        let Some(boxes) = boxes_of.get_mut(&a.image_id) else {
            return Err(malformed(format!(
                "annotation {i} names image_id {}, which `images` does not list",
                a.image_id
            )));
        };
        boxes.push(a);
    }
    Ok((by_name, boxes_of))
}

/// The frame's boxes in the build's classes, or why it is left out: the
/// first box, in file order, that cannot be mapped decides.
fn labelled(
    frame: &Path,
    entry: Option<&CocoImage>,
    boxes: &[&CocoAnnotation],
    cats: &[Category],
    codes: &CodeMap,
) -> Result<Vec<LabelBox>, Skip> {
    let (Some(entry), false) = (entry, boxes.is_empty()) else {
        return Err(Skip::NoAnnotation);
    };
    let mut classes = Vec::new();
    for cat in cats {
        classes.push(match cat {
            Category::Code(c) => codes.class_of(c).ok_or(Skip::NoState)?,
            Category::ErrorState => return Err(Skip::ErrorState),
            Category::Other(..) => return Err(Skip::UnknownCategory),
        });
    }
    if classes.windows(2).any(|w| w[0] != w[1]) {
        return Err(Skip::MixedStates);
    }
    let (width, height) = frame_size(frame, entry).ok_or(Skip::UnreadableImage)?;
    let mut labels = Vec::new();
    for (a, class) in boxes.iter().zip(classes) {
        labels.push(normalised(&a.bbox, width, height, class).ok_or(Skip::BadBox)?);
    }
    Ok(labels)
}

fn frame_size(frame: &Path, entry: &CocoImage) -> Option<(f64, f64)> {
    match (entry.width, entry.height) {
        (Some(w), Some(h)) if w.is_finite() && h.is_finite() && w > 0.0 && h > 0.0 => Some((w, h)),
        _ => image::image_dimensions(frame)
            .ok()
            .filter(|&(w, h)| w > 0 && h > 0)
            .map(|(w, h)| (f64::from(w), f64::from(h))),
    }
}

/// A COCO box in pixels as a YOLO box, clipped to the image; `None` when
/// nothing of it is inside.
fn normalised(bbox: &[f64], width: f64, height: f64, class: usize) -> Option<LabelBox> {
    let &[x, y, w, h] = bbox else {
        return None;
    };
    if ![x, y, w, h].iter().all(|v| v.is_finite()) || w <= 0.0 || h <= 0.0 {
        return None;
    }
    let (x0, x1) = (x.max(0.0), (x + w).min(width));
    let (y0, y1) = (y.max(0.0), (y + h).min(height));
    if x1 <= x0 || y1 <= y0 {
        return None;
    }
    Some(LabelBox {
        class,
        cx: (x0 + x1) / 2.0 / width,
        cy: (y0 + y1) / 2.0 / height,
        w: (x1 - x0) / width,
        h: (y1 - y0) / height,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boxes_are_clipped_to_the_image_and_refused_when_outside() {
        let b = normalised(&[-10.0, 20.0, 60.0, 40.0], 100.0, 80.0, 3).unwrap();
        assert_eq!((b.class, b.cx, b.cy, b.w, b.h), (3, 0.25, 0.5, 0.5, 0.5));
        assert!(normalised(&[100.0, 0.0, 5.0, 5.0], 100.0, 80.0, 0).is_none());
        assert!(normalised(&[0.0, 0.0, 0.0, 5.0], 100.0, 80.0, 0).is_none());
        assert!(normalised(&[0.0, 0.0, f64::NAN, 5.0], 100.0, 80.0, 0).is_none());
        assert!(normalised(&[0.0, 0.0, 5.0], 100.0, 80.0, 0).is_none());
    }
}
