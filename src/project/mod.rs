//! The pipeline as one library: load a file with its imports and resolve
//! it, generate the extended graph, write a build directory, write a
//! preview. The command line, the pack tests, the benchmarks, the fuzz
//! targets and the tests all go through here, so none of them repeats the
//! steps. Nothing here prints: long work reports through [`Progress`].

mod build_dir;
pub mod dataset_stamp;
mod load;
mod progress;
mod step_warnings;

pub use build_dir::{write_build, BuildRequest, BuiltDir};
pub use load::{
    load, load_bytes, load_files, load_overlaid, load_text, Assembly, Loaded, NotAnAssembly,
};
pub use progress::{Progress, Silent};
pub use step_warnings::generation_warnings;

use crate::generate::{BuildError, BuildOptions};
use crate::graph::ExtendedGraph;
use crate::model::Model;
use crate::preview::PreviewError;
use std::path::{Path, PathBuf};

/// The extended graph of `model`, reporting its progress in steps.
pub fn generate(
    model: &Model,
    options: &BuildOptions,
    progress: &mut dyn Progress,
) -> Result<ExtendedGraph, BuildError> {
    progress.begin(&format!("generating error states of {}", model.name));
    let result = crate::generate::build(model, options, &mut |done, total| {
        progress.advance(done, total)
    });
    progress.end();
    result
}

/// `asmc preview`: a thumbnail of every state and `index.html` in `out`;
/// returns the page's path.
pub fn write_preview(
    model: &Model,
    graph: &ExtendedGraph,
    out: &Path,
) -> Result<PathBuf, PreviewError> {
    let (cards, images) = crate::emit::preview::scene(model, graph)?;
    crate::preview::write_preview(out, &cards, &images)
}
