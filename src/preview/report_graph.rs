//! What the report shows, as plain data: the states as cards and the edges
//! as arrows, in display order. Callers fill it from any graph; nothing
//! here knows the graph stage.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::error::PreviewError;
use super::html::is_safe_relative_path;

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CardKind {
    Correct,
    Error,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ArrowKind {
    Step,
    Error,
    Repair,
}

/// One state as the report shows it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct PreviewState {
    pub id: String,
    pub name: String,
    pub kind: CardKind,
    /// What went wrong (error states).
    pub message: Option<String>,
    /// How to get back on track, one instruction per entry.
    pub repair: Vec<String>,
    /// The thumbnail's file name, relative to the report folder.
    pub thumbnail: String,
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct PreviewEdge {
    pub from: String,
    pub to: String,
    pub kind: ArrowKind,
    /// The step, rule or repair instruction of the edge.
    pub label: String,
}

/// Everything the report shows, in display order.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct PreviewGraph {
    pub assembly: String,
    pub states: Vec<PreviewState>,
    pub edges: Vec<PreviewEdge>,
}

impl PreviewGraph {
    /// State id → position, checking that ids are unique, that every edge
    /// joins two states and that thumbnails stay inside the report folder.
    pub fn index(&self) -> Result<BTreeMap<&str, usize>, PreviewError> {
        let mut index = BTreeMap::new();
        for (i, s) in self.states.iter().enumerate() {
            if index.insert(s.id.as_str(), i).is_some() {
                return Err(PreviewError::DuplicateState { id: s.id.clone() });
            }
            if !is_safe_relative_path(&s.thumbnail) {
                return Err(PreviewError::BadThumbnail {
                    id: s.id.clone(),
                    path: s.thumbnail.clone(),
                });
            }
        }
        for (i, e) in self.edges.iter().enumerate() {
            for (end, id) in [("from", &e.from), ("to", &e.to)] {
                if !index.contains_key(id.as_str()) {
                    return Err(PreviewError::UnknownState {
                        index: i,
                        end,
                        id: id.clone(),
                    });
                }
            }
        }
        Ok(index)
    }
}
