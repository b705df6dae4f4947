//! `asmc export coco`: a rendered dataset (and predictions) as COCO JSON;
//! `asmc export gltf`: states as glTF 2.0 binary files.

use super::exit_codes::{EXIT_FAILED, EXIT_OK, EXIT_USAGE};
use asmc::eval::{read_folders, EvalError};
use asmc::export::coco;
use asmc::runtime::tables::{RuntimeTables, TablesError};
use clap::{Args, Subcommand};
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct ExportArgs {
    #[command(subcommand)]
    format: ExportFormat,
}

#[derive(Subcommand)]
enum ExportFormat {
    /// COCO detection JSON of one split of a dataset: `images` with their
    /// sizes, `annotations` in pixels, `categories` = the build's states
    /// (id = class index + 1, name = state id); with `--predictions`, also
    /// a COCO results file of them, for pycocotools' COCOeval and the tools
    /// that read COCO
    Coco(CocoArgs),
    /// States as glTF 2.0 binary files (`.glb`, y-up, metres): every placed
    /// part a node with its pose, meshes shared, the newest part marked
    /// `newest` (`wrong` in an error state) by material, and an error's
    /// correct pose as a translucent `ghost` node; one file per state, or
    /// one with a scene per state (`--single`)
    Gltf(GltfArgs),
}

#[derive(Args)]
struct GltfArgs {
    /// The assembly (.asm)
    file: PathBuf,
    /// Output folder: STATE.glb per state, or ASSEMBLY.glb with `--single`
    #[arg(short, long, value_name = "DIR")]
    out: PathBuf,
    /// One file with a scene per state (the start state the default scene)
    #[arg(long)]
    single: bool,
    /// Only these states (ids, comma-separated: `S0,E3`)
    #[arg(long, value_name = "ID,...", value_delimiter = ',')]
    state: Vec<String>,
    /// Refuse assemblies with more states than this
    #[arg(long, default_value_t = 10_000)]
    max_states: usize,
    #[command(flatten)]
    sources: super::compile::SourceArgs,
}

#[derive(Args)]
struct CocoArgs {
    /// The dataset folder asmc-render wrote (`images/SPLIT`, `labels/SPLIT`)
    #[arg(long, value_name = "DIR")]
    dataset: PathBuf,
    /// The split to export
    #[arg(long, default_value = "test", value_parser = ["train", "val", "test"])]
    split: String,
    /// The build's runtime.json, whose states are the categories (default:
    /// `runtime.json` beside the dataset folder, as `asmc build` lays it out)
    #[arg(long, value_name = "FILE")]
    tables: Option<PathBuf>,
    /// Where to write the annotations; `file_name`s are relative to the
    /// dataset folder
    #[arg(short, long, value_name = "FILE")]
    out: PathBuf,
    /// YOLO prediction files `cls cx cy w h conf` (`asmc eval --model
    /// --predictions DIR` writes them), to export as results too
    #[arg(long, value_name = "DIR", requires = "results")]
    predictions: Option<PathBuf>,
    /// Where to write the results of `--predictions`
    #[arg(long, value_name = "FILE", requires = "predictions")]
    results: Option<PathBuf>,
}

pub fn run(args: ExportArgs) -> u8 {
    match args.format {
        ExportFormat::Coco(a) => export_coco(&a),
        ExportFormat::Gltf(a) => export_gltf(a),
    }
}

