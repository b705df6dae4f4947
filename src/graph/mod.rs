//! The assembly graph: configurations, the lattice of correct states, and
//! the extended graph's types (states, causes, edges) that generation
//! (`generate`) fills with the error states and the repair edges back.

pub mod config;
pub mod lattice;
mod poses;
pub mod shapes;

use config::Configuration;
use petgraph::graph::DiGraph;

/// Why an error state exists: one rule on one step.
#[derive(Debug, Clone, PartialEq)]
pub struct Cause {
    /// `std.wrong_location`.
    pub rule: String,
    pub category: String,
    pub step: String,
    pub part: String,
    pub site: Option<String>,
    pub expected: Option<String>,
    pub message: String,
    pub repair: String,
}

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
    /// Index of the state before the step: a correct state, or for a
    /// chained error the error state the step was done in.
    pub from: usize,
    /// Index of the correct state the step should have reached (in a
    /// chain: where the whole chain, done right, would be).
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
    /// An external label (`label` on a step), for correct states.
    pub label: Option<crate::model::StepLabel>,
    /// Step ids, in file order. For an error state, those of the state it
    /// was derived from.
    pub steps_done: std::sync::Arc<[String]>,
    pub config: Configuration,
    pub causes: Vec<StateCause>,
}

impl State {
    /// The repair instructions of the state's causes, each once, in cause
    /// order (empty for a correct state).
    pub fn repairs(&self) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for c in &self.causes {
            if !out.contains(&c.cause.repair) {
                out.push(c.cause.repair.clone());
            }
        }
        out
    }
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
    /// In a chain, the error state the step was done in.
    pub made_in: Option<usize>,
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
    /// Each part's mesh in metres (primitives triangulated), indexed like
    /// `Model::parts`, for the artifacts that need geometry.
    pub meshes: Vec<std::sync::Arc<crate::geometry::TriMesh>>,
}

impl ExtendedGraph {
    pub fn states(&self) -> impl Iterator<Item = &State> {
        self.graph.node_weights()
    }

    pub fn state(&self, index: usize) -> &State {
        &self.graph[petgraph::graph::NodeIndex::new(index)]
    }

    /// The instances the state's newest step placed: for a correct state
    /// the step of its first incoming edge, for an error state what the
    /// error placed. Empty for the start.
    pub fn newest(&self, index: usize) -> Vec<usize> {
        let s = self.state(index);
        let before = match s.kind {
            StateKind::Error => Some(s.causes[0].from),
            StateKind::Correct => self
                .graph
                .edges_directed(
                    petgraph::graph::NodeIndex::new(index),
                    petgraph::Direction::Incoming,
                )
                .filter(|e| matches!(e.weight(), EdgeKind::Step { .. }))
                .map(|e| petgraph::visit::EdgeRef::source(&e).index())
                .min(),
        };
        let Some(before) = before else {
            return Vec::new();
        };
        let before = &self.state(before).config;
        s.config
            .placed()
            .map(|(i, _)| i)
            .filter(|&i| !before.is_placed(i))
            .collect()
    }

    pub fn correct_count(&self) -> usize {
        self.states()
            .filter(|s| s.kind == StateKind::Correct)
            .count()
    }
}
