//! What a rule can see of one step done wrong: the state `u` it is done in
//! (a correct state, or an error state a chain goes on from) and the state
//! `v` it should reach.

use super::value::PartVal;
use crate::geometry::{Aabb, MirrorMemo, PointIndex, SimilarityCache};
use crate::graph::config::Configuration;
use crate::graph::lattice::{CorrectEdge, Lattice};
use crate::graph::shapes::Shapes;
use crate::model::{InstanceId, MatingDef, Model, MountAt, StepDef};
use nalgebra::Point3;
use std::cell::OnceCell;
use std::collections::BTreeSet;
use std::sync::Mutex;

pub struct EdgeContext<'a> {
    pub model: &'a Model,
    pub shapes: &'a Shapes,
    pub lattice: &'a Lattice,
    /// The correct edge of the step: its `to` gives the steps that come
    /// next. On a correct state, its `from` is `u`.
    pub edge: CorrectEdge,
    before: Before<'a>,
    pub similarity: &'a Mutex<SimilarityCache>,
    pub mirrors: &'a MirrorMemo,
    /// Bounding box of `u` and its longest side.
    pub bounds: Aabb,
    pub extent: f64,
    sites: OnceCell<SiteIndex>,
}

/// The state a step is done in, and the state the step should reach from
/// it: a correct edge's ends, or an error state and the step done right
/// on it.
#[derive(Clone, Copy)]
pub struct Before<'a> {
    pub u: &'a Configuration,
    /// `u`'s name, for `{state}`.
    pub name: &'a str,
    /// `u`'s world box.
    pub bounds: Option<Aabb>,
    pub v: &'a Configuration,
}

impl<'a> Before<'a> {
    /// The ends of a correct edge.
    pub fn correct(lattice: &'a Lattice, edge: CorrectEdge) -> Self {
        let u = &lattice.states[edge.from];
        Before {
            u: &u.config,
            name: &u.name,
            bounds: u.bounds,
            v: &lattice.states[edge.to].config,
        }
    }
}

/// The sites of `u` (`EdgeContext::sites`) and a k-d tree over their world
/// positions, for the radius and mirror queries of the rules.
pub struct SiteIndex {
    pub sites: Vec<MountAt>,
    /// Point `k` is the position of `sites[k]`.
    pub index: PointIndex,
}

impl<'a> EdgeContext<'a> {
    pub fn new(
        model: &'a Model,
        shapes: &'a Shapes,
        lattice: &'a Lattice,
        edge: CorrectEdge,
        before: Before<'a>,
        similarity: &'a Mutex<SimilarityCache>,
        mirrors: &'a MirrorMemo,
    ) -> Self {
        let bounds = before
            .bounds
            .unwrap_or_else(|| Aabb::from_point(Point3::origin()));
        let extent = bounds.extent();
        EdgeContext {
            model,
            shapes,
            lattice,
            edge,
            before,
            similarity,
            mirrors,
            bounds,
            extent,
            sites: OnceCell::new(),
        }
    }

    /// The site index of the edge, built on first use.
    pub fn site_index(&self) -> &SiteIndex {
        self.sites.get_or_init(|| {
            let sites = self.sites();
            let points = sites.iter().map(|&s| self.mount_position(s)).collect();
            SiteIndex {
                sites,
                index: PointIndex::new(points),
            }
        })
    }

    pub fn u(&self) -> &Configuration {
        self.before.u
    }

    pub fn v(&self) -> &Configuration {
        self.before.v
    }

    /// `u`'s name.
    pub fn state_name(&self) -> &str {
        self.before.name
    }

    pub fn step(&self) -> &StepDef {
        &self.model.steps[self.edge.step]
    }

    /// The instances the step adds, as one part value.
    pub fn group_value(&self) -> PartVal {
        self.step_group(self.edge.step)
    }

    pub fn step_group(&self, step: usize) -> PartVal {
        let s = &self.model.steps[step];
        let instances = s.added();
        let name = match s.partition {
            Some(p) => self.model.partitions[p].name.clone(),
            None => instances
                .iter()
                .map(|&i| self.model.instances[i].name.as_str())
                .collect::<Vec<_>>()
                .join(" + "),
        };
        PartVal { instances, name }
    }

