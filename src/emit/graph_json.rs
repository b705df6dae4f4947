//! `graph.json` (docs/formats.md#graphjson): every state with its parts and poses, every
//! edge, and every dropped candidate.

use super::json_layout::{compact, compact_open, Lines};
use super::ordered::{plain, write_in_order};
use super::pose_text::write_pose;
use super::round;
use crate::graph::{EdgeKind, ExtendedGraph, State, StateKind};
use crate::model::{Model, MountAt};
use petgraph::visit::EdgeRef;
use serde::Serialize;

pub const FORMAT: &str = "asmc-graph/1";

/// The text that every state repeats, made once: the start of each
/// instance's entry in `parts`, and each mount's name with its place in
/// name order (`occupied` is sorted by name).
struct Texts {
    /// `{"instance":…,"part":…,"type":…,"pose":` per instance.
    part_prefixes: Vec<Vec<u8>>,
    /// Index of each instance's first mount in `mount_names`.
    first_mount: Vec<usize>,
    /// Each mount's name as a JSON string, instance by instance.
    mount_names: Vec<Vec<u8>>,
    /// Each mount's rank in name order.
    mount_rank: Vec<u32>,
    /// Mounts in name order.
    by_rank: Vec<usize>,
}

impl Texts {
    fn new(model: &Model) -> Texts {
        #[derive(Serialize)]
        struct Named<'a> {
            instance: &'a str,
            part: &'a str,
            #[serde(rename = "type")]
            type_name: &'a str,
        }
        let mut texts = Texts {
            part_prefixes: Vec::new(),
            first_mount: Vec::new(),
            mount_names: Vec::new(),
            mount_rank: Vec::new(),
            by_rank: Vec::new(),
        };
        let mut names = Vec::new();
        for i in 0..model.instances.len() {
            let part = model.part_of(i);
            let mut text = Vec::new();
            let named = Named {
                instance: &model.instances[i].name,
                part: &part.name,
                type_name: &part.type_name,
            };
            compact_open(&mut text, &named);
            text.extend_from_slice(b",\"pose\":");
            texts.part_prefixes.push(text);
            texts.first_mount.push(names.len());
            names.extend(
                (0..part.mounts.len())
                    .map(|mount| model.mount_name(MountAt { instance: i, mount })),
            );
        }
        texts.by_rank = (0..names.len()).collect();
        texts.by_rank.sort_by(|&a, &b| names[a].cmp(&names[b]));
        texts.mount_rank = vec![0; names.len()];
        for (rank, &m) in texts.by_rank.iter().enumerate() {
            texts.mount_rank[m] = rank as u32;
        }
        texts.mount_names = names
            .iter()
            .map(|n| {
                let mut text = Vec::new();
                compact(&mut text, n);
                text
            })
            .collect();
        texts
    }

    /// The occupied mounts of a state as a JSON list, in name order.
    fn write_occupied(&self, out: &mut Vec<u8>, occupied: impl Iterator<Item = MountAt>) {
        let mut ranks: Vec<u32> = occupied
            .map(|m| self.mount_rank[self.first_mount[m.instance] + m.mount])
            .collect();
        ranks.sort_unstable();
        out.push(b'[');
        for (k, &rank) in ranks.iter().enumerate() {
            if k > 0 {
                out.push(b',');
            }
            out.extend_from_slice(&self.mount_names[self.by_rank[rank as usize]]);
        }
        out.push(b']');
    }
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
    /// The states before and after the intended step: correct states, but
    /// for a chained error `from` is the error state it was made in.
    pub from: String,
    pub to: String,
    /// A chained error: the errors before it, first to last, each the error
    /// state made and its first cause's rule and step. Empty (and left out)
    /// for an error made on a correct state.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub chain: Vec<JsonLink<'a>>,
}

#[derive(Serialize)]
pub struct JsonLink<'a> {
    pub state: &'a str,
    pub rule: &'a str,
    pub step: &'a str,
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
    #[serde(skip_serializing_if = "Option::is_none")]
    made_in: Option<&'a str>,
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
            chain: chain_of(g, c.from),
        })
        .collect()
}

/// The error states a cause made in `from` follows, along each one's first
/// cause back to the correct state, first to last.
fn chain_of(g: &ExtendedGraph, from: usize) -> Vec<JsonLink<'_>> {
    let mut out = Vec::new();
    let mut at = g.state(from);
    while at.kind == StateKind::Error {
        let first = &at.causes[0];
        out.push(JsonLink {
            state: &at.id,
            rule: &first.cause.rule,
            step: &first.cause.step,
        });
        at = g.state(first.from);
    }
    out.reverse();
    out
}

/// One state, at the indentation of the `states` list.
fn state(g: &ExtendedGraph, texts: &Texts, s: &State, out: &mut Vec<u8>) {
    let mut o = Lines::open(out, 2);
    o.field("id", &s.id);
    o.field("index", &s.index);
    o.field("kind", &s.kind.as_str());
    o.field("name", &s.name);
    o.field("steps_done", &&*s.steps_done);
    o.list_with("parts", s.config.placed(), |out, (i, pose)| {
        out.extend_from_slice(&texts.part_prefixes[i]);
        write_pose(out, pose);
        out.push(b'}');
    });
    o.field_with("occupied", |out| {
        texts.write_occupied(out, s.config.occupied.iter().copied());
    });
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
    let texts = Texts::new(model);
    write_in_order(
        &states,
        out,
        |s, buf| {
            buf.extend_from_slice(if s.index == 0 { b"\n    " } else { b",\n    " });
            state(g, &texts, s, buf);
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
        made_in: d.made_in.map(|e| g.state(e).id.as_str()),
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
