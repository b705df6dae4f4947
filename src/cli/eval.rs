//! `asmc eval`: mAP50 and mAP50-95 of predictions against labels.

use super::compile;
use super::detector_args::{parse_agreement, parse_positive};
use super::eval_sequences::{
    evaluate as evaluate_sequences, print as print_sequences, SequenceRequest,
};
use super::eval_unmodelled;
use super::exit_codes::{EXIT_FAILED, EXIT_OK, EXIT_USAGE};
use asmc::eval::{
    evaluate_plotted, Convention, Decoding, EvalError, EvalReport, ModelRun, PlotClass,
    PlotRequest, SideBySide, StateOrder, DEFAULT_PLOTS_CONF,
};
use asmc::project::Progress;
use asmc::runtime::decode::PostprocessConfig;
use asmc::runtime::novelty_check::NoveltyCheck;
use asmc::runtime::predict::{predict, PredictOptions, Predicted};
use asmc::runtime::prev_state::PrevStateProtocol;
use asmc::runtime::tables::{ClassKind, RuntimeTables, TablesError};
use clap::{Args, ValueEnum};
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct EvalArgs {
    /// YOLO label files `cls cx cy w h`, one STEM.txt per image
    #[arg(long, value_name = "DIR", required_unless_present = "sequences")]
    labels: Option<PathBuf>,
    /// YOLO prediction files `cls cx cy w h conf`, matched by stem; with
    /// `--model`, where the model's predictions are written (default: a
    /// temporary folder)
    #[arg(long, value_name = "DIR", required_unless_present_any = ["model", "sequences"])]
    predictions: Option<PathBuf>,
    /// Run this ONNX detector over `--images` first (needs `--tables`)
    #[arg(long, value_name = "M", requires = "tables")]
    model: Option<PathBuf>,
    /// The labelled images (PNG/JPEG, same stems as the labels)
    #[arg(long, value_name = "DIR")]
    images: Option<PathBuf>,
    /// Inference backend for `--model`: tract or onnxruntime
    #[arg(long, default_value = "tract")]
    backend: asmc::runtime::backend::BackendKind,
    /// Confidence threshold for `--model` (default 0.001, the method's
    /// protocol for mAP; with `--sequences` or `--unmodelled` 0.25, the
    /// runtime's)
    #[arg(long)]
    conf: Option<f32>,
    /// NMS IoU threshold for `--model`
    #[arg(long, default_value_t = 0.45)]
    iou: f32,
    /// With `--model`: keep every class scoring above `--conf` per anchor
    /// as its own box, then class-wise NMS, as the YOLOv8/v9 validators do
    /// (their numbers, the paper's table 2). Default: one class per anchor,
    /// the runtime's decoder
    #[arg(long, requires = "model")]
    multi_label: bool,
    /// With a state-aware `--model`, the previous state fed per image:
    /// `self` (its own labelled state: the middle of a step), `predecessor`
    /// (a state before it on the graph; for an error, the correct state it
    /// was made in: right after the user's action), `none` (all zeros),
    /// `labels:FILE` (`STEM STATE` per line), or `all` (self, predecessor
    /// and none side by side). Several may be given, comma-separated.
    /// A model without a previous-state input ignores it
    #[arg(
        long,
        value_name = "PROTOCOL",
        default_value = "self",
        value_delimiter = ',',
        value_parser = parse_protocols,
        requires = "model"
    )]
    prev_state: Vec<Protocols>,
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
    /// Also write figures into DIR (made if missing): confusion.{png,svg,csv},
    /// the confusion matrix of states (rows true, columns predicted, plus
    /// background: missed labels and false detections; rows normalised;
    /// with `--tables`, correct states first, then error states grouped by
    /// the state they were made in), and pr.{png,svg,csv}, the
    /// precision-recall curve of each class at IoU 0.5 and their mean. With
    /// several `--prev-state` protocols, one subfolder per protocol
    #[arg(long, value_name = "DIR")]
    plots: Option<PathBuf>,
    /// The confusion matrix counts detections of at least this confidence
    /// (matched at IoU >= 0.5), as ultralytics' ConfusionMatrix
    #[arg(long, value_name = "CONF", default_value_t = DEFAULT_PLOTS_CONF, requires = "plots")]
    plots_conf: f64,
    /// With `--model`: refuse a model trained on another build than
    /// `--tables` (a warning without it), and a model or tables that carry
    /// no build id
    #[arg(long, requires = "model")]
    strict: bool,
    /// Run the runtime (detector, vote and tracker, the confirmed state fed
    /// back as at run time) over the rendered sequences in DIR (`asmc-render
    /// --sequences`; one sequence folder, or a folder of them) and score its
    /// events against their truth: errors detected or missed, with the
    /// right state and repair, frames from an error to its event, false
    /// error events per 1,000 frames, progress and repairs. Needs `--model`
    /// and `--tables`
    #[arg(
        long,
        value_name = "DIR",
        requires_all = ["model", "tables"],
        conflicts_with_all = ["labels", "predictions", "images", "multi_label", "plots", "convention", "prev_state"]
    )]
    sequences: Option<PathBuf>,
    /// With `--sequences`: the vote windows to score, each in its own run,
    /// comma-separated (default: the tables' `vote.window`)
    #[arg(long, value_name = "N,...", value_delimiter = ',', value_parser = parse_positive, requires = "sequences")]
    window: Vec<usize>,
    /// With `--sequences`: the share of the window a state needs (default:
    /// the tables')
    #[arg(long, value_name = "SHARE", value_parser = parse_agreement, requires = "sequences")]
    min_agreement: Option<f64>,
    /// Judge single images with the model's embedding (`asmc-train
    /// --embedding`): DIR holds images of states the model was not trained
    /// on (e.g. error states of rules left out of its build), `--images`
    /// and `--labels` images of known states. Reports how many of each are
    /// flagged `unmodelled`: on known states the false alarms, on novel
    /// ones the catches, and which known states the rest were taken for.
    /// Confidence 0.25 (the runtime's), previous state all zeros
    #[arg(
        long,
        value_name = "DIR",
        requires_all = ["model", "tables", "images", "labels"],
        conflicts_with_all = ["sequences", "predictions", "multi_label", "plots", "convention", "prev_state"]
    )]
    unmodelled: Option<PathBuf>,
}

