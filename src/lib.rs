//! asmc: a compiler and runtime for error-aware AR assembly instructions.
//! See DESIGN.md for the pipeline; each module is one stage.

pub mod diagnostics;
pub mod syntax;
