//! The state graph as inline SVG: one linked box per state, edges routed
//! by kind. Step edges run between columns; error edges drop down the lane
//! left of a column to the error below; repair edges (dashed) climb back
//! up right of it.

use std::fmt::Write;

use super::graph_layout::{Layout, NodeBox, COL_GAP, TOP};
use super::html::{escape, truncate};
use super::report_graph::{ArrowKind, CardKind, PreviewGraph};

/// Approximate width of one character of the node labels, for truncation.
const CHAR_W: i64 = 7;

/// The anchor of state `i`'s card. Built from the position, not the id, so
/// it is always a valid fragment whatever the id holds.
pub fn anchor(i: usize) -> String {
    format!("state-{i}")
}

/// An SVG element holding the whole graph. `graph` must have passed
/// [`PreviewGraph::index`] (as [`super::graph_layout::layout_graph`] checks).
pub fn graph_svg(graph: &PreviewGraph, layout: &Layout) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" class="graph" width="{w}" height="{h}" viewBox="0 0 {w} {h}" role="img" aria-label="state graph of {a}">"#,
        w = layout.width,
        h = layout.height,
        a = escape(&graph.assembly)
    );
    s.push_str("<defs>");
    for kind in [ArrowKind::Step, ArrowKind::Error, ArrowKind::Repair] {
        let _ = write!(
            s,
            r#"<marker id="arrow-{k}" viewBox="0 0 10 10" refX="9" refY="5" markerWidth="7" markerHeight="7" orient="auto-start-reverse"><path d="M0,0 L10,5 L0,10 z" class="head {k}"></path></marker>"#,
            k = kind_class(kind)
        );
    }
    s.push_str("</defs>");

    let index = match graph.index() {
        Ok(index) => index,
        Err(_) => return s + "</svg>",
    };
    s.push_str(r#"<g class="edges">"#);
    for e in &graph.edges {
        let (Some(&from), Some(&to)) = (index.get(e.from.as_str()), index.get(e.to.as_str()))
        else {
            continue;
        };
        let d = route(&layout.nodes[from], &layout.nodes[to], e.kind);
        let k = kind_class(e.kind);
        let title = if e.label.is_empty() {
            format!("{} → {} ({k})", e.from, e.to)
        } else {
            format!("{} → {} ({k}: {})", e.from, e.to, e.label)
        };
        let _ = write!(
            s,
            r#"<path class="edge {k}" d="{d}" marker-end="url(#arrow-{k})"><title>{}</title></path>"#,
            escape(&title)
        );
    }
    s.push_str("</g>");

    s.push_str(r#"<g class="nodes">"#);
    for (i, (state, b)) in graph.states.iter().zip(&layout.nodes).enumerate() {
        let class = match state.kind {
            CardKind::Correct => "correct",
            CardKind::Error => "error",
        };
        let fit = ((b.w - 16) / CHAR_W).max(4) as usize;
        let _ = write!(
            s,
            r##"<a href="#{anchor}"><g class="node {class}"><title>{tip}</title><rect x="{x}" y="{y}" width="{w}" height="{h}" rx="6"></rect><text x="{tx}" y="{t1}" class="id">{id}</text><text x="{tx}" y="{t2}" class="name">{name}</text></g></a>"##,
            anchor = anchor(i),
            tip = escape(&format!("{}: {}", state.id, state.name)),
            x = b.x,
            y = b.y,
            w = b.w,
            h = b.h,
            tx = b.x + 8,
            t1 = b.y + 16,
            t2 = b.y + 32,
            id = escape(&truncate(&state.id, fit)),
            name = escape(&truncate(&state.name, fit)),
        );
    }
    s.push_str("</g></svg>");
    s
}

fn kind_class(kind: ArrowKind) -> &'static str {
    match kind {
        ArrowKind::Step => "step",
        ArrowKind::Error => "error",
        ArrowKind::Repair => "repair",
    }
}

/// The path of one edge between two boxes.
fn route(a: &NodeBox, b: &NodeBox, kind: ArrowKind) -> String {
    if a.column == b.column && a.x == b.x && a.y != b.y && kind != ArrowKind::Step {
        if kind == ArrowKind::Repair {
            // Up (or down) the right side, entering the target from the right
            // below its middle, apart from step edges leaving at the middle.
            let lane = a.right() + COL_GAP / 4;
            let (sy, ty) = (a.mid_y() + a.h / 4, b.mid_y() + b.h / 4);
            return format!("M{},{sy} H{lane} V{ty} H{}", a.right(), b.right() + 1);
        }
        // Down the lane on the left, entering the target from the left;
        // leaving below the middle, where step edges arrive.
        let lane = a.lane_x();
        let sy = a.mid_y() + a.h / 4;
        return format!("M{},{sy} H{lane} V{} H{}", a.x, b.mid_y(), b.x - 1);
    }
    if b.x > a.x {
        let (sx, sy, tx, ty) = (a.right(), a.mid_y(), b.x - 1, b.mid_y());
        let c = (tx - sx) / 2;
        return format!("M{sx},{sy} C{},{sy} {},{ty} {tx},{ty}", sx + c, tx - c);
    }
    // Back to an earlier column (or a self-loop): arc over the top.
    let (sx, sy, tx, ty) = (a.mid_x(), a.y, b.mid_x(), b.y - 1);
    let lift = (TOP - 8).min(a.y.min(b.y) - 4).max(0);
    let top = a.y.min(b.y) - lift;
    format!("M{sx},{sy} C{sx},{top} {tx},{top} {tx},{ty}")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(x: i64, y: i64, column: usize) -> NodeBox {
        NodeBox {
            x,
            y,
            w: 100,
            h: 40,
            column,
        }
    }

    #[test]
    fn routes_follow_the_kind() {
        let s = node(40, 48, 0);
        let e = node(40, 200, 0);
        let next = node(240, 48, 1);
        assert_eq!(route(&s, &e, ArrowKind::Error), "M40,78 H32 V220 H39");
        assert_eq!(route(&e, &s, ArrowKind::Repair), "M140,230 H154 V78 H141");
        assert!(route(&s, &next, ArrowKind::Step).starts_with("M140,68 C"));
        assert!(route(&next, &s, ArrowKind::Step).starts_with("M290,48 C290,"));
    }
}
