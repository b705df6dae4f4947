//! The generation stage: the extended graph of an assembly, its lattice of
//! correct states (`graph`) extended with the error states the rules
//! (`rules`) make.
//!
//! Error-state generation (docs/language.md#error-state-generation): every
//! rule on every correct edge; candidates equal to a correct state, visually
//! indistinguishable from the intended one, or colliding are dropped with a
//! reason; equal candidates merge and keep every cause. With `depth N`,
//! the rules run again on the error states of the depth before (`chain`).

mod chain;
mod error_state;
mod names;

use crate::geometry::bounds::transform_aabb;
use crate::geometry::collision::models_interpenetrate;
use crate::geometry::distinguish::{group_pose_difference_below, DifferenceMemo, Placement};
use crate::geometry::{Aabb, MeshError, MirrorMemo, SimilarityCache};
use crate::graph::config::{ConfigKey, Configuration, KeyIndex};
use crate::graph::lattice::Lattice;
use crate::graph::shapes::Shapes;
use crate::graph::{Cause, Dropped, EdgeKind, ExtendedGraph, State, StateCause, StateKind};
use crate::interpreter::{run_rule, Before, EdgeContext, Generated};
use crate::model::Model;
use chain::Work;
use error_state::ErrorState;
use petgraph::graph::{DiGraph, NodeIndex};
use rayon::prelude::*;
use std::cell::OnceCell;
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

#[derive(Debug, Clone)]
pub struct BuildOptions {
    /// More states than this is an error, not a hang (docs/language.md#correct-states).
    pub max_states: usize,
}

impl Default for BuildOptions {
    fn default() -> Self {
        BuildOptions { max_states: 10_000 }
    }
}

/// States times instances a build may hold. States share the poses they
/// do not change (see `poses.rs`), so this bounds the artifacts rather than
/// memory: `graph.json` and the render jobs list a pose per placed part of
/// every state, about 2 GB at this count, and an assembly of many instances
/// reaches it long before `--max-states`.
pub const MAX_POSES: usize = 16 << 20;

#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    #[error("the assembly has more than {limit} states; raise --max-states or constrain the steps with `after`")]
    TooManyStates { limit: usize },
    #[error(
        "the assembly has more than {states} states of {instances} part instances each, more \
         than the {MAX_POSES} part poses a build may hold; constrain the steps with `after` or \
         split the assembly"
    )]
    TooManyPoses { states: usize, instances: usize },
    #[error("{}", too_many_errors(*.limit, *.correct, *.depth, *.at_depth, .rule, *.count))]
    TooManyErrorStates {
        limit: usize,
        correct: usize,
        depth: usize,
        /// Error states of `depth`, the one past the limit included.
        at_depth: usize,
        /// The rule that made most of them, and how many.
        rule: String,
        count: usize,
    },
    #[error("a part's geometry is unusable: {0}")]
    Mesh(#[from] MeshError),
    #[error("rule `{rule}` failed on step `{step}`: {message}")]
    Rule {
        rule: String,
        step: String,
        message: String,
    },
}

fn too_many_errors(
    limit: usize,
    correct: usize,
    depth: usize,
    at_depth: usize,
    rule: &str,
    count: usize,
) -> String {
    let fix = if depth > 1 {
        "lower `depth` in the `errors` block, select fewer rules"
    } else {
        "select fewer rules in the `errors` block, constrain the steps with `after`"
    };
    format!(
        "the assembly has more than {limit} states: {correct} correct, and at depth {depth} \
         rule `{rule}` made {count} of the {at_depth} error states of that depth; {fix} or \
         raise --max-states"
    )
}

