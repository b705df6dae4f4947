//! What generation found that the author should hear about: a step whose
//! error candidates collided and none of which survived, so the detector
//! will learn no mistake for it. A step whose candidates equal states kept
//! for another step is represented by those; one whose candidates only
//! look like the correct state (a symmetric part) has nothing to fix.

use crate::diagnostics::{codes, Diagnostic};
use crate::graph::ExtendedGraph;
use crate::model::Model;
use std::collections::BTreeMap;

/// One warning per step that kept no error state, made none that another
/// step keeps, and lost candidates to collisions; the label counts the
/// candidates by why they were dropped.
pub fn steps_without_errors(model: &Model, graph: &ExtendedGraph) -> Vec<Diagnostic> {
    let mut kept: BTreeMap<&str, usize> = BTreeMap::new();
    for state in graph.states() {
        for c in &state.causes {
            *kept.entry(c.cause.step.as_str()).or_default() += 1;
        }
    }
    let mut dropped: BTreeMap<&str, BTreeMap<&str, usize>> = BTreeMap::new();
    for d in &graph.dropped {
        *dropped
            .entry(d.step.as_str())
            .or_default()
            .entry(d.reason)
            .or_default() += 1;
    }
    let mut out = Vec::new();
    for step in &model.steps {
        let Some(reasons) = dropped.get(step.id.as_str()) else {
            continue;
        };
        if kept.contains_key(step.id.as_str())
            || reasons.contains_key("duplicate")
            || !reasons.contains_key("collision")
        {
            continue;
        }
        let total: usize = reasons.values().sum();
        let counts: Vec<String> = reasons
            .iter()
            .map(|(r, n)| format!("{n} {}", r.replace('_', " ")))
            .collect();
        out.push(
            Diagnostic::warning(
                codes::STEP_WITHOUT_ERRORS,
                step.span,
                match total {
                    1 => format!("step `{}` gets no error states: its one error candidate was dropped", step.id),
                    _ => format!("step `{}` gets no error states: all {total} of its error candidates were dropped", step.id),
                },
            )
            .label(format!("dropped: {}", counts.join(", ")))
            .help("the wrong placements pass more than 1 mm into placed parts: check that this step's mounts lie on their parts' surfaces (`asm::mount-off-surface`) and that the parts' sizes are right; graph.json's `dropped` lists each candidate with its reason"),
        );
    }
    out
}
