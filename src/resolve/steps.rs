//! Steps: mount references, connector fits, the `after` order, and the
//! placement rules that make every path through the steps buildable.

use super::ancestry::Ancestry;
use super::connectors::ConnectorSpans;
use super::rules::duplicate;
use super::units;
use crate::diagnostics::{codes, suggest, Diagnostic, Diagnostics};
use crate::model::{InstanceId, MatingDef, Model, MountAt, PartitionDef, StepDef, StepLabel};
use crate::source::Span;
use crate::syntax::ast::{self, Label};
use std::collections::{BTreeMap, BTreeSet};

/// Finds part instances and mounts by the names users write.
pub struct Names<'a> {
    pub model: &'a Model,
    /// Each part name's first declaration, and the first instance of each
    /// part: a file of thousands of parts looks each name up thousands of
    /// times.
    parts: BTreeMap<&'a str, usize>,
    first_instance: Vec<Option<InstanceId>>,
}

impl<'a> Names<'a> {
    pub fn new(model: &'a Model) -> Names<'a> {
        let mut parts = BTreeMap::new();
        for (i, p) in model.parts.iter().enumerate() {
            parts.entry(p.name.as_str()).or_insert(i);
        }
        let mut first_instance = vec![None; model.parts.len()];
        for (i, inst) in model.instances.iter().enumerate() {
            first_instance[inst.part].get_or_insert(i);
        }
        Names {
            model,
            parts,
            first_instance,
        }
    }

    /// `side[1]`, `back`: the instance, or a diagnostic.
    pub fn instance(&self, r: &ast::InstRef) -> Result<InstanceId, Diagnostic> {
        let m = self.model;
        let Some(&part_index) = self.parts.get(r.name.node.as_str()) else {
            let names: Vec<&str> = m.parts.iter().map(|p| p.name.as_str()).collect();
            return Err(Diagnostic::error(
                codes::UNKNOWN_PART,
                r.name.span,
                format!("there is no part `{}`", r.name.node),
            )
            .label("unknown part")
            .maybe_help(suggest(&r.name.node, names.iter().copied())));
        };
        let part = &m.parts[part_index];
        let first = self.first_instance[part_index].expect("every part has an instance");
        let counted = m.instances[first].name != part.name;
        match (&r.index, counted) {
            (None, false) => Ok(first),
            (None, true) => Err(Diagnostic::error(
                codes::INDEX_OUT_OF_RANGE,
                r.span,
                format!(
                    "`{}` has {} instances; say which one",
                    part.name, part.count
                ),
            )
            .label("which instance?")
            .help(format!(
                "write `{}[0]` … `{}[{}]`",
                part.name,
                part.name,
                part.count - 1
            ))),
            (Some(i), true) if (i.node as usize) < part.count => Ok(first + i.node as usize),
            (Some(i), true) => Err(Diagnostic::error(
                codes::INDEX_OUT_OF_RANGE,
                i.span,
                format!(
                    "`{}` has {} instances, so index {} does not exist",
                    part.name, part.count, i.node
                ),
            )
            .label("out of range")
            .help(format!("indices run from 0 to {}", part.count - 1))),
            (Some(i), false) => Err(Diagnostic::error(
                codes::INDEX_OUT_OF_RANGE,
                i.span,
                format!("`{}` is a single part, it has no index", part.name),
            )
            .label("no instances to pick from")
            .help(format!(
                "write `{}`, or declare `part {}[N]` for N instances",
                part.name, part.name
            ))),
        }
    }

    /// `side[0].p1` or `partition.member.mount`.
    pub fn mount(
        &self,
        r: &ast::MountRef,
        partitions: &[PartitionDef],
    ) -> Result<MountAt, Diagnostic> {
        let m = self.model;
        let (instance, mount) = match r.path.as_slice() {
            [mount] => (self.instance(&r.inst)?, mount),
            [member, mount] => {
                let Some(partition) = partitions.iter().find(|p| p.name == r.inst.name.node) else {
                    return Err(Diagnostic::error(codes::UNKNOWN_PART, r.inst.span, format!("there is no partition `{}`", r.inst.name.node))
                        .label("unknown partition")
                        .help("`a.b.c` names mount `c` of member `b` of partition `a`; for a part write `part.mount`"));
                };
                let found = partition.members.iter().copied().find(|&i| {
                    m.instances[i].name == member.node || m.part_of(i).name == member.node
                });
                let Some(instance) = found else {
                    let names: Vec<&str> = partition
                        .members
                        .iter()
                        .map(|&i| m.instances[i].name.as_str())
                        .collect();
                    return Err(Diagnostic::error(
                        codes::UNKNOWN_PART,
                        member.span,
                        format!(
                            "partition `{}` has no member `{}`",
                            partition.name, member.node
                        ),
                    )
                    .label("not a member")
                    .help(
                        suggest(&member.node, names.iter().copied())
                            .unwrap_or_else(|| format!("its members are {}", names.join(", "))),
                    ));
                };
                (instance, mount)
            }
            _ => {
                return Err(Diagnostic::error(
                    codes::UNKNOWN_MOUNT,
                    r.span,
                    "a mount is named `part.mount` or `partition.member.mount`",
                )
                .label("too many parts to this name"))
            }
        };
        let part = m.part_of(instance);
        match part.mounts.iter().position(|x| x.id == mount.node) {
            Some(index) => Ok(MountAt {
                instance,
                mount: index,
            }),
            None => {
                let names: Vec<&str> = part.mounts.iter().map(|x| x.id.as_str()).collect();
                let help = suggest(&mount.node, names.iter().copied()).unwrap_or_else(|| {
                    if names.is_empty() {
                        format!("part `{}` declares no mounts", part.name)
                    } else {
                        format!("the mounts of `{}` are {}", part.name, names.join(", "))
                    }
                });
                Err(Diagnostic::error(
                    codes::UNKNOWN_MOUNT,
                    mount.span,
                    format!("part `{}` has no mount `{}`", part.name, mount.node),
                )
                .label("unknown mount")
                .with_secondary(part.span, format!("`{}` is declared here", part.name))
                .help(help))
            }
        }
    }
}

pub fn resolve_partitions(
    items: &[&ast::Partition],
    names: &Names,
    diags: &mut Diagnostics,
) -> Vec<PartitionDef> {
    let mut out: Vec<PartitionDef> = Vec::new();
    for p in items {
        if let Some(first) = out.iter().find(|q| q.name == p.name.node) {
            diags.push(duplicate("partition", &p.name, first.span));
            continue;
        }
        if let Some(part) = names.model.parts.iter().find(|q| q.name == p.name.node) {
            diags.push(
                duplicate("name", &p.name, part.span)
                    .help("a partition and a part cannot share a name; rename the partition"),
            );
            continue;
        }
        let members: Vec<InstanceId> = p
            .members
            .iter()
            .filter_map(|m| names.instance(m).map_err(|d| diags.push(d)).ok())
            .collect();
        out.push(PartitionDef {
            name: p.name.node.clone(),
            members,
            span: p.span,
        });
    }
    out
}

/// Resolves every step; the model must already have its parts, start and
/// partitions.
/// `connectors` is where each connector is declared, for the help of a
/// mating that uses one the other way round.
pub fn resolve_steps(
    items: &[&ast::Step],
    model: &Model,
    connectors: &ConnectorSpans,
    diags: &mut Diagnostics,
) -> Vec<StepDef> {
    let names = Names::new(model);
    let mut ids: BTreeMap<&str, usize> = BTreeMap::new();
    let mut kept: Vec<&ast::Step> = Vec::new();
    for s in items {
        if let Some(&first) = ids.get(s.id.node.as_str()) {
            diags.push(duplicate("step", &s.id, kept[first].id.span));
            continue;
        }
        ids.insert(&s.id.node, kept.len());
        kept.push(s);
    }
    let mut steps = Vec::new();
    for (index, s) in kept.iter().enumerate() {
        let after = after_of(s, index, &ids, diags);
        let matings = resolve_matings(s, &names, model, connectors, diags);
        if s.matings.is_empty() {
            diags.push(
                Diagnostic::error(
                    codes::EMPTY_STEP,
                    s.id.span,
                    format!("step `{}` mounts nothing", s.id.node),
                )
                .label("no `mount` line")
                .help("add `mount PART.MOUNT on OTHER.MOUNT` inside the braces"),
            );
        }
        let added: BTreeSet<InstanceId> = matings.iter().map(|m| m.moving.instance).collect();
        let partition = model
            .partitions
            .iter()
            .position(|p| p.members.iter().copied().collect::<BTreeSet<_>>() == added);
        steps.push(StepDef {
            id: s.id.node.clone(),
            title: s.title.as_ref().map(|t| t.node.clone()),
            after,
            matings,
            labels: s
                .labels
                .iter()
                .map(|l| match &l.node {
                    Label::Int(i) => StepLabel::Int(*i),
                    Label::Text(t) => StepLabel::Text(t.clone()),
                })
                .collect(),
            partition,
            span: s.span,
        });
    }
    let all_resolved = steps
        .iter()
        .zip(&kept)
        .all(|(s, k)| s.matings.len() == k.matings.len());
    if let Some(ancestry) = check_order(&steps, &kept, diags) {
        check_placement(model, &steps, &ancestry, all_resolved, diags);
    }
    steps
}

/// The steps a step waits for: those of its `after`, or else the step
/// written before it.
fn after_of(
    s: &ast::Step,
    index: usize,
    ids: &BTreeMap<&str, usize>,
    diags: &mut Diagnostics,
) -> Vec<usize> {
    if s.after.is_empty() {
        index.checked_sub(1).into_iter().collect()
    } else {
        s.after
            .iter()
            .filter_map(|a| match ids.get(a.node.as_str()) {
                Some(&i) => Some(i),
                // `after start`: only the start state is needed, so a
                // second step can begin a branch of its own.
                None if a.node == "start" => None,
                None => {
                    diags.push(
                        Diagnostic::error(
                            codes::UNKNOWN_STEP,
                            a.span,
                            format!("there is no step `{}`", a.node),
                        )
                        .label("unknown step")
                        .maybe_help(suggest(&a.node, ids.keys().copied())),
                    );
                    None
                }
            })
            .collect()
    }
}

/// A step's matings, each with both mounts known and fitting; the others
/// are reported.
fn resolve_matings(
    s: &ast::Step,
    names: &Names,
    model: &Model,
    connectors: &ConnectorSpans,
    diags: &mut Diagnostics,
) -> Vec<MatingDef> {
    let mut matings = Vec::new();
    for mt in &s.matings {
        let moving = names.mount(&mt.moving, &model.partitions);
        let target = names.mount(&mt.target, &model.partitions);
        let occupies: Vec<MountAt> = mt
            .occupies
            .iter()
            .filter_map(|o| {
                names
                    .mount(o, &model.partitions)
                    .map_err(|d| diags.push(d))
                    .ok()
            })
            .collect();
        let turned = mt.turned.as_ref().map(units::angle).transpose();
        match (moving, target, turned) {
            (Ok(moving), Ok(target), Ok(turned)) => {
                check_fit(model, (moving, target), mt, connectors, diags);
                matings.push(MatingDef {
                    moving,
                    target,
                    turned: turned.unwrap_or(0.0),
                    occupies,
                    span: mt.span,
                });
            }
            (moving, target, turned) => {
                diags.extend(moving.err());
                diags.extend(target.err());
                diags.extend(turned.err());
            }
        }
    }
    matings
}

fn check_fit(
    model: &Model,
    (moving, target): (MountAt, MountAt),
    mt: &ast::Mating,
    connectors: &ConnectorSpans,
    diags: &mut Diagnostics,
) {
    let (a, b) = (model.mount(moving), model.mount(target));
    if model.fits(&a.kind, &b.kind) {
        return;
    }
    let fits: Vec<String> = model
        .connectors
        .iter()
        .filter(|(from, _)| *from == a.kind)
        .map(|(_, to)| format!("`{to}`"))
        .collect();
    let reversed = connectors.get(&(b.kind.clone(), a.kind.clone()));
    let help = if reversed.is_some() {
        format!(
            "`connector {} fits {}` is declared the other way round: the moving mount's kind comes first, so it should read `connector {} fits {}`; change the connector's line rather than the steps",
            b.kind, a.kind, a.kind, b.kind
        )
    } else if fits.is_empty() {
        format!(
            "add `connector {} fits {}` if these really fit",
            a.kind, b.kind
        )
    } else {
        format!(
            "a `{}` fits {}; add `connector {} fits {}` if this one does too",
            a.kind,
            fits.join(", "),
            a.kind,
            b.kind
        )
    };
    let mut d = Diagnostic::error(
        codes::KINDS_DO_NOT_FIT,
        mt.span,
        format!("a `{}` mount cannot go into a `{}` mount", a.kind, b.kind),
    )
    .label(format!(
        "{} ({}) on {} ({})",
        model.mount_name(moving),
        a.kind,
        model.mount_name(target),
        b.kind
    ))
    .with_secondary(a.span, "the moving mount")
    .with_secondary(b.span, "the target mount")
    .help(help);
    if let Some(&line) = reversed {
        d = d.with_secondary(line, "the connector, target kind first");
    }
    diags.push(d);
}

/// Detects cycles in `after`; returns which steps wait for which.
fn check_order(
    steps: &[StepDef],
    spans: &[&ast::Step],
    diags: &mut Diagnostics,
) -> Option<Ancestry> {
    // 0 = unvisited, 1 = on the stack, 2 = done.
    let mut state = vec![0u8; steps.len()];
    // Steps as they are done: each after everything it waits for.
    let mut order: Vec<usize> = Vec::with_capacity(steps.len());
    let mut ok = true;
    for root in 0..steps.len() {
        if state[root] != 0 {
            continue;
        }
        // Iterative DFS: (step, next prerequisite to visit).
        let mut stack = vec![(root, 0usize)];
        state[root] = 1;
        while let Some(&mut (s, ref mut next)) = stack.last_mut() {
            if let Some(&p) = steps[s].after.get(*next) {
                *next += 1;
                match state[p] {
                    0 => {
                        state[p] = 1;
                        stack.push((p, 0));
                    }
                    1 => {
                        ok = false;
                        let at = spans[s]
                            .after
                            .iter()
                            .find(|a| a.node == steps[p].id)
                            .map(|a| a.span)
                            .unwrap_or(spans[s].id.span);
                        let mut chain: Vec<&str> = stack
                            .iter()
                            .skip_while(|(x, _)| *x != p)
                            .map(|(x, _)| steps[*x].id.as_str())
                            .collect();
                        chain.push(&steps[p].id);
                        diags.push(
                            Diagnostic::error(
                                codes::AFTER_CYCLE,
                                at,
                                "steps wait for each other in a cycle",
                            )
                            .label("this `after` closes the cycle")
                            .help(format!(
                                "the cycle is {}; remove one of these `after`s",
                                chain.join(" -> ")
                            )),
                        );
                    }
                    _ => {}
                }
            } else {
                state[s] = 2;
                stack.pop();
                order.push(s);
            }
        }
    }
    ok.then(|| Ancestry::new(steps.iter().map(|s| s.after.clone()).collect(), &order))
}

/// The steps that move each instance, per instance.
type Movers = BTreeMap<InstanceId, Vec<(usize, Span)>>;

/// `all_resolved` is false when some mating had an error: then "never
/// mounted" would only repeat it.
fn check_placement(
    model: &Model,
    steps: &[StepDef],
    ancestry: &Ancestry,
    all_resolved: bool,
    diags: &mut Diagnostics,
) {
    let (movers, remounted) = movers(model, steps, ancestry, diags);
    check_targets_placed(model, steps, ancestry, &movers, diags);
    check_occupancy(model, steps, ancestry, &remounted, diags);
    for (inst, i) in model.instances.iter().enumerate() {
        if all_resolved && inst != model.start.instance && !movers.contains_key(&inst) {
            let part = model.part_of(inst);
            diags.push(
                Diagnostic::warning(codes::NEVER_MOUNTED, part.span, format!("`{}` is never mounted by any step", i.name))
                    .label("declared but not used")
                    .help("add a step that mounts it, or remove it (an unused part only adds noise to the detector)"),
            );
        }
    }
}

/// Which steps (and matings) move each instance, several only when they
/// are alternatives; and the matings reported as mounting a part twice,
/// whose mounts are then not reported again as occupied twice.
fn movers(
    model: &Model,
    steps: &[StepDef],
    ancestry: &Ancestry,
    diags: &mut Diagnostics,
) -> (Movers, BTreeSet<usize>) {
    let uses: Vec<BTreeSet<MountAt>> = steps
        .iter()
        .map(|s| s.occupied().into_iter().collect())
        .collect();
    // Two steps exclude each other when they, or steps they wait for, use
    // one mount without an order between them: no path takes both.
    let exclusive = |a: usize, b: usize| {
        let mut users: BTreeMap<MountAt, Vec<usize>> = BTreeMap::new();
        for p in ancestry.with_ancestors(a) {
            for &at in &uses[p] {
                users.entry(at).or_default().push(p);
            }
        }
        ancestry.with_ancestors(b).into_iter().any(|q| {
            uses[q].iter().any(|at| {
                users
                    .get(at)
                    .is_some_and(|ps| ps.iter().any(|&p| !ancestry.ordered(p, q)))
            })
        })
    };
    let mut movers: Movers = BTreeMap::new();
    let mut remounted: BTreeSet<usize> = BTreeSet::new();
    for (si, s) in steps.iter().enumerate() {
        for m in &s.matings {
            let inst = m.moving.instance;
            if inst == model.start.instance {
                diags.push(
                    Diagnostic::error(
                        codes::MOUNTED_TWICE,
                        m.span,
                        format!(
                            "`{}` is the start part; it is already placed",
                            model.instances[inst].name
                        ),
                    )
                    .label("mounted again here")
                    .with_secondary(model.start.span, "placed here")
                    .help("mount another part, or start from a different one"),
                );
                continue;
            }
            let earlier = movers.entry(inst).or_default();
            if let Some((_, first)) = earlier.iter().find(|(o, _)| !exclusive(*o, si)) {
                remounted.insert(m.span.start);
                diags.push(
                    Diagnostic::error(codes::MOUNTED_TWICE, m.span, format!("`{}` is mounted by two steps on one path", model.instances[inst].name))
                        .label("mounted again here")
                        .with_secondary(*first, "first mounted here")
                        .help("each part instance is added once per path; use another instance (e.g. `part screw[2]`), or make the steps alternatives"),
                );
            } else {
                earlier.push((si, m.span));
            }
        }
    }
    (movers, remounted)
}

/// Every mating's target is placed before its step on every path.
fn check_targets_placed(
    model: &Model,
    steps: &[StepDef],
    ancestry: &Ancestry,
    movers: &Movers,
    diags: &mut Diagnostics,
) {
    for (si, s) in steps.iter().enumerate() {
        for (mi, m) in s.matings.iter().enumerate() {
            let inst = m.target.instance;
            let earlier_in_step = s.matings[..mi].iter().any(|x| x.moving.instance == inst);
            if inst == model.start.instance || earlier_in_step {
                continue;
            }
            let name = &model.instances[inst].name;
            let by = movers.get(&inst).map(Vec::as_slice).unwrap_or_default();
            if by.iter().any(|&(b, _)| ancestry.waits_for(si, b)) {
                continue;
            }
            match by.iter().find(|(b, _)| *b != si) {
                Some((b, span)) => diags.push(
                    Diagnostic::error(
                        codes::TARGET_NOT_PLACED,
                        m.span,
                        format!("`{name}` may not be placed yet when step `{}` runs", s.id),
                    )
                    .label(format!("mounts onto `{name}`"))
                    .with_secondary(
                        *span,
                        format!("`{name}` is mounted by step `{}`", steps[*b].id),
                    )
                    .help(format!("add `after {}` to step `{}`", steps[*b].id, s.id)),
                ),
                None => diags.push(
                    Diagnostic::error(
                        codes::TARGET_NOT_PLACED,
                        m.span,
                        format!("`{name}` is never placed before this step"),
                    )
                    .label(format!("mounts onto `{name}`"))
                    .help(format!(
                        "mount `{name}` in an earlier step, or in this step before this line"
                    )),
                ),
            }
        }
    }
}

/// A mount used by two steps on one path (one after the other) is occupied
/// twice. Two steps that no `after` orders and that use one mount are
/// alternatives: only one of them can happen on a path.
fn check_occupancy(
    model: &Model,
    steps: &[StepDef],
    ancestry: &Ancestry,
    remounted: &BTreeSet<usize>,
    diags: &mut Diagnostics,
) {
    let mut users: BTreeMap<MountAt, Vec<(usize, Span)>> = BTreeMap::new();
    for (si, s) in steps.iter().enumerate() {
        for m in s
            .matings
            .iter()
            .filter(|m| !remounted.contains(&m.span.start))
        {
            let mut here: Vec<MountAt> = vec![m.moving, m.target];
            here.extend(m.occupies.iter().copied());
            for at in here {
                let entry = users.entry(at).or_default();
                if let Some((first_step, first)) =
                    entry.iter().find(|&&(o, _)| ancestry.ordered(si, o))
                {
                    diags.push(
                        Diagnostic::error(
                            codes::OCCUPIED_TWICE,
                            m.span,
                            format!("mount `{}` is already occupied here", model.mount_name(at)),
                        )
                        .label("occupied again")
                        .with_secondary(
                            *first,
                            format!("occupied by step `{}`", steps[*first_step].id),
                        )
                        .help("mount onto a free mount, or drop it from `occupies`"),
                    );
                } else {
                    entry.push((si, m.span));
                }
            }
        }
    }
}
