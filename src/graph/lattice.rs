//! The correct states: every set of done steps closed under `after`,
//! reached one step at a time from `start`, merged by configuration.

use super::config::{ConfigKey, Configuration};
use super::shapes::Shapes;
use crate::model::{Model, StepLabel};
use std::collections::{BTreeMap, BTreeSet};

#[derive(Debug, Clone)]
pub struct CorrectState {
    /// Step indices, ascending.
    pub done: BTreeSet<usize>,
    pub config: Configuration,
    pub name: String,
    /// The `label` of the step whose completion (with everything it waits
    /// for, and nothing else) this state is.
    pub label: Option<StepLabel>,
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
            label: None,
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
                        let label = state_label(model, &done);
                        lattice.keys.insert(key, lattice.states.len());
                        lattice.states.push(CorrectState {
                            done,
                            config,
                            name,
                            label,
                        });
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

/// A state is named after its steps that no other done step waits for:
/// `right`, `screw_left+screw_right`.
fn state_name(model: &Model, done: &BTreeSet<usize>) -> String {
    let awaited: BTreeSet<usize> = done.iter().flat_map(|&s| ancestors(model, s)).collect();
    let latest: Vec<&str> = done
        .iter()
        .filter(|s| !awaited.contains(s))
        .map(|&s| model.steps[s].id.as_str())
        .collect();
    latest.join("+")
}

/// A step's `label` belongs to the state in which exactly that step and
/// the steps it waits for are done (IndustReal's state codes, say).
fn state_label(model: &Model, done: &BTreeSet<usize>) -> Option<StepLabel> {
    done.iter().find_map(|&s| {
        let label = model.steps[s].labels.first()?;
        let mut closure = ancestors(model, s);
        closure.insert(s);
        (closure == *done).then(|| label.clone())
    })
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
