//! Lays a run of tokens out on one line with the canonical spacing: one
//! space between tokens, except where the style glues them together.

use super::tokens::{Tok, TokKind};
use crate::syntax::parser::Rule;

/// A token that names what follows in parentheses or brackets: a call
/// `distance(a, b)`, a shape `box(1, 2, 3)`, an instance `side[0]`.
fn is_name(kind: TokKind) -> bool {
    matches!(
        kind,
        TokKind::Atom(Rule::ident | Rule::kw_box | Rule::kw_cylinder | Rule::kw_sphere)
    )
}

fn space_between(prev: TokKind, next: TokKind) -> bool {
    use TokKind::{Atom, Punct};
    match (prev, next) {
        (_, Punct(',' | ')' | ']' | '.' | ':')) => false,
        (Punct('(' | '[' | '.'), _) => false,
        (Punct('{'), Punct('}')) => false,
        (p, Punct('(' | '[')) => !is_name(p),
        // A quantity's unit follows its number directly: `20%`, `15mm`;
        // only `px` is a word apart (`400 px`), see `join`.
        (_, Atom(Rule::unit)) => false,
        _ => true,
    }
}

/// The tokens written out with canonical spacing.
pub fn join(src: &str, toks: &[Tok]) -> String {
    let mut line = String::new();
    let mut prev: Option<TokKind> = None;
    for tok in toks {
        let text = &src[tok.start..tok.end];
        let px = tok.kind == TokKind::Atom(Rule::unit) && text == "px";
        if prev.is_some_and(|p| px || space_between(p, tok.kind)) {
            line.push(' ');
        }
        line.push_str(text);
        prev = Some(tok.kind);
    }
    line
}
