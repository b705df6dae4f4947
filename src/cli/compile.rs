//! Shared by the commands that compile one assembly: load it through the
//! project layer, print its diagnostics, generate the extended graph with
//! a progress bar.

use super::exit_codes::{EXIT_FAILED, EXIT_USAGE};
use asmc::diagnostics::{human_report, Diagnostic};
use asmc::generate::BuildOptions;
use asmc::graph::ExtendedGraph;
use asmc::project::{self, Assembly, NotAnAssembly, Progress};
use asmc::resolve::LoadOptions;
use asmc::source::Sources;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::Path;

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

/// The assembly of an `.asm` file and the sources it was read from, or
/// the exit code to stop with. Diagnostics (warnings too) go to stderr.
fn assembly(path: &Path, src: SourceArgs) -> Result<(Assembly, Sources), u8> {
    let loaded = project::load(path, &src.options()).map_err(|e| {
        eprintln!("error: cannot read `{}`: {e}", path.display());
        EXIT_USAGE
    })?;
    report(&loaded.sorted(), &loaded.sources);
    let sources = loaded.sources.clone();
    loaded
        .into_assembly()
        .map(|a| (a, sources))
        .map_err(|e| match e {
            NotAnAssembly::Pack(_) => {
                eprintln!("error: {e}");
                EXIT_USAGE
            }
            NotAnAssembly::Errors(_) => {
                eprintln!("error: {e} (`asmc check` lists them)");
                EXIT_FAILED
            }
        })
}

/// The assembly of `path` and its extended graph.
pub fn built(
    path: &Path,
    max_states: usize,
    src: SourceArgs,
) -> Result<(Assembly, ExtendedGraph), u8> {
    let (assembly, sources) = assembly(path, src)?;
    let g = project::generate(
        &assembly.model,
        &BuildOptions { max_states },
        &mut Bar::on_terminal("steps"),
    )
    .map_err(|e| {
        eprintln!("error: {e}");
        EXIT_FAILED
    })?;
    report(&project::generation_warnings(&assembly.model, &g), &sources);
    Ok((assembly, g))
}

fn report(diagnostics: &[Diagnostic], sources: &Sources) {
    if !diagnostics.is_empty() {
        eprint!(
            "{}",
            human_report(diagnostics, sources, std::io::stderr().is_terminal())
        );
    }
}

/// A progress bar on stderr when it is a terminal, nothing otherwise.
pub struct Bar(ProgressBar);

impl Bar {
    /// A bar that counts in `unit`s (`steps`, `images`).
    pub fn on_terminal(unit: &str) -> Bar {
        if std::io::stderr().is_terminal() {
            let bar = ProgressBar::new(0);
            bar.set_style(
                ProgressStyle::with_template(&format!(
                    "{{msg}} [{{bar:30}}] {{pos}}/{{len}} {unit}"
                ))
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            Bar(bar)
        } else {
            Bar(ProgressBar::hidden())
        }
    }
}

impl Progress for Bar {
    fn begin(&mut self, what: &str) {
        self.0.set_message(what.to_string());
    }

    fn advance(&mut self, done: usize, total: usize) {
        self.0.set_length(total as u64);
        self.0.set_position(done as u64);
    }

    fn end(&mut self) {
        self.0.finish_and_clear();
    }
}
