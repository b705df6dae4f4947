//! The JSON-lines records `asmc run` prints and `asmc serve` returns
//! (docs/formats.md#asmc-run-events).

use serde::{Deserialize, Serialize};

/// The kind of change of confirmed state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EventKind {
    /// A valid next state.
    Progress,
    /// A valid state further ahead than the next.
    Skip,
    /// An earlier valid state.
    Back,
    /// A known error state.
    Error,
    /// No confident state for the whole window.
    Unknown,
    /// Back on the correct path after an error.
    Repaired,
    /// A chained error undone back to the error it was made on: one
    /// mistake is left, whose message and repair the event carries.
    #[serde(rename = "partly_repaired")]
    PartlyRepaired,
    /// A confirmed detection far from every state the model was trained
    /// on: a configuration no rule modelled.
    Unmodelled,
}

impl EventKind {
    /// The name used in the JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            EventKind::Progress => "progress",
            EventKind::Skip => "skip",
            EventKind::Back => "back",
            EventKind::Error => "error",
            EventKind::Unknown => "unknown",
            EventKind::Repaired => "repaired",
            EventKind::PartlyRepaired => "partly_repaired",
            EventKind::Unmodelled => "unmodelled",
        }
    }
}

/// The frame's strongest detection, as the event line shows it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Detected {
    /// Detector class index.
    pub class: usize,
    /// State id of that class.
    pub state: String,
    /// Its score.
    pub conf: f32,
    /// Cosine distance of the frame's embedding to the class's mean, for a
    /// model with an embedding (docs/formats.md#the-embedding-output).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distance: Option<f32>,
    /// The distance is above the model's threshold: this frame votes for
    /// `unmodelled`, not for the class.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub far: bool,
}

/// A known state an `unmodelled` configuration is nearest to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NearState {
    /// The state id.
    pub state: String,
    /// Cosine distance of the frame's embedding to the state's mean.
    pub distance: f32,
}

/// A change of confirmed state and what the user should be told.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// What kind of change.
    pub event: EventKind,
    /// The previously confirmed state id.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from: Option<String>,
    /// The newly confirmed state id (absent for `unknown`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub to: Option<String>,
    /// Error and partly_repaired events: the error state id.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub state: Option<String>,
    /// Error and partly_repaired events: the rule that describes the error.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rule: Option<String>,
    /// Error and partly_repaired events: the error category.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub category: Option<String>,
    /// Error and partly_repaired events: what went wrong, for the user.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
    /// Error and partly_repaired events: how to repair it, in order.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub repair: Option<Vec<String>>,
    /// Unmodelled events: the nearest known states, nearest first.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub looks_like: Option<Vec<NearState>>,
}

/// One JSON line: a frame, what was detected, what is confirmed, and the
/// event if the confirmed state changed on this frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameRecord {
    /// Frame number, from 0.
    pub frame: u64,
    /// Time of the frame in milliseconds since the first.
    pub t_ms: f64,
    /// The strongest detection, or `null` when nothing was confident.
    pub detected: Option<Detected>,
    /// The confirmed state id after this frame.
    pub confirmed: String,
    /// Present only on a frame that changed the confirmed state.
    #[serde(flatten)]
    pub event: Option<Event>,
}

impl FrameRecord {
    /// The record as one line of JSON (no newline).
    pub fn to_json_line(&self) -> String {
        serde_json::to_string(self)
            .unwrap_or_else(|e| unreachable!("frame records always serialise: {e}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_quiet_frame_prints_only_frame_detected_confirmed() {
        let r = FrameRecord {
            frame: 3,
            t_ms: 100.0,
            detected: None,
            confirmed: "S0".into(),
            event: None,
        };
        assert_eq!(
            r.to_json_line(),
            r#"{"frame":3,"t_ms":100.0,"detected":null,"confirmed":"S0"}"#
        );
    }

    #[test]
    fn events_are_flattened_into_the_line() {
        let r = FrameRecord {
            frame: 17,
            t_ms: 566.7,
            detected: Some(Detected {
                class: 1,
                state: "S1".into(),
                conf: 0.5,
                distance: None,
                far: false,
            }),
            confirmed: "S1".into(),
            event: Some(Event {
                event: EventKind::Progress,
                from: Some("S0".into()),
                to: Some("S1".into()),
                state: None,
                rule: None,
                category: None,
                message: None,
                repair: None,
                looks_like: None,
            }),
        };
        let line = r.to_json_line();
        assert_eq!(
            line,
            r#"{"frame":17,"t_ms":566.7,"detected":{"class":1,"state":"S1","conf":0.5},"confirmed":"S1","event":"progress","from":"S0","to":"S1"}"#
        );
        let back: FrameRecord = serde_json::from_str(&line).expect("parses");
        assert_eq!(back, r);
    }
}
