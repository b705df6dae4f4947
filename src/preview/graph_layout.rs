//! A small layered layout of the state graph, in whole pixels.
//!
//! Correct states go left to right in columns by their depth along `step`
//! edges (the longest path from a start state), ordered within a column by
//! the mean row of their predecessors. Error states stack below the
//! correct band, in the column of the state they come from. Everything is
//! integer and ordered by input position, so the same graph gives the same
//! picture.

use std::collections::{BTreeMap, BTreeSet};

use super::error::PreviewError;
use super::report_graph::{ArrowKind, CardKind, PreviewGraph};

pub const NODE_W: i64 = 168;
pub const NODE_H: i64 = 40;
/// Left of every node: a lane for the lines from a state to its errors.
pub const LANE: i64 = 16;
pub const COL_GAP: i64 = 56;
pub const ROW_GAP: i64 = 14;
/// Between the last correct row and the first error row.
pub const BAND_GAP: i64 = 34;
pub const MARGIN: i64 = 24;
/// Above the nodes: room for edges that arc back to an earlier column.
pub const TOP: i64 = 48;

/// Where one state's node is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NodeBox {
    pub x: i64,
    pub y: i64,
    pub w: i64,
    pub h: i64,
    pub column: usize,
}

impl NodeBox {
    /// Left edge of the column's lane.
    pub fn lane_x(&self) -> i64 {
        self.x - LANE / 2
    }

    pub fn mid_y(&self) -> i64 {
        self.y + self.h / 2
    }

    pub fn right(&self) -> i64 {
        self.x + self.w
    }

    pub fn bottom(&self) -> i64 {
        self.y + self.h
    }

    pub fn mid_x(&self) -> i64 {
        self.x + self.w / 2
    }
}

/// The layout of a whole graph: one box per state, in state order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layout {
    pub width: i64,
    pub height: i64,
    pub nodes: Vec<NodeBox>,
}

/// Lays out `graph` (which must have unique state ids and edges between
/// its states).
pub fn layout_graph(graph: &PreviewGraph) -> Result<Layout, PreviewError> {
    let index = graph.index()?;
    let n = graph.states.len();
    let is_correct = |i: usize| graph.states[i].kind == CardKind::Correct;
    let ends: Vec<(usize, usize, ArrowKind)> = graph
        .edges
        .iter()
        .map(|e| (index[e.from.as_str()], index[e.to.as_str()], e.kind))
        .collect();

    let depth = correct_depths(n, &ends, is_correct);
    let mut columns: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for (i, d) in depth.iter().enumerate() {
        if let Some(d) = d {
            columns.entry(*d).or_default().push(i);
        }
    }
    let row = order_rows(&ends, &depth, &mut columns, &is_correct);
    let correct_cols = columns.keys().next_back().map_or(0, |c| c + 1);
    let error_cols = error_columns(graph, &ends, &depth, &row, correct_cols, &is_correct);

    let rows = columns.values().map(Vec::len).max().unwrap_or(0) as i64;
    let pitch = NODE_H + ROW_GAP;
    let error_top = if rows > 0 {
        TOP + rows * pitch - ROW_GAP + BAND_GAP
    } else {
        TOP
    };
    let col_x = |c: usize| MARGIN + LANE + c as i64 * (LANE + NODE_W + COL_GAP);
    let mut nodes = vec![
        NodeBox {
            x: 0,
            y: 0,
            w: NODE_W,
            h: NODE_H,
            column: 0
        };
        n
    ];
    // Correct states in rows from the top, error states in the band below.
    let correct = columns
        .iter()
        .map(|(&c, members)| (c, TOP, members.clone()));
    let errors = error_cols
        .iter()
        .map(|(&c, members)| (c, error_top, members.iter().map(|&(_, i)| i).collect()));
    for (c, top, members) in correct.chain(errors) {
        for (r, i) in members.into_iter().enumerate() {
            nodes[i] = NodeBox {
                x: col_x(c),
                y: top + r as i64 * pitch,
                w: NODE_W,
                h: NODE_H,
                column: c,
            };
        }
    }
    let width = nodes.iter().map(|b| b.right()).max().unwrap_or(0) + COL_GAP.max(MARGIN);
    let height = nodes.iter().map(|b| b.bottom()).max().unwrap_or(TOP) + MARGIN;
    Ok(Layout {
        width,
        height,
        nodes,
    })
}

