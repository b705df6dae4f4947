//! `asmc check`.

use super::exit_codes::{EXIT_FAILED, EXIT_OK, EXIT_USAGE};
use super::{compile, files};
use asmc::diagnostics::{
    github_annotations, human_report, json_report, sarif_report, short_report, Severity,
};
use asmc::project;
use clap::{Args, ValueEnum};
use std::io::IsTerminal;
use std::path::PathBuf;

#[derive(Args)]
pub struct CheckArgs {
    /// Files, directories or glob patterns (e.g. `examples/*/*.asm`), or
    /// `-` for the text on standard input (an editor's unsaved buffer)
    #[arg(required = true)]
    files: Vec<String>,
    /// With `-`: the path the text is checked as, for its diagnostics and
    /// its relative imports and meshes (default `<stdin>.asm` in the
    /// current folder)
    #[arg(long, value_name = "PATH")]
    stdin_filename: Option<PathBuf>,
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
    /// One line each, `file:line:col: severity[code]: message` (editors'
    /// problem matchers)
    Short,
    /// A SARIF 2.1.0 log, for code-scanning upload
    Sarif,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum DenyLevel {
    Warnings,
}

pub fn run(args: CheckArgs) -> u8 {
    let loaded = files::is_stdin(&args.files).and_then(|stdin| {
        if stdin {
            let path = args
                .stdin_filename
                .clone()
                .unwrap_or_else(|| PathBuf::from("<stdin>.asm"));
            let bytes =
                files::read_stdin().map_err(|e| format!("cannot read standard input: {e}"))?;
            let loaded = project::load_bytes(&path, bytes, &args.sources.options());
            Ok((vec![path], loaded))
        } else {
            let paths = files::expand(&args.files)?;
            project::load_files(&paths, &args.sources.options())
                .map(|l| (paths, l))
                .map_err(|(path, e)| format!("cannot read `{}`: {e}", path.display()))
        }
    });
    let (paths, loaded) = match loaded {
        Ok(l) => l,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_USAGE;
        }
    };
    let sorted = loaded.sorted();
    let sources = &loaded.sources;
    let out = match args.format {
        OutputFormat::Human => human_report(&sorted, sources, std::io::stdout().is_terminal()),
        OutputFormat::Json => json_report(&sorted, sources),
        OutputFormat::Github => github_annotations(&sorted, sources),
        OutputFormat::Short => short_report(&sorted, sources),
        OutputFormat::Sarif => sarif_report(&sorted, sources),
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
