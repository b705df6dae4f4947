//! The correct states: every set of done steps closed under `after`,
//! reached one step at a time from `start`, merged by configuration.

use super::config::{ConfigKey, Configuration};
use super::shapes::Shapes;
use crate::model::Model;
use std::collections::{BTreeMap, BTreeSet};

#[derive(Debug, Clone)]
pub struct CorrectState {
    /// Step indices, ascending.
    pub done: BTreeSet<usize>,
    pub config: Configuration,
    pub name: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CorrectEdge {
    pub from: usize,
    pub to: usize,
    pub step: usize,
}

#[derive(Debug, Clone)]
pub struct Lattice {
    pub states: Vec<CorrectState>,
    pub edges: Vec<CorrectEdge>,
    pub keys: BTreeMap<ConfigKey, usize>,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TooManyStates {
    pub limit: usize,
}

impl Lattice {
    /// Breadth first, steps in file order: states come out by the number
    /// of steps done, which is the class order of the detector.
    pub fn build(
        model: &Model,
        shapes: &Shapes,
        max_states: usize,
    ) -> Result<Lattice, TooManyStates> {
        let start = CorrectState {
            done: BTreeSet::new(),
            config: Configuration::start(model),
            name: "start".into(),
        };
        let mut lattice = Lattice {
            keys: BTreeMap::from([(start.config.key(model), 0)]),
            states: vec![start],
            edges: Vec::new(),
        };
        let mut next = 0;
        while next < lattice.states.len() {
            let from = next;
            next += 1;
            for (si, step) in model.steps.iter().enumerate() {
                let state = &lattice.states[from];
                if state.done.contains(&si) || !step.after.iter().all(|a| state.done.contains(a)) {
                    continue;
                }
                let Some(config) = state.config.apply(model, shapes, step) else {
                    continue;
                };
                let key = config.key(model);
                let to = match lattice.keys.get(&key) {
                    Some(&to) => to,
                    None => {
                        if lattice.states.len() >= max_states {
                            return Err(TooManyStates { limit: max_states });
                        }
                        let mut done = state.done.clone();
                        done.insert(si);
                        let name = state_name(model, &done);
                        lattice.keys.insert(key, lattice.states.len());
                        lattice.states.push(CorrectState { done, config, name });
                        lattice.states.len() - 1
                    }
                };
                lattice.edges.push(CorrectEdge { from, to, step: si });
            }
        }
        Ok(lattice)
    }

    pub fn edges_from(&self, state: usize) -> impl Iterator<Item = &CorrectEdge> {
        self.edges.iter().filter(move |e| e.from == state)
    }
}

/// A state is named after its steps that no other done step waits for
/// (`right`, `screw_left+screw_right`), or after the labels of those steps
/// when they have labels (IndustReal's state codes, say).
fn state_name(model: &Model, done: &BTreeSet<usize>) -> String {
    let awaited: BTreeSet<usize> = done.iter().flat_map(|&s| ancestors(model, s)).collect();
    let latest: Vec<String> = done
        .iter()
        .filter(|s| !awaited.contains(s))
        .map(|&s| {
            let step = &model.steps[s];
            match step.labels.first() {
                Some(crate::model::StepLabel::Int(i)) => i.to_string(),
                Some(crate::model::StepLabel::Text(t)) => t.clone(),
                None => step.id.clone(),
            }
        })
        .collect();
    latest.join("+")
}

fn ancestors(model: &Model, step: usize) -> BTreeSet<usize> {
    let mut out = BTreeSet::new();
    let mut stack = model.steps[step].after.clone();
    while let Some(s) = stack.pop() {
        if out.insert(s) {
            stack.extend(model.steps[s].after.iter().copied());
        }
    }
    out
}
