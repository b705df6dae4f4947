//! The snapshot text of a rule-pack test: what a reviewer needs to judge
//! the generated error states, one line per cause, nothing that changes
//! when unrelated code does (no poses, no ids beyond the state's).

use crate::graph::{ExtendedGraph, StateKind};
use std::fmt::Write;

pub fn render(fixture: &str, g: &ExtendedGraph) -> String {
    let errors: Vec<_> = g.states().filter(|s| s.kind == StateKind::Error).collect();
    let mut out = String::new();
    let _ = writeln!(out, "# asmc test snapshot of {fixture}");
    let _ = writeln!(
        out,
        "# {} correct states, {} error states, {} dropped candidates",
        g.correct_count(),
        errors.len(),
        g.dropped.len()
    );
    out.push_str("\ncorrect states\n");
    for s in g.states().filter(|s| s.kind == StateKind::Correct) {
        let _ = writeln!(out, "  {} {}", s.id, s.name);
    }
    out.push_str("\nerror states\n");
    for s in &errors {
        let _ = writeln!(out, "  {} {}", s.id, s.name);
        for c in &s.causes {
            let c2 = &c.cause;
            let _ = writeln!(
                out,
                "    {} step={} part={} site={} expected={} from={}",
                c2.rule,
                c2.step,
                c2.part,
                c2.site.as_deref().unwrap_or("-"),
                c2.expected.as_deref().unwrap_or("-"),
                g.state(c.from).id,
            );
            let _ = writeln!(out, "      message: {}", c2.message);
            let _ = writeln!(out, "      repair:  {}", c2.repair);
        }
    }
    out.push_str("\ndropped\n");
    for d in &g.dropped {
        let _ = writeln!(
            out,
            "  {} step={} part={} site={}: {} ({})",
            d.rule,
            d.step,
            d.part,
            d.site.as_deref().unwrap_or("-"),
            d.reason,
            d.detail
        );
    }
    out
}
