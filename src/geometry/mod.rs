//! Geometry of parts and assemblies: meshes and their loading, primitive
//! shapes, mount frames and mating, bounding boxes, surface sampling, a point
//! index, and the shape comparisons the error rules need (similarity,
//! mirror symmetry, collision, visual distinguishability).
//!
//! Everything is in metres, `f64`, with nalgebra 0.34 types. This module
//! knows nothing about the `.asm` language: callers pass meshes and poses.

pub mod bounds;
pub mod collision;
pub mod distinguish;
pub mod error;
pub mod frames;
pub mod gltf;
pub mod load;
pub mod mesh;
pub mod primitives;
pub mod raw;
pub mod sampling;
pub mod similarity;
pub mod spatial;
pub mod surface;
pub mod symmetry;
pub mod write;

pub use bounds::world_bounds;
pub use collision::interpenetrates;
pub use distinguish::{group_pose_difference, indistinguishable, pose_difference, Placement};
pub use error::MeshError;
pub use frames::{mate, mount_frame};
pub use load::load_mesh;
pub use mesh::{Aabb, TriMesh};
pub use primitives::{box_mesh, cylinder_mesh, sphere_mesh};
pub use sampling::sample_surface;
pub use similarity::{size_difference, surface_distance, SimilarityCache};
pub use spatial::PointIndex;
pub use surface::SurfaceModel;
pub use symmetry::{
    mirror_across, mirror_frame, mirror_images, mirror_point, mirrored_sites, Axis, MirrorMemo,
    Placed, Plane,
};
pub use write::write_binary_stl;
