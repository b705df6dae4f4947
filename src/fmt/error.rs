//! Why a file was left unformatted (its own file: the token pass returns
//! it too, and must not import the module that imports it).

use crate::syntax::parser::Rule;
use crate::syntax::MAX_NESTING;

#[derive(Debug, thiserror::Error)]
pub enum FormatError {
    /// The input does not parse.
    #[error("{0}")]
    Syntax(Box<pest::error::Error<Rule>>),
    /// The input nests brackets deeper than [`MAX_NESTING`].
    #[error("brackets nest deeper than {MAX_NESTING} levels at byte {offset}")]
    TooDeep { offset: usize },
    /// The formatted text would not mean what the input meant: a bug in the
    /// formatter. The input should be left untouched.
    #[error("internal formatter error, file left unformatted: {0}")]
    Internal(String),
}
