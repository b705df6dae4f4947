//! `asmc run`: frames from files through detector and tracker, one JSON
//! line per frame (FORMATS.md, "`asmc run` events").
//!
//! Exit codes: 0 all frames processed; 1 the model does not fit the tables
//! or inference failed; 2 usage or I/O (tables, frames, model file, a
//! missing ONNX Runtime).

use super::backend::{Backend, BackendError, BackendKind, Detector};
use super::cli_args::RunArgs;
use super::decode::PostprocessConfig;
use super::frames::{expand_frames, load_frame, FrameError};
use super::pipeline::{FramePipeline, PipelineError};
use super::tables::{RuntimeTables, TablesError};
use super::tracker::Tracker;
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;

/// Everything `run` needs, independent of clap.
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

impl From<&RunArgs> for RunOptions {
    fn from(a: &RunArgs) -> Self {
        RunOptions {
            tables: a.detector.tables.clone(),
            model: a.detector.model.clone(),
            frames: a.frames.clone(),
            backend: a.detector.backend,
            post: PostprocessConfig {
                conf_threshold: a.detector.conf,
                iou_threshold: a.detector.iou,
                ..PostprocessConfig::default()
            },
            window: a.detector.window,
            min_agreement: a.detector.min_agreement,
            fps: a.fps,
        }
    }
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

impl RunError {
    /// The process exit code for this failure.
    pub fn exit_code(&self) -> u8 {
        match self {
            RunError::Backend(BackendError::Mismatch { .. } | BackendError::Inference(_))
            | RunError::Pipeline { .. } => 1,
            _ => 2,
        }
    }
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

/// `asmc run`: prints events to stdout, errors to stderr; returns the exit
/// code.
pub fn run_command(args: &RunArgs) -> u8 {
    let opts = RunOptions::from(args);
    let stdout = std::io::stdout();
    let mut lock = stdout.lock();
    match run(&opts, &mut lock) {
        Ok(_) => 0,
        Err(RunError::Output(e)) if e.kind() == std::io::ErrorKind::BrokenPipe => 0,
        Err(e) => {
            eprintln!("error: {e}");
            e.exit_code()
        }
    }
}