#[derive(Clone, Copy, ValueEnum)]
enum ConventionArg {
    /// pycocotools: 101 recall points, maxDets 100
    Coco,
    /// The YOLOv5/v8/v9 validators' match_predictions + ap_per_class
    /// (YOLOv9's, as the paper; ultralytics 8.4 matches greedily)
    Yolo,
}

#[derive(Clone, Copy, ValueEnum)]
enum EvalFormat {
    Human,
    Json,
}

/// One word of `--prev-state`: a protocol, or `all` for three.
#[derive(Clone)]
struct Protocols(Vec<PrevStateProtocol>);

fn parse_protocols(s: &str) -> Result<Protocols, String> {
    match s {
        "all" => Ok(Protocols(PrevStateProtocol::ALL.to_vec())),
        one => one.parse().map(|p| Protocols(vec![p])),
    }
}

/// The protocols asked for, each once, in the order first named; two
/// different `labels:` files would share a folder name and are refused.
fn protocols(words: &[Protocols]) -> Result<Vec<PrevStateProtocol>, String> {
    let mut out: Vec<PrevStateProtocol> = Vec::new();
    for p in words.iter().flat_map(|w| w.0.iter()) {
        match out.iter().find(|q| q.short_name() == p.short_name()) {
            Some(q) if q == p => {}
            Some(q) => {
                return Err(format!(
                    "--prev-state names `{q}` and `{p}`: evaluate one `labels:` file at a time"
                ))
            }
            None => out.push(p.clone()),
        }
    }
    Ok(out)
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
    if let Some(dir) = args.plots.as_deref().filter(|d| d.exists() && !d.is_dir()) {
        eprintln!(
            "error: --plots {}: is a file; name a folder (made if missing)",
            dir.display()
        );
        return EXIT_USAGE;
    }
    if !(0.0..=1.0).contains(&args.plots_conf) {
        eprintln!("error: --plots-conf {} is outside 0..1", args.plots_conf);
        return EXIT_USAGE;
    }
    if let Some(dir) = &args.sequences {
        return sequences(
            &args,
            dir,
            tables.expect("clap requires --tables with --sequences"),
        );
    }
    if let Some(novel) = &args.unmodelled {
        let tables = tables.expect("clap requires --tables with --unmodelled");
        let req = NoveltyCheck {
            backend: args.backend,
            model: args.model.as_deref().expect("clap requires --model"),
            tables: &tables,
            known_images: args.images.as_deref().expect("clap requires --images"),
            known_labels: args.labels.as_deref().expect("clap requires --labels"),
            novel_images: novel,
            post: PostprocessConfig {
                conf_threshold: args.conf.unwrap_or(RUN_CONF),
                iou_threshold: args.iou,
                ..PostprocessConfig::default()
            },
            strict: args.strict,
        };
        return eval_unmodelled::run(&req, &tables, matches!(args.format, EvalFormat::Json));
    }
    if args.model.is_some() && args.images.is_none() {
        eprintln!("error: --model runs the detector over --images DIR: name the labelled images");
        return EXIT_USAGE;
    }
    let scratch = tempfile_dir();
    let result = match (&args.model, &args.predictions) {
        (Some(model), out) => {
            let out = out.clone().unwrap_or_else(|| scratch.clone());
            let tables = tables
                .as_ref()
                .expect("clap requires --tables with --model");
            run_model(&args, model, tables, &out, names.as_deref())
        }
        (None, Some(p)) => {
            let plots = plot_request(&args, tables.as_ref(), None);
            evaluate_with(&args, p, names.as_deref(), plots.as_ref()).map(|r| vec![r])
        }
        (None, None) => unreachable!("clap requires --predictions without --model"),
    };
    let _ = std::fs::remove_dir_all(&scratch);
    match result {
        Ok(reports) => {
            print_reports(reports, args.format);
            EXIT_OK
        }
        Err(code) => code,
    }
}

