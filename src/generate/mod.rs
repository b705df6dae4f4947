//! The generation stage: the extended graph of an assembly, its lattice of
//! correct states (`graph`) extended with the error states the rules
//! (`rules`) make.
//!
//! Error-state generation (docs/language.md#error-state-generation): every
//! rule on every correct edge; candidates equal to a correct state, visually
//! indistinguishable from the intended one, or colliding are dropped with a
//! reason; equal candidates merge and keep every cause.

use crate::geometry::bounds::transform_aabb;
use crate::geometry::collision::models_interpenetrate;
use crate::geometry::distinguish::{group_pose_difference_below, DifferenceMemo, Placement};
use crate::geometry::{Aabb, MeshError, MirrorMemo, SimilarityCache};
use crate::graph::config::{ConfigKey, Configuration, KeyIndex};
use crate::graph::lattice::{CorrectEdge, Lattice};
use crate::graph::shapes::Shapes;
use crate::graph::{Cause, Dropped, EdgeKind, ExtendedGraph, State, StateCause, StateKind};
use crate::interpreter::{run_rule, EdgeContext, Generated};
use crate::model::Model;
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
    #[error("a part's geometry is unusable: {0}")]
    Mesh(#[from] MeshError),
    #[error("rule `{rule}` failed on step `{step}`: {message}")]
    Rule {
        rule: String,
        step: String,
        message: String,
    },
}

/// Builds the extended graph. `progress` is called after each correct
/// edge with (done, total).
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
    let similarity = Mutex::new(SimilarityCache::new());
    let memo = DifferenceMemo::new(model.generation.indistinguishable);
    let mirrors = MirrorMemo::default();
    let mut errors: Vec<ErrorState> = Vec::new();
    let mut error_keys = KeyIndex::default();
    let mut dropped = Vec::new();
    let mut done = 0;
    // The rules and the geometry checks of a batch of edges run on every
    // core; their outcomes are then merged in edge order, exactly as one
    // thread would, so the graph does not depend on the thread count.
    for batch in lattice.edges.chunks(EDGE_BATCH) {
        let known = (errors.as_slice(), &error_keys);
        let outcomes: Vec<Result<Vec<Checked>, BuildError>> = batch
            .par_iter()
            .map(|edge| {
                check_edge(
                    model,
                    &shapes,
                    &lattice,
                    *edge,
                    (&similarity, &memo, &mirrors),
                    known,
                )
            })
            .collect();
        for outcome in outcomes {
            for checked in outcome? {
                let (key, config, state_cause, verdict) = match checked {
                    Checked::Dropped(d) => {
                        dropped.push(d);
                        continue;
                    }
                    Checked::Error {
                        key,
                        config,
                        cause,
                        verdict,
                    } => (key, config, cause, verdict),
                };
                if let Some(e) = error_with(&errors, &error_keys, &lattice, &key, &config) {
                    if !errors[e].causes.contains(&state_cause) {
                        errors[e].causes.push(state_cause);
                    }
                    continue;
                }
                match verdict {
                    Verdict::Keep => {}
                    Verdict::Drop(reason, detail) => {
                        dropped.push(drop_of(&state_cause.cause, reason, detail));
                        continue;
                    }
                    Verdict::Unchecked => {
                        unreachable!("only candidates equal to an earlier error state go unchecked")
                    }
                }
                if lattice.states.len() + errors.len() >= max_states {
                    return Err(too_many(max_states));
                }
                error_keys.insert(&key, errors.len());
                errors.push(ErrorState {
                    config,
                    causes: vec![state_cause],
                });
            }
            done += 1;
            progress(done, lattice.edges.len());
        }
    }
    Ok(assemble(model, &shapes, lattice, errors, dropped))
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

