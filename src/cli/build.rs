//! `asmc build` and `asmc graph`.

use super::compile;
use super::exit_codes::{EXIT_OK, EXIT_USAGE};
use asmc::emit::jobs::Shard;
use asmc::emit::sequences::{SequenceOptions, DEFAULT_HOLD};
use asmc::emit::{graph_dot, graph_json, graph_mermaid};
use asmc::graph::StateKind;
use asmc::project::{write_build, BuildRequest};
use asmc::runtime::tables::short_id;
use clap::{Args, ValueEnum};
use std::path::{Path, PathBuf};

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
    #[command(flatten)]
    sources: compile::SourceArgs,
    /// Render jobs per state, overriding the `render` block (e.g. a few
    /// for a quick look at the dataset)
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=asmc::resolve::MAX_SAMPLES))]
    samples: Option<u64>,
    /// Write only shard I of N of the render jobs (jobs I, I+N, I+2N, …),
    /// for a cluster task that renders one shard
    #[arg(long, value_name = "I/N", value_parser = parse_shard)]
    shard: Option<Shard>,
    /// Warn about states whose newest part the configured camera barely
    /// sees (fewer pixels than `min_visible`), drawn by the built-in renderer
    #[arg(long)]
    check_visibility: bool,
    /// Do not draw a picture of every state into `pictures/` (the web
    /// client of `asmc serve` shows them beside an error alert)
    #[arg(long)]
    no_pictures: bool,
    /// Also write N synthetic sequences into `render/sequences.jsonl`:
    /// walks from the start to an end along the correct graph, making and
    /// repairing errors on the way (every error state in some sequence;
    /// more than N walks when one cannot pass them all), for
    /// `asmc-render --sequences` and `asmc eval --sequences`
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=10_000), conflicts_with = "shard")]
    sequences: Option<u64>,
    /// Frames each state of a sequence is held for, drawn per state from
    /// MIN..MAX (at 30 fps; default 30..60: 1 to 2 seconds)
    #[arg(long, value_name = "MIN..MAX", value_parser = parse_hold, requires = "sequences")]
    hold: Option<(u32, u32)>,
}

fn parse_hold(s: &str) -> Result<(u32, u32), String> {
    let number = |t: &str| {
        t.trim()
            .parse::<u32>()
            .ok()
            .filter(|&n| (1..=100_000).contains(&n))
            .ok_or_else(|| format!("`{t}` is not a frame count from 1 to 100000"))
    };
    let (lo, hi) = match s.split_once("..") {
        Some((lo, hi)) => (number(lo)?, number(hi)?),
        None => {
            let n = number(s)?;
            (n, n)
        }
    };
    if lo > hi {
        return Err(format!("write the shorter hold first: {hi}..{lo}"));
    }
    Ok((lo, hi))
}