/// Builds the extended graph. `progress` is called after each piece of
/// work (a correct edge, or a step on an error state of a chain) with
/// (done, total so far).
pub fn build(
    model: &Model,
    options: &BuildOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<ExtendedGraph, BuildError> {
    let shapes = Shapes::new(model)?;
    let instances = model.instances.len().max(1);
    let by_poses = (MAX_POSES / instances).max(1);
    let max_states = options.max_states.min(by_poses);
    let too_many = |limit: usize| {
        if limit < options.max_states {
            BuildError::TooManyPoses {
                states: limit,
                instances,
            }
        } else {
            BuildError::TooManyStates { limit }
        }
    };
    let lattice = Lattice::build(model, &shapes, max_states).map_err(|e| too_many(e.limit))?;
    let mut found = Found {
        errors: Vec::new(),
        keys: KeyIndex::default(),
        names: Vec::new(),
        dropped: Vec::new(),
    };
    let shared = Shared {
        model,
        shapes: &shapes,
        lattice: &lattice,
        similarity: Mutex::new(SimilarityCache::new()),
        memo: DifferenceMemo::new(model.errors.indistinguishable),
        mirrors: MirrorMemo::default(),
    };
    let mut work: Vec<Work> = lattice
        .edges
        .iter()
        .map(|&edge| Work { edge, on: None })
        .collect();
    let (mut done, mut total) = (0, 0);
    for depth in 1..=model.errors.depth {
        total += work.len();
        let first = found.errors.len();
        let level = Level {
            depth,
            first,
            max_states,
        };
        found
            .run(&shared, &work, &level, &mut |k| progress(done + k, total))
            .map_err(|e| match e {
                BuildError::TooManyErrorStates { .. } if max_states < options.max_states => {
                    too_many(max_states)
                }
                e => e,
            })?;
        done += work.len();
        let names = names::error_names(&lattice, &found.errors[first..], &found.names);
        found.names.extend(names);
        if depth == model.errors.depth {
            break;
        }
        work = chain::next_work(
            model,
            &shapes,
            &lattice,
            &found.errors,
            first..found.errors.len(),
        );
        if work.is_empty() {
            break;
        }
    }
    Ok(assemble(model, &shapes, lattice, found))
}

/// What every piece of work reads.
struct Shared<'a> {
    model: &'a Model,
    shapes: &'a Shapes,
    lattice: &'a Lattice,
    similarity: Mutex<SimilarityCache>,
    memo: DifferenceMemo,
    mirrors: MirrorMemo,
}

/// The error states found so far, their names (those of the depths done),
/// and the candidates dropped.
struct Found {
    errors: Vec<ErrorState>,
    keys: KeyIndex,
    names: Vec<String>,
    dropped: Vec<Dropped>,
}

/// One depth of generation: the errors it makes start at `first`.
struct Level {
    depth: usize,
    first: usize,
    max_states: usize,
}

impl Found {
    /// Runs the rules on `work` and merges what they make. The rules and
    /// the geometry checks of a batch run on every core; their outcomes are
    /// then merged in work order, exactly as one thread would, so the graph
    /// does not depend on the thread count. `progress` gets the pieces done.
    fn run(
        &mut self,
        shared: &Shared,
        work: &[Work],
        level: &Level,
        progress: &mut dyn FnMut(usize),
    ) -> Result<(), BuildError> {
        let n = shared.lattice.states.len();
        let mut done = 0;
        for batch in work.chunks(EDGE_BATCH) {
            let outcomes: Vec<Result<Vec<Checked>, BuildError>> = batch
                .par_iter()
                .map(|w| check_edge(shared, w, self))
                .collect();
            for outcome in outcomes {
                for checked in outcome? {
                    let (key, config, state_cause, verdict) = match checked {
                        Checked::Dropped(d) => {
                            self.dropped.push(d);
                            continue;
                        }
                        Checked::Error {
                            key,
                            config,
                            cause,
                            verdict,
                        } => (key, config, cause, verdict),
                    };
                    if let Some(e) =
                        error_with(&self.errors, &self.keys, shared.lattice, &key, &config)
                    {
                        if !self.errors[e].causes.contains(&state_cause) {
                            self.errors[e].causes.push(state_cause);
                        }
                        continue;
                    }
                    match verdict {
                        Verdict::Keep => {}
                        Verdict::Drop(reason, detail) => {
                            let on = chained(state_cause.from, n);
                            self.dropped
                                .push(drop_of(&state_cause.cause, on, reason, detail));
                            continue;
                        }
                        Verdict::Unchecked => {
                            unreachable!(
                                "only candidates equal to an earlier error state go unchecked"
                            )
                        }
                    }
                    if n + self.errors.len() >= level.max_states {
                        return Err(self.too_many(n, level, &state_cause));
                    }
                    self.keys.insert(&key, self.errors.len());
                    self.errors.push(ErrorState {
                        config,
                        causes: vec![state_cause],
                    });
                }
                done += 1;
                progress(done);
            }
        }
        Ok(())
    }

