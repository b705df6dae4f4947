//! A rendered sequence's folder: `truth.json` and `frames/NNNNNN.png`
//! (docs/formats.md#rendered-sequences).

use crate::eval::EvalError;
use serde::Deserialize;
use std::path::{Path, PathBuf};

pub const TRUTH_FORMAT: &str = "asmc-sequence-truth/1";
const TRUTH: &str = "truth.json";
/// truth.json lists segments, not frames: a few kilobytes even for hours.
const MAX_TRUTH_BYTES: u64 = 64 << 20;

/// One state held for `frames` frames from frame `first`.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
pub struct TruthSegment {
    pub state: String,
    pub class: usize,
    pub first: u64,
    pub frames: u64,
}

/// What a sequence shows, frame by frame, and where its frames are.
#[derive(Debug, Clone, PartialEq)]
pub struct SequenceTruth {
    pub sequence: String,
    pub build_id: Option<String>,
    pub fps: f64,
    pub segments: Vec<TruthSegment>,
    pub frames: Vec<PathBuf>,
}

#[derive(Deserialize)]
struct TruthFile {
    format: String,
    #[serde(default)]
    build_id: Option<String>,
    sequence: String,
    fps: f64,
    frames: u64,
    segments: Vec<TruthSegment>,
}

impl SequenceTruth {
    /// Frames in the sequence.
    pub fn len(&self) -> u64 {
        self.frames.len() as u64
    }

    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }
}

/// The sequence folders under `dir`: `dir` itself when it holds a
/// `truth.json`, else its subfolders that do, in name order.
pub fn find_sequences(dir: &Path) -> Result<Vec<PathBuf>, EvalError> {
    if !dir.is_dir() {
        return Err(EvalError::MissingFolder {
            what: "sequences",
            path: dir.to_path_buf(),
        });
    }
    if dir.join(TRUTH).is_file() {
        return Ok(vec![dir.to_path_buf()]);
    }
    let io = |source| EvalError::Io {
        path: dir.to_path_buf(),
        source,
    };
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(io)? {
        let path = entry.map_err(io)?.path();
        if path.join(TRUTH).is_file() {
            out.push(path);
        }
    }
    out.sort();
    if out.is_empty() {
        return Err(EvalError::NoSequences {
            path: dir.to_path_buf(),
        });
    }
    Ok(out)
}

/// Reads and checks one sequence folder: the segments tile the frames
/// from 0, and `frames/` holds exactly those frames.
pub fn read_truth(dir: &Path) -> Result<SequenceTruth, EvalError> {
    let path = dir.join(TRUTH);
    let bad = |message: String| EvalError::Parse {
        path: path.clone(),
        line: 1,
        message,
    };
    let text =
        crate::input::read_text_capped(&path, MAX_TRUTH_BYTES).map_err(|e| EvalError::Io {
            path: path.clone(),
            source: e,
        })?;
    let file: TruthFile = serde_json::from_str(&text).map_err(|e| EvalError::Parse {
        path: path.clone(),
        line: e.line(),
        message: e.to_string(),
    })?;
    if file.format != TRUTH_FORMAT {
        return Err(bad(format!(
            "format `{}`, expected `{TRUTH_FORMAT}`",
            file.format
        )));
    }
    if !(file.fps.is_finite() && file.fps > 0.0) {
        return Err(bad(format!(
            "fps {} is not a positive frame rate",
            file.fps
        )));
    }
    let mut next = 0;
    for s in &file.segments {
        if s.first != next || s.frames == 0 {
            return Err(bad(format!(
                "segment of {} starts at frame {} with {} frames; segments follow each other from frame 0, \
                 each at least one frame",
                s.state, s.first, s.frames
            )));
        }
        next += s.frames;
    }
    if next != file.frames {
        return Err(bad(format!(
            "the segments cover {next} frames, `frames` says {}",
            file.frames
        )));
    }
    let frames = frame_files(&dir.join("frames"), file.frames)?;
    Ok(SequenceTruth {
        sequence: file.sequence,
        build_id: file.build_id,
        fps: file.fps,
        segments: file.segments,
        frames,
    })
}

/// `frames/000000.png` … in order; every one must be there.
fn frame_files(dir: &Path, count: u64) -> Result<Vec<PathBuf>, EvalError> {
    let frames: Vec<PathBuf> = (0..count)
        .map(|n| dir.join(format!("{n:06}.png")))
        .collect();
    if let Some(missing) = frames.iter().find(|f| !f.is_file()) {
        return Err(EvalError::MissingFrame {
            path: missing.clone(),
            frames: count,
        });
    }
    Ok(frames)
}
