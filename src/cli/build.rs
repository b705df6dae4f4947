//! `asmc build` and `asmc graph`.

use super::{compile, EXIT_OK, EXIT_USAGE};
use asmc::atomic::{StagedDir, Writeback};
use asmc::emit::jobs::{self, Shard};
use asmc::emit::{
    dataset_yaml, graph_dot, graph_json, graph_mermaid, manifest, meshes, runtime_json,
};
use asmc::graph::{ExtendedGraph, StateKind};
use asmc::model::Model;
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
    let (model, inputs, g) = match compile::built(&args.file, args.max_states, args.sources) {
        Ok(b) => b,
        Err(code) => return code,
    };
    if args.check_visibility {
        match asmc::emit::visibility::hidden_newest(&model, &g) {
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
    let shard = args.shard.unwrap_or(Shard::ALL);
    let samples = args.samples.unwrap_or(model.render.samples_per_state);
    match write_all(&args.out, &args.file, &model, &g, &inputs, samples, shard) {
        Ok(jobs) => {
            let errors = g.states().filter(|s| s.kind == StateKind::Error).count();
            eprintln!(
                "built {}: {} correct states, {errors} error states, {} candidates dropped, {jobs} render jobs -> {}",
                model.name,
                g.correct_count(),
                g.dropped.len(),
                args.out.display()
            );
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

/// Every artifact, staged beside `out` and swapped in whole with the
/// manifest (see [`StagedDir`]). Returns the number of render jobs written.
fn write_all(
    out: &Path,
    asm: &Path,
    model: &Model,
    g: &ExtendedGraph,
    inputs: &[PathBuf],
    samples: u64,
    shard: Shard,
) -> std::io::Result<usize> {
    let mut dir = StagedDir::create(out, manifest::OWNED)?;
    if let Some(inside) = inputs
        .iter()
        .find(|p| std::fs::canonicalize(p).is_ok_and(|p| p.starts_with(dir.target())))
    {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!(
                "the input `{}` lies in the output directory, which a build replaces",
                inside.display()
            ),
        ));
    }
    let mut outputs = Vec::new();
    // The largest artifact, streamed: it grows with states times parts.
    stream(&mut dir, "graph.json", &mut outputs, |w| {
        graph_json::write(model, g, w)
    })?;
    let mut files: Vec<(String, Vec<u8>)> = vec![
        ("graph.dot".into(), graph_dot::emit(g).into_bytes()),
        (
            "runtime.json".into(),
            runtime_json::emit(model, g).into_bytes(),
        ),
        ("dataset.yaml".into(), dataset_yaml::emit(g).into_bytes()),
    ];
    files.extend(meshes::emit(model, g));
    for (name, bytes) in &files {
        dir.write(name, bytes)?;
        outputs.push(manifest::Entry::of(name.clone(), bytes));
    }
    let background = model.render.backgrounds.as_ref().map(|b| {
        let bg = asm.parent().unwrap_or(Path::new("")).join(b);
        relative_to(&bg, dir.target())
    });
    let count = stream(&mut dir, "render/jobs.jsonl", &mut outputs, |w| {
        jobs::write(model, g, samples, background, shard, w)
    })?;
    let mut input_entries = Vec::new();
    for path in inputs {
        // The standard pack is compiled in; hash the text the build used.
        let bytes = std::fs::read(path).or_else(|e| match path.to_str() {
            Some(p) if p.starts_with("<std>") => Ok(asmc::resolve::STD_RULES.as_bytes().to_vec()),
            _ => Err(e),
        })?;
        input_entries.push(manifest::Entry::of(path.display().to_string(), &bytes));
    }
    let options = manifest::Options {
        samples,
        shard: (shard != Shard::ALL).then(|| format!("{}/{}", shard.index, shard.count)),
    };
    let text = manifest::emit(&model.name, &options, &mut input_entries, &mut outputs);
    dir.write(manifest::NAME, text.as_bytes())?;
    if let Some(kept) = dir.commit()?.kept {
        eprintln!(
            "warning: files that appeared in `{}` during the build clash with its outputs; they are kept in `{}`",
            out.display(),
            kept.display()
        );
    }
    Ok(count)
}

/// Streams the artifact `name` into the staged directory through `write`,
/// hashing it on the way into its manifest entry, and syncs it.
fn stream<T>(
    dir: &mut StagedDir,
    name: &str,
    outputs: &mut Vec<manifest::Entry>,
    write: impl FnOnce(&mut std::io::BufWriter<manifest::Hashing<Writeback>>) -> std::io::Result<T>,
) -> std::io::Result<T> {
    let file = Writeback::new(dir.create_file(name)?);
    let mut file = std::io::BufWriter::new(manifest::Hashing::new(file));
    let result = write(&mut file)?;
    let file = file.into_inner().map_err(|e| e.into_error())?;
    outputs.push(file.entry(name.into()));
    file.inner.sync_all()?;
    Ok(result)
}

/// `target` as seen from `base` (`../../examples/drawer/backgrounds`), so
/// that the jobs stay valid wherever the checkout lies.
fn relative_to(target: &Path, base: &Path) -> String {
    let (Ok(t), Ok(b)) = (std::fs::canonicalize(target), std::fs::canonicalize(base)) else {
        return target.display().to_string();
    };
    let common = t
        .components()
        .zip(b.components())
        .take_while(|(x, y)| x == y)
        .count();
    let mut rel = PathBuf::new();
    for _ in b.components().skip(common) {
        rel.push("..");
    }
    for c in t.components().skip(common) {
        rel.push(c);
    }
    let mut s = rel.display().to_string();
    if !s.ends_with('/') {
        s.push('/');
    }
    s
}

pub fn graph(args: GraphArgs) -> u8 {
    let (model, _, g) = match compile::built(&args.file, args.max_states, args.sources) {
        Ok(b) => b,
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
