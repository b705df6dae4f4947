//! The resolved model: names bound to indices, units normalised (lengths in
//! metres, angles in radians), instances expanded. Built by `resolve`, read
//! by every later stage; it holds no syntax, only spans for diagnostics.

pub mod range;
pub mod rules;
pub mod thresholds;

pub use range::{range_values, RangeError, MAX_RANGE};
pub use rules::*;
pub use thresholds::*;

use crate::geometry::collision::DEFAULT_TOLERANCE;
use crate::geometry::distinguish::DEFAULT_THRESHOLD;
use crate::geometry::TriMesh;
use crate::source::Span;
use nalgebra::{Isometry3, Point3, Vector3};
use std::collections::BTreeSet;
use std::path::PathBuf;
use std::sync::Arc;

#[derive(Debug, Clone)]
pub struct Model {
    pub name: String,
    pub title: Option<String>,
    /// `(moving kind, target kind)`: a mount of the first kind can go into
    /// a mount of the second.
    pub connectors: BTreeSet<(String, String)>,
    pub parts: Vec<PartDef>,
    pub instances: Vec<Instance>,
    pub partitions: Vec<PartitionDef>,
    pub start: StartDef,
    pub steps: Vec<StepDef>,
    /// The rules that run, in order, with parameters already overridden.
    pub rules: Vec<RuleDef>,
    /// The `errors` block's settings of generation.
    pub errors: ErrorSettings,
    pub render: RenderSettings,
    pub lints: LintThresholds,
    pub symmetry_planes: Vec<Plane>,
    pub span: Span,
}

impl Model {
    pub fn fits(&self, moving_kind: &str, target_kind: &str) -> bool {
        // A handful of connectors: a scan beats building two keys.
        self.connectors
            .iter()
            .any(|(m, t)| m == moving_kind && t == target_kind)
    }

    pub fn part_of(&self, instance: InstanceId) -> &PartDef {
        &self.parts[self.instances[instance].part]
    }

    pub fn mount(&self, at: MountAt) -> &MountDef {
        &self.part_of(at.instance).mounts[at.mount]
    }

    /// `side[0].p1`, as users write it.
    pub fn mount_name(&self, at: MountAt) -> String {
        format!("{}.{}", self.instances[at.instance].name, self.mount(at).id)
    }
}

/// Index into `Model::instances`.
pub type InstanceId = usize;

/// A mount of one part instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct MountAt {
    pub instance: InstanceId,
    /// Index into the part's `mounts`.
    pub mount: usize,
}

#[derive(Debug, Clone)]
pub struct PartDef {
    pub name: String,
    /// Parts of one type are interchangeable (defaults to the name).
    pub type_name: String,
    pub count: usize,
    pub geometry: Geometry,
    pub material: Material,
    pub mounts: Vec<MountDef>,
    pub span: Span,
}

/// How the renderer draws a part. What is not given, the renderer chooses
/// (docs/formats.md#render-jobs): a colour per part type, a random
/// roughness, no texture.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Material {
    /// sRGB, as written (`#8b5a2b`).
    pub colour: Option<[u8; 3]>,
    /// 0 (mirror-like) to 1 (matte).
    pub roughness: Option<f64>,
    /// Image files (PNG or JPEG), checked to exist; relative paths are
    /// relative to the working directory, as a mesh's.
    pub texture: Option<PathBuf>,
    pub normal_map: Option<PathBuf>,
}

#[derive(Debug, Clone)]
pub enum Geometry {
    /// Full side lengths, centred on the origin.
    Box {
        size: [f64; 3],
    },
    /// Axis +z, centred on the origin.
    Cylinder {
        radius: f64,
        height: f64,
    },
    Sphere {
        radius: f64,
    },
    /// A mesh file, read and validated at resolve time; its coordinates
    /// are in the assembly's units (a glTF file's in metres, turned z-up),
    /// already scaled to metres here.
    Mesh {
        path: PathBuf,
        /// The glTF buffer files the mesh was read from besides `path`.
        buffers: Vec<PathBuf>,
        mesh: Arc<TriMesh>,
    },
}

#[derive(Debug, Clone)]
pub struct MountDef {
    pub id: String,
    pub kind: String,
    pub origin: Point3<f64>,
    /// Unit length, outward.
    pub facing: Vector3<f64>,
    /// Radians about `facing`.
    pub roll: f64,
    pub span: Span,
}

