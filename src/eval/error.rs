use std::path::PathBuf;

/// Everything that can stop an evaluation. Errors about a file carry its
/// path and the 1-based line number so that a user can go straight there.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error("{what} folder `{}` does not exist or is not a folder", path.display())]
    MissingFolder { what: &'static str, path: PathBuf },

    #[error(
        "frame `{}` is missing: the sequence's truth.json has {frames} frames (render the sequence again)",
        path.display()
    )]
    MissingFrame { path: PathBuf, frames: u64 },

    #[error(
        "no rendered sequence in `{}`: no truth.json in it or in a folder of it \
         (asmc-render --sequences BUILD/render/sequences.jsonl --out DIR renders them)",
        path.display()
    )]
    NoSequences { path: PathBuf },

    #[error("cannot read `{}`: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    #[error("{}:{line}: {message}", path.display())]
    Parse {
        path: PathBuf,
        line: usize,
        message: String,
    },

    #[error(
        "{}:{line}: class index {class} is out of range: the dataset has {num_classes} classes (0..={})",
        path.display(),
        num_classes.saturating_sub(1)
    )]
    ClassOutOfRange {
        path: PathBuf,
        line: usize,
        class: usize,
        num_classes: usize,
    },

    #[error(
        "{}:{line}: {field} = {value} is outside 0..1 (YOLO boxes are normalised by the image size)",
        path.display()
    )]
    OutOfUnitRange {
        path: PathBuf,
        line: usize,
        field: &'static str,
        value: f64,
    },

    #[error("cannot write `{}`: {source}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    #[error("`{}`: {message}", path.display())]
    Plot { path: PathBuf, message: String },

    /// A file of a real-image folder that does not fit its layout as a
    /// whole (no line is at fault).
    #[error("{}: {message}", path.display())]
    Layout { path: PathBuf, message: String },

    #[error("no ground-truth boxes in the dataset: mAP is undefined")]
    NoLabels,
}