/// The runtime's confidence threshold (`asmc run --conf`'s default): the
/// sequences measure what a user would see.
const RUN_CONF: f32 = 0.25;
/// The method's threshold for mAP: every detection counts.
const MAP_CONF: f32 = 0.001;

fn sequences(args: &EvalArgs, dir: &Path, tables: RuntimeTables) -> u8 {
    let req = SequenceRequest {
        dir,
        model: args
            .model
            .as_deref()
            .expect("clap requires --model with --sequences"),
        tables_path: args
            .tables
            .as_deref()
            .expect("clap requires --tables with --sequences"),
        backend: args.backend,
        post: PostprocessConfig {
            conf_threshold: args.conf.unwrap_or(RUN_CONF),
            iou_threshold: args.iou,
            ..PostprocessConfig::default()
        },
        windows: &args.window,
        min_agreement: args.min_agreement,
        strict: args.strict,
    };
    match evaluate_sequences(&req, tables) {
        Ok(report) => print_sequences(&report, matches!(args.format, EvalFormat::Json)),
        Err(code) => code,
    }
}

/// `--labels`, which clap requires in every mode but `--sequences`.
fn labels(args: &EvalArgs) -> &Path {
    args.labels
        .as_deref()
        .expect("clap requires --labels without --sequences")
}

/// Runs the detector once per protocol (once for a model that is not
/// state-aware) and evaluates each run.
fn run_model(
    args: &EvalArgs,
    model: &Path,
    tables: &RuntimeTables,
    out: &Path,
    names: Option<&[String]>,
) -> Result<Vec<EvalReport>, u8> {
    let protocols = protocols(&args.prev_state).map_err(|e| {
        eprintln!("error: {e}");
        EXIT_USAGE
    })?;
    // One protocol writes into the folder itself, as before; several each
    // into a subfolder named after it.
    let runs: Vec<(PrevStateProtocol, PathBuf)> = protocols
        .iter()
        .map(|p| {
            let dir = if protocols.len() == 1 {
                out.to_path_buf()
            } else {
                out.join(p.short_name())
            };
            (p.clone(), dir)
        })
        .collect();
    let decoding = if args.multi_label {
        Decoding::MultiLabel
    } else {
        Decoding::SingleLabel
    };
    let opts = PredictOptions {
        backend: args.backend,
        model,
        tables,
        images: args
            .images
            .as_deref()
            .expect("checked: --images with --model"),
        labels: labels(args),
        post: PostprocessConfig {
            conf_threshold: args.conf.unwrap_or(MAP_CONF),
            iou_threshold: args.iou,
            multi_label: args.multi_label,
            ..PostprocessConfig::default()
        },
        runs: &runs,
        strict: args.strict,
    };
    let mut bar = compile::Bar::on_terminal("images");
    bar.begin("running the detector");
    let done = predict(&opts, &mut |n, total| bar.advance(n, total));
    bar.end();
    let Predicted {
        state_aware, notes, ..
    } = done.map_err(|e| {
        eprintln!("error: {e}");
        EXIT_FAILED
    })?;
    for note in notes {
        eprintln!("warning: {note}");
    }
    if !state_aware && args.prev_state_given() {
        eprintln!(
            "warning: {} has no previous-state input: --prev-state does not apply, the model ran once",
            model.display()
        );
    }
    let evaluated = if state_aware {
        &runs[..]
    } else {
        &runs[..runs.len().min(1)]
    };
    evaluated
        .iter()
        .map(|(protocol, dir)| {
            let run = ModelRun {
                decoding,
                state_aware,
                prev_state: state_aware.then(|| protocol.to_string()),
            };
            let sub = (evaluated.len() > 1).then(|| protocol.short_name());
            let plots = plot_request(args, Some(tables), sub);
            evaluate_with(args, dir, names, plots.as_ref()).map(|r| r.with_model_run(run))
        })
        .collect()
}