    /// The bound, with the rule that made most of the states of this depth
    /// (the one whose candidate overflowed counts too).
    fn too_many(&self, correct: usize, level: &Level, last: &StateCause) -> BuildError {
        let mut by_rule: BTreeMap<&str, usize> = BTreeMap::new();
        let made = &self.errors[level.first..];
        for e in made {
            *by_rule.entry(&e.causes[0].cause.rule).or_default() += 1;
        }
        *by_rule.entry(&last.cause.rule).or_default() += 1;
        let (rule, count) = by_rule
            .iter()
            .fold(None, |best: Option<(&str, usize)>, (&r, &c)| match best {
                Some((_, b)) if b >= c => best,
                _ => Some((r, c)),
            })
            .expect("the overflowing candidate counts");
        BuildError::TooManyErrorStates {
            limit: level.max_states,
            correct,
            depth: level.depth,
            at_depth: made.len() + 1,
            rule: rule.to_string(),
            count,
        }
    }
}

/// Correct edges whose rules run side by side before their outcomes merge:
/// enough to share out among the cores, few enough that candidates equal
/// to an error state of an earlier batch are seldom checked again.
const EDGE_BATCH: usize = 64;

/// A candidate of one edge after the checks that need no other edge.
enum Checked {
    Dropped(Dropped),
    Error {
        key: ConfigKey,
        config: Configuration,
        cause: StateCause,
        verdict: Verdict,
    },
}

