use std::path::PathBuf;

/// Everything that can go wrong while rendering a preview or writing its
/// report. Messages say what to fix.
#[derive(Debug, thiserror::Error)]
pub enum PreviewError {
    #[error("invalid view: {message}")]
    InvalidView { message: String },

    #[error("cannot write `{}`: {source}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    #[error("cannot encode `{}` as PNG: {message}", path.display())]
    Encode { path: PathBuf, message: String },

    #[error("the preview graph has two states with id `{id}`; state ids must be unique")]
    DuplicateState { id: String },

    #[error(
        "edge {index} of the preview graph goes {end} `{id}`, which is not a state of the graph"
    )]
    UnknownState {
        index: usize,
        end: &'static str,
        id: String,
    },

    #[error("{images} thumbnails for {states} states; give one image per state, in state order")]
    ImageCount { images: usize, states: usize },

    #[error("states `{first}` and `{second}` both use thumbnail `{path}`; each state needs its own file")]
    SharedThumbnail {
        first: String,
        second: String,
        path: String,
    },

    #[error("thumbnail `{path}` of state `{id}` must be a relative path inside the report folder")]
    BadThumbnail { id: String, path: String },
}
