//! The emit stage: one module per artifact, each a pure function of the
//! extended graph (and the model) to bytes.

pub mod dataset_yaml;
pub mod gltf;
pub mod graph_dot;
pub mod graph_json;
pub mod graph_mermaid;
pub mod jobs;
mod json_layout;
pub mod manifest;
pub mod meshes;
mod numbers;
mod ordered;
mod pose_text;
pub mod preview;
pub mod runtime_json;
pub mod sequences;
pub mod textures;
pub mod visibility;

pub use numbers::{pose_matrix, round};
