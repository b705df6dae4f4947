//! The COCO convention: pycocotools' `COCOeval` for boxes with
//! `areaRng = all` and `maxDets = 100`, reproduced step by step.
//!
//! Box convention: pycocotools takes `[x, y, w, h]` in pixels; we feed it the
//! normalised box itself (`x = cx - w / 2`, image size 1, no `+1`). IoU is
//! invariant under scaling each axis, so the numbers equal those of a pixel
//! evaluation up to floating-point rounding, and they equal pycocotools on
//! the same normalised input bit for bit.

use rayon::prelude::*;

use super::dataset::{ClassTable, Dataset, NormBox};
use super::error::EvalError;
use super::report::{ClassAp, Convention, EvalReport};
use super::thresholds::{coco_iou_thresholds, coco_recall_thresholds};

/// pycocotools' `maxDets[-1]`: detections kept per image *and category*.
pub const MAX_DETS: usize = 100;

#[derive(Clone, Copy)]
struct Xywh {
    x: f64,
    y: f64,
    w: f64,
    h: f64,
}

impl From<NormBox> for Xywh {
    fn from(b: NormBox) -> Self {
        Xywh {
            x: b.cx - b.w / 2.0,
            y: b.cy - b.h / 2.0,
            w: b.w,
            h: b.h,
        }
    }
}

/// `bbIou` of pycocotools' maskApi.c, operation for operation.
fn iou(d: Xywh, g: Xywh) -> f64 {
    let w = (d.w + d.x).min(g.w + g.x) - d.x.max(g.x);
    if w <= 0.0 {
        return 0.0;
    }
    let h = (d.h + d.y).min(g.h + g.y) - d.y.max(g.y);
    if h <= 0.0 {
        return 0.0;
    }
    let i = w * h;
    let u = d.w * d.h + g.w * g.h - i;
    i / u
}

/// One kept detection of one category: its score and, per IoU threshold,
/// whether it matched a ground-truth box (bit t).
#[derive(Clone, Copy)]
struct Scored {
    score: f64,
    matched: u16,
}

/// `evaluateImg` for one image and one category: greedy matching in
/// descending score, each detection taking the unmatched ground truth of
/// highest IoU (the later one on equal IoU, as `>=` in pycocotools does).
fn evaluate_image(gts: &[Xywh], dts: &mut Vec<(f64, Xywh)>, thresholds: &[f64]) -> Vec<Scored> {
    // Stable, like numpy's mergesort on -score.
    dts.sort_by(|a, b| b.0.partial_cmp(&a.0).unwrap_or(std::cmp::Ordering::Equal));
    dts.truncate(MAX_DETS);
    let ious: Vec<f64> = dts
        .iter()
        .flat_map(|(_, d)| gts.iter().map(move |g| iou(*d, *g)))
        .collect();
    let g_count = gts.len();
    let mut out: Vec<Scored> = dts
        .iter()
        .map(|(score, _)| Scored {
            score: *score,
            matched: 0,
        })
        .collect();
    let mut gt_taken = vec![false; g_count];
    for (t_index, &t) in thresholds.iter().enumerate() {
        gt_taken.iter_mut().for_each(|v| *v = false);
        for (d_index, det) in out.iter_mut().enumerate() {
            let row = &ious[d_index * g_count..(d_index + 1) * g_count];
            let mut best = t.min(1.0 - 1e-10);
            let mut m = None;
            for (g_index, &value) in row.iter().enumerate() {
                if gt_taken[g_index] || value < best {
                    continue;
                }
                best = value;
                m = Some(g_index);
            }
            if let Some(g_index) = m {
                gt_taken[g_index] = true;
                det.matched |= 1 << t_index;
            }
        }
    }
    out
}

