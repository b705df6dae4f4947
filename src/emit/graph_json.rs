//! `graph.json` (FORMATS.md): every state with its parts and poses, every
//! edge, and every dropped candidate.

use super::{pose_matrix, round};
use crate::graph::config::Configuration;
use crate::graph::{EdgeKind, ExtendedGraph, State, StateKind};
use crate::model::Model;
use petgraph::visit::EdgeRef;
use serde::{Serialize, Serializer};

pub const FORMAT: &str = "asmc-graph/1";

#[derive(Serialize)]
struct Doc<'a> {
    format: &'static str,
    assembly: &'a str,
    extent_m: f64,
    states: States<'a>,
    edges: Vec<JsonEdge<'a>>,
    dropped: Vec<JsonDropped<'a>>,
}

#[derive(Serialize)]
struct JsonState<'a> {
    id: &'a str,
    index: usize,
    kind: &'static str,
    name: &'a str,
    steps_done: &'a [String],
    parts: Parts<'a>,
    occupied: Vec<String>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    causes: Vec<JsonCause<'a>>,
}

#[derive(Serialize)]
struct JsonPart<'a> {
    instance: &'a str,
    part: &'a str,
    #[serde(rename = "type")]
    type_name: &'a str,
    pose: [[f64; 4]; 4],
}

#[derive(Serialize)]
pub struct JsonCause<'a> {
    pub rule: &'a str,
    pub category: &'a str,
    pub step: &'a str,
    pub part: &'a str,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub site: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub expected: Option<&'a str>,
    pub message: &'a str,
    pub repair: &'a str,
    /// The correct states before and after the intended step.
    pub from: String,
    pub to: String,
}

#[derive(Serialize)]
struct JsonEdge<'a> {
    from: &'a str,
    to: &'a str,
    kind: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    step: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rule: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    instruction: Option<&'a str>,
}

#[derive(Serialize)]
struct JsonDropped<'a> {
    rule: &'a str,
    step: &'a str,
    part: &'a str,
    #[serde(skip_serializing_if = "Option::is_none")]
    site: Option<&'a str>,
    reason: &'static str,
    detail: &'a str,
}

pub fn causes_of<'a>(g: &'a ExtendedGraph, s: &'a State) -> Vec<JsonCause<'a>> {
    s.causes
        .iter()
        .map(|c| JsonCause {
            rule: &c.cause.rule,
            category: &c.cause.category,
            step: &c.cause.step,
            part: &c.cause.part,
            site: c.cause.site.as_deref(),
            expected: c.cause.expected.as_deref(),
            message: &c.cause.message,
            repair: &c.cause.repair,
            from: g.state(c.from).id.clone(),
            to: g.state(c.to).id.clone(),
        })
        .collect()
}

/// Every state, serialised one at a time: at hundreds of parts the
/// document is hundreds of megabytes, and is written without being held.
struct States<'a> {
    model: &'a Model,
    g: &'a ExtendedGraph,
}

impl Serialize for States<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_seq(self.g.states().map(|s| json_state(self.model, self.g, s)))
    }
}

/// The placed parts of a state with their poses, serialised as they come.
struct Parts<'a> {
    model: &'a Model,
    config: &'a Configuration,
}

impl Serialize for Parts<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let model = self.model;
        serializer.collect_seq(self.config.placed().map(|(i, pose)| {
            let part = model.part_of(i);
            JsonPart {
                instance: &model.instances[i].name,
                part: &part.name,
                type_name: &part.type_name,
                pose: pose_matrix(pose),
            }
        }))
    }
}

fn json_state<'a>(model: &'a Model, g: &'a ExtendedGraph, s: &'a State) -> JsonState<'a> {
    JsonState {
        id: &s.id,
        index: s.index,
        kind: s.kind.as_str(),
        name: &s.name,
        steps_done: &s.steps_done,
        parts: Parts {
            model,
            config: &s.config,
        },
        occupied: {
            let mut o: Vec<String> = s
                .config
                .occupied
                .iter()
                .map(|&m| model.mount_name(m))
                .collect();
            o.sort();
            o
        },
        causes: if s.kind == StateKind::Error {
            causes_of(g, s)
        } else {
            Vec::new()
        },
    }
}

/// `graph.json` as a string (for `asmc graph --format json` and tests).
pub fn emit(model: &Model, g: &ExtendedGraph) -> String {
    let mut out = Vec::new();
    write(model, g, &mut out).expect("writing to memory cannot fail");
    String::from_utf8(out).expect("serde_json writes UTF-8")
}

/// `graph.json`, streamed to `out`.
pub fn write(
    model: &Model,
    g: &ExtendedGraph,
    out: &mut impl std::io::Write,
) -> std::io::Result<()> {
    let states = States { model, g };
    let edges = g
        .graph
        .edge_references()
        .map(|e| {
            let (from, to) = (&g.graph[e.source()].id, &g.graph[e.target()].id);
            let (kind, step, rule, instruction) = match e.weight() {
                EdgeKind::Step { step } => ("step", Some(step.as_str()), None, None),
                EdgeKind::Error { rule, step } => {
                    ("error", Some(step.as_str()), Some(rule.as_str()), None)
                }
                EdgeKind::Repair { instruction } => {
                    ("repair", None, None, Some(instruction.as_str()))
                }
            };
            JsonEdge {
                from,
                to,
                kind,
                step,
                rule,
                instruction,
            }
        })
        .collect();
    let dropped = g
        .dropped
        .iter()
        .map(|d| JsonDropped {
            rule: &d.rule,
            step: &d.step,
            part: &d.part,
            site: d.site.as_deref(),
            reason: d.reason,
            detail: &d.detail,
        })
        .collect();
    let doc = Doc {
        format: FORMAT,
        assembly: &g.assembly,
        extent_m: round(g.extent),
        states,
        edges,
        dropped,
    };
    serde_json::to_writer_pretty(&mut *out, &doc)?;
    out.write_all(b"\n")
}