/// One report as before; several side by side.
fn print_reports(mut reports: Vec<EvalReport>, format: EvalFormat) {
    if reports.len() == 1 {
        let report = reports.remove(0);
        match format {
            EvalFormat::Human => print!("{}", report.to_table()),
            EvalFormat::Json => println!("{}", report.to_json()),
        }
    } else {
        let all = SideBySide::new(reports);
        match format {
            EvalFormat::Human => print!("{}", all.to_table()),
            EvalFormat::Json => println!("{}", all.to_json()),
        }
    }
}

fn evaluate_with(
    args: &EvalArgs,
    predictions: &Path,
    names: Option<&[String]>,
    plots: Option<&PlotRequest>,
) -> Result<EvalReport, u8> {
    let convention = match args.convention {
        ConventionArg::Coco => Convention::Coco,
        ConventionArg::Yolo => Convention::Yolo,
    };
    evaluate_plotted(labels(args), predictions, convention, names, plots).map_err(|e| {
        eprintln!("error: {e}");
        match e {
            EvalError::MissingFolder { .. }
            | EvalError::Io { .. }
            | EvalError::Write { .. }
            | EvalError::Plot { .. } => EXIT_USAGE,
            _ => EXIT_FAILED,
        }
    })
}

impl EvalArgs {
    /// Whether `--prev-state` asks for more than the default.
    fn prev_state_given(&self) -> bool {
        !matches!(self.prev_state.as_slice(), [Protocols(p)] if p == &[PrevStateProtocol::Own])
    }
}

/// `--plots`, into `DIR/SUB` for one of several protocols.
fn plot_request(
    args: &EvalArgs,
    tables: Option<&RuntimeTables>,
    sub: Option<&str>,
) -> Option<PlotRequest> {
    let dir = args.plots.as_ref()?;
    Some(PlotRequest {
        dir: sub.map_or_else(|| dir.clone(), |s| dir.join(s)),
        order: tables.map_or_else(|| StateOrder::new(Vec::new()), state_order),
        conf: args.plots_conf,
    })
}

/// The tables' classes, each error state with the correct state it was
/// made in: the correct state listing it among its `errors`, else the one
/// its repair returns to.
fn state_order(tables: &RuntimeTables) -> StateOrder {
    let made_in = |index: usize| {
        let listed = tables
            .classes
            .iter()
            .find(|c| c.kind == ClassKind::Correct && c.errors.contains(&index));
        listed
            .map(|c| c.index)
            .or_else(|| tables.classes.get(index).and_then(|c| c.return_to))
    };
    StateOrder::new(
        tables
            .classes
            .iter()
            .map(|c| PlotClass {
                index: c.index,
                id: c.state.clone(),
                name: c.name.clone(),
                error: (c.kind == ClassKind::Error).then(|| made_in(c.index)),
            })
            .collect(),
    )
}

/// A fresh folder for predictions nobody asked to keep.
fn tempfile_dir() -> PathBuf {
    std::env::temp_dir().join(format!("asmc-eval-{}", std::process::id()))
}
