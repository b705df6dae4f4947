//! The syntax stage: source text to a spanned AST (pest grammar in
//! `grammar/asm.pest`).

pub mod ast;
mod convert;
mod errors;
pub mod parser;

pub use convert::{parse_file, too_deep, walk_code, MAX_NESTING};
