//! `runtime.json`: the tables the runtime loads (docs/formats.md#runtimejson), through the
//! same structs the runtime reads.

use super::json_layout::laid_out;
use crate::graph::{EdgeKind, ExtendedGraph, StateKind};
use crate::model::{Model, StepLabel};
use crate::runtime::tables::{
    self, ClassEntry, ClassKind, InputSize, Label, RuntimeTables, VoteConfig,
};
use petgraph::graph::NodeIndex;
use petgraph::visit::EdgeRef;

/// StateYOLO confirms a state after about a second of frames (docs/design.md#from-detections-to-events).
pub const DEFAULT_VOTE: VoteConfig = VoteConfig {
    window: 15,
    min_agreement: 0.6,
};

/// The tables; `pictures` when the build writes a picture of every state
/// ([`picture_path`]).
pub fn tables(model: &Model, g: &ExtendedGraph, pictures: bool) -> RuntimeTables {
    let classes = g
        .states()
        .map(|s| {
            let out = g.graph.edges(NodeIndex::new(s.index));
            let (mut next, mut errors) = (Vec::new(), Vec::new());
            for e in out {
                match e.weight() {
                    EdgeKind::Step { .. } => next.push(e.target().index()),
                    EdgeKind::Error { .. } => errors.push(e.target().index()),
                    EdgeKind::Repair { .. } => {}
                }
            }
            next.sort();
            next.dedup();
            errors.sort();
            errors.dedup();
            let first = s.causes.first();
            let steps = g
                .graph
                .edges(NodeIndex::new(s.index))
                .filter_map(|e| match e.weight() {
                    EdgeKind::Step { step } => Some(tables::NextStep {
                        step: step.clone(),
                        title: model
                            .steps
                            .iter()
                            .find(|d| &d.id == step)
                            .and_then(|d| d.title.clone())
                            .unwrap_or_else(|| step.clone()),
                        to: e.target().index(),
                    }),
                    _ => None,
                })
                .collect::<Vec<_>>();
            let repair = (s.kind == StateKind::Error).then(|| s.repairs());
            ClassEntry {
                index: s.index,
                state: s.id.clone(),
                kind: match s.kind {
                    StateKind::Correct => ClassKind::Correct,
                    StateKind::Error => ClassKind::Error,
                },
                name: s.name.clone(),
                label: s.label.as_ref().map(|l| match l {
                    StepLabel::Int(i) => Label::Number(*i),
                    StepLabel::Text(t) => Label::Text(t.clone()),
                }),
                present: (0..model.instances.len())
                    .map(|i| u8::from(s.config.is_placed(i)))
                    .collect(),
                next,
                errors,
                repair,
                return_to: first.map(|c| c.from),
                then: first.map(|c| c.to),
                cause: first.map(|c| tables::CauseEntry {
                    rule: c.cause.rule.clone(),
                    category: c.cause.category.clone(),
                    step: c.cause.step.clone(),
                    part: c.cause.part.clone(),
                    site: c.cause.site.clone(),
                    expected: c.cause.expected.clone(),
                    message: Some(c.cause.message.clone()),
                    repair: Some(c.cause.repair.clone()),
                }),
                done: Some(s.steps_done.len()),
                steps: sorted_by_class(steps),
                picture: pictures.then(|| picture_path(&s.id)),
            }
        })
        .collect();
    RuntimeTables {
        format: tables::FORMAT.to_string(),
        assembly: model.name.clone(),
        build_id: None,
        parts: model.instances.iter().map(|i| i.name.clone()).collect(),
        classes,
        start: 0,
        prev_state_encoding: "one_hot".into(),
        vote: DEFAULT_VOTE,
        input: InputSize {
            width: model.render.image.0,
            height: model.render.image.1,
        },
        steps_total: Some(model.steps.len()),
    }
}

/// Where a state's picture lies in the build directory.
pub fn picture_path(state: &str) -> String {
    format!("{}/{state}.png", tables::PICTURES_DIR)
}

/// petgraph lists a node's edges newest first; the file lists them in
/// class order, which does not depend on how the graph was built.
fn sorted_by_class(mut steps: Vec<tables::NextStep>) -> Vec<tables::NextStep> {
    steps.sort_by(|a, b| (a.to, &a.step).cmp(&(b.to, &b.step)));
    steps
}

/// `runtime.json`, a class per line: pretty printed to the last entry,
/// the `present` lists made it 72 MB at 800 parts.
pub fn emit(model: &Model, g: &ExtendedGraph, pictures: bool, build_id: &str) -> String {
    let tables = RuntimeTables {
        build_id: Some(build_id.to_string()),
        ..tables(model, g, pictures)
    };
    String::from_utf8(laid_out(&tables, 2)).expect("serde_json writes UTF-8")
}