/// `accumulate` for one category: the precision at each recall threshold,
/// per IoU threshold.
fn precision_table(
    mut dets: Vec<Scored>,
    gt_count: usize,
    iou_count: usize,
    recall_thresholds: &[f64],
) -> Vec<Vec<f64>> {
    dets.sort_by(|a, b| {
        b.score
            .partial_cmp(&a.score)
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    let npig = gt_count as f64;
    let nd = dets.len();
    let mut rc = vec![0.0; nd];
    let mut pr = vec![0.0; nd];
    (0..iou_count)
        .map(|t| {
            let (mut tp, mut fp) = (0.0_f64, 0.0_f64);
            for (i, d) in dets.iter().enumerate() {
                if d.matched & (1 << t) != 0 {
                    tp += 1.0;
                } else {
                    fp += 1.0;
                }
                rc[i] = tp / npig;
                pr[i] = tp / (fp + tp + f64::EPSILON);
            }
            for i in (1..nd).rev() {
                if pr[i] > pr[i - 1] {
                    pr[i - 1] = pr[i];
                }
            }
            recall_thresholds
                .iter()
                .map(|&r| {
                    let i = rc.partition_point(|&v| v < r);
                    if i < nd {
                        pr[i]
                    } else {
                        0.0
                    }
                })
                .collect()
        })
        .collect()
}

fn mean(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    sum / n as f64
}

/// mAP50 and mAP50-95 per class and overall, as pycocotools computes them
/// (`stats[1]`, `stats[0]`), for the images in `dataset` order (that order is
/// pycocotools' image-id order and breaks ties in score across images).
///
/// Classes without ground truth are left out of the mean (pycocotools' -1);
/// `per_class` lists the classes with ground truth.
pub fn coco_map(dataset: &Dataset) -> Result<EvalReport, EvalError> {
    let table = ClassTable::of(dataset);
    if !table.has_labels() {
        return Err(EvalError::NoLabels);
    }
    let iou_thresholds = coco_iou_thresholds();
    let recall_thresholds = coco_recall_thresholds();

    // Per image, per category present: the kept detections and their matches.
    let per_image: Vec<Vec<(usize, Vec<Scored>)>> = dataset
        .images
        .par_iter()
        .map(|image| {
            let mut classes: Vec<usize> = image
                .labels
                .iter()
                .map(|l| l.class)
                .chain(image.predictions.iter().map(|p| p.class))
                .collect();
            classes.sort_unstable();
            classes.dedup();
            classes
                .into_iter()
                .map(|c| (c, table.slot(c)))
                .filter(|&(_, slot)| table.labels[slot] > 0)
                .map(|(c, slot)| {
                    let gts: Vec<Xywh> = image
                        .labels
                        .iter()
                        .filter(|l| l.class == c)
                        .map(|l| l.bbox.into())
                        .collect();
                    let mut dts: Vec<(f64, Xywh)> = image
                        .predictions
                        .iter()
                        .filter(|p| p.class == c)
                        .map(|p| (p.confidence, p.bbox.into()))
                        .collect();
                    (slot, evaluate_image(&gts, &mut dts, &iou_thresholds))
                })
                .collect()
        })
        .collect();

    let mut per_class: Vec<Vec<Scored>> = vec![Vec::new(); table.len()];
    for image in per_image {
        for (slot, dets) in image {
            per_class[slot].extend(dets);
        }
    }

    let classes: Vec<ClassAp> = per_class
        .into_par_iter()
        .enumerate()
        .filter(|(slot, _)| table.labels[*slot] > 0)
        .map(|(slot, dets)| {
            let precision = precision_table(
                dets,
                table.labels[slot],
                iou_thresholds.len(),
                &recall_thresholds,
            );
            ClassAp {
                class: table.classes[slot],
                name: None,
                ap50: mean(precision[0].iter().copied()),
                ap50_95: mean(precision.iter().flatten().copied()),
                labels: table.labels[slot],
                predictions: table.predictions[slot],
            }
        })
        .collect();

    Ok(EvalReport::from_classes(
        Convention::Coco,
        classes,
        dataset.images.len(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::dataset::{Image, Label, Prediction};

    fn nb(cx: f64, cy: f64, w: f64, h: f64) -> NormBox {
        NormBox { cx, cy, w, h }
    }

    #[test]
    fn iou_of_half_overlap() {
        let a = Xywh::from(nb(0.25, 0.5, 0.5, 1.0));
        let b = Xywh::from(nb(0.5, 0.5, 0.5, 1.0));
        assert!((iou(a, b) - 1.0 / 3.0).abs() < 1e-15);
        assert_eq!(iou(a, Xywh::from(nb(0.9, 0.5, 0.1, 0.1))), 0.0);
    }

    #[test]
    fn perfect_predictions_score_one() {
        let images = (0..5)
            .map(|i| {
                let b = nb(0.1 + 0.1 * i as f64, 0.5, 0.1, 0.2);
                Image {
                    name: format!("{i}"),
                    labels: vec![Label {
                        class: i % 2,
                        bbox: b,
                    }],
                    predictions: vec![Prediction {
                        class: i % 2,
                        bbox: b,
                        confidence: 0.9,
                    }],
                }
            })
            .collect();
        let r = coco_map(&Dataset { images }).expect("labels present");
        assert_eq!(r.map50, 1.0);
        assert_eq!(r.map50_95, 1.0);
        assert_eq!(r.per_class.len(), 2);
    }

    #[test]
    fn huge_class_indices_cost_nothing() {
        let b = nb(0.5, 0.5, 0.2, 0.2);
        let ds = Dataset {
            images: vec![Image {
                name: "a".into(),
                labels: vec![Label {
                    class: 4_000_000_000,
                    bbox: b,
                }],
                predictions: vec![Prediction {
                    class: 4_000_000_000,
                    bbox: b,
                    confidence: 0.5,
                }],
            }],
        };
        let r = coco_map(&ds).expect("labels present");
        assert_eq!(r.per_class[0].class, 4_000_000_000);
        // pycocotools' precision is tp / (tp + fp + eps): 1 / (1 + eps) < 1.
        assert!(r.map50 < 1.0 && r.map50 > 1.0 - 1e-12, "{}", r.map50);
        assert_eq!(
            crate::eval::yolo_map(&ds).expect("labels").per_class.len(),
            1
        );
    }

    #[test]
    fn no_labels_is_an_error() {
        let ds = Dataset {
            images: vec![Image {
                name: "a".into(),
                labels: vec![],
                predictions: vec![Prediction {
                    class: 0,
                    bbox: nb(0.5, 0.5, 0.1, 0.1),
                    confidence: 0.5,
                }],
            }],
        };
        assert!(matches!(coco_map(&ds), Err(EvalError::NoLabels)));
    }

    #[test]
    fn false_positive_first_halves_precision() {
        // One label; a wrong detection outranks the right one: precision 0.5
        // at every recall threshold up to 1.
        let g = nb(0.3, 0.3, 0.2, 0.2);
        let ds = Dataset {
            images: vec![Image {
                name: "a".into(),
                labels: vec![Label { class: 0, bbox: g }],
                predictions: vec![
                    Prediction {
                        class: 0,
                        bbox: nb(0.8, 0.8, 0.1, 0.1),
                        confidence: 0.9,
                    },
                    Prediction {
                        class: 0,
                        bbox: g,
                        confidence: 0.8,
                    },
                ],
            }],
        };
        let r = coco_map(&ds).expect("labels present");
        assert!((r.map50 - 0.5).abs() < 1e-12, "{}", r.map50);
    }
}
