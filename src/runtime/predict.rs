//! Running the detector over a labelled image set for `asmc eval --model`:
//! the method's protocol (confidence 0.001, NMS IoU 0.45 by default), each
//! image's predictions written as a YOLO text file beside the others.
//! A state-aware model gets the previous image's labelled state (by file
//! name order) as its previous state, as StateYOLO is evaluated.

use super::backend::{Backend, BackendKind, Detector};
use super::decode::PostprocessConfig;
use super::frames::{expand_frames, load_frame};
use super::pipeline::FramePipeline;
use super::tables::RuntimeTables;
use std::fmt::Write as _;
use std::path::Path;

pub struct PredictOptions<'a> {
    pub backend: BackendKind,
    pub model: &'a Path,
    pub tables: &'a RuntimeTables,
    pub images: &'a Path,
    pub labels: &'a Path,
    pub post: PostprocessConfig,
    pub out: &'a Path,
}

/// Writes `out/STEM.txt` (`cls cx cy w h conf`) for every image; returns
/// how many. `progress` gets (done, total).
pub fn predict(
    opts: &PredictOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<usize, String> {
    let backend = Backend::init(opts.backend).map_err(|e| e.to_string())?;
    let mut detector =
        Detector::load(backend, opts.model, opts.tables).map_err(|e| e.to_string())?;
    let nc = opts.tables.classes.len();
    let mut pipeline = FramePipeline::new(nc, opts.post);
    let images = expand_frames(&[opts.images.to_path_buf()]).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(opts.out)
        .map_err(|e| format!("cannot create {}: {e}", opts.out.display()))?;
    let mut prev = vec![0.0f32; if detector.is_state_aware() { nc } else { 0 }];
    let mut prev_class = opts.tables.start;
    for (n, path) in images.iter().enumerate() {
        let frame = load_frame(path).map_err(|e| e.to_string())?;
        if detector.is_state_aware() {
            prev.iter_mut().for_each(|v| *v = 0.0);
            prev[prev_class.min(nc - 1)] = 1.0;
        }
        let dets = pipeline
            .detect(&mut detector, &frame, &prev)
            .map_err(|e| e.to_string())?;
        let (w, h) = (f64::from(frame.width()), f64::from(frame.height()));
        let mut text = String::new();
        for d in &dets {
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
        let stem = stem_of(path);
        let path = opts.out.join(format!("{stem}.txt"));
        crate::atomic::write_atomic(&path, text.as_bytes())
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        if let Some(c) = labelled_state(&opts.labels.join(format!("{stem}.txt"))) {
            prev_class = c;
        }
        progress(n + 1, images.len());
    }
    Ok(images.len())
}

fn stem_of(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// The class of the first label line of an image, if it has one.
fn labelled_state(label: &Path) -> Option<usize> {
    let text = std::fs::read_to_string(label).ok()?;
    text.lines()
        .find_map(|l| l.split_whitespace().next()?.parse().ok())
}
