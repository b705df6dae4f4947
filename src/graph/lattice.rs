//! The correct states: every set of done steps closed under `after`,
//! reached one step at a time from `start`, merged by configuration.

use super::config::{ConfigKey, Configuration, KeyIndex, TypeRanks};
use super::shapes::Shapes;
use crate::geometry::{bounds::posed_bounds, Aabb};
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
    /// World box of the placed parts (`Configuration::bounds`), kept here
    /// because every edge from the state needs it: built from the parent's
    /// box and the new parts' alone, which gives the same box, since
    /// merging boxes is exact and in any order.
    pub bounds: Option<Aabb>,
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
    pub keys: KeyIndex,
    /// The types that the keys are made of.
    pub types: TypeRanks,
    /// Indices into `edges` of the edges leaving each state, in order.
    out: Vec<Vec<usize>>,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TooManyStates {
    pub limit: usize,
}

impl Lattice {
    /// The correct state of `config`, whose key is `key`.
    pub fn state_with(&self, key: &ConfigKey, config: &Configuration) -> Option<usize> {
        self.keys.find(key, |s| {
            self.states[s].config.same_placement(config, &self.types)
        })
    }

    /// Breadth first, steps in file order: states come out by the number
    /// of steps done, which is the class order of the detector.
    pub fn build(
        model: &Model,
        shapes: &Shapes,
        max_states: usize,
    ) -> Result<Lattice, TooManyStates> {
        let config = Configuration::start(model);
        let start = CorrectState {
            done: BTreeSet::new(),
            bounds: config.bounds(model, shapes),
            config,
            name: "start".into(),
            label: None,
        };
        let types = TypeRanks::new(model);
        let mut keys = KeyIndex::default();
        keys.insert(&start.config.key(&types), 0);
        let mut lattice = Lattice {
            keys,
            types,
            states: vec![start],
            edges: Vec::new(),
            out: vec![Vec::new()],
        };
        let closures = closure_sizes(model);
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
                let key = config.key(&lattice.types);
                let found = lattice.state_with(&key, &config);
                let to = match found {
                    Some(to) => to,
                    None => {
                        if lattice.states.len() >= max_states {
                            return Err(TooManyStates { limit: max_states });
                        }
                        let mut done = state.done.clone();
                        done.insert(si);
                        let name = state_name(model, &done);
                        let label = state_label(model, &closures, &done);
                        let bounds = config
                            .placed()
                            .filter(|&(i, _)| !state.config.is_placed(i))
                            .map(|(i, pose)| posed_bounds(&shapes.of(model, i).mesh, pose))
                            .fold(state.bounds, |b, new| {
                                Some(b.map_or(new, |b: Aabb| b.merged(&new)))
                            });
                        lattice.keys.insert(&key, lattice.states.len());
                        lattice.states.push(CorrectState {
                            done,
                            config,
                            name,
                            label,
                            bounds,
                        });
                        lattice.out.push(Vec::new());
                        lattice.states.len() - 1
                    }
                };
                lattice.out[from].push(lattice.edges.len());
                lattice.edges.push(CorrectEdge { from, to, step: si });
            }
        }
        Ok(lattice)
    }

    pub fn edges_from(&self, state: usize) -> impl Iterator<Item = &CorrectEdge> {
        self.out[state].iter().map(|&e| &self.edges[e])
    }
}

/// A state is named after its steps that no other done step waits for:
/// `right`, `screw_left+screw_right`. The done steps are closed under
/// `after`, so a step that some done step waits for at all is one that a
/// done step names in its own `after`.
fn state_name(model: &Model, done: &BTreeSet<usize>) -> String {
    let awaited: BTreeSet<usize> = done
        .iter()
        .flat_map(|&s| model.steps[s].after.iter().copied())
        .collect();
    let latest: Vec<&str> = done
        .iter()
        .filter(|s| !awaited.contains(s))
        .map(|&s| model.steps[s].id.as_str())
        .collect();
    latest.join("+")
}

/// A step's `label` belongs to the state in which exactly that step and
/// the steps it waits for are done (IndustReal's state codes, say). The
/// done steps are closed under `after`, so that step's closure lies within
/// them and is all of them when it is as large.
fn state_label(
    model: &Model,
    closures: &BTreeMap<usize, usize>,
    done: &BTreeSet<usize>,
) -> Option<StepLabel> {
    done.iter().find_map(|&s| {
        let label = model.steps[s].labels.first()?;
        (closures.get(&s) == Some(&done.len())).then(|| label.clone())
    })
}

/// For each labelled step, how many steps its closure holds (itself and
/// every step it waits for).
fn closure_sizes(model: &Model) -> BTreeMap<usize, usize> {
    (0..model.steps.len())
        .filter(|&s| !model.steps[s].labels.is_empty())
        .map(|s| (s, ancestors(model, s).len() + 1))
        .collect()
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
