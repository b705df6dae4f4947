//! `asmc eval --sequences DIR --model M --tables T`: the runtime itself
//! (detector, vote, tracker, the confirmed state fed back as the previous
//! state) over rendered sequences, its events scored against their truth.

use super::compile::Bar;
use super::exit_codes::{EXIT_FAILED, EXIT_OK, EXIT_USAGE};
use asmc::eval::sequences::{
    find_sequences, read_truth, score, SequenceReport, SequenceTruth, WindowReport, FORMAT,
};
use asmc::eval::EvalError;
use asmc::project::Progress;
use asmc::runtime::backend::{Backend, BackendKind, Detector};
use asmc::runtime::decode::PostprocessConfig;
use asmc::runtime::run::{track_frames, RunOptions};
use asmc::runtime::tables::{short_id, RuntimeTables};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// What to evaluate and how the runtime decides.
pub struct SequenceRequest<'a> {
    pub dir: &'a Path,
    pub model: &'a Path,
    pub tables_path: &'a Path,
    pub backend: BackendKind,
    pub post: PostprocessConfig,
    /// Vote windows to score, each its own run (default: the tables').
    pub windows: &'a [usize],
    pub min_agreement: Option<f64>,
    pub strict: bool,
}

/// Runs and scores; the report, or the exit code after the message.
pub fn evaluate(req: &SequenceRequest<'_>, tables: RuntimeTables) -> Result<SequenceReport, u8> {
    let truths = read_all(req.dir).map_err(|e| {
        eprintln!("error: {e}");
        match e {
            EvalError::Parse { .. } => EXIT_FAILED,
            _ => EXIT_USAGE,
        }
    })?;
    for t in &truths {
        check_truth(t, &tables, req.strict)?;
    }
    let tables = Arc::new(tables);
    let failed = |e: &dyn std::fmt::Display| {
        eprintln!("error: {e}");
        EXIT_FAILED
    };
    let backend = Backend::init(req.backend).map_err(|e| {
        eprintln!("error: {e}");
        EXIT_USAGE
    })?;
    let mut detector = Detector::load(backend, req.model, &tables).map_err(|e| failed(&e))?;
    for note in [
        detector
            .provenance_note(&tables, req.strict)
            .map_err(|e| failed(&e))?,
        detector.input_size_note(&tables),
    ]
    .into_iter()
    .flatten()
    {
        eprintln!("warning: {note}");
    }
    let windows: Vec<usize> = if req.windows.is_empty() {
        vec![tables.vote.window]
    } else {
        req.windows.to_vec()
    };
    let frames: u64 = truths.iter().map(SequenceTruth::len).sum();
    let total = frames as usize * windows.len();
    let mut bar = Bar::on_terminal("frames");
    bar.begin("running the runtime over the sequences");
    let mut done = 0;
    let mut reports = Vec::new();
    for &window in &windows {
        let mut scores = Vec::new();
        for truth in &truths {
            let opts = RunOptions {
                tables: req.tables_path.to_path_buf(),
                model: req.model.to_path_buf(),
                frames: Vec::new(),
                backend: req.backend,
                post: req.post,
                window: Some(window),
                min_agreement: req.min_agreement,
                fps: Some(truth.fps),
                strict: req.strict,
            };
            let mut events = Vec::new();
            let mut sink = |record: &asmc::runtime::events::FrameRecord| {
                if let Some(e) = &record.event {
                    events.push((record.frame, e.clone()));
                }
                done += 1;
                bar.advance(done, total);
                Ok(())
            };
            track_frames(
                tables.clone(),
                &mut detector,
                &truth.frames,
                &opts,
                &mut sink,
            )
            .map_err(|e| failed(&e))?;
            scores.push(score(truth, &events, &tables, window));
        }
        let agreement = req.min_agreement.unwrap_or(tables.vote.min_agreement);
        reports.push(WindowReport::new(window, agreement, scores));
    }
    bar.end();
    Ok(SequenceReport {
        format: FORMAT,
        model: req.model.display().to_string(),
        sequences: truths.len(),
        frames,
        windows: reports,
    })
}

fn read_all(dir: &Path) -> Result<Vec<SequenceTruth>, EvalError> {
    find_sequences(dir)?
        .iter()
        .map(|d: &PathBuf| read_truth(d))
        .collect()
}

/// The truth names states by id and class: both must be the tables'. A
/// sequence of another build warns (refused with `--strict`), as a model of
/// another build does.
fn check_truth(t: &SequenceTruth, tables: &RuntimeTables, strict: bool) -> Result<(), u8> {
    for s in &t.segments {
        let known = tables.classes.get(s.class).map(|c| c.state.as_str());
        if known != Some(s.state.as_str()) {
            eprintln!(
                "error: sequence {}: state {} is class {}, which the tables know {}; \
                 it was rendered from another build",
                t.sequence,
                s.state,
                s.class,
                known.map_or_else(|| "not at all".into(), |k| format!("as {k}"))
            );
            return Err(EXIT_FAILED);
        }
    }
    let (Some(ours), Some(theirs)) = (tables.build_id.as_deref(), t.build_id.as_deref()) else {
        return Ok(());
    };
    if ours != theirs {
        let note = format!(
            "sequence {} was rendered from build {}, the tables are of build {}",
            t.sequence,
            short_id(theirs),
            short_id(ours)
        );
        if strict {
            eprintln!("error: {note} (--strict)");
            return Err(EXIT_FAILED);
        }
        eprintln!("warning: {note}");
    }
    Ok(())
}

/// Prints the report; the exit code.
pub fn print(report: &SequenceReport, json: bool) -> u8 {
    if json {
        println!("{}", report.to_json());
    } else {
        print!("{}", report.to_table());
    }
    EXIT_OK
}
