//! The YOLO convention: `ap_per_class` of the YOLOv5/v8/v9 validators
//! (ultralytics `metrics.py`), with their `match_predictions`.
//!
//! Those validators hold IoUs, thresholds and confidences in float32
//! tensors; we compute IoU in f64 on normalised `xyxy` boxes and round it to
//! f32 before every comparison, so equal boxes tie and thresholds flip as
//! they do there. Two places where the validators' result is not fully
//! defined are fixed here: ties in confidence or IoU, which numpy's default
//! (unstable) argsort leaves in an order that depends on the CPU, are broken
//! as a stable sort would (image order, then file order); and the `1e-7`
//! added to the union in pixel² is left out, being below float32 resolution
//! at any realistic image size.

use rayon::prelude::*;

use super::dataset::{ClassTable, Dataset, NormBox};
use super::error::EvalError;
use super::numpy_ops::{interp, trapezoid};
use super::report::{ClassAp, Convention, EvalReport};
use super::thresholds::{np_linspace, yolo_iou_thresholds};

#[derive(Clone, Copy)]
pub(super) struct Xyxy {
    x1: f64,
    y1: f64,
    x2: f64,
    y2: f64,
}

impl From<NormBox> for Xyxy {
    /// ultralytics' `xywh2xyxy`.
    fn from(b: NormBox) -> Self {
        let dw = b.w / 2.0;
        let dh = b.h / 2.0;
        Xyxy {
            x1: b.cx - dw,
            y1: b.cy - dh,
            x2: b.cx + dw,
            y2: b.cy + dh,
        }
    }
}

/// ultralytics' `box_iou`, rounded to float32.
pub(super) fn iou(a: Xyxy, b: Xyxy) -> f32 {
    let iw = (a.x2.min(b.x2) - a.x1.max(b.x1)).max(0.0);
    let ih = (a.y2.min(b.y2) - a.y1.max(b.y1)).max(0.0);
    let inter = iw * ih;
    if inter <= 0.0 {
        return 0.0;
    }
    let union = (a.x2 - a.x1) * (a.y2 - a.y1) + (b.x2 - b.x1) * (b.y2 - b.y1) - inter;
    (inter / union) as f32
}

/// Row-major (label, detection, IoU) pairs with IoU > 0: of the same class
/// only, or of any classes (the confusion matrix's matching).
pub(super) fn iou_pairs(
    labels: &[(usize, Xyxy)],
    dets: &[(usize, Xyxy)],
    same_class: bool,
) -> Vec<(f32, usize, usize)> {
    let mut pairs: Vec<(f32, usize, usize)> = Vec::new();
    for (l, (lc, lb)) in labels.iter().enumerate() {
        for (d, (dc, db)) in dets.iter().enumerate() {
            if !same_class || lc == dc {
                let v = iou(*lb, *db);
                if v > 0.0 {
                    pairs.push((v, l, d));
                }
            }
        }
    }
    pairs
}

/// The indices of `pairs` by descending IoU; ties: later row-major position
/// first (the validators' reversed argsort).
pub(super) fn by_descending_iou(pairs: &[(f32, usize, usize)]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..pairs.len()).collect();
    order.sort_by(|&a, &b| {
        pairs[b]
            .0
            .partial_cmp(&pairs[a].0)
            .unwrap_or(std::cmp::Ordering::Equal)
            .then(b.cmp(&a))
    });
    order
}

/// `match_predictions` for one image: bit t of entry d says whether
/// detection d is a true positive at threshold t.
///
/// Per threshold the validators sort the (label, detection) pairs above it by
/// IoU, descending; each detection keeps its best label (on equal IoU the
/// pair later in row-major order, as the reversed argsort puts it first);
/// then each label keeps, of the detections that chose it, the one with the
/// lowest index, because `np.unique` has reordered the pairs by detection.
/// A detection whose best label went to another is not offered its second
/// choice.
fn match_predictions(
    labels: &[(usize, Xyxy)],
    dets: &[(usize, Xyxy)],
    thresholds: &[f32],
) -> Vec<u16> {
    let d_count = dets.len();
    let mut correct = vec![0u16; d_count];
    if labels.is_empty() || d_count == 0 {
        return correct;
    }
    let pairs = iou_pairs(labels, dets, true);
    let order = by_descending_iou(&pairs);
    let mut best_label: Vec<Option<usize>> = vec![None; d_count];
    let mut winner: Vec<Option<usize>> = vec![None; labels.len()];
    for (t, &threshold) in thresholds.iter().enumerate() {
        best_label.iter_mut().for_each(|v| *v = None);
        for &p in &order {
            let (v, l, d) = pairs[p];
            // The order is descending, so the rest are below the threshold.
            if v < threshold {
                break;
            }
            best_label[d].get_or_insert(l);
        }
        winner.iter_mut().for_each(|v| *v = None);
        for (d, l) in best_label.iter().enumerate() {
            if let Some(l) = *l {
                winner[l].get_or_insert(d);
            }
        }
        for d in winner.iter().flatten() {
            correct[*d] |= 1 << t;
        }
    }
    correct
}

