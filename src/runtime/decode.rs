//! Decoding of YOLOv8/v9 detector outputs and class-wise non-maximum
//! suppression.
//!
//! The output holds, per anchor, a box (centre x, y, width, height in
//! letterboxed input pixels) followed by `nc` class scores that are already
//! sigmoid-activated; there is no objectness. Exports put either the
//! channels (`[1, 4+nc, A]`) or the anchors (`[1, A, 4+nc]`) second.

use super::preprocess::BoxXyxy;

/// Which axis of the output holds the `4+nc` channels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputLayout {
    /// `[1, 4+nc, A]`, the usual ultralytics export.
    ChannelsFirst,
    /// `[1, A, 4+nc]`, a transposed export.
    AnchorsFirst,
}

/// One detection after decoding.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Detection {
    /// Detector class index.
    pub class: usize,
    /// Class score (0..1).
    pub conf: f32,
    /// Box in letterboxed input pixels, or frame pixels once mapped back.
    #[serde(rename = "box")]
    pub bbox: BoxXyxy,
}

/// Post-processing thresholds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PostprocessConfig {
    /// Minimum class score to keep a candidate (strictly greater).
    pub conf_threshold: f32,
    /// Boxes of one class overlapping more than this are suppressed.
    pub iou_threshold: f32,
    /// At most this many detections are returned.
    pub max_detections: usize,
    /// Every class scoring above the threshold becomes a candidate of its
    /// own (the YOLOv8/v9 validators' multi-label NMS, for `asmc eval
    /// --multi-label`), instead of the anchor's best class alone. The
    /// runtime keeps one class per anchor.
    pub multi_label: bool,
}

/// In multi-label decoding at most this many candidates, the strongest,
/// enter the NMS: ultralytics' `max_nms`.
pub const MAX_NMS_CANDIDATES: usize = 30_000;

impl Default for PostprocessConfig {
    fn default() -> Self {
        PostprocessConfig {
            conf_threshold: 0.25,
            iou_threshold: 0.45,
            max_detections: 300,
            multi_label: false,
        }
    }
}

/// Why an output tensor cannot be decoded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    /// The shape fits neither layout for the tables' class count.
    #[error(
        "model output has shape {shape:?}, but {nc} classes need [1, {c}, A] or [1, A, {c}]; \
         was the model trained for these runtime tables?",
        c = nc + 4
    )]
    Shape { shape: Vec<usize>, nc: usize },
    /// The buffer length disagrees with the shape.
    #[error("model output has {len} values but shape {shape:?}")]
    Length { shape: Vec<usize>, len: usize },
}

/// Tells the layout from the shape, given the class count.
///
/// When both axes equal `4+nc` (a model with exactly `4+nc` anchors) the
/// channels-first layout of the ultralytics export is assumed.
pub fn detect_layout(shape: &[usize], nc: usize) -> Result<(OutputLayout, usize), DecodeError> {
    let err = || DecodeError::Shape {
        shape: shape.to_vec(),
        nc,
    };
    let &[batch, a, b] = shape else {
        return Err(err());
    };
    if batch != 1 {
        return Err(err());
    }
    let c = nc.checked_add(4).ok_or_else(err)?;
    if a == c {
        Ok((OutputLayout::ChannelsFirst, b))
    } else if b == c {
        Ok((OutputLayout::AnchorsFirst, a))
    } else {
        Err(err())
    }
}

/// A candidate box: the anchor it came from (the tie-break of the NMS
/// order), the detection and its area, computed once for all its IoUs.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    anchor: u32,
    det: Detection,
    area: f32,
}

/// Reusable scratch space so that decoding a stream allocates once.
#[derive(Debug, Default)]
pub struct DecodeScratch {
    best_score: Vec<f32>,
    candidates: Vec<Candidate>,
    suppressed: Vec<bool>,
    /// Candidate indices grouped by class, each group in NMS order.
    by_class: Vec<u32>,
    /// Where each class's group starts in `by_class` (`nc + 1` entries).
    class_start: Vec<usize>,
    /// Each candidate's position in `by_class`.
    slot: Vec<u32>,
}

