//! Type checks shared by expressions and calls.

use crate::diagnostics::{codes, Diagnostic, Diagnostics};
use crate::model::{Expr, Type};

/// Checks that `e` has type `want`, with a diagnostic when not.
pub fn expect(e: &Expr, want: &Type, diags: &mut Diagnostics) -> Option<()> {
    if e.ty.compatible(want) {
        Some(())
    } else {
        diags.push(mismatch(e, want, ""));
        None
    }
}

pub fn mismatch(e: &Expr, want: &Type, help: &str) -> Diagnostic {
    let d = Diagnostic::error(
        codes::TYPE_MISMATCH,
        e.span,
        format!("expected {}, found {}", want.describe(), e.ty.describe()),
    )
    .label(format!("this is {}", e.ty.describe()));
    if help.is_empty() {
        d
    } else {
        d.help(help)
    }
}
