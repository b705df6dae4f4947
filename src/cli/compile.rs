//! Shared by the commands that compile one assembly: check it, print its
//! diagnostics, build the extended graph with a progress bar.

use super::{EXIT_FAILED, EXIT_USAGE};
use asmc::diagnostics::{render_human, Diagnostics};
use asmc::generate::{self, BuildOptions};
use asmc::graph::ExtendedGraph;
use asmc::model::Model;
use asmc::resolve::{self, Checked, LoadOptions};
use asmc::source::Sources;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// How the commands that read sources find the files those name.
#[derive(Args, Clone, Copy)]
pub struct SourceArgs {
    /// Let `use`, `mesh` and `backgrounds` paths lead out of the project
    /// directory (the root file's folder, or the nearest folder above it
    /// with an `asmc.project` file)
    #[arg(long)]
    allow_outside: bool,
}

impl SourceArgs {
    pub fn options(self) -> LoadOptions {
        LoadOptions {
            allow_outside: self.allow_outside,
        }
    }
}

/// The model of an `.asm` file and every file it was made from (sources,
/// packs, meshes), or the exit code to stop with. Diagnostics (warnings
/// too) go to stderr.
pub fn model_and_inputs(path: &Path, src: SourceArgs) -> Result<(Model, Vec<PathBuf>), u8> {
    let mut sources = Sources::new();
    let mut diags = Diagnostics::default();
    let checked = match resolve::load_with(path, &src.options(), &mut sources, &mut diags) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: cannot read `{}`: {e}", path.display());
            return Err(EXIT_USAGE);
        }
    };
    let sorted = diags.sorted(&sources);
    if !sorted.is_empty() {
        eprint!(
            "{}",
            render_human(&sorted, &sources, std::io::stderr().is_terminal())
        );
    }
    match checked {
        Some(Checked::Assembly(model)) => {
            let mut inputs: Vec<PathBuf> = sources.files().map(|f| f.path.clone()).collect();
            inputs.extend(model.parts.iter().filter_map(|p| match &p.geometry {
                asmc::model::Geometry::Mesh { path, .. } => Some(path.clone()),
                _ => None,
            }));
            Ok((*model, inputs))
        }
        Some(Checked::Pack { .. }) => {
            eprintln!(
                "error: `{}` is a rule pack; give an .asm file with an assembly",
                path.display()
            );
            Err(EXIT_USAGE)
        }
        None => {
            eprintln!(
                "error: `{}` has errors; nothing was built (`asmc check` lists them)",
                path.display()
            );
            Err(EXIT_FAILED)
        }
    }
}

/// The model of `path`, the files it was made from, and its extended graph.
pub fn built(
    path: &Path,
    max_states: usize,
    src: SourceArgs,
) -> Result<(Model, Vec<PathBuf>, ExtendedGraph), u8> {
    let (model, inputs) = model_and_inputs(path, src)?;
    let g = graph(&model, &BuildOptions { max_states })?;
    Ok((model, inputs, g))
}

/// The extended graph, with a progress bar on a terminal.
pub fn graph(model: &Model, options: &BuildOptions) -> Result<ExtendedGraph, u8> {
    let bar = if std::io::stderr().is_terminal() {
        let bar = ProgressBar::new(0);
        bar.set_style(
            ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} steps")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar.set_message(format!("generating error states of {}", model.name));
        bar
    } else {
        ProgressBar::hidden()
    };
    let result = generate::build(model, options, &mut |done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    });
    bar.finish_and_clear();
    result.map_err(|e| {
        eprintln!("error: {e}");
        EXIT_FAILED
    })
}
