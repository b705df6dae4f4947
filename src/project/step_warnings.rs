//! What generation found that the author should hear about: parts that
//! pass into each other once assembled, and a step whose error candidates
//! collided and none of which survived, so the detector will learn no
//! mistake for it. A step whose candidates equal states kept for another
//! step is represented by those; one whose candidates only look like the
//! correct state (a symmetric part), equal a correct state or do not apply
//! has nothing to fix.

use crate::diagnostics::{codes, Diagnostic};
use crate::geometry::bounds::posed_bounds;
use crate::geometry::collision::{models_interpenetrate, penetration_depth};
use crate::geometry::{Aabb, SurfaceModel};
use crate::graph::ExtendedGraph;
use crate::graph::StateKind;
use crate::model::Model;
use std::collections::BTreeMap;

/// Every warning generation gives, in source order.
pub fn generation_warnings(model: &Model, graph: &ExtendedGraph) -> Vec<Diagnostic> {
    let mut out = parts_interpenetrating(model, graph);
    out.extend(steps_without_errors(model, graph));
    out.sort_by_key(|d| (d.primary.span.file, d.primary.span.start));
    out
}

/// One warning per step that kept no error state, made none that another
/// step keeps nor one that is a correct state, and lost candidates to
/// collisions; the message counts the candidates by why they were dropped.
fn steps_without_errors(model: &Model, graph: &ExtendedGraph) -> Vec<Diagnostic> {
    let mut kept: BTreeMap<&str, usize> = BTreeMap::new();
    for state in graph.states() {
        for c in &state.causes {
            *kept.entry(c.cause.step.as_str()).or_default() += 1;
        }
    }
    let mut dropped: BTreeMap<&str, BTreeMap<&str, usize>> = BTreeMap::new();
    // Candidates of a chain are dropped on error states, which say nothing
    // of the step's mounts.
    for d in graph.dropped.iter().filter(|d| d.made_in.is_none()) {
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
        // Without a collision there is nothing to fix: a symmetric part, a
        // rule with nothing to do here. A candidate that is a correct state
        // says the step's placements are symmetric too (the toy car's rear
        // axle, either way round), and its collisions are the placements
        // that are not.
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
        let counts = counts.join(", ");
        out.push(
            Diagnostic::warning(
                codes::STEP_WITHOUT_ERRORS,
                step.span,
                match total {
                    1 => format!("step `{}` gets no error states: its one error candidate was dropped ({counts})", step.id),
                    _ => format!("step `{}` gets no error states: all {total} of its error candidates were dropped ({counts})", step.id),
                },
            )
            .label("no error state is made at this step")
            .help(format!(
                "the wrong placements pass more than {} into placed parts: check that this step's mounts lie on their parts' surfaces (`asm::mount-off-surface`) and that the parts' sizes are right, or, if the parts really go that deep, raise `collision` in the `errors` block; graph.json's `dropped` lists each candidate with its reason",
                millimetres(model.errors.collision)
            )),
        );
    }
    out
}

/// One warning per pair of parts that pass into each other, by more than
/// the `check` block's `interpenetration` depth, in a correct state with
/// every part placed: a mount misplaced or a size wrong, which the error
/// states inherit.
fn parts_interpenetrating(model: &Model, graph: &ExtendedGraph) -> Vec<Diagnostic> {
    let Some(full) = graph
        .states()
        .filter(|s| s.kind == StateKind::Correct)
        .max_by_key(|s| s.config.poses.iter().filter(|p| p.is_some()).count())
    else {
        return Vec::new();
    };
    // The step that placed each instance, where the warning points.
    let mut placed_by = vec![None; model.instances.len()];
    for step in &model.steps {
        for m in &step.matings {
            placed_by[m.moving.instance] = Some(step);
        }
    }
    let placed: Vec<(usize, nalgebra::Isometry3<f64>)> = full
        .config
        .poses
        .iter()
        .enumerate()
        .filter_map(|(i, p)| p.map(|p| (i, p)))
        .collect();
    let part = |i: usize| model.instances[i].part;
    let bounds: Vec<Aabb> = placed
        .iter()
        .map(|(i, pose)| posed_bounds(&graph.meshes[part(*i)], pose))
        .collect();
    // Surface models only for parts whose boxes share some volume: at
    // hundreds of parts most pairs never need one. Not by more than the
    // depth allowed: a small part sunk in a large one lies deeper in it
    // than their boxes overlap.
    let mut surfaces: Vec<Option<Option<SurfaceModel>>> = std::iter::repeat_with(|| None)
        .take(graph.meshes.len())
        .collect();
    let depth_allowed = model.lints.interpenetration;
    let mut out = Vec::new();
    for (k, (a, pose_a)) in placed.iter().enumerate() {
        for (l, (b, pose_b)) in placed.iter().enumerate().skip(k + 1) {
            if !bounds[k].overlaps(&bounds[l], 0.0) {
                continue;
            }
            for p in [part(*a), part(*b)] {
                if surfaces[p].is_none() {
                    surfaces[p] = Some(SurfaceModel::new(&graph.meshes[p]).ok());
                }
            }
            let (Some(Some(sa)), Some(Some(sb))) = (&surfaces[part(*a)], &surfaces[part(*b)])
            else {
                continue;
            };
            if !models_interpenetrate(sa, pose_a, sb, pose_b, depth_allowed) {
                continue;
            }
            // The later of the two steps, where the overlap is made.
            let Some(step) = placed_by[*b].or(placed_by[*a]) else {
                continue;
            };
            let depth = penetration_depth(sa, pose_a, sb, pose_b);
            let (na, nb) = (&model.instances[*a].name, &model.instances[*b].name);
            out.push(
                Diagnostic::warning(
                    codes::PARTS_INTERPENETRATE,
                    step.span,
                    format!("once assembled, `{na}` and `{nb}` pass {} into each other", millimetres(depth)),
                )
                .label("the step that makes them overlap")
                .help(format!(
                    "check the positions and facings of the mounts this step mates, and the parts' sizes: real parts do not overlap, and every error state made from this state inherits it (parts may share up to {}; `check {{ interpenetration … }}` sets that depth)",
                    millimetres(depth_allowed)
                )),
            );
        }
    }
    out
}

/// To a tenth of a millimetre, the precision of the depths measured.
fn millimetres(metres: f64) -> String {
    format!("{:.1} mm", metres * 1000.0)
}
