//! `asmc export coco`: a rendered dataset (and predictions) as COCO JSON.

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
