//! `asmc eval`: mAP50 and mAP50-95 of predictions against labels.

use super::compile;
use super::exit_codes::{EXIT_FAILED, EXIT_OK, EXIT_USAGE};
use asmc::eval::{evaluate, Convention, EvalError};
use asmc::project::Progress;
use asmc::runtime::decode::PostprocessConfig;
use asmc::runtime::predict::{predict, PredictOptions};
use asmc::runtime::tables::{RuntimeTables, TablesError};
use clap::{Args, ValueEnum};
use std::path::PathBuf;

#[derive(Args)]
pub struct EvalArgs {
    /// YOLO label files `cls cx cy w h`, one STEM.txt per image
    #[arg(long, value_name = "DIR")]
    labels: PathBuf,
    /// YOLO prediction files `cls cx cy w h conf`, matched by stem; with
    /// `--model`, where the model's predictions are written (default: a
    /// temporary folder)
    #[arg(long, value_name = "DIR", required_unless_present = "model")]
    predictions: Option<PathBuf>,
    /// Run this ONNX detector over `--images` first (needs `--tables`)
    #[arg(long, value_name = "M", requires_all = ["images", "tables"])]
    model: Option<PathBuf>,
    /// The labelled images (PNG/JPEG, same stems as the labels)
    #[arg(long, value_name = "DIR")]
    images: Option<PathBuf>,
    /// Inference backend for `--model`: tract or onnxruntime
    #[arg(long, default_value = "tract")]
    backend: asmc::runtime::backend::BackendKind,
    /// Confidence threshold for `--model` (the method's protocol: 0.001)
    #[arg(long, default_value_t = 0.001)]
    conf: f32,
    /// NMS IoU threshold for `--model`
    #[arg(long, default_value_t = 0.45)]
    iou: f32,
    /// Which convention to compute: pycocotools' (coco) or the YOLO
    /// validators' ap_per_class (yolo)
    #[arg(long, value_enum, default_value_t = ConventionArg::Coco)]
    convention: ConventionArg,
    /// Output: a table like the paper's, or JSON
    #[arg(long, value_enum, default_value_t = EvalFormat::Human)]
    format: EvalFormat,
    /// runtime.json of the build: class names, and class indices are checked
    #[arg(long, value_name = "FILE")]
    tables: Option<PathBuf>,
}

#[derive(Clone, Copy, ValueEnum)]
enum ConventionArg {
    /// pycocotools: 101 recall points, maxDets 100
    Coco,
    /// ultralytics / YOLOv9 ap_per_class
    Yolo,
}

#[derive(Clone, Copy, ValueEnum)]
enum EvalFormat {
    Human,
    Json,
}

pub fn run(args: EvalArgs) -> u8 {
    // The runtime's own loader: the version check and the validation that
    // `asmc run` and `serve` rely on apply here too.
    let tables: Option<RuntimeTables> = match args.tables.as_deref().map(RuntimeTables::load) {
        None => None,
        Some(Ok(t)) => Some(t),
        Some(Err(e)) => {
            eprintln!("error: {e}");
            return match e {
                TablesError::Io { .. } => EXIT_USAGE,
                _ => EXIT_FAILED,
            };
        }
    };
    let names: Option<Vec<String>> = tables
        .as_ref()
        .map(|t| t.classes.iter().map(|c| c.name.clone()).collect());
    let scratch = tempfile_dir();
    let predictions = match (&args.model, &args.predictions) {
        (Some(model), out) => {
            let out = out.clone().unwrap_or_else(|| scratch.clone());
            let opts = PredictOptions {
                backend: args.backend,
                model,
                tables: tables
                    .as_ref()
                    .expect("clap requires --tables with --model"),
                images: args
                    .images
                    .as_deref()
                    .expect("clap requires --images with --model"),
                labels: &args.labels,
                post: PostprocessConfig {
                    conf_threshold: args.conf,
                    iou_threshold: args.iou,
                    ..PostprocessConfig::default()
                },
                out: &out,
            };
            let mut bar = compile::Bar::on_terminal("images");
            bar.begin("running the detector");
            let done = predict(&opts, &mut |n, total| bar.advance(n, total));
            bar.end();
            if let Err(e) = done {
                eprintln!("error: {e}");
                return EXIT_FAILED;
            }
            out
        }
        (None, Some(p)) => p.clone(),
        (None, None) => unreachable!("clap requires --predictions without --model"),
    };
    let result = evaluate_with(&args, &predictions, names.as_deref());
    let _ = std::fs::remove_dir_all(&scratch);
    result
}

fn evaluate_with(args: &EvalArgs, predictions: &std::path::Path, names: Option<&[String]>) -> u8 {
    let convention = match args.convention {
        ConventionArg::Coco => Convention::Coco,
        ConventionArg::Yolo => Convention::Yolo,
    };
    match evaluate(&args.labels, predictions, convention, names) {
        Ok(report) => {
            match args.format {
                EvalFormat::Human => print!("{}", report.to_table()),
                EvalFormat::Json => println!("{}", report.to_json()),
            }
            EXIT_OK
        }
        Err(e) => {
            eprintln!("error: {e}");
            match e {
                EvalError::MissingFolder { .. } | EvalError::Io { .. } => EXIT_USAGE,
                _ => EXIT_FAILED,
            }
        }
    }
}

/// A fresh folder for predictions nobody asked to keep.
fn tempfile_dir() -> PathBuf {
    std::env::temp_dir().join(format!("asmc-eval-{}", std::process::id()))
}