#[derive(Debug, Clone)]
pub struct Instance {
    /// `back`, or `side[1]` for a part with a count.
    pub name: String,
    pub part: usize,
}

#[derive(Debug, Clone)]
pub struct PartitionDef {
    pub name: String,
    pub members: Vec<InstanceId>,
    pub span: Span,
}

#[derive(Debug, Clone)]
pub struct StartDef {
    pub instance: InstanceId,
    pub pose: Isometry3<f64>,
    pub span: Span,
}

#[derive(Debug, Clone)]
pub struct StepDef {
    pub id: String,
    pub title: Option<String>,
    /// Indices of the steps that must be done first.
    pub after: Vec<usize>,
    pub matings: Vec<MatingDef>,
    pub labels: Vec<StepLabel>,
    /// The named partition this step adds, when its parts form one.
    pub partition: Option<usize>,
    pub span: Span,
}

impl StepDef {
    /// The instances this step adds, in mating order.
    pub fn added(&self) -> Vec<InstanceId> {
        self.matings.iter().map(|m| m.moving.instance).collect()
    }

    /// Every mount the step occupies: both sides of each mating and the
    /// mounts named in `occupies`.
    pub fn occupied(&self) -> Vec<MountAt> {
        let mut out = Vec::new();
        for m in &self.matings {
            out.push(m.moving);
            out.push(m.target);
            out.extend(m.occupies.iter().copied());
        }
        out
    }
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StepLabel {
    Int(u64),
    Text(String),
}

#[derive(Debug, Clone)]
pub struct MatingDef {
    pub moving: MountAt,
    pub target: MountAt,
    /// Radians about the target mount's axis.
    pub turned: f64,
    pub occupies: Vec<MountAt>,
    pub span: Span,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// 0, 1, 2 for a plane normal to x, y, z.
    pub axis: usize,
    /// Metres.
    pub at: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub width: u32,
    pub height: u32,
}

impl Camera {
    /// The HoloLens 2 photo/video camera at 1280x720 (docs/design.md#camera).
    pub fn hololens2_pv() -> Camera {
        Camera {
            fx: 1010.6,
            fy: 1010.6,
            cx: 640.0,
            cy: 360.0,
            width: 1280,
            height: 720,
        }
    }
}

/// How error states are generated: the settings of the `errors` blocks
/// (docs/language.md#errors-block), with the defaults that apply without a
/// setting.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorSettings {
    /// How many errors a chain holds at most: 1 makes errors on correct
    /// states only, 2 also on those errors, and so on.
    pub depth: usize,
    /// A candidate whose moved parts differ from the intended placement by
    /// less than this share of their size is dropped as indistinguishable
    /// (docs/language.md#error-state-generation, step 3).
    pub indistinguishable: f64,
    /// A candidate whose new part passes deeper than this, in metres, into
    /// a placed part is dropped as a collision (step 4).
    pub collision: f64,
}

impl Default for ErrorSettings {
    fn default() -> Self {
        ErrorSettings {
            depth: 1,
            indistinguishable: DEFAULT_THRESHOLD,
            collision: DEFAULT_TOLERANCE,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct RenderSettings {
    pub camera: Camera,
    pub image: (u32, u32),
    pub samples_per_state: u64,
    /// Fractions for train, val, test; they sum to 1.
    pub split: [f64; 3],
    pub backgrounds: Option<String>,
    pub min_visible_px: u64,
    pub seed: u64,
}

/// The newest part must show at least one cell of the detector's finest
/// feature map (8 x 8 px at YOLO's stride 8): the method drops frames in
/// which the user cannot be looking at the part just mounted, and below
/// one cell the detector cannot see it either.
pub const DEFAULT_MIN_VISIBLE_PX: u64 = 64;

impl Default for RenderSettings {
    /// The method's settings, used without a `render` block.
    fn default() -> Self {
        RenderSettings {
            camera: Camera::hololens2_pv(),
            image: (512, 512),
            samples_per_state: 1500,
            split: [0.7, 0.1, 0.2],
            backgrounds: None,
            min_visible_px: DEFAULT_MIN_VISIBLE_PX,
            seed: 0,
        }
    }
}