/// `compute_ap`: precision envelope with sentinels `[0] + recall + [1]` /
/// `[1] + precision + [0]`, sampled by `np.interp` at 101 recall points and
/// integrated with the trapezoid rule.
fn compute_ap(recall: &[f64], precision: &[f64], x: &[f64]) -> f64 {
    trapezoid(&envelope_samples(recall, precision, x), x)
}

/// The precision envelope of [`compute_ap`] sampled at the recall points `x`:
/// the curve whose trapezoid area is the AP.
fn envelope_samples(recall: &[f64], precision: &[f64], x: &[f64]) -> Vec<f64> {
    let mut mrec = Vec::with_capacity(recall.len() + 2);
    mrec.push(0.0);
    mrec.extend_from_slice(recall);
    mrec.push(1.0);
    let mut mpre = Vec::with_capacity(precision.len() + 2);
    mpre.push(1.0);
    mpre.extend_from_slice(precision);
    mpre.push(0.0);
    for i in (0..mpre.len() - 1).rev() {
        mpre[i] = mpre[i].max(mpre[i + 1]);
    }
    x.iter().map(|&v| interp(v, &mrec, &mpre)).collect()
}

struct Det {
    confidence: f32,
    class: usize,
    correct: u16,
}

/// Per slot of `table`, the detections of its class by descending
/// confidence, each with its true-positive bits per threshold.
fn correct_by_class(dataset: &Dataset, table: &ClassTable, thresholds: &[f32]) -> Vec<Vec<u16>> {
    let per_image: Vec<Vec<Det>> = dataset
        .images
        .par_iter()
        .map(|image| {
            let labels: Vec<(usize, Xyxy)> = image
                .labels
                .iter()
                .map(|l| (l.class, l.bbox.into()))
                .collect();
            let dets: Vec<(usize, Xyxy)> = image
                .predictions
                .iter()
                .map(|p| (p.class, p.bbox.into()))
                .collect();
            let correct = match_predictions(&labels, &dets, thresholds);
            image
                .predictions
                .iter()
                .zip(correct)
                .map(|(p, correct)| Det {
                    confidence: p.confidence as f32,
                    class: p.class,
                    correct,
                })
                .collect()
        })
        .collect();
    let mut dets: Vec<Det> = per_image.into_iter().flatten().collect();
    dets.sort_by(|a, b| {
        b.confidence
            .partial_cmp(&a.confidence)
            .unwrap_or(std::cmp::Ordering::Equal)
    });

    let mut by_class: Vec<Vec<u16>> = vec![Vec::new(); table.len()];
    for d in &dets {
        by_class[table.slot(d.class)].push(d.correct);
    }
    by_class
}

/// mAP50 and mAP50-95 per class and overall as the YOLO validators compute
/// them: over the classes that occur in the labels, a labelled class that is
/// never predicted counting as 0.
pub fn yolo_map(dataset: &Dataset) -> Result<EvalReport, EvalError> {
    let table = ClassTable::of(dataset);
    if !table.has_labels() {
        return Err(EvalError::NoLabels);
    }
    let thresholds = yolo_iou_thresholds();
    let by_class = correct_by_class(dataset, &table, &thresholds);
    let x = np_linspace(0.0, 1.0, 101);

    let classes: Vec<ClassAp> = by_class
        .into_par_iter()
        .enumerate()
        .filter(|(slot, _)| table.labels[*slot] > 0)
        .map(|(slot, correct)| {
            let n_l = table.labels[slot];
            let aps: Vec<f64> = if correct.is_empty() {
                vec![0.0; thresholds.len()]
            } else {
                (0..thresholds.len())
                    .map(|t| {
                        let (recall, precision) = curve(&correct, t, n_l);
                        compute_ap(&recall, &precision, &x)
                    })
                    .collect()
            };
            ClassAp {
                class: table.classes[slot],
                name: None,
                ap50: aps[0],
                ap50_95: aps.iter().sum::<f64>() / aps.len() as f64,
                labels: n_l,
                predictions: table.predictions[slot],
            }
        })
        .collect();

    Ok(EvalReport::from_classes(
        Convention::Yolo,
        classes,
        dataset.images.len(),
    ))
}