    pub fn instance_value(&self, instance: InstanceId) -> PartVal {
        PartVal {
            instances: vec![instance],
            name: self.model.instances[instance].name.clone(),
        }
    }

    /// Every mount of the parts placed in `u`, in instance and mount order.
    pub fn sites(&self) -> Vec<MountAt> {
        self.u()
            .placed()
            .flat_map(|(instance, _)| {
                (0..self.model.part_of(instance).mounts.len())
                    .map(move |mount| MountAt { instance, mount })
            })
            .collect()
    }

    /// Parts not placed in `u`, one per type, other than the type of the
    /// step's part.
    pub fn spares(&self) -> Vec<PartVal> {
        let group = self.step().added();
        let own_types: BTreeSet<&str> = group
            .iter()
            .map(|&i| self.model.part_of(i).type_name.as_str())
            .collect();
        let mut seen: BTreeSet<&str> = BTreeSet::new();
        let mut out = Vec::new();
        for i in 0..self.model.instances.len() {
            let t = self.model.part_of(i).type_name.as_str();
            if self.u().is_placed(i)
                || group.contains(&i)
                || own_types.contains(t)
                || !seen.insert(t)
            {
                continue;
            }
            out.push(self.instance_value(i));
        }
        out
    }

    /// Every part placed in `u`, one instance each, in instance order.
    pub fn placed(&self) -> Vec<PartVal> {
        self.u()
            .placed()
            .map(|(i, _)| self.instance_value(i))
            .collect()
    }

    /// Parts not placed in `v` of the types of the step's part, the first
    /// instance of each type: a second one of what the step mounts.
    pub fn twins(&self) -> Vec<PartVal> {
        let mut seen: BTreeSet<&str> = BTreeSet::new();
        let mut out = Vec::new();
        for i in self.step().added() {
            let t = self.model.part_of(i).type_name.as_str();
            if !seen.insert(t) {
                continue;
            }
            let twin = (0..self.model.instances.len())
                .find(|&j| !self.v().is_placed(j) && self.model.part_of(j).type_name == t);
            out.extend(twin.map(|j| self.instance_value(j)));
        }
        out
    }

    /// The mating by which `instance` sits in `u`: both of its mounts are
    /// occupied there. `None` for the start part.
    pub fn seat(&self, instance: InstanceId) -> Option<&MatingDef> {
        let u = self.u();
        self.model.steps.iter().flat_map(|s| &s.matings).find(|m| {
            m.moving.instance == instance
                && u.occupied.contains(&m.moving)
                && u.occupied.contains(&m.target)
        })
    }

    /// The first mount of `instance` whose kind fits into `site`.
    pub fn fitting_mount(&self, instance: InstanceId, site: MountAt) -> Option<MountAt> {
        let kind = &self.model.mount(site).kind;
        self.model
            .part_of(instance)
            .mounts
            .iter()
            .position(|m| self.model.fits(&m.kind, kind))
            .map(|mount| MountAt { instance, mount })
    }

    /// Whether step `step` waits for step `other`, directly or through
    /// other steps of its `after`.
    pub fn waits_for(&self, step: usize, other: usize) -> bool {
        let steps = &self.model.steps;
        let mut seen = vec![false; steps.len()];
        let mut stack = vec![step];
        while let Some(s) = stack.pop() {
            for &a in &steps[s].after {
                if a == other {
                    return true;
                }
                if !seen[a] {
                    seen[a] = true;
                    stack.push(a);
                }
            }
        }
        false
    }

    /// The steps that leave `v`.
    pub fn next_steps(&self) -> Vec<usize> {
        self.lattice
            .edges_from(self.edge.to)
            .map(|e| e.step)
            .collect()
    }

    /// A mount's world position: in `u` when its part is placed there, else
    /// where the step puts it (`own`).
    pub fn mount_position(&self, at: MountAt) -> Point3<f64> {
        let frame = self
            .u()
            .mount_world(self.model, self.shapes, at)
            .or_else(|| self.v().mount_world(self.model, self.shapes, at));
        frame
            .map(|f| Point3::from(f.translation.vector))
            .unwrap_or_else(|| self.model.mount(at).origin)
    }
}
