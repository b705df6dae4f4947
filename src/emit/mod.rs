//! The emit stage: one module per artifact, each a pure function of the
//! extended graph (and the model) to bytes.

pub mod graph_dot;
pub mod graph_json;
pub mod graph_mermaid;
mod numbers;

pub use numbers::{pose_matrix, round};
