//! Frames from files through detector and tracker, one JSON line per frame
//! (`docs/formats.md`, "Events").

use super::backend::{Backend, BackendError, BackendKind, Detector};
use super::decode::PostprocessConfig;
use super::frames::{expand_frames, load_frame, FrameError};
use super::pipeline::{FramePipeline, PipelineError};
use super::tables::{RuntimeTables, TablesError};
use super::tracker::Tracker;
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;

/// Everything [`run`] needs, independent of any command line.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// `runtime.json`.
    pub tables: PathBuf,
    /// The ONNX model.
    pub model: PathBuf,
    /// Frame files or folders.
    pub frames: Vec<PathBuf>,
    /// The backend to initialise for this process.
    pub backend: BackendKind,
    /// Confidence and IoU thresholds.
    pub post: PostprocessConfig,
    /// Vote window override.
    pub window: Option<usize>,
    /// Vote agreement override.
    pub min_agreement: Option<f64>,
    /// Frame rate for `t_ms`.
    pub fps: f64,
}

/// What a finished run did.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// Frames processed.
    pub frames: u64,
    /// Events emitted.
    pub events: u64,
    /// The confirmed state at the end.
    pub confirmed: String,
}

/// Why a run stopped.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Tables unreadable or invalid.
    #[error(transparent)]
    Tables(#[from] TablesError),
    /// A frame could not be read.
    #[error("frame {path}: {source}")]
    Frame { path: PathBuf, source: FrameError },
    /// Frame arguments that name nothing usable.
    #[error(transparent)]
    Frames(FrameError),
    /// Backend setup or model loading failed.
    #[error(transparent)]
    Backend(#[from] BackendError),
    /// A frame failed in the detector.
    #[error("frame {path}: {source}")]
    Pipeline {
        path: PathBuf,
        source: PipelineError,
    },
    /// Writing the events failed.
    #[error("cannot write events: {0}")]
    Output(std::io::Error),
}

/// Initialises the backend, loads tables and model, and processes the
/// frames, writing one JSON line per frame to `out`.
pub fn run(opts: &RunOptions, out: &mut dyn Write) -> Result<RunSummary, RunError> {
    let tables = Arc::new(RuntimeTables::load(&opts.tables)?);
    let frames = expand_frames(&opts.frames).map_err(RunError::Frames)?;
    let backend = Backend::init(opts.backend)?;
    let mut detector = Detector::load(backend, &opts.model, &tables)?;
    run_frames(tables, &mut detector, &frames, opts, out)
}

/// Processes `frames` with an already loaded detector.
pub fn run_frames(
    tables: Arc<RuntimeTables>,
    detector: &mut Detector,
    frames: &[PathBuf],
    opts: &RunOptions,
    out: &mut dyn Write,
) -> Result<RunSummary, RunError> {
    let mut tracker = Tracker::new(tables.clone(), opts.window, opts.min_agreement);
    let mut pipeline = FramePipeline::new(tables.num_classes(), opts.post);
    let mut events = 0;
    // A second thread reads and decodes the next frame while the model runs
    // on this one: decoding a 1280x720 JPEG costs about a twentieth of a
    // YOLOv8n inference on one thread, and overlapping it takes it out of
    // the time per frame. One frame waits at most, so memory stays bounded.
    let (ready, decoded) = std::sync::mpsc::sync_channel(1);
    std::thread::scope(|scope| {
        scope.spawn(move || {
            for path in frames {
                // A closed channel means the main loop stopped early.
                if ready.send(load_frame(path)).is_err() {
                    break;
                }
            }
        });
        for (i, (path, image)) in frames.iter().zip(decoded).enumerate() {
            let image = image.map_err(|source| RunError::Frame {
                path: path.clone(),
                source,
            })?;
            let prev = tracker.prev_state_one_hot();
            let dets =
                pipeline
                    .detect(detector, &image, &prev)
                    .map_err(|source| RunError::Pipeline {
                        path: path.clone(),
                        source,
                    })?;
            let t_ms = (i as f64 * 1000.0 / opts.fps * 10.0).round() / 10.0;
            let record = tracker.step(dets.first().map(|d| (d.class, d.conf)), t_ms);
            if record.event.is_some() {
                events += 1;
            }
            writeln!(out, "{}", record.to_json_line()).map_err(RunError::Output)?;
            out.flush().map_err(RunError::Output)?;
        }
        Ok::<(), RunError>(())
    })?;
    Ok(RunSummary {
        frames: frames.len() as u64,
        events,
        confirmed: tables.classes[tracker.confirmed()].state.clone(),
    })
}
