//! `asmc eval --unmodelled`: what the embedding says about single images.
//! Images of states the model knows should pass as their state (a flagged
//! one is a false alarm); images of states it never saw, e.g. the error
//! states of rules left out of its training, should be flagged rather than
//! taken for a known state. Every image is judged on its own, with the
//! runtime's confidence threshold and an all-zero previous state, so that
//! known and novel images are treated alike.

use super::backend::{Backend, BackendKind, Detector};
use super::decode::PostprocessConfig;
use super::frames::{expand_frames, load_frame};
use super::pipeline::FramePipeline;
use super::predict::labelled_state;
use super::tables::RuntimeTables;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// The `format` of the JSON report.
pub const FORMAT: &str = "asmc-unmodelled/1";

pub struct NoveltyCheck<'a> {
    pub backend: BackendKind,
    pub model: &'a Path,
    pub tables: &'a RuntimeTables,
    /// Images of known states, with their YOLO labels in `known_labels`.
    pub known_images: &'a Path,
    pub known_labels: &'a Path,
    /// Images of states the model was not trained on.
    pub novel_images: &'a Path,
    pub post: PostprocessConfig,
    pub strict: bool,
}

/// What happened to the images of known states.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct KnownFigures {
    pub images: usize,
    /// No detection above the confidence threshold: nothing to judge.
    pub no_detection: usize,
    /// Detected and far from the class: an `unmodelled` false alarm.
    pub flagged: usize,
    /// Detected as their labelled state and not flagged.
    pub right: usize,
    /// Detected as another state and not flagged.
    pub wrong: usize,
    /// `flagged` over the images with a detection.
    pub false_alarm_rate: f64,
}

/// What happened to the images of states the model never saw.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct NovelFigures {
    pub images: usize,
    pub no_detection: usize,
    /// Detected and far from the class: reported as `unmodelled`.
    pub flagged: usize,
    /// Detected and taken for a known state.
    pub mistaken: usize,
    /// `flagged` over the images with a detection.
    pub flagged_rate: f64,
    /// The known states they were taken for, by state id.
    pub mistaken_for: BTreeMap<String, usize>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NoveltyReport {
    pub format: &'static str,
    pub model: String,
    pub threshold: f32,
    pub target_false_alarm: f64,
    pub conf: f32,
    pub known: KnownFigures,
    pub novel: NovelFigures,
    /// One-line warnings about the model.
    #[serde(skip)]
    pub notes: Vec<String>,
}

/// The verdict on one image.
enum Verdict {
    Nothing,
    Flagged,
    Taken(usize),
}