/// Decodes a raw output into detections in input pixels, strongest first
/// (ties by anchor index, then class), after the confidence filter and
/// class-wise NMS.
pub fn decode(
    data: &[f32],
    shape: &[usize],
    nc: usize,
    cfg: &PostprocessConfig,
    scratch: &mut DecodeScratch,
) -> Result<Vec<Detection>, DecodeError> {
    let (layout, anchors) = detect_layout(shape, nc)?;
    let c = nc + 4;
    // A shape from the model may claim more values than memory holds.
    if c.checked_mul(anchors) != Some(data.len()) {
        return Err(DecodeError::Length {
            shape: shape.to_vec(),
            len: data.len(),
        });
    }
    // Without anchors there is nothing to decode, however many classes
    // the shape claims (found by fuzzing: the class sweep below would run
    // over every class of an empty output).
    if anchors == 0 {
        return Ok(Vec::new());
    }
    let at = |ch: usize, a: usize| match layout {
        OutputLayout::ChannelsFirst => data[ch * anchors + a],
        OutputLayout::AnchorsFirst => data[a * c + ch],
    };

    // Best score per anchor first; the class is looked up only for the few
    // anchors that pass the threshold. The channel-major max sweep reads the
    // common layout sequentially and vectorises.
    scratch.best_score.clear();
    scratch.best_score.resize(anchors, f32::NEG_INFINITY);
    match layout {
        OutputLayout::ChannelsFirst => {
            best_per_anchor(&data[4 * anchors..], anchors, &mut scratch.best_score)
        }
        OutputLayout::AnchorsFirst => {
            for (a, best) in scratch.best_score.iter_mut().enumerate() {
                *best = data[a * c + 4..(a + 1) * c]
                    .iter()
                    .fold(f32::NEG_INFINITY, |m, &s| if s > m { s } else { m });
            }
        }
    }

    scratch.candidates.clear();
    for (a, &s) in scratch.best_score.iter().enumerate() {
        if s > cfg.conf_threshold {
            let bbox = BoxXyxy::from_cxcywh(at(0, a), at(1, a), at(2, a), at(3, a));
            let candidate = |class: usize, conf: f32| Candidate {
                anchor: a as u32,
                det: Detection { class, conf, bbox },
                area: bbox.area(),
            };
            if cfg.multi_label {
                // In class order, as `torch.where(cls > conf)` lists them.
                for k in 0..nc {
                    let v = at(4 + k, a);
                    if v > cfg.conf_threshold {
                        scratch.candidates.push(candidate(k, v));
                    }
                }
            } else {
                // The first class holding the maximum, as a strict `>` scan
                // in class order would pick.
                let class = (0..nc).find(|&k| at(4 + k, a) == s).unwrap_or(0);
                scratch.candidates.push(candidate(class, s));
            }
        }
    }
    let cap = if cfg.multi_label {
        MAX_NMS_CANDIDATES
    } else {
        usize::MAX
    };
    Ok(nms(scratch, nc, cap, cfg))
}

/// The best score of each anchor over the class rows of `scores` (class
/// after class, `anchors` each). This sweep reads every score and is most
/// of the decoding; where the processor has AVX2 it runs twice as wide.
fn best_per_anchor(scores: &[f32], anchors: usize, best: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has AVX2, as checked just above.
        unsafe { best_per_anchor_avx2(scores, anchors, best) };
        return;
    }
    sweep(scores, anchors, best);
}

/// [`sweep`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn best_per_anchor_avx2(scores: &[f32], anchors: usize, best: &mut [f32]) {
    sweep(scores, anchors, best);
}

#[inline(always)]
fn sweep(scores: &[f32], anchors: usize, best: &mut [f32]) {
    // A NaN score never wins; written as a comparison (not `f32::max`)
    // each is one `maxps` per group of lanes. Four rows at a time, so that
    // `best` is loaded and stored once per four classes.
    let max = |a: f32, b: f32| if b > a { b } else { a };
    let mut rows = scores.chunks_exact(anchors);
    while rows.len() >= 4 {
        let (r0, r1, r2, r3) = (
            rows.next().unwrap_or_default(),
            rows.next().unwrap_or_default(),
            rows.next().unwrap_or_default(),
            rows.next().unwrap_or_default(),
        );
        for ((((b, &s0), &s1), &s2), &s3) in best.iter_mut().zip(r0).zip(r1).zip(r2).zip(r3) {
            *b = max(max(max(max(*b, s0), s1), s2), s3);
        }
    }
    for row in rows {
        for (b, &s) in best.iter_mut().zip(row) {
            *b = max(*b, s);
        }
    }
}

