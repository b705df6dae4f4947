//! The graph stage: the lattice of correct states, then the extended graph
//! with the error states the rules generate and the repair edges back.

pub mod config;
mod extend;
pub mod lattice;
pub mod shapes;

pub use extend::{build, BuildError, BuildOptions};

use crate::rules::Cause;
use config::Configuration;
use petgraph::graph::DiGraph;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StateKind {
    Correct,
    Error,
}

impl StateKind {
    pub fn as_str(self) -> &'static str {
        match self {
            StateKind::Correct => "correct",
            StateKind::Error => "error",
        }
    }
}

/// One cause of an error state, with the correct edge it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct StateCause {
    pub cause: Cause,
    /// Index of the correct state before the step.
    pub from: usize,
    /// Index of the correct state the step should have reached.
    pub to: usize,
}

#[derive(Debug, Clone)]
pub struct State {
    /// `S3`, `E0`.
    pub id: String,
    /// The detector class index: correct states first, then errors.
    pub index: usize,
    pub kind: StateKind,
    pub name: String,
    /// Step ids, in file order. For an error state, those of the state it
    /// was derived from.
    pub steps_done: Vec<String>,
    pub config: Configuration,
    pub causes: Vec<StateCause>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum EdgeKind {
    Step { step: String },
    Error { rule: String, step: String },
    Repair { instruction: String },
}

/// A candidate that generation dropped, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Dropped {
    pub rule: String,
    pub step: String,
    pub part: String,
    pub site: Option<String>,
    /// `indistinguishable`, `collision`, `duplicate`, `not_applicable`.
    pub reason: &'static str,
    pub detail: String,
}

/// The extended assembly graph. Node indices equal class indices.
#[derive(Debug, Clone)]
pub struct ExtendedGraph {
    pub assembly: String,
    /// Longest side of the largest correct state's bounding box, metres.
    pub extent: f64,
    pub graph: DiGraph<State, EdgeKind>,
    pub dropped: Vec<Dropped>,
}

impl ExtendedGraph {
    pub fn states(&self) -> impl Iterator<Item = &State> {
        self.graph.node_weights()
    }

    pub fn state(&self, index: usize) -> &State {
        &self.graph[petgraph::graph::NodeIndex::new(index)]
    }

    pub fn correct_count(&self) -> usize {
        self.states()
            .filter(|s| s.kind == StateKind::Correct)
            .count()
    }
}
