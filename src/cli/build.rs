//! `asmc build` and `asmc graph`.

use super::{compile, EXIT_OK, EXIT_USAGE};
use asmc::atomic::write_atomic;
use asmc::emit::{graph_dot, graph_json, graph_mermaid};
use asmc::graph::{BuildOptions, StateKind};
use clap::{Args, ValueEnum};
use std::path::PathBuf;

#[derive(Args)]
pub struct BuildArgs {
    /// The assembly (.asm) to compile
    file: PathBuf,
    /// Output directory (created if missing)
    #[arg(short, long, value_name = "DIR", default_value = "build")]
    out: PathBuf,
    /// Refuse assemblies with more states than this
    #[arg(long, default_value_t = 10_000)]
    max_states: usize,
}

#[derive(Args)]
pub struct GraphArgs {
    /// The assembly (.asm)
    file: PathBuf,
    /// Output format
    #[arg(long, value_enum, default_value_t = GraphFormat::Dot)]
    format: GraphFormat,
    /// Refuse assemblies with more states than this
    #[arg(long, default_value_t = 10_000)]
    max_states: usize,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum GraphFormat {
    /// Graphviz DOT
    Dot,
    /// A Mermaid flowchart
    Mermaid,
    /// graph.json
    Json,
}

pub fn build(args: BuildArgs) -> u8 {
    let model = match compile::model(&args.file) {
        Ok(m) => m,
        Err(code) => return code,
    };
    let g = match compile::graph(
        &model,
        &BuildOptions {
            max_states: args.max_states,
        },
    ) {
        Ok(g) => g,
        Err(code) => return code,
    };
    if let Err(e) = std::fs::create_dir_all(&args.out) {
        eprintln!("error: cannot create `{}`: {e}", args.out.display());
        return EXIT_USAGE;
    }
    let artifacts = [
        ("graph.json", graph_json::emit(&model, &g)),
        ("graph.dot", graph_dot::emit(&g)),
    ];
    for (name, text) in &artifacts {
        let path = args.out.join(name);
        if let Err(e) = write_atomic(&path, text.as_bytes()) {
            eprintln!("error: cannot write `{}`: {e}", path.display());
            return EXIT_USAGE;
        }
    }
    let errors = g.states().filter(|s| s.kind == StateKind::Error).count();
    eprintln!(
        "built {}: {} correct states, {errors} error states, {} candidates dropped -> {}",
        model.name,
        g.correct_count(),
        g.dropped.len(),
        args.out.display()
    );
    EXIT_OK
}

pub fn graph(args: GraphArgs) -> u8 {
    let model = match compile::model(&args.file) {
        Ok(m) => m,
        Err(code) => return code,
    };
    let g = match compile::graph(
        &model,
        &BuildOptions {
            max_states: args.max_states,
        },
    ) {
        Ok(g) => g,
        Err(code) => return code,
    };
    let text = match args.format {
        GraphFormat::Dot => graph_dot::emit(&g),
        GraphFormat::Mermaid => graph_mermaid::emit(&g),
        GraphFormat::Json => graph_json::emit(&model, &g),
    };
    print!("{text}");
    EXIT_OK
}
