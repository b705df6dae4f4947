//! `asmc lsp`: the language server, for editors to start.

use super::exit_codes::{EXIT_OK, EXIT_USAGE};
use clap::Args;

#[derive(Args)]
pub struct LspArgs {
    /// Accepted for editors' clients that pass it; stdio is the only
    /// transport
    #[arg(long)]
    stdio: bool,
}

pub fn run(_args: LspArgs) -> u8 {
    match asmc::lsp::run_stdio() {
        Ok(()) => EXIT_OK,
        Err(e) => {
            eprintln!("error: asmc lsp: {e}");
            EXIT_USAGE
        }
    }
}
