//! The skipping actions: `omit` (the step, `N` steps in a row, or every
//! step until a named one) and `early` (a step done before one it waits
//! for). Each does a later step in `u`, where `u` holds what it needs.

use super::context::EdgeContext;
use crate::graph::config::Configuration;
use std::collections::BTreeSet;

/// A step done in `u`, or why it cannot be.
pub type Done = (usize, Result<Configuration, String>);

/// `omit`: for each step leaving `v` that can be done in `u`, that step
/// applied to `u`. Returns the skipped-to step with its configuration.
pub fn omit(cx: &EdgeContext) -> Vec<(usize, Configuration)> {
    cx.next_steps()
        .into_iter()
        .filter_map(|step| done_in_u(cx, step).ok().map(|c| (step, c)))
        .collect()
}

/// `omit N`: the edge's step and the `n - 1` steps after it skipped, along
/// every path of correct steps from `v`; each step that comes next, done in
/// `u`. `Err` when the steps run out first.
pub fn omit_count(cx: &EdgeContext, n: usize) -> Result<Vec<Done>, String> {
    let mut frontier: BTreeSet<usize> = BTreeSet::from([cx.edge.to]);
    // Stops where the steps run out, so that a huge `N` costs nothing.
    for _ in 1..n {
        if frontier.is_empty() {
            break;
        }
        frontier = frontier
            .iter()
            .flat_map(|&s| cx.lattice.edges_from(s).map(|e| e.to))
            .collect();
    }
    let mut seen = BTreeSet::new();
    let out: Vec<Done> = frontier
        .iter()
        .flat_map(|&s| cx.lattice.edges_from(s).map(|e| e.step))
        .filter(|&step| seen.insert(step))
        .map(|step| (step, done_in_u(cx, step)))
        .collect();
    if out.is_empty() {
        return Err(format!(
            "no step is left to do after skipping {n} steps from `{}` on",
            cx.step().id
        ));
    }
    Ok(out)
}

/// `omit until STEP`: every step from the edge's up to `name` skipped, and
/// `name` done in `u`. `Err` when `name` does not come after the edge's step.
pub fn omit_until(cx: &EdgeContext, name: &str) -> Result<Vec<Done>, String> {
    let Some(target) = cx.model.steps.iter().position(|s| s.id == name) else {
        return Err(format!("there is no step `{name}`"));
    };
    if target == cx.edge.step {
        return Err(format!("`until {name}` names the step being skipped"));
    }
    if !comes_after_v(cx, target) {
        return Err(format!(
            "step `{name}` does not come after `{}`",
            cx.step().id
        ));
    }
    Ok(vec![(target, done_in_u(cx, target))])
}

/// `early`: each step that waits for the edge's step (directly or through
/// others), done in `u` instead.
pub fn early(cx: &EdgeContext) -> Vec<Done> {
    let own = cx.edge.step;
    (0..cx.model.steps.len())
        .filter(|&w| w != own && cx.waits_for(w, own))
        .map(|w| (w, done_in_u(cx, w)))
        .collect()
}

/// Whether some path of correct steps from `v` takes `step`.
fn comes_after_v(cx: &EdgeContext, step: usize) -> bool {
    let mut seen = vec![false; cx.lattice.states.len()];
    let mut stack = vec![cx.edge.to];
    seen[cx.edge.to] = true;
    while let Some(state) = stack.pop() {
        for e in cx.lattice.edges_from(state) {
            if e.step == step {
                return true;
            }
            if !seen[e.to] {
                seen[e.to] = true;
                stack.push(e.to);
            }
        }
    }
    false
}

/// `step` done in `u`: its parts are not placed there, and its first
/// target is on a part placed in `u` and free.
fn done_in_u(cx: &EdgeContext, step: usize) -> Result<Configuration, String> {
    let (model, u) = (cx.model, cx.u());
    let t = &model.steps[step];
    if let Some(&i) = t.added().iter().find(|&&i| u.is_placed(i)) {
        return Err(format!("{} is already placed", model.instances[i].name));
    }
    let target = t.matings[0].target;
    if !u.is_placed(target.instance) {
        return Err(format!(
            "step `{}` mounts on {}, which is not placed yet",
            t.id, model.instances[target.instance].name
        ));
    }
    if u.occupied.contains(&target) {
        return Err(format!("{} is taken", model.mount_name(target)));
    }
    u.apply(model, cx.shapes, t).ok_or_else(|| {
        format!(
            "step `{}` cannot be done here: a mount it uses is taken or a part it needs is not placed",
            t.id
        )
    })
}
