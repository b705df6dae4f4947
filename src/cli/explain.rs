//! `asmc explain CODE`.

use super::exit_codes::{EXIT_OK, EXIT_USAGE};
use asmc::diagnostics::{codes, suggest};
use clap::Args;

#[derive(Args)]
pub struct ExplainArgs {
    /// A code like `asm::unknown-part` (the `asm::` may be left out);
    /// `--list` shows them all
    #[arg(required_unless_present = "list")]
    code: Option<String>,
    /// List every code
    #[arg(long)]
    list: bool,
}

pub fn run(args: ExplainArgs) -> u8 {
    if args.list {
        for (code, text) in codes::ALL {
            println!("{:<28} {}", code.to_string(), codes::summary(text));
        }
        return EXIT_OK;
    }
    let name = args.code.unwrap_or_default();
    match codes::lookup(&name) {
        Some((_, text)) => {
            print!("{text}");
            EXIT_OK
        }
        None => {
            let bare = name.strip_prefix("asm::").unwrap_or(&name);
            let hint = suggest(bare, codes::ALL.iter().map(|(c, _)| c.0))
                .map(|h| format!(" ({h})"))
                .unwrap_or_default();
            eprintln!("error: there is no diagnostic code `{name}`{hint}; `asmc explain --list` shows them all");
            EXIT_USAGE
        }
    }
}