/// Runs every rule on `edge` and checks each candidate: not applicable,
/// equal to a correct state, equal to an error state of `known`, or else
/// distinguishable from the intended state and free of collisions.
fn check_edge(
    model: &Model,
    shapes: &Shapes,
    lattice: &Lattice,
    edge: CorrectEdge,
    (similarity, memo, mirrors): (&Mutex<SimilarityCache>, &DifferenceMemo, &MirrorMemo),
    (errors, error_keys): (&[ErrorState], &KeyIndex),
) -> Result<Vec<Checked>, BuildError> {
    let cx = EdgeContext::new(model, shapes, lattice, edge, similarity, mirrors);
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
                    out.push(Checked::Dropped(drop_of(&cause, "not_applicable", why)));
                    continue;
                }
            };
            let key = config.key(&lattice.types);
            if let Some(s) = lattice.state_with(&key, &config) {
                let detail = format!(
                    "same configuration as correct state {}",
                    lattice.states[s].name
                );
                out.push(Checked::Dropped(drop_of(&cause, "duplicate", detail)));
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
                    from: edge.from,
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

struct ErrorState {
    config: Configuration,
    causes: Vec<StateCause>,
}

fn drop_of(cause: &Cause, reason: &'static str, detail: String) -> Dropped {
    Dropped {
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
    let threshold = model.generation.indistinguishable;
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
            if models_interpenetrate(sa, &pose_a, sb, pose_b, model.generation.collision) {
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
fn assemble(
    model: &Model,
    shapes: &Shapes,
    lattice: Lattice,
    errors: Vec<ErrorState>,
    dropped: Vec<Dropped>,
) -> ExtendedGraph {
    let extent = lattice
        .states
        .iter()
        .filter_map(|s| s.bounds)
        .map(|b| b.extent())
        .fold(0.0, f64::max);
    // One list per correct state, shared with the error states made from it.
    let done: Vec<Arc<[String]>> = lattice
        .states
        .iter()
        .map(|s| s.done.iter().map(|&s| model.steps[s].id.clone()).collect())
        .collect();
    let names = error_names(&lattice, &errors);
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
        let from = e.causes[0].from;
        graph.add_node(State {
            id: format!("E{i}"),
            index: n + i,
            kind: StateKind::Error,
            name,
            label: None,
            steps_done: Arc::clone(&done[from]),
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

/// `wrong_location(left)`; where one rule makes several errors of a step,
/// the shortest of these that is unique: with the site
/// (`wrong_location(left)@back.r2`), with the state it was made in
/// (`wrong_location(right) in screw_left`), with both, else numbered
/// (`quarter_turn(insert)#2`).
fn error_names(lattice: &Lattice, errors: &[ErrorState]) -> Vec<String> {
    let options: Vec<[String; 4]> = errors
        .iter()
        .map(|e| {
            let c = &e.causes[0].cause;
            let rule = c.rule.rsplit('.').next().unwrap_or(&c.rule);
            let base = format!("{rule}({})", c.step);
            let sited = match &c.site {
                Some(site) => format!("{base}@{site}"),
                None => base.clone(),
            };
            let from = &lattice.states[e.causes[0].from].name;
            [
                base.clone(),
                sited.clone(),
                format!("{base} in {from}"),
                format!("{sited} in {from}"),
            ]
        })
        .collect();
    // How often each form of name occurs, per form.
    let mut uses: [BTreeMap<&str, usize>; 4] = Default::default();
    for names in &options {
        for (k, name) in names.iter().enumerate() {
            *uses[k].entry(name).or_default() += 1;
        }
    }
    let mut numbered: BTreeMap<&str, usize> = BTreeMap::new();
    let mut out: Vec<String> = Vec::with_capacity(errors.len());
    for names in &options {
        let unique = (0..4).find(|&k| uses[k][names[k].as_str()] == 1);
        let name = match unique {
            Some(k) => names[k].clone(),
            None => {
                // Same rule, step, site and state: number them in order.
                let k = numbered.entry(&names[3]).or_default();
                *k += 1;
                format!("{}#{k}", names[0])
            }
        };
        out.push(name);
    }
    out
}
