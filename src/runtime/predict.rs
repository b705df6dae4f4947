//! Running the detector over a labelled image set for `asmc eval --model`:
//! the method's protocol (confidence 0.001, NMS IoU 0.45 by default), each
//! image's predictions written as a YOLO text file beside the others.
//! A state-aware model is run once per previous-state protocol
//! ([`super::prev_state`]), each run into its own folder; a model without
//! a previous-state input once.

use super::backend::{Backend, BackendKind, Detector};
use super::decode::{Detection, PostprocessConfig};
use super::frames::{expand_frames, load_frame};
use super::pipeline::FramePipeline;
use super::prev_state::{PrevStateFeeder, PrevStateProtocol};
use super::tables::RuntimeTables;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

pub struct PredictOptions<'a> {
    pub backend: BackendKind,
    pub model: &'a Path,
    pub tables: &'a RuntimeTables,
    pub images: &'a Path,
    pub labels: &'a Path,
    pub post: PostprocessConfig,
    /// The protocols to run, each with the folder its predictions go to;
    /// a model that is not state-aware runs only the first.
    pub runs: &'a [(PrevStateProtocol, PathBuf)],
    /// Refuse a model of another build than the tables, or one that
    /// cannot be checked ([`provenance`](super::provenance)).
    pub strict: bool,
}

/// What [`predict`] did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Predicted {
    /// Images run through the detector.
    pub images: usize,
    /// Whether the model takes a previous state (and so ran every protocol).
    pub state_aware: bool,
    /// One-line warnings about the model (another build than the tables').
    pub notes: Vec<String>,
}

/// Writes `out/STEM.txt` (`cls cx cy w h conf`) for every image and run.
/// `progress` gets (done, total) images.
pub fn predict(
    opts: &PredictOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Predicted, String> {
    // A `labels:` file is checked before the model loads.
    let mut feeders = opts
        .runs
        .iter()
        .map(|(protocol, _)| PrevStateFeeder::new(protocol, opts.tables))
        .collect::<Result<Vec<_>, _>>()?;
    let backend = Backend::init(opts.backend).map_err(|e| e.to_string())?;
    let mut detector =
        Detector::load(backend, opts.model, opts.tables).map_err(|e| e.to_string())?;
    let notes: Vec<String> = detector
        .provenance_note(opts.tables, opts.strict)
        .map_err(|e| e.to_string())?
        .into_iter()
        .collect();
    let state_aware = detector.is_state_aware();
    let runs = if state_aware {
        opts.runs
    } else {
        &opts.runs[..opts.runs.len().min(1)]
    };
    let nc = opts.tables.classes.len();
    let mut pipeline = FramePipeline::new(nc, opts.post);
    let images = expand_frames(&[opts.images.to_path_buf()]).map_err(|e| e.to_string())?;
    for (_, out) in runs {
        std::fs::create_dir_all(out)
            .map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    }
    let mut prev = vec![0.0f32; if state_aware { nc } else { 0 }];
    for (n, path) in images.iter().enumerate() {
        let frame = load_frame(path).map_err(|e| e.to_string())?;
        let stem = stem_of(path);
        let labelled = labelled_state(&opts.labels.join(format!("{stem}.txt")), nc)?;
        for ((_, out), feeder) in runs.iter().zip(&mut feeders) {
            if state_aware {
                prev.iter_mut().for_each(|v| *v = 0.0);
                if let Some(c) = feeder.next(&stem, labelled)? {
                    prev[c] = 1.0;
                }
            }
            let dets = pipeline
                .detect(&mut detector, &frame, &prev)
                .map_err(|e| e.to_string())?;
            let text = yolo_lines(&dets, frame.width(), frame.height());
            let path = out.join(format!("{stem}.txt"));
            crate::atomic::write_atomic(&path, text.as_bytes())
                .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        }
        progress(n + 1, images.len());
    }
    Ok(Predicted {
        images: images.len(),
        state_aware,
        notes,
    })
}

/// Detections in frame pixels as prediction lines, normalised, six decimals.
fn yolo_lines(dets: &[Detection], width: u32, height: u32) -> String {
    let (w, h) = (f64::from(width), f64::from(height));
    let mut text = String::new();
    for d in dets {
        let b = &d.bbox;
        let (x1, y1, x2, y2) = (
            f64::from(b.x1),
            f64::from(b.y1),
            f64::from(b.x2),
            f64::from(b.y2),
        );
        let _ = writeln!(
            text,
            "{} {:.6} {:.6} {:.6} {:.6} {:.6}",
            d.class,
            ((x1 + x2) / 2.0 / w).clamp(0.0, 1.0),
            ((y1 + y2) / 2.0 / h).clamp(0.0, 1.0),
            ((x2 - x1) / w).clamp(0.0, 1.0),
            ((y2 - y1) / h).clamp(0.0, 1.0),
            d.conf
        );
    }
    text
}

fn stem_of(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// The class of the first label line of an image, if it has one (an
/// image without a label file has none).
pub(super) fn labelled_state(label: &Path, nc: usize) -> Result<Option<usize>, String> {
    let Ok(text) = std::fs::read_to_string(label) else {
        return Ok(None);
    };
    // `3.0` is class 3, as the label reader takes it; a line that is no
    // label is reported by the evaluation.
    let first = text
        .lines()
        .find_map(|l| l.split_whitespace().next())
        .and_then(|v| v.parse::<f64>().ok())
        .filter(|v| *v >= 0.0 && v.fract() == 0.0 && *v < 1e15)
        .map(|v| v as usize);
    match first {
        Some(c) if c >= nc => Err(format!(
            "{}: class {c} is out of range: the tables have {nc} classes",
            label.display()
        )),
        other => Ok(other),
    }
}
