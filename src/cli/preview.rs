//! `asmc preview`.

use super::{compile, EXIT_OK, EXIT_USAGE};
use asmc::emit::preview;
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
    let (model, _, g) = match compile::built(&args.file, args.max_states, args.sources) {
        Ok(b) => b,
        Err(code) => return code,
    };
    let written = preview::scene(&model, &g)
        .and_then(|(graph, images)| asmc::preview::write_preview(&args.out, &graph, &images));
    match written {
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
