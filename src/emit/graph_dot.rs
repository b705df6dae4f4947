//! `graph.dot`: Graphviz, correct path left to right, error states red,
//! repair edges dashed.

use crate::graph::{EdgeKind, ExtendedGraph, StateKind};
use petgraph::visit::EdgeRef;
use std::fmt::Write;

pub fn emit(g: &ExtendedGraph) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "digraph {} {{", quote(&g.assembly));
    out.push_str("  rankdir=LR;\n  node [shape=box, style=rounded, fontname=\"Helvetica\"];\n");
    for s in g.states() {
        let label = format!("{}\\n{}", s.id, escape(&s.name));
        match s.kind {
            StateKind::Correct => {
                let _ = writeln!(out, "  {} [label=\"{label}\"];", quote(&s.id));
            }
            StateKind::Error => {
                let _ = writeln!(
                    out,
                    "  {} [label=\"{label}\", color=red, fontcolor=red, style=\"rounded,filled\", fillcolor=\"#fde8e8\"];",
                    quote(&s.id)
                );
            }
        }
    }
    for e in g.graph.edge_references() {
        let (a, b) = (
            quote(&g.graph[e.source()].id),
            quote(&g.graph[e.target()].id),
        );
        let _ = match e.weight() {
            EdgeKind::Step { step } => writeln!(
                out,
                "  {a} -> {b} [label=\"{}\", penwidth=2];",
                escape(step)
            ),
            EdgeKind::Error { rule, .. } => writeln!(
                out,
                "  {a} -> {b} [label=\"{}\", color=red, fontcolor=red];",
                escape(rule)
            ),
            EdgeKind::Repair { .. } => writeln!(
                out,
                "  {a} -> {b} [style=dashed, color=gray40, constraint=false];"
            ),
        };
    }
    out.push_str("}\n");
    out
}

fn quote(s: &str) -> String {
    format!("\"{}\"", escape(s))
}

fn escape(s: &str) -> String {
    s.replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}
