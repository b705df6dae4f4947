//! A configuration: which instances are placed where, and which mounts are
//! occupied. Its canonical key identifies a state: equal keys are one
//! state, however the parts got there.

use super::poses::Poses;
use super::shapes::Shapes;
use crate::geometry::{mate, Aabb};
use crate::model::{InstanceId, Model, MountAt, StepDef};
use nalgebra::Isometry3;
use std::collections::{BTreeMap, BTreeSet};

#[derive(Debug, Clone, PartialEq)]
pub struct Configuration {
    /// Indexed by instance; `None` when not placed.
    pub poses: Poses,
    pub occupied: BTreeSet<MountAt>,
}

/// Poses are compared after rounding to this many metres (and the same
/// fraction of a unit rotation entry): far below any visible difference,
/// far above floating-point noise.
const KEY_RESOLUTION: f64 = 1e-6;

/// What identifies a configuration: the (type, rounded pose) of every
/// placed part, whichever instance sits where (instances of one type are
/// interchangeable). A key is its 64-bit digest, the same for any order of
/// the parts, so that making one needs no sorting; keys that match are
/// confirmed with [`Configuration::same_placement`], so colliding digests
/// never merge two states.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConfigKey {
    digest: u64,
}

/// Each instance's type as its rank among the sorted type names: keys
/// compare and sort as they would with the names, without copying a name
/// per part into every key.
#[derive(Debug, Clone)]
pub struct TypeRanks(Vec<u32>);

impl TypeRanks {
    pub fn new(model: &Model) -> TypeRanks {
        let names: std::collections::BTreeSet<&str> =
            model.parts.iter().map(|p| p.type_name.as_str()).collect();
        let rank: std::collections::BTreeMap<&str, u32> = names.into_iter().zip(0u32..).collect();
        TypeRanks(
            (0..model.instances.len())
                .map(|i| rank[model.part_of(i).type_name.as_str()])
                .collect(),
        )
    }
}

/// States by the key of their configuration: a digest, not the parts,
/// which at hundreds of parts and thousands of states took hundreds of
/// megabytes.
#[derive(Debug, Clone, Default)]
pub struct KeyIndex {
    by_digest: BTreeMap<u64, Vec<usize>>,
}

impl KeyIndex {
    /// The state with key `key` for which `same` holds (the caller's
    /// comparison of placements).
    pub fn find(&self, key: &ConfigKey, same: impl Fn(usize) -> bool) -> Option<usize> {
        self.by_digest
            .get(&key.digest)?
            .iter()
            .copied()
            .find(|&s| same(s))
    }

    pub fn insert(&mut self, key: &ConfigKey, state: usize) {
        self.by_digest.entry(key.digest).or_default().push(state);
    }
}

/// The digest of one placed part (FNV-1a over its words, then mixed so
/// that the sum of the parts' digests is well spread). SipHash took a
/// tenth of the generation of large assemblies, and a digest only points
/// at states to compare, so it needs no strength against chosen keys.
fn part_digest(ty: u32, pose: &[i64; 12]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |w: u64| h = (h ^ w).wrapping_mul(0x0100_0000_01b3);
    eat(u64::from(ty));
    for &v in pose {
        eat(v as u64);
    }
    h ^= h >> 33;
    h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
    h ^ (h >> 33)
}

impl Configuration {
    pub fn start(model: &Model) -> Configuration {
        let mut poses = Poses::unplaced(model.instances.len());
        poses.set(model.start.instance, Some(model.start.pose));
        Configuration {
            poses,
            occupied: BTreeSet::new(),
        }
    }

    pub fn is_placed(&self, instance: InstanceId) -> bool {
        self.poses[instance].is_some()
    }

    pub fn placed(&self) -> impl Iterator<Item = (InstanceId, &Isometry3<f64>)> {
        self.poses
            .iter()
            .enumerate()
            .filter_map(|(i, p)| p.as_ref().map(|p| (i, p)))
    }

    pub fn key(&self, types: &TypeRanks) -> ConfigKey {
        let digest = self
            .placed()
            .map(|(i, pose)| part_digest(types.0[i], &quantize(pose)))
            .fold(0u64, u64::wrapping_add);
        ConfigKey { digest }
    }

    /// Whether both place the same types at the same rounded poses, the
    /// equality that keys stand for.
    pub fn same_placement(&self, other: &Configuration, types: &TypeRanks) -> bool {
        let sorted = |c: &Configuration| {
            let mut parts: Vec<(u32, [i64; 12])> = c
                .placed()
                .map(|(i, pose)| (types.0[i], quantize(pose)))
                .collect();
            parts.sort_unstable();
            parts
        };
        self.placed().count() == other.placed().count() && sorted(self) == sorted(other)
    }

    /// World-space bounding box of the placed parts.
    pub fn bounds(&self, model: &Model, shapes: &Shapes) -> Option<Aabb> {
        crate::geometry::world_bounds(
            self.placed()
                .map(|(i, pose)| (&*shapes.of(model, i).mesh, pose)),
        )
    }

    /// The world frame of a mount of a placed instance.
    pub fn mount_world(
        &self,
        model: &Model,
        shapes: &Shapes,
        at: MountAt,
    ) -> Option<Isometry3<f64>> {
        self.poses[at.instance].map(|pose| pose * shapes.frame(model, at))
    }

    /// The step applied here, or `None` when it cannot be: a part it adds
    /// is placed, a target is not, or a mount it occupies is taken.
    pub fn apply(&self, model: &Model, shapes: &Shapes, step: &StepDef) -> Option<Configuration> {
        let mut next = self.clone();
        for m in &step.matings {
            if next.is_placed(m.moving.instance) {
                return None;
            }
            let target = next.poses[m.target.instance]?;
            let pose = mate(
                &target,
                shapes.frame(model, m.target),
                shapes.frame(model, m.moving),
                m.turned,
            );
            next.poses.set(m.moving.instance, Some(pose));
            for at in std::iter::once(m.moving)
                .chain(std::iter::once(m.target))
                .chain(m.occupies.iter().copied())
            {
                if !next.occupied.insert(at) {
                    return None;
                }
            }
        }
        Some(next)
    }
}

fn quantize(pose: &Isometry3<f64>) -> [i64; 12] {
    let m = pose.to_homogeneous();
    let mut out = [0i64; 12];
    for r in 0..3 {
        for c in 0..4 {
            out[r * 4 + c] = (m[(r, c)] / KEY_RESOLUTION).round() as i64;
        }
    }
    out
}
