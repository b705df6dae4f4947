//! `asmc preview`.

use super::compile;
use super::exit_codes::{EXIT_OK, EXIT_USAGE};
use asmc::project::write_preview;
use clap::Args;
use std::path::PathBuf;

#[derive(Args)]
pub struct PreviewArgs {
    /// The assembly (.asm)
    file: PathBuf,
    /// Output directory for index.html and thumbs/
    #[arg(short, long, value_name = "DIR", default_value = "preview")]
    out: PathBuf,
    /// Refuse assemblies with more states than this
    #[arg(long, default_value_t = 10_000)]
    max_states: usize,
    #[command(flatten)]
    sources: compile::SourceArgs,
}

pub fn run(args: PreviewArgs) -> u8 {
    let (assembly, g) = match compile::built(&args.file, args.max_states, args.sources) {
        Ok(b) => b,
        Err(code) => return code,
    };
    let model = &assembly.model;
    match write_preview(model, &g, &args.out) {
        Ok(index) => {
            eprintln!(
                "preview of {}: {} states -> {}",
                model.name,
                g.graph.node_count(),
                index.display()
            );
            EXIT_OK
        }
        Err(e) => {
            eprintln!("error: {e}");
            EXIT_USAGE
        }
    }
}
