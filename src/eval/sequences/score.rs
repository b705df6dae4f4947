//! One sequence's events against its ground truth: which changes of state
//! the runtime reported, how late, and what it reported that did not
//! happen (docs/formats.md#sequence-evaluation).
//!
//! Each change of state in the truth expects one event. An event answers
//! the change whose span holds its frame: from the change's first frame to
//! `window` frames after the new state's last, because the vote confirms a
//! state only once it holds enough of the window. Events are matched in
//! frame order to the earliest change still unanswered; an error event
//! that answers no error made is a false alarm.

use super::truth::{SequenceTruth, TruthSegment};
use crate::runtime::events::{Event, EventKind};
use crate::runtime::tables::{ClassKind, RuntimeTables};
use serde::Serialize;

/// What kind of change a pair of neighbouring truth segments is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Change {
    /// Into an error state: an `error` event is due.
    ErrorMade,
    /// From an error state back onto the correct graph: `repaired`.
    Repair,
    /// To a successor on the correct graph: `progress`.
    Progress,
    /// Anything else (not written by `asmc build --sequences`).
    Other,
}

struct Expected<'a> {
    change: Change,
    to: &'a TruthSegment,
    end: u64,
    answered: bool,
}

/// An error made that no event reported.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Missed {
    pub sequence: String,
    pub state: String,
    pub frame: u64,
}

/// The counts of one sequence under one vote window.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct SequenceScore {
    pub sequence: String,
    pub frames: u64,
    pub errors_made: u64,
    pub errors_detected: u64,
    /// Detected with the error state that was made.
    pub right_state: u64,
    /// Detected with the repair instructions of the error made (a wrong
    /// but equally repaired state counts here).
    pub right_repair: u64,
    /// Frames from each detected error's first frame to its event.
    #[serde(skip)]
    pub delays: Vec<u64>,
    /// Error events that answer no error made.
    pub false_errors: u64,
    pub progress_expected: u64,
    pub progress_correct: u64,
    pub repairs_expected: u64,
    pub repairs_detected: u64,
    /// Events that answer nothing: progress or repairs to the wrong state,
    /// `skip`, `back`, `unknown`.
    pub other_events: u64,
    #[serde(skip)]
    pub missed: Vec<Missed>,
}

fn change(tables: &RuntimeTables, from: usize, to: usize) -> Change {
    let class = |c: usize| tables.classes.get(c);
    match (class(from), class(to)) {
        (_, Some(t)) if t.kind == ClassKind::Error => Change::ErrorMade,
        (Some(f), Some(_)) if f.kind == ClassKind::Error => Change::Repair,
        (Some(f), Some(_)) if f.next.contains(&to) => Change::Progress,
        _ => Change::Other,
    }
}

/// Scores the events (with the frame each came on) of one sequence.
pub fn score(
    truth: &SequenceTruth,
    events: &[(u64, Event)],
    tables: &RuntimeTables,
    window: usize,
) -> SequenceScore {
    let mut expected: Vec<Expected> = truth
        .segments
        .windows(2)
        .map(|pair| Expected {
            change: change(tables, pair[0].class, pair[1].class),
            to: &pair[1],
            end: pair[1].first + pair[1].frames + window as u64,
            answered: false,
        })
        .collect();
    let count = |c: Change| expected.iter().filter(|e| e.change == c).count() as u64;
    let mut s = SequenceScore {
        sequence: truth.sequence.clone(),
        frames: truth.len(),
        errors_made: count(Change::ErrorMade),
        progress_expected: count(Change::Progress),
        repairs_expected: count(Change::Repair),
        ..SequenceScore::default()
    };
    for (frame, event) in events {
        let wanted = match event.event {
            EventKind::Error => Change::ErrorMade,
            EventKind::Repaired => Change::Repair,
            EventKind::Progress => Change::Progress,
            _ => {
                s.other_events += 1;
                continue;
            }
        };
        let to_state = |e: &Expected| event.to.as_deref() == Some(e.to.state.as_str());
        let answer = expected.iter_mut().find(|e| {
            !e.answered
                && e.change == wanted
                && (e.to.first..e.end).contains(frame)
                && (wanted == Change::ErrorMade || to_state(e))
        });
        match (answer, wanted) {
            (Some(e), Change::ErrorMade) => {
                e.answered = true;
                s.errors_detected += 1;
                s.delays.push(frame - e.to.first);
                if event.state.as_deref() == Some(e.to.state.as_str()) {
                    s.right_state += 1;
                }
                let due = tables
                    .classes
                    .get(e.to.class)
                    .and_then(|c| c.repair.as_ref());
                if due.is_some() && event.repair.as_ref() == due {
                    s.right_repair += 1;
                }
            }
            (Some(e), Change::Repair) => {
                e.answered = true;
                s.repairs_detected += 1;
            }
            (Some(e), _) => {
                e.answered = true;
                s.progress_correct += 1;
            }
            (None, Change::ErrorMade) => s.false_errors += 1,
            (None, _) => s.other_events += 1,
        }
    }
    s.missed = expected
        .iter()
        .filter(|e| e.change == Change::ErrorMade && !e.answered)
        .map(|e| Missed {
            sequence: truth.sequence.clone(),
            state: e.to.state.clone(),
            frame: e.to.first,
        })
        .collect();
    s
}
