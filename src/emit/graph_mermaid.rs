//! The graph as a Mermaid flowchart, for Markdown viewers.

use crate::graph::{EdgeKind, ExtendedGraph, StateKind};
use petgraph::visit::EdgeRef;
use std::fmt::Write;

pub fn emit(g: &ExtendedGraph) -> String {
    let mut out = String::from("flowchart LR\n");
    for s in g.states() {
        let _ = writeln!(out, "  {}[\"{}: {}\"]", s.id, s.id, escape(&s.name));
    }
    for e in g.graph.edge_references() {
        let (a, b) = (&g.graph[e.source()].id, &g.graph[e.target()].id);
        let _ = match e.weight() {
            EdgeKind::Step { step } => writeln!(out, "  {a} ==>|\"{}\"| {b}", escape(step)),
            EdgeKind::Error { rule, .. } => writeln!(out, "  {a} -->|\"{}\"| {b}", escape(rule)),
            EdgeKind::Repair { .. } => writeln!(out, "  {a} -.-> {b}"),
        };
    }
    out.push_str("  classDef error fill:#fde8e8,stroke:#c00,color:#900\n");
    let errors: Vec<&str> = g
        .states()
        .filter(|s| s.kind == StateKind::Error)
        .map(|s| s.id.as_str())
        .collect();
    if !errors.is_empty() {
        let _ = writeln!(out, "  class {} error", errors.join(","));
    }
    out
}

/// Mermaid labels are quoted; quotes inside become `#quot;`.
fn escape(s: &str) -> String {
    s.replace('"', "#quot;")
}
