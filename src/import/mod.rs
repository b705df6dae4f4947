//! `asmc import`: annotated real images from other datasets, turned into
//! the real-data layout (docs/formats.md#real-images) with the build's
//! classes, so that `asmc-train --real` and `asmc eval --real` read them.
//! [`industreal`] reads the IndustReal recordings; [`real_layout`] writes
//! the layout.

pub mod industreal;
pub mod real_layout;

use std::path::PathBuf;

/// Why an import stopped. Skipped frames are not errors: they are counted
/// in the import's summary.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// A file or folder could not be read or written.
    #[error("`{}`: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A file of the source dataset is not what its layout says.
    #[error("`{}`: {message}", path.display())]
    Malformed { path: PathBuf, message: String },
    /// A JSON file of the source dataset does not parse: where and why.
    #[error("{}:{line}:{column}: {message}", path.display())]
    Syntax {
        path: PathBuf,
        line: usize,
        column: usize,
        message: String,
    },
    /// The build cannot take the dataset's classes.
    #[error("{0}")]
    Build(String),
}

impl ImportError {
    /// Usage and I/O failures are exit 2 in the CLI, bad data exit 1.
    pub fn is_io(&self) -> bool {
        matches!(self, ImportError::Io { .. })
    }
}