/// Judges every known and novel image; `progress` gets (done, total).
pub fn check_novelty(
    req: &NoveltyCheck,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<NoveltyReport, String> {
    let known = expand_frames(&[req.known_images.to_path_buf()]).map_err(|e| e.to_string())?;
    let novel = expand_frames(&[req.novel_images.to_path_buf()]).map_err(|e| e.to_string())?;
    let nc = req.tables.num_classes();
    // Labels are read before the model loads: a wrong folder fails fast.
    let labelled = known
        .iter()
        .map(|p| {
            let stem = p.file_stem().unwrap_or_default().to_string_lossy();
            labelled_state(&req.known_labels.join(format!("{stem}.txt")), nc)?.ok_or_else(|| {
                format!(
                    "{}: no label in {} (the known images need their states)",
                    p.display(),
                    req.known_labels.display()
                )
            })
        })
        .collect::<Result<Vec<usize>, String>>()?;
    let backend = Backend::init(req.backend).map_err(|e| e.to_string())?;
    let mut detector = Detector::load(backend, req.model, req.tables).map_err(|e| e.to_string())?;
    let mut notes: Vec<String> = detector
        .provenance_note(req.tables, req.strict)
        .map_err(|e| e.to_string())?
        .into_iter()
        .collect();
    notes.extend(detector.novelty_note().map(str::to_owned));
    let Some(stats) = detector.novelty_stats() else {
        return Err(format!(
            "model {} has no embedding output with statistics, so it cannot tell unmodelled states; \
             train it with `asmc-train --supcon W --embedding` (or re-export with `asmc-train export --embedding`)",
            req.model.display()
        ));
    };
    let (threshold, target_false_alarm) = (stats.threshold(), stats.target_false_alarm());
    let mut pipeline = FramePipeline::new(nc, req.post);
    let prev = vec![0.0f32; if detector.is_state_aware() { nc } else { 0 }];
    let total = known.len() + novel.len();
    let mut verdict = |path: &Path| -> Result<Verdict, String> {
        let frame = load_frame(path).map_err(|e| e.to_string())?;
        let dets = pipeline
            .detect(&mut detector, &frame, &prev)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(match dets.first() {
            None => Verdict::Nothing,
            Some(d) if detector.judge(d.class).is_some_and(|n| n.far) => Verdict::Flagged,
            Some(d) => Verdict::Taken(d.class),
        })
    };
    let mut k = KnownFigures {
        images: known.len(),
        ..KnownFigures::default()
    };
    for (n, (path, &state)) in known.iter().zip(&labelled).enumerate() {
        match verdict(path)? {
            Verdict::Nothing => k.no_detection += 1,
            Verdict::Flagged => k.flagged += 1,
            Verdict::Taken(c) if c == state => k.right += 1,
            Verdict::Taken(_) => k.wrong += 1,
        }
        progress(n + 1, total);
    }
    k.false_alarm_rate = share(k.flagged, k.images - k.no_detection);
    let mut u = NovelFigures {
        images: novel.len(),
        ..NovelFigures::default()
    };
    for (n, path) in novel.iter().enumerate() {
        match verdict(path)? {
            Verdict::Nothing => u.no_detection += 1,
            Verdict::Flagged => u.flagged += 1,
            Verdict::Taken(c) => {
                u.mistaken += 1;
                *u.mistaken_for
                    .entry(req.tables.classes[c].state.clone())
                    .or_default() += 1;
            }
        }
        progress(known.len() + n + 1, total);
    }
    u.flagged_rate = share(u.flagged, u.images - u.no_detection);
    Ok(NoveltyReport {
        format: FORMAT,
        model: req.model.display().to_string(),
        threshold,
        target_false_alarm,
        conf: req.post.conf_threshold,
        known: k,
        novel: u,
        notes,
    })
}

fn share(part: usize, whole: usize) -> f64 {
    if whole == 0 {
        0.0
    } else {
        (part as f64 / whole as f64 * 1e4).round() / 1e4
    }
}

impl NoveltyReport {
    /// The report for a person.
    pub fn to_text(&self, tables: &RuntimeTables) -> String {
        let (k, u) = (&self.known, &self.novel);
        let pct = |x: f64| format!("{:.1}%", x * 100.0);
        let mut out = format!(
            "unmodelled states: model {} (threshold {:.4}, chosen for {} false alarms; conf {})\n\
             known states:  {} images, {} with no detection; {} flagged unmodelled ({} false alarms), {} right, {} taken for another state\n\
             novel states:  {} images, {} with no detection; {} flagged unmodelled ({}), {} taken for a known state\n",
            self.model,
            self.threshold,
            pct(self.target_false_alarm),
            self.conf,
            k.images,
            k.no_detection,
            k.flagged,
            pct(k.false_alarm_rate),
            k.right,
            k.wrong,
            u.images,
            u.no_detection,
            u.flagged,
            pct(u.flagged_rate),
            u.mistaken,
        );
        let mut taken: Vec<(&String, &usize)> = u.mistaken_for.iter().collect();
        taken.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
        for (state, n) in taken {
            let name = tables
                .classes
                .iter()
                .find(|c| &c.state == state)
                .map_or("", |c| c.name.as_str());
            out.push_str(&format!("  taken for {state} {name}: {n}\n"));
        }
        out
    }
}
