//! `asmc eval`: mAP50 and mAP50-95 of predictions against labels.

use super::compile;
use super::detector_args::{parse_agreement, parse_positive};
use super::eval_sequences::{
    evaluate as evaluate_sequences, print as print_sequences, SequenceRequest,
};
use super::eval_unmodelled;
use super::exit_codes::{EXIT_FAILED, EXIT_OK, EXIT_USAGE};
use asmc::eval::{
    evaluate_plotted, map_split, Convention, Decoding, EvalError, EvalReport, ModelRun, PlotClass,
    PlotRequest, SetReport, StateOrder, TestSet, TestSets, DEFAULT_PLOTS_CONF, REAL_TEST_SPLIT,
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
    #[arg(long, value_name = "DIR", required_unless_present_any = ["sequences", "real"])]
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
    /// With `--model`, also score the test split of the real-image folder
    /// REAL (REAL/images/test, REAL/labels/test, and REAL/data.yaml's
    /// `names`: each class number's state id; docs/formats.md, "Real
    /// images") and report it apart from the synthetic test set of
    /// `--images`/`--labels`, which may then be left out. With
    /// `--predictions DIR` or `--plots DIR`, each set goes into a subfolder
    /// `synthetic/` or `real/` of it
    #[arg(
        long,
        value_name = "REAL",
        requires = "model",
        conflicts_with = "sequences"
    )]
    real: Option<PathBuf>,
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
        conflicts_with_all = ["sequences", "real", "predictions", "multi_label", "plots", "convention", "prev_state"]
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
    if let Err(e) = check_image_sets(&args) {
        eprintln!("error: {e}");
        return EXIT_USAGE;
    }
    let scratch = tempfile_dir();
    let result = match (&args.model, &args.predictions) {
        (Some(model), out) => {
            let run = ModelArgs {
                model,
                tables: tables
                    .as_ref()
                    .expect("clap requires --tables with --model"),
                names: names.as_deref(),
            };
            let out = out.clone().unwrap_or_else(|| scratch.clone());
            with_model(&args, &run, &out, &scratch)
        }
        (None, Some(p)) => {
            let plots = plot_request(&args, args.plots.as_deref(), tables.as_ref(), None);
            evaluate_with(&args, labels(&args), p, names.as_deref(), plots.as_ref())
                .map(|r| Printed::One(SetReport::Single(r)))
        }
        (None, None) => unreachable!("clap requires --predictions without --model"),
    };
    let _ = std::fs::remove_dir_all(&scratch);
    match result {
        Ok(printed) => {
            printed.print(args.format);
            EXIT_OK
        }
        Err(code) => code,
    }
}

/// `--model` runs over `--images`, whose labels `--labels` holds; with
/// `--real` the two name the synthetic test set, given together or not at
/// all.
fn check_image_sets(args: &EvalArgs) -> Result<(), &'static str> {
    match (&args.real, args.images.is_some(), args.labels.is_some()) {
        (None, false, _) if args.model.is_some() => {
            Err("--model runs the detector over --images DIR: name the labelled images")
        }
        (Some(_), true, false) | (Some(_), false, true) => Err(
            "with --real, --images and --labels name the synthetic test set: give both, \
             or neither to score the real test set alone",
        ),
        _ => Ok(()),
    }
}

/// What `asmc eval` prints: one image set's figures, or `--real`'s two.
enum Printed {
    One(SetReport),
    Sets(TestSets),
}

impl Printed {
    fn print(&self, format: EvalFormat) {
        match (self, format) {
            (Printed::One(r), EvalFormat::Human) => print!("{}", r.to_table()),
            (Printed::One(r), EvalFormat::Json) => println!("{}", r.to_json()),
            (Printed::Sets(s), EvalFormat::Human) => print!("{}", s.to_table()),
            (Printed::Sets(s), EvalFormat::Json) => println!("{}", s.to_json()),
        }
    }
}

/// The detector and the build it runs for.
struct ModelArgs<'a> {
    model: &'a Path,
    tables: &'a RuntimeTables,
    names: Option<&'a [String]>,
}

/// One labelled image set to run the detector over: where its
/// predictions and figures go.
struct ImageSet<'a> {
    images: &'a Path,
    labels: &'a Path,
    out: PathBuf,
    plots: Option<PathBuf>,
}

