//! `asmc fmt`.

use super::exit_codes::{EXIT_FAILED, EXIT_OK, EXIT_USAGE};
use super::files;
use asmc::atomic::write_atomic;
use asmc::diagnostics::{human_report, Diagnostics};
use asmc::fmt::format_source;
use asmc::source::Sources;
use asmc::syntax::parse_file;
use clap::Args;
use std::io::IsTerminal;

#[derive(Args)]
pub struct FmtArgs {
    /// Files, directories or glob patterns
    #[arg(required = true)]
    files: Vec<String>,
    /// Change nothing; list the files that are not formatted and exit 1
    #[arg(long)]
    check: bool,
}

pub fn run(args: FmtArgs) -> u8 {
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
        let text = match std::fs::read(path) {
            Ok(bytes) => match String::from_utf8(bytes) {
                Ok(t) => t,
                Err(_) => {
                    eprintln!(
                        "error: `{}` is not UTF-8 text; `asmc check` shows where",
                        path.display()
                    );
                    status = EXIT_FAILED;
                    continue;
                }
            },
            Err(e) => {
                eprintln!("error: cannot read `{}`: {e}", path.display());
                return EXIT_USAGE;
            }
        };
        let id = sources.add(path.display().to_string(), path, text.clone());
        if let Err(d) = parse_file(id, &text) {
            let mut diags = Diagnostics::default();
            diags.push(d);
            print!(
                "{}",
                human_report(&diags.items, &sources, std::io::stdout().is_terminal())
            );
            eprintln!(
                "error: `{}` left unformatted: it does not parse",
                path.display()
            );
            status = EXIT_FAILED;
            continue;
        }
        let formatted = match format_source(&text) {
            Ok(f) => f,
            Err(e) => {
                eprintln!("error: `{}` left unformatted: {e}", path.display());
                status = EXIT_FAILED;
                continue;
            }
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