/// What the distinguishability and collision checks said of a candidate.
enum Verdict {
    Keep,
    Drop(&'static str, String),
    /// Equal to an error state already made: it merges into that state,
    /// whatever the checks would say.
    Unchecked,
}

/// Runs every rule on the step of `work` and checks each candidate: not
/// applicable, equal to a correct state, equal to an error state `found`
/// already holds, or else distinguishable from the intended state and free
/// of collisions.
fn check_edge(shared: &Shared, work: &Work, found: &Found) -> Result<Vec<Checked>, BuildError> {
    let Shared {
        model,
        shapes,
        lattice,
        ..
    } = *shared;
    let (errors, error_keys, memo) = (&found.errors, &found.keys, &shared.memo);
    let (edge, n) = (work.edge, lattice.states.len());
    let (before, from) = match &work.on {
        None => (Before::correct(lattice, edge), edge.from),
        Some(on) => (
            Before {
                u: &errors[on.error].config,
                name: &found.names[on.error],
                bounds: on.bounds,
                v: &on.intended,
            },
            n + on.error,
        ),
    };
    let cx = EdgeContext::new(
        model,
        shapes,
        lattice,
        edge,
        before,
        &shared.similarity,
        &shared.mirrors,
    );
    let u_boxes = OnceCell::new();
    let mut out = Vec::new();
    for rule in &model.rules {
        let generated = run_rule(rule, &cx).map_err(|message| BuildError::Rule {
            rule: rule.qualified(),
            step: cx.step().id.clone(),
            message,
        })?;
        for g in generated {
            let (config, cause, allow_overlap) = match g {
                Generated::Candidate {
                    config,
                    cause,
                    allow_overlap,
                } => (config, cause, allow_overlap),
                Generated::NotApplicable { cause, why } => {
                    let on = chained(from, n);
                    out.push(Checked::Dropped(drop_of(&cause, on, "not_applicable", why)));
                    continue;
                }
            };
            let key = config.key(&lattice.types);
            if let Some(s) = lattice.state_with(&key, &config) {
                let detail = format!(
                    "same configuration as correct state {}",
                    lattice.states[s].name
                );
                let on = chained(from, n);
                out.push(Checked::Dropped(drop_of(&cause, on, "duplicate", detail)));
                continue;
            }
            let verdict = if error_with(errors, error_keys, lattice, &key, &config).is_some() {
                Verdict::Unchecked
            } else if let Some(detail) = indistinguishable(model, shapes, memo, &config, cx.v()) {
                Verdict::Drop("indistinguishable", detail)
            } else if let Some(detail) = (!allow_overlap)
                .then(|| collision(model, shapes, cx.u(), &u_boxes, &config))
                .flatten()
            {
                Verdict::Drop("collision", detail)
            } else {
                Verdict::Keep
            };
            out.push(Checked::Error {
                key,
                config,
                cause: StateCause {
                    cause,
                    from,
                    to: edge.to,
                },
                verdict,
            });
        }
    }
    Ok(out)
}

/// The error state of `config` (whose key is `key`) among `errors`.
fn error_with(
    errors: &[ErrorState],
    keys: &KeyIndex,
    lattice: &Lattice,
    key: &ConfigKey,
    config: &Configuration,
) -> Option<usize> {
    keys.find(key, |e| {
        errors[e].config.same_placement(config, &lattice.types)
    })
}

/// The state `from` when it is an error state (a chain goes on from it):
/// the `n` correct states come first.
fn chained(from: usize, n: usize) -> Option<usize> {
    (from >= n).then_some(from)
}

fn drop_of(cause: &Cause, made_in: Option<usize>, reason: &'static str, detail: String) -> Dropped {
    Dropped {
        made_in,
        rule: cause.rule.clone(),
        step: cause.step.clone(),
        part: cause.part.clone(),
        site: cause.site.clone(),
        reason,
        detail,
    }
}

/// Visually indistinguishable from the intended state `v`: the same parts,
/// and those whose poses differ look the same in both (the geometry
/// module's measure, below the assembly's `indistinguishable` share of
/// the part's size, 1% by default). A candidate with other
/// parts than `v` (an omission, a confused part) always differs.
fn indistinguishable(
    model: &Model,
    shapes: &Shapes,
    memo: &DifferenceMemo,
    candidate: &Configuration,
    v: &Configuration,
) -> Option<String> {
    let mut moved = Vec::new();
    for (i, (a, b)) in candidate.poses.iter().zip(v.poses.iter()).enumerate() {
        match (a, b) {
            (Some(a), Some(b)) if a != b => moved.push((
                i,
                Placement {
                    model: &shapes.of(model, i).surface,
                    pose1: *a,
                    pose2: *b,
                },
            )),
            (Some(_), Some(_)) | (None, None) => {}
            _ => return None,
        }
    }
    if moved.is_empty() {
        return Some("the same placement as the correct state".into());
    }
    let threshold = model.errors.indistinguishable;
    let difference = match moved.as_slice() {
        [one] => memo.below(
            model.instances[one.0].part,
            one.1.model,
            &one.1.pose1,
            &one.1.pose2,
        ),
        _ => {
            let group: Vec<Placement> = moved.iter().map(|(_, p)| *p).collect();
            group_pose_difference_below(&group, threshold)
        }
    };
    difference.map(|difference| {
        format!(
            "differs from the correct placement by {:.2}% of the part's size (threshold {}%)",
            difference * 100.0,
            percent(threshold)
        )
    })
}

/// A share as the author wrote it: `0.5` for 0.005, not
/// `0.49999999999999994`.
fn percent(share: f64) -> f64 {
    (share * 100.0 * 1e9).round() / 1e9
}

/// A part the candidate places that passes through a part already placed.
/// `u_boxes` holds the world boxes of `u`'s parts, made on first use and
/// shared by the candidates of one edge.
fn collision(
    model: &Model,
    shapes: &Shapes,
    u: &Configuration,
    u_boxes: &OnceCell<Vec<(usize, Aabb)>>,
    candidate: &Configuration,
) -> Option<String> {
    // A part `swap` moves counts as new, and no longer stands where it did.
    let new: Vec<usize> = (0..candidate.poses.len())
        .filter(|&i| candidate.poses[i].is_some() && candidate.poses[i] != u.poses[i])
        .collect();
    let boxes = u_boxes.get_or_init(|| {
        u.placed()
            .map(|(b, pose)| {
                (
                    b,
                    transform_aabb(shapes.of(model, b).surface.bounds(), pose),
                )
            })
            .collect()
    });
    for &a in &new {
        let pose_a = candidate.poses[a]?;
        let sa = &shapes.of(model, a).surface;
        let wa = transform_aabb(sa.bounds(), &pose_a);
        for &(b, wb) in boxes.iter().filter(|(b, _)| !new.contains(b)) {
            // The first test of models_interpenetrate, on boxes made once:
            // most placed parts are far from the new one.
            if !wa.overlaps(&wb, 0.0) {
                continue;
            }
            let (sb, pose_b) = (&shapes.of(model, b).surface, u.poses[b].as_ref()?);
            if models_interpenetrate(sa, &pose_a, sb, pose_b, model.errors.collision) {
                return Some(format!(
                    "{} would pass through {}",
                    model.instances[a].name, model.instances[b].name
                ));
            }
        }
    }
    None
}

/// An error edge from the correct state before each cause to its error
/// state, and a repair edge back for each distinct repair of a cause.
fn add_error_and_repair_edges(graph: &mut DiGraph<State, EdgeKind>) {
    let error_edges: Vec<(usize, StateCause)> = graph
        .node_weights()
        .filter(|s| s.kind == StateKind::Error)
        .flat_map(|s| s.causes.iter().map(move |c| (s.index, c.clone())))
        .collect();
    for (index, c) in &error_edges {
        graph.add_edge(
            NodeIndex::new(c.from),
            NodeIndex::new(*index),
            EdgeKind::Error {
                rule: c.cause.rule.clone(),
                step: c.cause.step.clone(),
            },
        );
    }
    let mut repairs: Vec<(usize, usize, String)> = Vec::new();
    let mut seen: std::collections::BTreeSet<(usize, usize, &str)> = Default::default();
    for (index, c) in &error_edges {
        if seen.insert((*index, c.from, &c.cause.repair)) {
            repairs.push((*index, c.from, c.cause.repair.clone()));
        }
    }
    for (index, to, instruction) in repairs {
        graph.add_edge(
            NodeIndex::new(index),
            NodeIndex::new(to),
            EdgeKind::Repair { instruction },
        );
    }
}

/// The final graph: correct states in lattice order, then error states in
/// order of discovery; step, error and repair edges.
fn assemble(model: &Model, shapes: &Shapes, lattice: Lattice, found: Found) -> ExtendedGraph {
    let Found {
        errors,
        names,
        dropped,
        ..
    } = found;
    let extent = lattice
        .states
        .iter()
        .filter_map(|s| s.bounds)
        .map(|b| b.extent())
        .fold(0.0, f64::max);
    // One list per correct state, shared with the error states made from it
    // (and, in a chain, from those): indexed by class.
    let mut done: Vec<Arc<[String]>> = lattice
        .states
        .iter()
        .map(|s| s.done.iter().map(|&s| model.steps[s].id.clone()).collect())
        .collect();
    let n = lattice.states.len();
    let mut graph: DiGraph<State, EdgeKind> = DiGraph::new();
    // The lattice's configurations move into the graph: at hundreds of
    // parts, a copy of them is a good part of the build's memory.
    for (i, s) in lattice.states.into_iter().enumerate() {
        graph.add_node(State {
            id: format!("S{i}"),
            index: i,
            kind: StateKind::Correct,
            name: s.name,
            label: s.label,
            steps_done: Arc::clone(&done[i]),
            config: s.config,
            causes: Vec::new(),
        });
    }
    for (i, (e, name)) in errors.into_iter().zip(names).enumerate() {
        let steps_done = Arc::clone(&done[e.causes[0].from]);
        done.push(Arc::clone(&steps_done));
        graph.add_node(State {
            id: format!("E{i}"),
            index: n + i,
            kind: StateKind::Error,
            name,
            label: None,
            steps_done,
            config: e.config,
            causes: e.causes,
        });
    }
    for e in &lattice.edges {
        graph.add_edge(
            NodeIndex::new(e.from),
            NodeIndex::new(e.to),
            EdgeKind::Step {
                step: model.steps[e.step].id.clone(),
            },
        );
    }
    add_error_and_repair_edges(&mut graph);
    ExtendedGraph {
        assembly: model.name.clone(),
        extent,
        graph,
        dropped,
        meshes: shapes
            .parts
            .iter()
            .map(|p| std::sync::Arc::clone(&p.mesh))
            .collect(),
    }
}
