//! The sequences' scores summed per vote window, as `asmc eval
//! --sequences` prints them: a table, or JSON (`asmc-sequence-eval/1`).

use super::score::{Missed, SequenceScore};
use serde::Serialize;

pub const FORMAT: &str = "asmc-sequence-eval/1";

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Delay {
    pub median: Option<f64>,
    pub p90: Option<f64>,
}

impl Delay {
    /// The median (the mean of the middle two of an even count) and the
    /// 90th percentile by nearest rank: a value that occurred.
    fn of(mut frames: Vec<u64>) -> Delay {
        frames.sort_unstable();
        let n = frames.len();
        if n == 0 {
            return Delay {
                median: None,
                p90: None,
            };
        }
        let median = if n % 2 == 1 {
            frames[n / 2] as f64
        } else {
            (frames[n / 2 - 1] + frames[n / 2]) as f64 / 2.0
        };
        let rank = (0.9 * n as f64).ceil() as usize;
        Delay {
            median: Some(median),
            p90: Some(frames[rank.clamp(1, n) - 1] as f64),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ErrorCounts {
    pub made: u64,
    pub detected: u64,
    pub missed: u64,
    pub right_state: u64,
    pub right_repair: u64,
    pub frames_to_event: Delay,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProgressCounts {
    pub expected: u64,
    pub correct: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RepairCounts {
    pub expected: u64,
    pub detected: u64,
}

/// All sequences under one vote setting.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WindowReport {
    pub window: usize,
    pub min_agreement: f64,
    pub errors: ErrorCounts,
    pub false_errors: u64,
    pub false_errors_per_1000_frames: f64,
    pub progress: ProgressCounts,
    pub repairs: RepairCounts,
    pub other_events: u64,
    pub missed_errors: Vec<Missed>,
    pub per_sequence: Vec<SequenceScore>,
}

impl WindowReport {
    pub fn new(window: usize, min_agreement: f64, scores: Vec<SequenceScore>) -> WindowReport {
        let sum = |f: fn(&SequenceScore) -> u64| scores.iter().map(f).sum::<u64>();
        let frames = sum(|s| s.frames);
        let made = sum(|s| s.errors_made);
        let detected = sum(|s| s.errors_detected);
        let false_errors = sum(|s| s.false_errors);
        WindowReport {
            window,
            min_agreement,
            errors: ErrorCounts {
                made,
                detected,
                missed: made - detected,
                right_state: sum(|s| s.right_state),
                right_repair: sum(|s| s.right_repair),
                frames_to_event: Delay::of(scores.iter().flat_map(|s| s.delays.clone()).collect()),
            },
            false_errors,
            false_errors_per_1000_frames: if frames == 0 {
                0.0
            } else {
                (false_errors as f64 * 1000.0 / frames as f64 * 100.0).round() / 100.0
            },
            progress: ProgressCounts {
                expected: sum(|s| s.progress_expected),
                correct: sum(|s| s.progress_correct),
            },
            repairs: RepairCounts {
                expected: sum(|s| s.repairs_expected),
                detected: sum(|s| s.repairs_detected),
            },
            other_events: sum(|s| s.other_events),
            missed_errors: scores.iter().flat_map(|s| s.missed.clone()).collect(),
            per_sequence: scores,
        }
    }
}

/// The whole evaluation: every window asked for.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SequenceReport {
    pub format: &'static str,
    pub model: String,
    pub sequences: usize,
    pub frames: u64,
    pub windows: Vec<WindowReport>,
}

fn share(part: u64, whole: u64) -> String {
    if whole == 0 {
        format!("{part}/0")
    } else {
        format!(
            "{part}/{whole} ({:.0}%)",
            part as f64 * 100.0 / whole as f64
        )
    }
}

fn frames(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |f| format!("{f}"))
}

impl SequenceReport {
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self)
            .unwrap_or_else(|e| unreachable!("reports always serialise: {e}"))
    }

    /// One row per window, then the errors no event reported.
    pub fn to_table(&self) -> String {
        let mut out = format!(
            "{} sequences, {} frames, model {}\n\n",
            self.sequences, self.frames, self.model
        );
        let head = [
            "window",
            "errors detected",
            "right state",
            "right repair",
            "frames to event (median / p90)",
            "false errors per 1,000 frames",
            "progress correct",
            "repairs detected",
        ];
        let rows: Vec<[String; 8]> = self
            .windows
            .iter()
            .map(|w| {
                let e = &w.errors;
                [
                    format!("{} ({:.0}%)", w.window, w.min_agreement * 100.0),
                    share(e.detected, e.made),
                    share(e.right_state, e.made),
                    share(e.right_repair, e.made),
                    format!(
                        "{} / {}",
                        frames(e.frames_to_event.median),
                        frames(e.frames_to_event.p90)
                    ),
                    format!("{:.2} ({})", w.false_errors_per_1000_frames, w.false_errors),
                    share(w.progress.correct, w.progress.expected),
                    share(w.repairs.detected, w.repairs.expected),
                ]
            })
            .collect();
        let widths: Vec<usize> = (0..head.len())
            .map(|i| {
                rows.iter()
                    .map(|r| r[i].chars().count())
                    .chain([head[i].chars().count()])
                    .max()
                    .unwrap_or(0)
            })
            .collect();
        let line = |cells: &[String]| {
            let padded: Vec<String> = cells
                .iter()
                .zip(&widths)
                .map(|(c, w)| format!("{c:<w$}"))
                .collect();
            format!("{}\n", padded.join("  ").trim_end())
        };
        out += &line(&head.map(String::from));
        for r in &rows {
            out += &line(r);
        }
        for w in &self.windows {
            for m in &w.missed_errors {
                out += &format!(
                    "window {}: missed {} in {} at frame {}\n",
                    w.window, m.state, m.sequence, m.frame
                );
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_and_p90_are_of_the_delays_detected() {
        let d = Delay::of(vec![9, 3, 4, 10, 5, 6, 7, 8, 1, 2]);
        assert_eq!(d.median, Some(5.5));
        assert_eq!(d.p90, Some(9.0));
        let one = Delay::of(vec![4]);
        assert_eq!((one.median, one.p90), (Some(4.0), Some(4.0)));
        assert_eq!(Delay::of(Vec::new()).median, None);
    }
}