/// The row of each correct state in its column: columns are sorted by the
/// mean row of each state's predecessors, left to right.
fn order_rows(
    ends: &[(usize, usize, ArrowKind)],
    depth: &[Option<usize>],
    columns: &mut BTreeMap<usize, Vec<usize>>,
    is_correct: &dyn Fn(usize) -> bool,
) -> Vec<usize> {
    let n = depth.len();
    let mut row = vec![0usize; n];
    let mut preds: Vec<Vec<usize>> = vec![Vec::new(); n];
    for &(from, to, kind) in ends {
        if kind == ArrowKind::Step && from != to && is_correct(from) && is_correct(to) {
            preds[to].push(from);
        }
    }
    for members in columns.values_mut() {
        // Mean predecessor row as a fraction, compared exactly.
        let key = |i: usize| -> (u64, u64) {
            let p: Vec<usize> = preds[i]
                .iter()
                .copied()
                .filter(|&p| depth[p] < depth[i])
                .collect();
            if p.is_empty() {
                (0, 1)
            } else {
                (p.iter().map(|&q| row[q] as u64).sum(), p.len() as u64)
            }
        };
        members.sort_by(|&a, &b| {
            let ((sa, ca), (sb, cb)) = (key(a), key(b));
            (sa * cb).cmp(&(sb * ca)).then(a.cmp(&b))
        });
        for (r, &i) in members.iter().enumerate() {
            row[i] = r;
        }
    }

    row
}

/// The error states by column: each below the correct state it comes
/// from (its root), sorted by that state's row.
fn error_columns(
    graph: &PreviewGraph,
    ends: &[(usize, usize, ArrowKind)],
    depth: &[Option<usize>],
    row: &[usize],
    correct_cols: usize,
    is_correct: &dyn Fn(usize) -> bool,
) -> BTreeMap<usize, Vec<(usize, usize)>> {
    let roots = error_roots(graph, ends);
    // Errors without any correct ancestor get a column of their own.
    let orphan_col = correct_cols;
    let mut error_cols: BTreeMap<usize, Vec<(usize, usize)>> = BTreeMap::new();
    for (i, root) in roots.iter().enumerate() {
        if is_correct(i) {
            continue;
        }
        let (col, key) = match root.and_then(|r| depth[r].map(|d| (d, row[r]))) {
            Some((d, r)) => (d, r),
            None => (orphan_col, 0),
        };
        error_cols.entry(col).or_default().push((key, i));
    }
    for members in error_cols.values_mut() {
        members.sort();
    }

    error_cols
}

/// Longest-path depth of each correct state along step edges between
/// correct states; `None` for error states. States on a cycle (which a
/// correct graph has not) get one more than their deepest placed
/// predecessor, in input order.
fn correct_depths(
    n: usize,
    ends: &[(usize, usize, ArrowKind)],
    is_correct: impl Fn(usize) -> bool,
) -> Vec<Option<usize>> {
    let mut succ: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut preds: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut indegree = vec![0usize; n];
    for &(from, to, kind) in ends {
        if kind == ArrowKind::Step && from != to && is_correct(from) && is_correct(to) {
            succ[from].push(to);
            preds[to].push(from);
            indegree[to] += 1;
        }
    }
    let mut depth: Vec<Option<usize>> = vec![None; n];
    let mut ready: BTreeSet<usize> = (0..n)
        .filter(|&i| is_correct(i) && indegree[i] == 0)
        .collect();
    for &i in &ready {
        depth[i] = Some(0);
    }
    let mut placed = vec![false; n];
    loop {
        while let Some(u) = ready.pop_first() {
            placed[u] = true;
            let du = depth[u].unwrap_or(0);
            for &v in &succ[u] {
                if placed[v] {
                    continue;
                }
                depth[v] = Some(depth[v].map_or(du + 1, |d| d.max(du + 1)));
                indegree[v] = indegree[v].saturating_sub(1);
                if indegree[v] == 0 {
                    ready.insert(v);
                }
            }
        }
        // Break a cycle at its first state in input order.
        let Some(u) = (0..n).find(|&i| is_correct(i) && !placed[i]) else {
            break;
        };
        let d = preds[u]
            .iter()
            .filter(|&&p| placed[p])
            .filter_map(|&p| depth[p])
            .map(|d| d + 1)
            .max()
            .unwrap_or(0);
        depth[u] = Some(depth[u].map_or(d, |x| x.max(d)));
        indegree[u] = 0;
        ready.insert(u);
    }
    depth
}

