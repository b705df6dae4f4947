//! `asmc run`: frames through detector and tracker, one JSON line per
//! frame on stdout.
//!
//! Exit codes: 0 all frames processed; 1 the model does not fit the tables
//! or inference failed; 2 usage or I/O (tables, frames, model file, a
//! missing ONNX Runtime).

use super::detector_args::{parse_fps, DetectorArgs};
use super::exit_codes::{EXIT_FAILED, EXIT_OK, EXIT_USAGE};
use asmc::runtime::backend::BackendError;
use asmc::runtime::run::{run, RunError, RunOptions};
use std::path::PathBuf;

/// `asmc run --tables T --model M FRAMES…`
#[derive(Debug, Clone, clap::Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub detector: DetectorArgs,
    /// Image frames: their frame rate, for `t_ms` in the events (default
    /// 30). A video: take this many frames per second of it (default:
    /// every frame; `t_ms` is then the video's own time).
    #[arg(long, value_parser = parse_fps)]
    pub fps: Option<f64>,
    /// Image files (PNG/JPEG) in the order given, folders of frames (taken
    /// in name order), or one video: a file (`clip.mp4`), a camera
    /// (`/dev/video0`) or a stream (`rtsp://…`), decoded by `ffmpeg`.
    #[arg(required = true, value_name = "FRAMES")]
    pub frames: Vec<PathBuf>,
}

impl RunArgs {
    fn options(&self) -> RunOptions {
        RunOptions {
            tables: self.detector.tables_path(),
            model: self.detector.model.clone(),
            frames: self.frames.clone(),
            backend: self.detector.backend,
            post: self.detector.post(),
            window: self.detector.window,
            min_agreement: self.detector.min_agreement,
            fps: self.fps,
            strict: self.detector.strict,
        }
    }
}

/// The exit code of a failed run.
fn exit_code(e: &RunError) -> u8 {
    match e {
        RunError::Backend(
            BackendError::Mismatch { .. }
            | BackendError::OtherBuild { .. }
            | BackendError::Inference(_),
        )
        | RunError::Pipeline { .. } => EXIT_FAILED,
        _ => EXIT_USAGE,
    }
}

pub fn run_command(args: RunArgs) -> u8 {
    let stdout = std::io::stdout();
    let mut lock = stdout.lock();
    let mut warn = |note: &str| eprintln!("warning: {note}");
    match run(&args.options(), &mut lock, &mut warn) {
        Ok(_) => EXIT_OK,
        // The reader went away (`asmc run … | head`): not a failure.
        Err(RunError::Output(e)) if e.kind() == std::io::ErrorKind::BrokenPipe => EXIT_OK,
        Err(e) => {
            eprintln!("error: {e}");
            exit_code(&e)
        }
    }
}
