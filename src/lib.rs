//! asmc: a compiler and runtime for error-aware AR assembly instructions.
//! See docs/design.md#the-pipeline and docs/ARCHITECTURE.md for the pipeline; each module is one stage.

pub mod atomic;
pub mod diagnostics;
pub mod emit;
pub mod eval;
pub mod export;
pub mod fmt;
pub mod generate;
pub mod geometry;
pub mod graph;
pub mod import;
pub mod input;
pub mod interpreter;
pub mod lsp;
pub mod model;
pub mod packtest;
pub mod preview;
pub mod project;
pub mod resolve;
pub mod runtime;
pub mod source;
pub mod syntax;
