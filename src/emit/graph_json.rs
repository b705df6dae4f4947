//! `graph.json` (FORMATS.md): every state with its parts and poses, every
//! edge, and every dropped candidate.

use super::layout::Lines;
use super::ordered::{plain, write_in_order};
use super::{pose_matrix, round};
use crate::graph::{EdgeKind, ExtendedGraph, State, StateKind};
use crate::model::Model;
use petgraph::visit::EdgeRef;
use serde::Serialize;

pub const FORMAT: &str = "asmc-graph/1";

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

/// One state, at the indentation of the `states` list.
fn state(model: &Model, g: &ExtendedGraph, s: &State, out: &mut Vec<u8>) {
    let mut occupied: Vec<String> = s
        .config
        .occupied
        .iter()
        .map(|&m| model.mount_name(m))
        .collect();
    occupied.sort();
    let parts = s.config.placed().map(|(i, pose)| {
        let part = model.part_of(i);
        JsonPart {
            instance: &model.instances[i].name,
            part: &part.name,
            type_name: &part.type_name,
            pose: pose_matrix(pose),
        }
    });
    let mut o = Lines::open(out, 2);
    o.field("id", &s.id);
    o.field("index", &s.index);
    o.field("kind", &s.kind.as_str());
    o.field("name", &s.name);
    o.field("steps_done", &&*s.steps_done);
    o.list("parts", parts);
    o.field("occupied", &occupied);
    if s.kind == StateKind::Error {
        o.list("causes", causes_of(g, s).into_iter());
    }
    o.close();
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
    out: &mut (impl std::io::Write + Send),
) -> std::io::Result<()> {
    let mut head = Vec::new();
    let mut doc = Lines::open(&mut head, 0);
    doc.field("format", &FORMAT);
    doc.field("assembly", &g.assembly);
    doc.field("extent_m", &round(g.extent));
    doc.key("states");
    head.push(b'[');
    out.write_all(&head)?;
    let states: Vec<&State> = g.states().collect();
    write_in_order(
        &states,
        out,
        |s, buf| {
            buf.extend_from_slice(if s.index == 0 { b"\n    " } else { b",\n    " });
            state(model, g, s, buf);
        },
        plain,
    )?;
    let edges = g.graph.edge_references().map(|e| {
        let (from, to) = (&g.graph[e.source()].id, &g.graph[e.target()].id);
        let (kind, step, rule, instruction) = match e.weight() {
            EdgeKind::Step { step } => ("step", Some(step.as_str()), None, None),
            EdgeKind::Error { rule, step } => {
                ("error", Some(step.as_str()), Some(rule.as_str()), None)
            }
            EdgeKind::Repair { instruction } => ("repair", None, None, Some(instruction.as_str())),
        };
        JsonEdge {
            from,
            to,
            kind,
            step,
            rule,
            instruction,
        }
    });
    let dropped = g.dropped.iter().map(|d| JsonDropped {
        rule: &d.rule,
        step: &d.step,
        part: &d.part,
        site: d.site.as_deref(),
        reason: d.reason,
        detail: &d.detail,
    });
    let mut tail = b"\n  ]".to_vec();
    let mut doc = Lines::resume(&mut tail, 0);
    doc.list("edges", edges);
    doc.list("dropped", dropped);
    doc.close();
    tail.push(b'\n');
    out.write_all(&tail)
}
