//! What a client gets back for a frame: the reply to a processed frame,
//! the notice of a dropped one, or an error.

use crate::runtime::decode::Detection;
use crate::runtime::events::FrameRecord;
use crate::runtime::preprocess::BoxXyxy;
use crate::runtime::tables::RuntimeTables;
use serde::Serialize;
/// One detection as a client sees it.
#[derive(Debug, Clone, Serialize)]
pub struct DetectionOut {
    /// Class index.
    pub class: usize,
    /// State id.
    pub state: String,
    /// Score.
    pub conf: f32,
    /// Box in frame pixels.
    #[serde(rename = "box")]
    pub bbox: BoxXyxy,
}

/// The answer to one frame.
#[derive(Debug, Clone, Serialize)]
pub struct FrameReply {
    /// The session the frame belonged to.
    pub session: String,
    /// The event line of the frame, as `asmc run` prints it.
    #[serde(flatten)]
    pub record: FrameRecord,
    /// All detections after NMS, strongest first.
    pub detections: Vec<DetectionOut>,
    /// Frames of this session dropped so far under overload.
    pub dropped_total: u64,
}

/// What became of a queued frame.
#[derive(Debug)]
pub(super) enum Outcome {
    Done(Box<FrameReply>),
    /// Dropped unprocessed, for the reason given.
    Dropped(String),
    /// The session was reset; it is in its start state again.
    Reset {
        session: String,
        confirmed: String,
    },
    BadFrame(String),
    Failed(String),
}

/// Why frames waiting when their session was reset were dropped.
pub(super) const RESET_REASON: &str =
    "frame dropped: the session was reset before it was processed";

pub(super) fn drop_notice(reason: &str, total: u64) -> String {
    serde_json::json!({
        "dropped": { "frames": 1, "total": total, "reason": reason }
    })
    .to_string()
}

pub(super) fn dropped_reason(waiting: usize) -> String {
    format!(
        "frame dropped: {waiting} newer frame(s) of this session were waiting; send frames no faster than they are processed"
    )
}

pub(super) fn detection_out(tables: &RuntimeTables, d: &Detection) -> DetectionOut {
    DetectionOut {
        class: d.class,
        state: tables
            .class(d.class)
            .map_or_else(|| format!("#{}", d.class), |c| c.state.clone()),
        conf: d.conf,
        bbox: d.bbox,
    }
}
