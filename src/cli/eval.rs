//! `asmc eval`: mAP50 and mAP50-95 of predictions against labels.

use super::{EXIT_FAILED, EXIT_OK, EXIT_USAGE};
use asmc::eval::{evaluate, Convention, EvalError};
use asmc::runtime::tables::RuntimeTables;
use clap::{Args, ValueEnum};
use std::path::PathBuf;

#[derive(Args)]
pub struct EvalArgs {
    /// YOLO label files `cls cx cy w h`, one STEM.txt per image
    #[arg(long, value_name = "DIR")]
    labels: PathBuf,
    /// YOLO prediction files `cls cx cy w h conf`, matched by stem
    #[arg(long, value_name = "DIR")]
    predictions: PathBuf,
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
    let names: Option<Vec<String>> = match &args.tables {
        None => None,
        Some(path) => match std::fs::read_to_string(path) {
            Ok(text) => match serde_json::from_str::<RuntimeTables>(&text) {
                Ok(t) => Some(t.classes.into_iter().map(|c| c.name).collect()),
                Err(e) => {
                    eprintln!("error: `{}` is not a runtime.json: {e}", path.display());
                    return EXIT_FAILED;
                }
            },
            Err(e) => {
                eprintln!("error: cannot read `{}`: {e}", path.display());
                return EXIT_USAGE;
            }
        },
    };
    let convention = match args.convention {
        ConventionArg::Coco => Convention::Coco,
        ConventionArg::Yolo => Convention::Yolo,
    };
    match evaluate(
        &args.labels,
        &args.predictions,
        convention,
        names.as_deref(),
    ) {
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
