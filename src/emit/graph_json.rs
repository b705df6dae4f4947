//! `graph.json` (FORMATS.md): every state with its parts and poses, every
//! edge, and every dropped candidate.

use super::{pose_matrix, round};
use crate::graph::{EdgeKind, ExtendedGraph, State, StateKind};
use crate::model::Model;
use petgraph::visit::EdgeRef;
use serde::Serialize;

pub const FORMAT: &str = "asmc-graph/1";

#[derive(Serialize)]
struct Doc<'a> {
    format: &'static str,
    assembly: &'a str,
    extent_m: f64,
    states: Vec<JsonState<'a>>,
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
    parts: Vec<JsonPart<'a>>,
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

pub fn emit(model: &Model, g: &ExtendedGraph) -> String {
    let states = g
        .states()
        .map(|s| JsonState {
            id: &s.id,
            index: s.index,
            kind: s.kind.as_str(),
            name: &s.name,
            steps_done: &s.steps_done,
            parts: s
                .config
                .placed()
                .map(|(i, pose)| {
                    let part = model.part_of(i);
                    JsonPart {
                        instance: &model.instances[i].name,
                        part: &part.name,
                        type_name: &part.type_name,
                        pose: pose_matrix(pose),
                    }
                })
                .collect(),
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
        })
        .collect();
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
    let mut out = serde_json::to_string_pretty(&doc).expect("graph.json serialises");
    out.push('\n');
    out
}
