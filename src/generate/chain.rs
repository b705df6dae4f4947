//! Chained errors (`errors { depth N }`, docs/language.md#chained-errors):
//! which steps the user can go on with after a mistake, so that the rules
//! run again on the error states of the depth before.

use super::error_state::ErrorState;
use crate::geometry::Aabb;
use crate::graph::config::Configuration;
use crate::graph::lattice::{CorrectEdge, Lattice};
use crate::graph::shapes::Shapes;
use crate::model::Model;
use std::ops::Range;

/// What the rules run on: the step of a correct edge, done on the edge's
/// `from` (`on: None`) or on an error state standing in for it.
pub(super) struct Work {
    pub edge: CorrectEdge,
    pub on: Option<OnError>,
}

/// An error state a chain goes on from, with the step of the work done
/// right on it (`intended`, the state the rules' candidates are compared
/// with) and its world box, for the rules' `extent`.
pub(super) struct OnError {
    /// Index into the error states.
    pub error: usize,
    pub intended: Configuration,
    pub bounds: Option<Aabb>,
}

/// The work of the next depth: for each error state of `made` (those the
/// depth before made), in order, each step that can come next from it.
///
/// An error state `e` made by a cause on `u -> v` stands in for `v`: the
/// user carries on after the mistake. Where `e` already holds the parts of
/// a step leaving `v` (an omission did that step instead of the skipped
/// one), it stands in for the state after that step too ([`carried_on`]).
/// The steps that can come next are the steps leaving that correct state
/// which can be done on `e` as written: their parts are not placed in `e`,
/// their targets are, and every mount they occupy is free. Each step is
/// taken once per error state, for the first of its causes that offers it.
pub(super) fn next_work(
    model: &Model,
    shapes: &Shapes,
    lattice: &Lattice,
    errors: &[ErrorState],
    made: Range<usize>,
) -> Vec<Work> {
    let mut out = Vec::new();
    for error in made {
        let e = &errors[error];
        let mut bounds = None;
        let mut taken: Vec<usize> = Vec::new();
        for cause in &e.causes {
            let w = carried_on(model, lattice, &e.config, cause.to);
            for &edge in lattice.edges_from(w) {
                if taken.contains(&edge.step) {
                    continue;
                }
                taken.push(edge.step);
                let Some(intended) = e.config.apply(model, shapes, &model.steps[edge.step]) else {
                    continue;
                };
                let bounds = *bounds.get_or_insert_with(|| e.config.bounds(model, shapes));
                out.push(Work {
                    edge,
                    on: Some(OnError {
                        error,
                        intended,
                        bounds,
                    }),
                });
            }
        }
    }
    out
}

/// The correct state `v` advanced along each step leaving it whose parts
/// `e` already places, as far as that goes.
fn carried_on(model: &Model, lattice: &Lattice, e: &Configuration, v: usize) -> usize {
    let mut w = v;
    while let Some(edge) = lattice.edges_from(w).find(|edge| {
        model.steps[edge.step]
            .added()
            .iter()
            .all(|&i| e.is_placed(i))
    }) {
        w = edge.to;
    }
    w
}
