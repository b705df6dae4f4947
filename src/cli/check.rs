//! `asmc check`.

use super::exit_codes::{EXIT_FAILED, EXIT_OK, EXIT_USAGE};
use super::{compile, files};
use asmc::diagnostics::{github_annotations, human_report, json_report, Severity};
use asmc::project;
use clap::{Args, ValueEnum};
use std::io::IsTerminal;

#[derive(Args)]
pub struct CheckArgs {
    /// Files, directories or glob patterns (e.g. `examples/*/*.asm`)
    #[arg(required = true)]
    files: Vec<String>,
    /// How to print diagnostics
    #[arg(long, value_enum, default_value_t = OutputFormat::Human)]
    format: OutputFormat,
    /// Treat warnings as errors (`--deny warnings`)
    #[arg(long, value_name = "LEVEL")]
    deny: Option<DenyLevel>,
    #[command(flatten)]
    sources: compile::SourceArgs,
}

#[derive(Clone, Copy, ValueEnum, PartialEq)]
pub enum OutputFormat {
    /// Reports with the source and labels
    Human,
    /// One JSON object with a `diagnostics` array
    Json,
    /// GitHub Actions annotations (`::error file=…`)
    Github,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum DenyLevel {
    Warnings,
}

pub fn run(args: CheckArgs) -> u8 {
    let paths = match files::expand(&args.files) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_USAGE;
        }
    };
    let loaded = match project::load_files(&paths, &args.sources.options()) {
        Ok(l) => l,
        Err((path, e)) => {
            eprintln!("error: cannot read `{}`: {e}", path.display());
            return EXIT_USAGE;
        }
    };
    let sorted = loaded.sorted();
    let sources = &loaded.sources;
    let out = match args.format {
        OutputFormat::Human => human_report(&sorted, sources, std::io::stdout().is_terminal()),
        OutputFormat::Json => json_report(&sorted, sources),
        OutputFormat::Github => github_annotations(&sorted, sources),
    };
    print!("{out}");
    let errors = sorted
        .iter()
        .filter(|d| d.severity == Severity::Error)
        .count();
    let warnings = sorted.len() - errors;
    if args.format == OutputFormat::Human {
        let files = if paths.len() == 1 {
            "file".to_string()
        } else {
            "files".to_string()
        };
        eprintln!(
            "checked {} {files}: {errors} error{}, {warnings} warning{}",
            paths.len(),
            if errors == 1 { "" } else { "s" },
            if warnings == 1 { "" } else { "s" },
        );
    }
    if errors > 0 || (warnings > 0 && args.deny.is_some()) {
        EXIT_FAILED
    } else {
        EXIT_OK
    }
}
