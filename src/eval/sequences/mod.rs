//! `asmc eval --sequences`: the runtime's events over rendered synthetic
//! sequences, scored against the states each frame shows: errors reported
//! or missed, with the right state and repair, how many frames late, false
//! alarms per 1,000 frames, progress and repairs
//! (docs/formats.md#sequence-evaluation).

mod report;
mod score;
mod truth;

pub use report::{SequenceReport, WindowReport, FORMAT};
pub use score::{score, Missed, SequenceScore};
pub use truth::{find_sequences, read_truth, SequenceTruth, TruthSegment, TRUTH_FORMAT};