/// Greedy class-wise NMS: one sort into the global order (of which the
/// first `cap` candidates are kept), then each kept box is compared only
/// with the later boxes of its own class.
fn nms(
    scratch: &mut DecodeScratch,
    nc: usize,
    cap: usize,
    cfg: &PostprocessConfig,
) -> Vec<Detection> {
    let cands = &mut scratch.candidates;
    // (anchor, class) pairs are unique, so the order is total and an
    // unstable sort is deterministic.
    cands.sort_unstable_by(|a, b| {
        b.det
            .conf
            .total_cmp(&a.det.conf)
            .then(a.anchor.cmp(&b.anchor))
            .then(a.det.class.cmp(&b.det.class))
    });
    cands.truncate(cap);
    // Counting sort by class keeps the global order inside each class.
    let starts = &mut scratch.class_start;
    starts.clear();
    starts.resize(nc + 1, 0);
    for cand in cands.iter() {
        starts[cand.det.class + 1] += 1;
    }
    for k in 0..nc {
        starts[k + 1] += starts[k];
    }
    scratch.by_class.clear();
    scratch.by_class.resize(cands.len(), 0);
    scratch.slot.clear();
    scratch.slot.resize(cands.len(), 0);
    // `starts[k]` serves as the fill cursor of class k and ends as the
    // start of class k + 1; the group of class k is then
    // `starts[k - 1]..starts[k]` (from 0 for class 0).
    for (i, cand) in cands.iter().enumerate() {
        let pos = &mut starts[cand.det.class];
        scratch.by_class[*pos] = i as u32;
        scratch.slot[i] = *pos as u32;
        *pos += 1;
    }
    scratch.suppressed.clear();
    scratch.suppressed.resize(cands.len(), false);
    let mut kept = Vec::new();
    for i in 0..cands.len() {
        // Checked before the push: `max_detections` 0 keeps nothing.
        if kept.len() >= cfg.max_detections {
            break;
        }
        if scratch.suppressed[i] {
            continue;
        }
        let ci = cands[i];
        kept.push(ci.det);
        let end = starts[ci.det.class];
        let later = scratch.slot[i] as usize + 1..end;
        for &j in &scratch.by_class[later] {
            let cj = &cands[j as usize];
            let gone = &mut scratch.suppressed[j as usize];
            if !*gone
                && ci.det.bbox.iou_with_areas(ci.area, &cj.det.bbox, cj.area) > cfg.iou_threshold
            {
                *gone = true;
            }
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Builds a channels-first output from (cx, cy, w, h, class scores).
    fn channels_first(anchors: &[([f32; 4], Vec<f32>)], nc: usize) -> Vec<f32> {
        let a = anchors.len();
        let mut out = vec![0.0; (4 + nc) * a];
        for (i, (b, s)) in anchors.iter().enumerate() {
            for ch in 0..4 {
                out[ch * a + i] = b[ch];
            }
            for k in 0..nc {
                out[(4 + k) * a + i] = s[k];
            }
        }
        out
    }

    fn transpose(data: &[f32], c: usize, a: usize) -> Vec<f32> {
        let mut t = vec![0.0; data.len()];
        for ch in 0..c {
            for i in 0..a {
                t[i * c + ch] = data[ch * a + i];
            }
        }
        t
    }

    fn sample() -> Vec<([f32; 4], Vec<f32>)> {
        vec![
            ([50.0, 50.0, 20.0, 20.0], vec![0.9, 0.1]),
            ([52.0, 50.0, 20.0, 20.0], vec![0.8, 0.1]), // overlaps the first: suppressed
            ([51.0, 50.0, 20.0, 20.0], vec![0.1, 0.7]), // other class: kept
            ([10.0, 10.0, 8.0, 8.0], vec![0.3, 0.2]),   // separate: kept
            ([90.0, 90.0, 8.0, 8.0], vec![0.2, 0.1]),   // below threshold
        ]
    }

    /// Found by fuzzing: `max_detections` 0 returned every detection.
    #[test]
    fn max_detections_zero_keeps_nothing() {
        let data = channels_first(&[([10.0, 10.0, 4.0, 4.0], vec![0.9])], 1);
        let cfg = PostprocessConfig {
            max_detections: 0,
            ..PostprocessConfig::default()
        };
        let mut scratch = DecodeScratch::default();
        let found = decode(&data, &[1, 5, 1], 1, &cfg, &mut scratch).expect("decodes");
        assert!(found.is_empty(), "{found:?}");
    }

    #[test]
    fn shapes_that_overflow_are_errors() {
        let mut scratch = DecodeScratch::default();
        let cfg = PostprocessConfig::default();
        let huge = usize::MAX / 2;
        for (shape, nc) in [
            (vec![1, 6, huge], 2),
            (vec![1, huge, 6], 2),
            (vec![1, 3, 8], usize::MAX),
            (vec![1, usize::MAX, 8], usize::MAX - 3),
        ] {
            let r = decode(&[0.5; 48], &shape, nc, &cfg, &mut scratch);
            assert!(r.is_err(), "{shape:?} with {nc} classes: {r:?}");
        }
        // No anchors and a class count near usize::MAX: empty at once.
        let nc = usize::MAX - 4;
        let r = decode(&[], &[1, usize::MAX, 0], nc, &cfg, &mut scratch);
        assert_eq!(r, Ok(Vec::new()));
    }

    #[test]
    fn both_layouts_give_the_same_detections() {
        let nc = 2;
        let cf = channels_first(&sample(), nc);
        let af = transpose(&cf, 4 + nc, 5);
        let cfg = PostprocessConfig::default();
        let mut s = DecodeScratch::default();
        let a = decode(&cf, &[1, 6, 5], nc, &cfg, &mut s).expect("decodes");
        let b = decode(&af, &[1, 5, 6], nc, &cfg, &mut s).expect("decodes");
        assert_eq!(a, b);
        let classes: Vec<_> = a.iter().map(|d| (d.class, d.conf)).collect();
        assert_eq!(classes, vec![(0, 0.9), (1, 0.7), (0, 0.3)]);
        assert_eq!(a[0].bbox, BoxXyxy::from_cxcywh(50.0, 50.0, 20.0, 20.0));
    }

    #[test]
    fn iou_threshold_is_configurable() {
        let nc = 2;
        let cf = channels_first(&sample(), nc);
        let cfg = PostprocessConfig {
            iou_threshold: 0.95,
            ..Default::default()
        };
        let d = decode(&cf, &[1, 6, 5], nc, &cfg, &mut DecodeScratch::default()).expect("ok");
        assert_eq!(d.len(), 4);
    }

    #[test]
    fn ties_keep_anchor_order() {
        let nc = 1;
        let anchors = vec![
            ([10.0, 10.0, 4.0, 4.0], vec![0.5]),
            ([30.0, 10.0, 4.0, 4.0], vec![0.5]),
        ];
        let cf = channels_first(&anchors, nc);
        let cfg = PostprocessConfig::default();
        let d = decode(&cf, &[1, 5, 2], nc, &cfg, &mut DecodeScratch::default()).expect("ok");
        assert_eq!(d[0].bbox.x1, 8.0);
        assert_eq!(d[1].bbox.x1, 28.0);
    }

    #[test]
    fn wrong_shapes_are_explained() {
        let err = decode(
            &[0.0; 12],
            &[1, 3, 4],
            2,
            &Default::default(),
            &mut Default::default(),
        )
        .unwrap_err();
        assert!(err.to_string().contains("[1, 6, A]"), "{err}");
        let err = decode(
            &[0.0; 5],
            &[1, 6, 4],
            2,
            &Default::default(),
            &mut Default::default(),
        )
        .unwrap_err();
        assert!(matches!(err, DecodeError::Length { .. }));
    }

    /// The obvious per-anchor argmax (or, multi-label, every class above
    /// the threshold) and O(n²) NMS, to check the fast path.
    fn naive(data: &[f32], a: usize, nc: usize, cfg: &PostprocessConfig) -> Vec<Detection> {
        let mut cands: Vec<(usize, Detection)> = (0..a)
            .flat_map(|i| {
                let mut best = (0, f32::NEG_INFINITY);
                for k in 0..nc {
                    let s = data[(4 + k) * a + i];
                    if s > best.1 {
                        best = (k, s);
                    }
                }
                let b = |ch: usize| data[ch * a + i];
                let bbox = BoxXyxy::from_cxcywh(b(0), b(1), b(2), b(3));
                let classes: Vec<(usize, f32)> = if cfg.multi_label {
                    (0..nc).map(|k| (k, data[(4 + k) * a + i])).collect()
                } else {
                    vec![best]
                };
                classes
                    .into_iter()
                    .filter(|&(_, conf)| conf > cfg.conf_threshold)
                    .map(move |(class, conf)| (i, Detection { class, conf, bbox }))
            })
            .collect();
        cands.sort_by(|(ia, x), (ib, y)| {
            y.conf
                .total_cmp(&x.conf)
                .then(ia.cmp(ib))
                .then(x.class.cmp(&y.class))
        });
        let mut kept: Vec<Detection> = Vec::new();
        for (_, d) in cands {
            if kept
                .iter()
                .all(|k| k.class != d.class || k.bbox.iou(&d.bbox) <= cfg.iou_threshold)
            {
                kept.push(d);
            }
        }
        kept.truncate(cfg.max_detections);
        kept
    }

    #[test]
    fn matches_the_naive_decoder_on_random_outputs() {
        let mut seed = 7u64;
        let mut rnd = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 40) as f32) / (1u64 << 24) as f32
        };
        let (a, nc) = (300, 6);
        for round in 0..20 {
            let mut data = vec![0.0; (4 + nc) * a];
            for i in 0..a {
                data[i] = rnd() * 100.0;
                data[a + i] = rnd() * 100.0;
                data[2 * a + i] = 5.0 + rnd() * 30.0;
                data[3 * a + i] = 5.0 + rnd() * 30.0;
                for k in 0..nc {
                    // Quantised scores make exact ties between classes common.
                    data[(4 + k) * a + i] = (rnd() * 8.0).floor() / 8.0;
                }
            }
            let cfg = PostprocessConfig {
                conf_threshold: 0.3,
                iou_threshold: 0.2 + round as f32 * 0.03,
                max_detections: 50,
                multi_label: round % 2 == 1,
            };
            let want = naive(&data, a, nc, &cfg);
            let mut s = DecodeScratch::default();
            let got = decode(&data, &[1, 4 + nc, a], nc, &cfg, &mut s).expect("decodes");
            assert_eq!(got, want, "round {round}");
            let t = transpose(&data, 4 + nc, a);
            let got = decode(&t, &[1, a, 4 + nc], nc, &cfg, &mut s).expect("decodes");
            assert_eq!(got, want, "round {round}, anchors first");
        }
    }

    #[test]
    fn multi_label_keeps_every_class_above_the_threshold() {
        let nc = 2;
        let cf = channels_first(&sample(), nc);
        let cfg = PostprocessConfig {
            multi_label: true,
            ..Default::default()
        };
        let d = decode(&cf, &[1, 6, 5], nc, &cfg, &mut DecodeScratch::default()).expect("ok");
        let classes: Vec<_> = d.iter().map(|d| (d.class, d.conf)).collect();
        // At 0.25 no anchor has a second class above the threshold: as
        // single-label.
        assert_eq!(classes, vec![(0, 0.9), (1, 0.7), (0, 0.3)]);
        // At 0.15 the anchor at (10, 10) is also a class-1 box (0.2), which
        // no other class-1 box covers, and ties on 0.2 go by anchor.
        let low = PostprocessConfig {
            conf_threshold: 0.15,
            ..cfg
        };
        let d = decode(&cf, &[1, 6, 5], nc, &low, &mut DecodeScratch::default()).expect("ok");
        let classes: Vec<_> = d.iter().map(|d| (d.class, d.conf)).collect();
        assert_eq!(
            classes,
            vec![(0, 0.9), (1, 0.7), (0, 0.3), (1, 0.2), (0, 0.2)]
        );
    }

    #[test]
    fn nan_scores_are_dropped() {
        let cf = channels_first(&[([1.0, 1.0, 1.0, 1.0], vec![f32::NAN])], 1);
        let d = decode(
            &cf,
            &[1, 5, 1],
            1,
            &Default::default(),
            &mut Default::default(),
        )
        .expect("ok");
        assert!(d.is_empty());
    }
}