fn parse_shard(s: &str) -> Result<Shard, String> {
    let (i, n) = s
        .split_once('/')
        .ok_or("write the shard as I/N, e.g. 0/8")?;
    let index: usize = i
        .trim()
        .parse()
        .map_err(|_| format!("`{i}` is not a shard number"))?;
    let count: usize = n
        .trim()
        .parse()
        .map_err(|_| format!("`{n}` is not a shard count"))?;
    if count == 0 || index >= count {
        return Err(format!(
            "shard {index}/{count} does not exist: I runs from 0 to N-1"
        ));
    }
    Ok(Shard { index, count })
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
    #[command(flatten)]
    sources: compile::SourceArgs,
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
    let (assembly, g) = match compile::built(&args.file, args.max_states, args.sources) {
        Ok(b) => b,
        Err(code) => return code,
    };
    let model = &assembly.model;
    if args.check_visibility {
        match asmc::emit::visibility::hidden_newest(model, &g) {
            Ok(hidden) => {
                for h in &hidden {
                    eprintln!(
                        "warning: in state {} ({}) the newest part {} shows {} px to the camera, fewer than min_visible {} px",
                        h.state, h.name, h.part, h.pixels, h.min_visible
                    );
                }
                eprintln!(
                    "visibility: {} of {} states have a hidden newest part",
                    hidden.len(),
                    g.graph.node_count()
                );
            }
            Err(e) => {
                eprintln!("error: visibility check failed: {e}");
                return EXIT_USAGE;
            }
        }
    }
    let samples = args.samples.unwrap_or(model.render.samples_per_state);
    warn_empty_splits(samples, model.render.split);
    let request = BuildRequest {
        out: &args.out,
        source: &args.file,
        samples,
        shard: args.shard.unwrap_or(Shard::ALL),
        pictures: !args.no_pictures,
        sequences: args.sequences.map(|count| SequenceOptions {
            count: count as usize,
            hold: args.hold.unwrap_or(DEFAULT_HOLD),
        }),
    };
    match write_build(&assembly, &g, &request) {
        Ok(built) => {
            if let Some(kept) = built.kept {
                eprintln!(
                    "warning: files that appeared in `{}` during the build clash with its outputs; they are kept in `{}`",
                    args.out.display(),
                    kept.display()
                );
            }
            warn_stale_dataset(&args.out, &built.build_id);
            let errors = g.states().filter(|s| s.kind == StateKind::Error).count();
            eprintln!(
                "built {}: {} correct states, {errors} error states, {} candidates dropped, {} render jobs -> {}",
                model.name,
                g.correct_count(),
                g.dropped.len(),
                built.jobs,
                args.out.display()
            );
            if let Some((sequences, frames)) = built.sequences {
                let asked = args.sequences.unwrap_or_default() as usize;
                let more = if sequences > asked {
                    format!(
                        " ({asked} asked; {} more make the errors that lie on branches the others did not take)",
                        sequences - asked
                    )
                } else {
                    String::new()
                };
                eprintln!(
                    "sequences: {sequences} walks of {frames} frames in all{more} -> {}",
                    args.out.join("render/sequences.jsonl").display()
                );
            }
            EXIT_OK
        }
        Err(e) => {
            eprintln!(
                "error: cannot write the build to `{}`: {e}",
                args.out.display()
            );
            EXIT_USAGE
        }
    }
}

/// The build keeps `dataset/` on purpose (renders are costly), but images
/// rendered from another build's jobs label other states by the same class
/// numbers.
fn warn_stale_dataset(out: &Path, build_id: &str) {
    let dataset = out.join(asmc::emit::dataset_yaml::DATASET_DIR);
    if let Some(old) = asmc::project::dataset_stamp::build_id(&dataset) {
        if old != build_id {
            eprintln!(
                "warning: `{}` holds images rendered from another build ({}), whose class numbers may mean \
                 other states than this build's ({}); render this build into a new folder, or remove the old one \
                 (asmc-render refuses to add to it)",
                dataset.display(),
                short_id(&old),
                short_id(build_id),
            );
        }
    }
}

/// A split the `render` block gives a share, but that rounds to no image
/// of any state: training then has nothing to validate (or test) on.
fn warn_empty_splits(samples: u64, shares: [f64; 3]) {
    let split_sizes = |n| asmc::emit::jobs::split_sizes(n, shares);
    let fills = |n| (0..3).all(|i| shares[i] == 0.0 || split_sizes(n)[i] > 0);
    let sizes = split_sizes(samples);
    if fills(samples) {
        return;
    }
    // The fewest images per state that give every split with a share an
    // image; `samples N per state` allows up to a million.
    let advice = (samples + 1..=1_000_000)
        .find(|&n| fills(n))
        .map(|n| format!("; build with --samples {n} or more"))
        .unwrap_or_default();
    for (i, name) in ["train", "val", "test"].into_iter().enumerate() {
        if shares[i] > 0.0 && sizes[i] == 0 {
            eprintln!(
                "warning: the {name} split gets no images: {}% of {samples} image(s) per state rounds to 0 \
                 ({} train, {} val, {} test per state){advice}",
                (shares[i] * 1000.0).round() / 10.0,
                sizes[0],
                sizes[1],
                sizes[2],
            );
        }
    }
}

pub fn graph(args: GraphArgs) -> u8 {
    let (assembly, g) = match compile::built(&args.file, args.max_states, args.sources) {
        Ok(b) => b,
        Err(code) => return code,
    };
    let model = &assembly.model;
    let text = match args.format {
        GraphFormat::Dot => graph_dot::emit(&g),
        GraphFormat::Mermaid => graph_mermaid::emit(&g),
        GraphFormat::Json => graph_json::emit(model, &g),
    };
    print!("{text}");
    EXIT_OK
}
