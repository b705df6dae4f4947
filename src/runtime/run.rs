//! Frames from files through detector and tracker, one JSON line per frame
//! (`docs/formats.md`, "Events").

use super::backend::{Backend, BackendError, BackendKind, Detector};
use super::decode::PostprocessConfig;
use super::events::FrameRecord;
use super::frames::{expand_frames, load_frame, FrameError};
use super::pipeline::{FramePipeline, PipelineError};
use super::tables::{RuntimeTables, TablesError};
use super::tracker::Tracker;
use super::video::{is_video_source, Video, VideoError};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Everything [`run`] needs, independent of any command line.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// `runtime.json`.
    pub tables: PathBuf,
    /// The ONNX model.
    pub model: PathBuf,
    /// Frame files or folders, or one video source (a file, a camera
    /// device, a stream URL).
    pub frames: Vec<PathBuf>,
    /// The backend to initialise for this process.
    pub backend: BackendKind,
    /// Confidence and IoU thresholds.
    pub post: PostprocessConfig,
    /// Vote window override.
    pub window: Option<usize>,
    /// Vote agreement override.
    pub min_agreement: Option<f64>,
    /// Image frames: their frame rate, for `t_ms` (default 30). A video:
    /// the rate to subsample it to (default: every frame).
    pub fps: Option<f64>,
    /// Refuse a model of another build than the tables, or one that
    /// cannot be checked ([`provenance`](super::provenance)).
    pub strict: bool,
}

/// The frame rate image frames are taken at when none is given.
pub const DEFAULT_FPS: f64 = 30.0;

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
    /// The video could not be decoded (further).
    #[error(transparent)]
    Video(#[from] VideoError),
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

/// Image frames, or one video.
enum Input {
    Frames(Vec<PathBuf>),
    Video(PathBuf),
}

fn input(args: &[PathBuf]) -> Result<Input, RunError> {
    match args {
        [one] if is_video_source(one) => Ok(Input::Video(one.clone())),
        many => match many.iter().find(|a| is_video_source(a)) {
            Some(video) => Err(RunError::Frames(FrameError::NoFrames(format!(
                "`{}` is a video: give either image frames or one video",
                video.display()
            )))),
            None => expand_frames(many)
                .map(Input::Frames)
                .map_err(RunError::Frames),
        },
    }
}

/// Initialises the backend, loads tables and model, and processes the
/// frames, writing one JSON line per frame to `out`; `warn` gets one-line
/// warnings about the setup before the first frame.
pub fn run(
    opts: &RunOptions,
    out: &mut dyn Write,
    warn: &mut dyn FnMut(&str),
) -> Result<RunSummary, RunError> {
    let tables = Arc::new(RuntimeTables::load(&opts.tables)?);
    let input = input(&opts.frames)?;
    let backend = Backend::init(opts.backend)?;
    let mut detector = Detector::load(backend, &opts.model, &tables)?;
    if let Some(note) = detector.provenance_note(&tables, opts.strict)? {
        warn(&note);
    }
    if let Some(note) = detector.input_size_note(&tables) {
        warn(&note);
    }
    if let Some(note) = detector.novelty_note() {
        warn(note);
    }
    match input {
        Input::Frames(frames) => {
            track_frames(tables, &mut detector, &frames, opts, &mut json_lines(out))
        }
        Input::Video(source) => run_video(tables, &mut detector, &source, opts, out),
    }
}

/// The tracker and its pipeline over one run, frame by frame.
struct Steps<'a> {
    tables: Arc<RuntimeTables>,
    tracker: Tracker,
    pipeline: FramePipeline,
    events: u64,
    frames: u64,
    sink: &'a mut dyn FnMut(&FrameRecord) -> std::io::Result<()>,
}

impl<'a> Steps<'a> {
    fn new(
        tables: Arc<RuntimeTables>,
        opts: &RunOptions,
        sink: &'a mut dyn FnMut(&FrameRecord) -> std::io::Result<()>,
    ) -> Self {
        Steps {
            tracker: Tracker::new(tables.clone(), opts.window, opts.min_agreement),
            pipeline: FramePipeline::new(tables.num_classes(), opts.post),
            tables,
            events: 0,
            frames: 0,
            sink,
        }
    }

    /// One frame through detector and tracker, and its event line out.
    fn step(
        &mut self,
        detector: &mut Detector,
        image: &image::RgbImage,
        t_ms: f64,
        name: impl FnOnce() -> PathBuf,
    ) -> Result<(), RunError> {
        let prev = self.tracker.prev_state_one_hot();
        let dets = self
            .pipeline
            .detect(detector, image, &prev)
            .map_err(|source| RunError::Pipeline {
                path: name(),
                source,
            })?;
        let first = dets.first();
        let novelty = first.and_then(|d| detector.judge(d.class));
        let record = self
            .tracker
            .step_judged(first.map(|d| (d.class, d.conf)), novelty, t_ms);
        if record.event.is_some() {
            self.events += 1;
        }
        self.frames += 1;
        (self.sink)(&record).map_err(RunError::Output)
    }

    fn summary(&self) -> RunSummary {
        RunSummary {
            frames: self.frames,
            events: self.events,
            confirmed: self.tables.classes[self.tracker.confirmed()].state.clone(),
        }
    }
}

/// Each record as its JSON line into `out`, flushed: a reader sees every
/// frame as it is processed.
fn json_lines(out: &mut dyn Write) -> impl FnMut(&FrameRecord) -> std::io::Result<()> + '_ {
    move |record| {
        writeln!(out, "{}", record.to_json_line())?;
        out.flush()
    }
}

/// Processes `frames` with an already loaded detector, handing each
/// frame's record to `sink` (`asmc eval --sequences` scores them).
pub fn track_frames(
    tables: Arc<RuntimeTables>,
    detector: &mut Detector,
    frames: &[PathBuf],
    opts: &RunOptions,
    sink: &mut dyn FnMut(&FrameRecord) -> std::io::Result<()>,
) -> Result<RunSummary, RunError> {
    let fps = opts.fps.unwrap_or(DEFAULT_FPS);
    let mut steps = Steps::new(tables, opts, sink);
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
            let t_ms = (i as f64 * 1000.0 / fps * 10.0).round() / 10.0;
            steps.step(detector, &image, t_ms, || path.clone())?;
        }
        Ok::<(), RunError>(())
    })?;
    Ok(steps.summary())
}

/// Processes the frames of a video, a camera or a stream, decoded by
/// ffmpeg (which decodes ahead while the model runs); events carry the
/// media time. An error of the video comes after the events of every
/// frame decoded before it.
fn run_video(
    tables: Arc<RuntimeTables>,
    detector: &mut Detector,
    source: &Path,
    opts: &RunOptions,
    out: &mut dyn Write,
) -> Result<RunSummary, RunError> {
    let mut video = Video::open(source, opts.fps)?;
    let mut sink = json_lines(out);
    let mut steps = Steps::new(tables, opts, &mut sink);
    while let Some(frame) = video.next_frame() {
        let (image, t_ms) = frame?;
        let n = steps.frames;
        steps.step(detector, &image, t_ms, || {
            PathBuf::from(format!("{} of {}", n, source.display()))
        })?;
    }
    Ok(steps.summary())
}
