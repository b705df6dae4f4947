//! `asmc fmt`.

use super::exit_codes::{EXIT_FAILED, EXIT_OK, EXIT_USAGE};
use super::files;
use asmc::atomic::write_atomic;
use asmc::diagnostics::{human_report, Diagnostics};
use asmc::fmt::format_source;
use asmc::source::Sources;
use asmc::syntax::parse_file;
use clap::Args;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct FmtArgs {
    /// Files, directories or glob patterns, or `-` to format standard input
    /// to standard output (format-on-save in an editor)
    #[arg(required = true)]
    files: Vec<String>,
    /// Change nothing; list the files that are not formatted and exit 1
    #[arg(long)]
    check: bool,
    /// With `-`: the path the text is reported as
    #[arg(long, value_name = "PATH")]
    stdin_filename: Option<PathBuf>,
}

pub fn run(args: FmtArgs) -> u8 {
    match files::is_stdin(&args.files) {
        Ok(true) => return stdin(&args),
        Ok(false) => {}
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_USAGE;
        }
    }
    let paths = match files::expand(&args.files) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_USAGE;
        }
    };
    let mut sources = Sources::new();
    let mut status = EXIT_OK;
    for path in &paths {
        let bytes = match asmc::input::read_capped(path, asmc::resolve::MAX_SOURCE_BYTES) {
            Ok(b) => b,
            Err(e) => {
                eprintln!("error: cannot read `{}`: {e}", path.display());
                return EXIT_USAGE;
            }
        };
        let Some((text, formatted)) = formatted(path, bytes, &mut sources) else {
            status = EXIT_FAILED;
            continue;
        };
        if formatted == text {
            continue;
        }
        if args.check {
            println!("would reformat {}", path.display());
            status = EXIT_FAILED;
        } else if let Err(e) = write_atomic(path, formatted.as_bytes()) {
            eprintln!("error: cannot write `{}`: {e}", path.display());
            return EXIT_USAGE;
        } else {
            println!("formatted {}", path.display());
        }
    }
    status
}

/// `asmc fmt -`: the formatted text on stdout (the input unchanged when it
/// does not parse, so an editor never loses its buffer), or with --check
/// only whether it would change.
fn stdin(args: &FmtArgs) -> u8 {
    let path = args
        .stdin_filename
        .clone()
        .unwrap_or_else(|| PathBuf::from("<stdin>"));
    let bytes = match files::read_stdin() {
        Ok(b) => b,
        Err(e) => {
            eprintln!("error: cannot read standard input: {e}");
            return EXIT_USAGE;
        }
    };
    let mut sources = Sources::new();
    let Some((text, formatted)) = formatted(&path, bytes, &mut sources) else {
        return EXIT_FAILED;
    };
    if args.check {
        if formatted == text {
            return EXIT_OK;
        }
        println!("would reformat {}", path.display());
        return EXIT_FAILED;
    }
    let mut out = std::io::stdout().lock();
    match out
        .write_all(formatted.as_bytes())
        .and_then(|()| out.flush())
    {
        Ok(()) => EXIT_OK,
        Err(e) => {
            eprintln!("error: cannot write the formatted text: {e}");
            EXIT_USAGE
        }
    }
}

/// The text and its canonical form; `None`, with the reason printed, when
/// it is not UTF-8 or does not parse.
fn formatted(path: &Path, bytes: Vec<u8>, sources: &mut Sources) -> Option<(String, String)> {
    let Ok(text) = String::from_utf8(bytes) else {
        eprintln!(
            "error: `{}` is not UTF-8 text; `asmc check` shows where",
            path.display()
        );
        return None;
    };
    let id = sources.add(path.display().to_string(), path, text.clone());
    if let Err(d) = parse_file(id, &text) {
        let mut diags = Diagnostics::default();
        diags.push(d);
        // On stderr: with `-`, stdout is the formatted text.
        eprint!(
            "{}",
            human_report(&diags.items, sources, std::io::stderr().is_terminal())
        );
        eprintln!(
            "error: `{}` left unformatted: it does not parse",
            path.display()
        );
        return None;
    }
    match format_source(&text) {
        Ok(f) => Some((text, f)),
        Err(e) => {
            eprintln!("error: `{}` left unformatted: {e}", path.display());
            None
        }
    }
}