/// `ap_per_class`'s recall and precision after each detection of one class
/// (by descending confidence) at IoU threshold `t`.
fn curve(correct: &[u16], t: usize, n_l: usize) -> (Vec<f64>, Vec<f64>) {
    let (mut tpc, mut fpc) = (0u64, 0u64);
    let mut recall = Vec::with_capacity(correct.len());
    let mut precision = Vec::with_capacity(correct.len());
    for bits in correct {
        if bits & (1 << t) != 0 {
            tpc += 1;
        } else {
            fpc += 1;
        }
        recall.push(tpc as f64 / (n_l as f64 + 1e-16));
        precision.push(tpc as f64 / (tpc + fpc) as f64);
    }
    (recall, precision)
}

/// One class's precision-recall curve at IoU 0.5, as [`yolo_map`]
/// integrates it for AP50.
pub(super) struct PrCurve {
    pub class: usize,
    /// The recall points (101, 0 to 1).
    pub recall: Vec<f64>,
    /// The precision envelope at each recall point.
    pub precision: Vec<f64>,
}

/// The AP50 curve of each labelled class, in class order: the trapezoid
/// area of each is its AP50 in [`yolo_map`]'s report (a class never
/// predicted: precision 0 throughout).
pub(super) fn pr_curves(dataset: &Dataset) -> Vec<PrCurve> {
    let table = ClassTable::of(dataset);
    let by_class = correct_by_class(dataset, &table, &yolo_iou_thresholds());
    let x = np_linspace(0.0, 1.0, 101);
    by_class
        .iter()
        .enumerate()
        .filter(|(slot, _)| table.labels[*slot] > 0)
        .map(|(slot, correct)| {
            let precision = if correct.is_empty() {
                vec![0.0; x.len()]
            } else {
                let (recall, precision) = curve(correct, 0, table.labels[slot]);
                envelope_samples(&recall, &precision, &x)
            };
            PrCurve {
                class: table.classes[slot],
                recall: x.clone(),
                precision,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bx(cx: f64, cy: f64, w: f64, h: f64) -> Xyxy {
        NormBox { cx, cy, w, h }.into()
    }

    #[test]
    fn a_detection_whose_label_is_taken_gets_no_second_choice() {
        // Labels A and B; both detections overlap A best (detection 1
        // exactly). Detection 0 wins A for its lower index, although
        // detection 1 has the higher IoU, and B stays unmatched although
        // detection 0 overlaps it above the threshold.
        let a = bx(0.30, 0.5, 0.2, 0.2);
        let b = bx(0.36, 0.5, 0.2, 0.2);
        let labels = [(0, a), (0, b)];
        let dets = [(0, bx(0.31, 0.5, 0.2, 0.2)), (0, bx(0.30, 0.5, 0.2, 0.2))];
        let c = match_predictions(&labels, &dets, &[0.5]);
        assert_eq!(c, [1, 0]);
    }

    #[test]
    fn classes_never_match_across() {
        let a = bx(0.3, 0.5, 0.2, 0.2);
        let c = match_predictions(&[(0, a)], &[(1, a)], &yolo_iou_thresholds());
        assert_eq!(c, [0]);
    }

    #[test]
    fn compute_ap_of_a_perfect_curve_is_one() {
        let x = np_linspace(0.0, 1.0, 101);
        // Recall 1 at precision 1: the sentinel drops to 0 only at recall 1,
        // which the trapezoid over the last interval halves.
        let ap = compute_ap(&[1.0], &[1.0], &x);
        assert!((ap - 0.995).abs() < 1e-12, "{ap}");
    }
}