/// `--model`: the detector over `--images`, or with `--real` over both
/// test sets.
fn with_model(args: &EvalArgs, run: &ModelArgs, out: &Path, scratch: &Path) -> Result<Printed, u8> {
    if let Some(real) = &args.real {
        return real_and_synthetic(args, run, real, out, scratch).map(Printed::Sets);
    }
    let set = ImageSet {
        images: args
            .images
            .as_deref()
            .expect("checked: --images with --model"),
        labels: labels(args),
        out: out.to_path_buf(),
        plots: args.plots.clone(),
    };
    run_model(args, run, &set, true).map(|r| Printed::One(SetReport::new(r)))
}

/// `--real`: the real test split, and the synthetic test set when
/// `--images` names one, each scored on its own.
fn real_and_synthetic(
    args: &EvalArgs,
    run: &ModelArgs,
    real: &Path,
    out: &Path,
    scratch: &Path,
) -> Result<TestSets, u8> {
    // The real folder is read first: a mistake in it should not wait for
    // the detector to finish the synthetic set. A folder left by an
    // earlier process of the same id would add its files as images.
    let mapped = scratch.join("real-labels");
    let _ = std::fs::remove_dir_all(&mapped);
    let split = map_split(real, REAL_TEST_SPLIT, run.tables, &mapped).map_err(|e| {
        eprintln!("error: {e}");
        exit_code(&e)
    })?;
    let plots = |name: &str| args.plots.as_ref().map(|d| d.join(name));
    let synthetic = match (&args.images, &args.labels) {
        (Some(images), Some(labels)) => {
            let set = ImageSet {
                images,
                labels,
                out: out.join("synthetic"),
                plots: plots("synthetic"),
            };
            let report = SetReport::new(run_model(args, run, &set, true)?);
            Some(TestSet {
                images: images.clone(),
                report,
            })
        }
        _ => None,
    };
    let set = ImageSet {
        images: &split.images,
        labels: &split.labels,
        out: out.join("real"),
        plots: plots("real"),
    };
    // The model's warnings were given with the synthetic set, if any.
    let report = SetReport::new(run_model(args, run, &set, synthetic.is_none())?);
    Ok(TestSets {
        synthetic,
        real: TestSet {
            images: split.images,
            report,
        },
    })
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
        .expect("clap requires --labels without --sequences or --real")
}

/// Runs the detector over one image set once per protocol (once for a
/// model that is not state-aware) and evaluates each run; `warn`: say what
/// does not fit the model.
fn run_model(
    args: &EvalArgs,
    run: &ModelArgs,
    set: &ImageSet,
    warn: bool,
) -> Result<Vec<EvalReport>, u8> {
    let ModelArgs {
        model,
        tables,
        names,
    } = *run;
    let out = set.out.as_path();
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
        images: set.images,
        labels: set.labels,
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
    for note in notes.iter().filter(|_| warn) {
        eprintln!("warning: {note}");
    }
    if warn && !state_aware && args.prev_state_given() {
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
            let plots = plot_request(args, set.plots.as_deref(), Some(tables), sub);
            evaluate_with(args, set.labels, dir, names, plots.as_ref())
                .map(|r| r.with_model_run(run))
        })
        .collect()
}

fn evaluate_with(
    args: &EvalArgs,
    labels: &Path,
    predictions: &Path,
    names: Option<&[String]>,
    plots: Option<&PlotRequest>,
) -> Result<EvalReport, u8> {
    let convention = match args.convention {
        ConventionArg::Coco => Convention::Coco,
        ConventionArg::Yolo => Convention::Yolo,
    };
    evaluate_plotted(labels, predictions, convention, names, plots).map_err(|e| {
        eprintln!("error: {e}");
        exit_code(&e)
    })
}

/// 2 for a folder or file that cannot be read or written, 1 for bad data.
fn exit_code(e: &EvalError) -> u8 {
    match e {
        EvalError::MissingFolder { .. }
        | EvalError::Io { .. }
        | EvalError::Write { .. }
        | EvalError::Plot { .. } => EXIT_USAGE,
        _ => EXIT_FAILED,
    }
}

impl EvalArgs {
    /// Whether `--prev-state` asks for more than the default.
    fn prev_state_given(&self) -> bool {
        !matches!(self.prev_state.as_slice(), [Protocols(p)] if p == &[PrevStateProtocol::Own])
    }
}

/// The figures of one image set, into `DIR/SUB` for one of several
/// protocols.
fn plot_request(
    args: &EvalArgs,
    dir: Option<&Path>,
    tables: Option<&RuntimeTables>,
    sub: Option<&str>,
) -> Option<PlotRequest> {
    let dir = dir?;
    Some(PlotRequest {
        dir: sub.map_or_else(|| dir.to_path_buf(), |s| dir.join(s)),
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
