//! Writing a build directory: every artifact staged beside the target and
//! swapped in whole with the manifest (see [`StagedDir`]).

use super::load::Assembly;
use crate::atomic::{StagedDir, Writeback};
use crate::emit::jobs::{self, Shard};
use crate::emit::sequences::{self, SequenceOptions};
use crate::emit::{dataset_yaml, graph_dot, graph_json, manifest, meshes, runtime_json, textures};
use crate::graph::ExtendedGraph;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Where and what to write.
#[derive(Debug, Clone)]
pub struct BuildRequest<'a> {
    /// The build directory (created if missing).
    pub out: &'a Path,
    /// The `.asm` file built; backgrounds are found beside it.
    pub source: &'a Path,
    /// Render jobs per state.
    pub samples: u64,
    /// Which render jobs to write.
    pub shard: Shard,
    /// Whether to draw a picture of every state into `pictures/` for the
    /// runtime's client.
    pub pictures: bool,
    /// Synthetic sequences to write into `render/sequences.jsonl`, if any.
    pub sequences: Option<SequenceOptions>,
}

/// What a build wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct BuiltDir {
    /// Render jobs written.
    pub jobs: usize,
    /// Where files that appeared in the directory during the build and
    /// clash with its outputs were kept, if any did.
    pub kept: Option<PathBuf>,
    /// The build's id, as its manifest gives it.
    pub build_id: String,
    /// Sequences and their frames written, with `--sequences`.
    pub sequences: Option<(usize, u64)>,
}

/// Writes every artifact of `graph` into `request.out`.
pub fn write_build(
    assembly: &Assembly,
    graph: &ExtendedGraph,
    request: &BuildRequest<'_>,
) -> std::io::Result<BuiltDir> {
    let model = &assembly.model;
    let mut dir = StagedDir::create(request.out, manifest::OWNED)?;
    if let Some(inside) = assembly
        .inputs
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
        graph_json::write(model, graph, w)
    })?;
    let mut input_entries = Vec::new();
    for path in &assembly.inputs {
        let bytes = match crate::resolve::builtin_source(path) {
            Some(text) => text.as_bytes().to_vec(),
            None => std::fs::read(path)?,
        };
        input_entries.push(manifest::Entry::of(path.display().to_string(), &bytes));
    }
    let shard = request.shard;
    let options = manifest::Options {
        samples: request.samples,
        shard: (shard != Shard::ALL).then(|| format!("{}/{}", shard.index, shard.count)),
        pictures: request.pictures,
        sequences: request.sequences,
    };
    // Known before the outputs, so that they carry it: the render jobs
    // (the renderer stamps the dataset with it), runtime.json and
    // dataset.yaml (docs/formats.md#provenance).
    let build_id = manifest::build_id(&model.name, &options, &input_entries);
    let mut files: Vec<(String, Vec<u8>)> = vec![
        ("graph.dot".into(), graph_dot::emit(graph).into_bytes()),
        (
            "runtime.json".into(),
            runtime_json::emit(model, graph, request.pictures, &build_id).into_bytes(),
        ),
        (
            "dataset.yaml".into(),
            dataset_yaml::emit(graph, &build_id).into_bytes(),
        ),
    ];
    files.extend(meshes::emit(model, graph));
    files.extend(textures::Textures::of(model).emit()?);
    if request.pictures {
        files.extend(pictures(assembly, graph)?);
    }
    for (name, bytes) in &files {
        dir.write(name, bytes)?;
        outputs.push(manifest::Entry::of(name.clone(), bytes));
    }
    let background = model.render.backgrounds.as_ref().map(|b| {
        let bg = request.source.parent().unwrap_or(Path::new("")).join(b);
        relative_to(&bg, dir.target())
    });
    let jobs = stream(&mut dir, "render/jobs.jsonl", &mut outputs, |w| {
        jobs::write(
            model,
            graph,
            request.samples,
            background,
            &build_id,
            request.shard,
            w,
        )
    })?;
    let sequences = match request.sequences {
        Some(options) => {
            let planned =
                sequences::plan(&sequences::Walkable::of(graph), options, model.render.seed);
            Some(stream(
                &mut dir,
                "render/sequences.jsonl",
                &mut outputs,
                |w| sequences::write(graph, &planned, &build_id, w),
            )?)
        }
        None => None,
    };
    let text = manifest::emit(&model.name, &options, &mut input_entries, &mut outputs);
    dir.write(manifest::NAME, text.as_bytes())?;
    let kept = dir.commit()?.kept;
    Ok(BuiltDir {
        jobs,
        kept,
        build_id,
        sequences,
    })
}

/// A PNG of every state, drawn as `asmc preview` draws its thumbnails.
fn pictures(assembly: &Assembly, graph: &ExtendedGraph) -> std::io::Result<Vec<(String, Vec<u8>)>> {
    // Encoded as they are drawn: 256x256 RGB is 196 KB a state, its PNG a
    // few KB (7,912 states of 800 parts held 1.5 GB of pixels).
    let pngs = crate::emit::preview::thumbnails(&assembly.model, graph, |img| {
        crate::preview::encode_png(&img)
    })
    .map_err(|e| std::io::Error::other(format!("cannot draw the state pictures: {e}")))?;
    graph
        .states()
        .zip(pngs)
        .map(|(s, png)| {
            Ok((
                runtime_json::picture_path(&s.id),
                png.map_err(std::io::Error::other)?,
            ))
        })
        .collect()
}

/// Streams the artifact `name` into the staged directory through `write`,
/// hashing it on the way into its manifest entry, and syncs it.
fn stream<T>(
    dir: &mut StagedDir,
    name: &str,
    outputs: &mut Vec<manifest::Entry>,
    write: impl FnOnce(&mut BufWriter<manifest::Hashing<Writeback>>) -> std::io::Result<T>,
) -> std::io::Result<T> {
    let file = Writeback::new(dir.create_file(name)?);
    let mut file = BufWriter::new(manifest::Hashing::new(file));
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
