//! The pest parser generated from `grammar/asm.pest`.
#[derive(pest_derive::Parser)]
#[grammar = "grammar/asm.pest"]
pub struct AsmParser;