/// For every state, the correct state it hangs from: itself for a correct
/// state; for an error state, the source of its first incoming error (or
/// other) edge, followed back to a correct state; failing that, the target
/// of its first repair edge.
fn error_roots(graph: &PreviewGraph, ends: &[(usize, usize, ArrowKind)]) -> Vec<Option<usize>> {
    let n = graph.states.len();
    let is_correct = |i: usize| graph.states[i].kind == CardKind::Correct;
    let mut parent: Vec<Option<usize>> = vec![None; n];
    for (i, p) in parent.iter_mut().enumerate() {
        if is_correct(i) {
            continue;
        }
        let incoming = |want: Option<ArrowKind>| {
            ends.iter()
                .find(|&&(f, t, k)| t == i && f != i && want.is_none_or(|w| w == k))
                .map(|&(f, _, _)| f)
        };
        *p = incoming(Some(ArrowKind::Error))
            .or_else(|| incoming(None))
            .or_else(|| {
                ends.iter()
                    .find(|&&(f, t, k)| f == i && t != i && k == ArrowKind::Repair)
                    .map(|&(_, t, _)| t)
            });
    }
    (0..n)
        .map(|i| {
            let mut at = i;
            // A chain of error states is followed at most n steps.
            for _ in 0..=n {
                if is_correct(at) {
                    return Some(at);
                }
                at = parent[at]?;
            }
            None
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preview::report_graph::{PreviewEdge, PreviewState};

    fn state(id: &str, kind: CardKind) -> PreviewState {
        PreviewState {
            id: id.to_string(),
            name: id.to_lowercase(),
            kind,
            message: None,
            repair: vec![],
            thumbnail: format!("{id}.png"),
        }
    }

    fn edge(from: &str, to: &str, kind: ArrowKind) -> PreviewEdge {
        PreviewEdge {
            from: from.to_string(),
            to: to.to_string(),
            kind,
            label: String::new(),
        }
    }

    /// S0 → S1 → S3 and S0 → S2 → S3 (a diamond), with E0 from S1 back
    /// to S1 and E1 from S0.
    fn diamond() -> PreviewGraph {
        use ArrowKind::{Repair, Step};
        let (c, e) = (CardKind::Correct, CardKind::Error);
        PreviewGraph {
            assembly: "t".into(),
            states: vec![
                state("S0", c),
                state("S1", c),
                state("S2", c),
                state("S3", c),
                state("E0", e),
                state("E1", e),
            ],
            edges: vec![
                edge("S0", "S1", Step),
                edge("S0", "S2", Step),
                edge("S1", "S3", Step),
                edge("S2", "S3", Step),
                edge("S1", "E0", ArrowKind::Error),
                edge("E0", "S1", Repair),
                edge("S0", "E1", ArrowKind::Error),
                edge("E1", "S0", Repair),
            ],
        }
    }

    #[test]
    fn correct_states_go_right_and_errors_below_their_source() {
        let l = layout_graph(&diamond()).unwrap();
        let [s0, s1, s2, s3, e0, e1] = [0, 1, 2, 3, 4, 5].map(|i| l.nodes[i]);
        assert_eq!([s0.column, s1.column, s2.column, s3.column], [0, 1, 1, 2]);
        assert!(s0.x < s1.x && s1.x == s2.x && s2.x < s3.x);
        assert!(s1.y < s2.y);
        assert_eq!((e0.column, e0.x), (1, s1.x));
        assert_eq!((e1.column, e1.x), (0, s0.x));
        assert!(e0.y > s2.bottom() && e1.y == e0.y);
        // Nothing overlaps and everything is inside the canvas.
        for (i, a) in l.nodes.iter().enumerate() {
            assert!(a.x >= 0 && a.y >= 0 && a.right() <= l.width && a.bottom() <= l.height);
            for b in &l.nodes[i + 1..] {
                let apart =
                    a.right() <= b.x || b.right() <= a.x || a.bottom() <= b.y || b.bottom() <= a.y;
                assert!(apart, "{a:?} overlaps {b:?}");
            }
        }
    }

    #[test]
    fn skipping_edges_take_the_longest_path_and_cycles_terminate() {
        use ArrowKind::*;
        let mut g = diamond();
        g.edges.push(edge("S0", "S3", Step));
        g.edges.push(edge("S3", "S0", Step));
        let l = layout_graph(&g).unwrap();
        // S3 -> S0 closes a cycle; S0 (first in order) starts it at 0.
        assert_eq!(l.nodes[0].column, 0);
        assert_eq!(l.nodes[3].column, 2);
    }

    #[test]
    fn orphan_errors_get_their_own_column_and_chains_follow_their_root() {
        use ArrowKind::Error;
        let mut g = diamond();
        g.states.push(state("E2", CardKind::Error));
        g.states.push(state("E3", CardKind::Error));
        g.edges.push(edge("E0", "E3", Error));
        let l = layout_graph(&g).unwrap();
        assert_eq!(l.nodes[6].column, 3);
        assert_eq!(l.nodes[7].column, l.nodes[4].column);
        assert!(l.nodes[7].y > l.nodes[4].y);
    }

    #[test]
    fn bad_graphs_are_errors() {
        let mut g = diamond();
        g.edges.push(edge("S0", "S9", ArrowKind::Step));
        assert!(matches!(
            layout_graph(&g),
            Err(PreviewError::UnknownState { .. })
        ));
        let mut g = diamond();
        g.states.push(state("S1", CardKind::Correct));
        assert!(matches!(
            layout_graph(&g),
            Err(PreviewError::DuplicateState { .. })
        ));
    }

    #[test]
    fn an_empty_graph_has_an_empty_layout() {
        let g = PreviewGraph {
            assembly: "x".into(),
            states: vec![],
            edges: vec![],
        };
        let l = layout_graph(&g).unwrap();
        assert!(l.nodes.is_empty() && l.width > 0 && l.height > 0);
    }
}