fn export_coco(a: &CocoArgs) -> u8 {
    let tables_path = a.tables.clone().unwrap_or_else(|| {
        a.dataset
            .parent()
            .unwrap_or(Path::new("."))
            .join("runtime.json")
    });
    let tables = match RuntimeTables::load(&tables_path) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: {e}");
            if a.tables.is_none() {
                eprintln!("help: name the build's tables with --tables BUILD/runtime.json");
            }
            return match e {
                TablesError::Io { .. } => EXIT_USAGE,
                _ => EXIT_FAILED,
            };
        }
    };
    let labels = a.dataset.join("labels").join(&a.split);
    let images = a.dataset.join("images").join(&a.split);
    let exported = read_folders(
        &labels,
        a.predictions.as_deref(),
        Some(tables.num_classes()),
    )
    .and_then(|dataset| {
        let files = coco::image_files(&images, &format!("images/{}/", a.split))?;
        let description = format!("asmc: {} split of the {} dataset", a.split, tables.assembly);
        coco::export(
            &dataset,
            &files,
            &tables,
            &labels,
            description,
            a.results.is_some(),
        )
        .map(|texts| (texts, files.len(), dataset))
    });
    let ((annotations, results), images_n, dataset) = match exported {
        Ok(e) => e,
        Err(e) => {
            eprintln!("error: {e}");
            return match e {
                EvalError::MissingFolder { .. } | EvalError::Io { .. } => EXIT_USAGE,
                _ => EXIT_FAILED,
            };
        }
    };
    let mut writes = vec![(a.out.as_path(), annotations)];
    if let (Some(path), Some(text)) = (a.results.as_deref(), results) {
        writes.push((path, text));
    }
    for (path, text) in writes {
        if let Err(e) = asmc::atomic::write_atomic(path, text.as_bytes()) {
            eprintln!("error: cannot write `{}`: {e}", path.display());
            return EXIT_USAGE;
        }
    }
    let boxes: usize = dataset.images.iter().map(|i| i.labels.len()).sum();
    let dets: usize = dataset.images.iter().map(|i| i.predictions.len()).sum();
    eprintln!(
        "exported {images_n} images, {boxes} boxes, {} categories -> {}{}",
        tables.num_classes(),
        a.out.display(),
        a.results
            .as_ref()
            .map(|r| format!("; {dets} detections -> {}", r.display()))
            .unwrap_or_default()
    );
    EXIT_OK
}

fn export_gltf(a: GltfArgs) -> u8 {
    let (assembly, g) = match super::compile::built(&a.file, a.max_states, a.sources) {
        Ok(b) => b,
        Err(code) => return code,
    };
    let model = &assembly.model;
    let mut states = Vec::new();
    for id in &a.state {
        match g.states().find(|s| &s.id == id) {
            Some(s) => states.push(s.index),
            None => {
                let ids: Vec<&str> = g.states().map(|s| s.id.as_str()).collect();
                eprintln!(
                    "error: {} has no state {id}{}",
                    model.name,
                    asmc::diagnostics::suggest(id, ids.iter().copied())
                        .map(|s| format!("; {s}"))
                        .unwrap_or_default()
                );
                return EXIT_USAGE;
            }
        }
    }
    if states.is_empty() {
        states = (0..g.graph.node_count()).collect();
    }
    let files: Vec<(String, Vec<usize>)> = if a.single {
        vec![(format!("{}.glb", model.name), states)]
    } else {
        states
            .iter()
            .map(|&s| (format!("{}.glb", g.state(s).id), vec![s]))
            .collect()
    };
    if let Err(e) = std::fs::create_dir_all(&a.out) {
        eprintln!("error: cannot make `{}`: {e}", a.out.display());
        return EXIT_USAGE;
    }
    let mut bytes = 0;
    for (name, of) in &files {
        let glb = match asmc::emit::gltf::glb(model, &g, of) {
            Ok(b) => b,
            Err(e) => {
                eprintln!("error: {name}: {e}");
                return EXIT_FAILED;
            }
        };
        let path = a.out.join(name);
        if let Err(e) = asmc::atomic::write_atomic(&path, &glb) {
            eprintln!("error: cannot write `{}`: {e}", path.display());
            return EXIT_USAGE;
        }
        bytes += glb.len();
    }
    eprintln!(
        "exported {} state(s) into {} file(s), {bytes} bytes -> {}",
        files.iter().map(|f| f.1.len()).sum::<usize>(),
        files.len(),
        a.out.display()
    );
    EXIT_OK
}
