//! Output lines and the columns aligned across runs of them (the rules are
//! in the module doc of `fmt`): the cells of similar one-line items, and
//! trailing `//` comments.

use crate::syntax::parser::Rule;

const INDENT: &str = "  ";

/// What a line is, as far as alignment cares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A whole item on one line.
    Item(Rule),
    /// A block's header or `}`, a line of an item printed over several
    /// lines, a comment on a line of its own.
    Other,
    /// A `//` comment continuing the trailing comment of the line above.
    Continuation,
    Blank,
}

/// A piece of a line's code: padded after its text (left-aligned) or
/// before it (right-aligned) to the widest cell of its column in the run.
#[derive(Debug, Clone)]
struct Cell {
    text: String,
    right: bool,
}

#[derive(Debug, Clone)]
pub struct Line {
    pub depth: usize,
    cells: Vec<Cell>,
    /// The trailing comment, or the text of a continuation line.
    pub comment: Option<String>,
    pub kind: Kind,
    /// Which optional cells a line has: only lines of one shape align.
    shape: u8,
}

impl Line {
    pub fn new(depth: usize, code: String, kind: Kind) -> Self {
        let cells = match kind {
            Kind::Item(rule_kind) => cells(rule_kind, &code),
            _ => None,
        };
        let (cells, shape) = cells.unwrap_or_else(|| (vec![left(&code)], 0));
        Line {
            depth,
            cells,
            comment: None,
            kind,
            shape,
        }
    }

    pub fn blank() -> Self {
        Line {
            depth: 0,
            cells: Vec::new(),
            comment: None,
            kind: Kind::Blank,
            shape: 0,
        }
    }

    pub fn continuation(depth: usize, comment: String) -> Self {
        Line {
            depth,
            cells: Vec::new(),
            comment: Some(comment),
            kind: Kind::Continuation,
            shape: 0,
        }
    }

    fn width(&self) -> usize {
        INDENT.len() * self.depth
            + self
                .cells
                .iter()
                .map(|c| c.text.chars().count())
                .sum::<usize>()
    }
}

/// Items whose cells line up across a run, and which of them share a run.
fn group(rule_kind: Rule) -> Option<Rule> {
    match rule_kind {
        Rule::mount | Rule::connector | Rule::partition | Rule::step => Some(rule_kind),
        Rule::message | Rule::repair => Some(Rule::message),
        _ => None,
    }
}

fn left(text: &str) -> Cell {
    Cell {
        text: text.to_string(),
        right: false,
    }
}

/// Splits the canonical one-line text of an item into its aligned cells,
/// and says which optional ones it has.
fn cells(rule_kind: Rule, code: &str) -> Option<(Vec<Cell>, u8)> {
    let split = |at: usize| Some((vec![left(&code[..at]), left(&code[at..])], 0));
    match group(rule_kind)? {
        // `step NAME ` | `"TITLE" ` | `after a, b ` | `{ mount ... }`
        Rule::step => step_cells(code),
        // `connector NAME ` | `fits KIND`
        Rule::connector => split(code.find(" fits ")? + 1),
        // `partition NAME ` | `{ a, b }`
        Rule::partition => split(code.find(" {")? + 1),
        // `message ` | `"..."`
        Rule::message => split(code.find(' ')? + 1),
        // `mount NAME: ` | `KIND ` | `at (` | x | `, ` | y | `, ` | z | `) facing ...`
        _ => {
            let name_end = code.find(": ")? + 2;
            let kind_end = name_end + code[name_end..].find(' ')? + 1;
            let rest = code[kind_end..].strip_prefix("at (")?;
            let close = rest.find(')')?;
            let coords: Vec<&str> = rest[..close].split(", ").collect();
            if coords.len() != 3 {
                return None;
            }
            let mut out = vec![
                left(&code[..name_end]),
                left(&code[name_end..kind_end]),
                left("at ("),
            ];
            for (k, coord) in coords.iter().enumerate() {
                if k > 0 {
                    out.push(left(", "));
                }
                out.push(Cell {
                    text: coord.to_string(),
                    right: true,
                });
            }
            out.push(left(&rest[close..]));
            Some((out, 0))
        }
    }
}

/// The cells of a one-line step (a block step has no cells to align).
fn step_cells(code: &str) -> Option<(Vec<Cell>, u8)> {
    let rest = code.strip_prefix("step ")?;
    let name_end = 5 + rest.find(' ')? + 1;
    let mut out = vec![left(&code[..name_end])];
    let mut shape = 0;
    let mut rest = name_end;
    if code[rest..].starts_with('"') {
        // The title ends at the first unescaped `"` after the opening one.
        let bytes = code.as_bytes();
        let mut k = rest + 1;
        while k < bytes.len() && bytes[k] != b'"' {
            k += if bytes[k] == b'\\' { 2 } else { 1 };
        }
        let end = (k + 2).min(code.len());
        out.push(left(&code[rest..end]));
        shape |= 1;
        rest = end;
    }
    let body = rest + code[rest..].find('{')?;
    if rest < body {
        out.push(left(&code[rest..body]));
        shape |= 2;
    }
    out.push(left(&code[body..]));
    Some((out, shape))
}

/// A run: lines `lo..hi`, one-line items (and the continuation lines among
/// them) at one depth, no blank line or other line between.
fn runs(lines: &[Line], mut joins: impl FnMut(&Line, &Line) -> bool) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut lo = 0;
    let mut anchor: Option<usize> = None; // the run's first item
    for (i, line) in lines.iter().enumerate() {
        match (line.kind, anchor) {
            (Kind::Continuation, Some(_)) => {}
            (Kind::Item(_), Some(a)) if joins(&lines[a], line) => {}
            (Kind::Item(_), _) => {
                out.push((lo, i));
                lo = i;
                anchor = Some(i);
            }
            _ => {
                out.push((lo, i));
                lo = i + 1;
                anchor = None;
            }
        }
    }
    out.push((lo, lines.len()));
    out.retain(|(lo, hi)| hi > lo);
    out
}

/// Pads the cells of similar one-line items in a run to common widths.
fn align_cells(lines: &mut [Line]) {
    let same = |a: &Line, b: &Line| {
        let groups = |l: &Line| match l.kind {
            Kind::Item(r) => group(r),
            _ => None,
        };
        a.depth == b.depth
            && groups(a).is_some()
            && groups(a) == groups(b)
            && a.cells.len() == b.cells.len()
            && a.shape == b.shape
    };
    for (lo, hi) in runs(lines, same) {
        let run = &mut lines[lo..hi];
        let Some(n) = run
            .iter()
            .find(|l| l.kind != Kind::Continuation)
            .map(|l| l.cells.len())
        else {
            continue;
        };
        // The last cell is never padded: nothing follows it but a comment.
        for col in 0..n.saturating_sub(1) {
            let width = run
                .iter()
                .filter_map(|l| l.cells.get(col))
                .map(|c| c.text.chars().count())
                .max()
                .unwrap_or(0);
            for cell in run.iter_mut().filter_map(|l| l.cells.get_mut(col)) {
                let pad = " ".repeat(width - cell.text.chars().count());
                if cell.right {
                    cell.text.insert_str(0, &pad);
                } else {
                    cell.text.push_str(&pad);
                }
            }
        }
    }
}

/// The lines as text: cells aligned, then trailing comments aligned in
/// each run to one space after the longest code of a line with one.
pub fn render(mut lines: Vec<Line>) -> String {
    align_cells(&mut lines);
    let mut comment_col = vec![0usize; lines.len()];
    for (lo, hi) in runs(&lines, |a, b| a.depth == b.depth) {
        let col = lines[lo..hi]
            .iter()
            .filter(|l| l.kind != Kind::Continuation && l.comment.is_some())
            .map(|l| l.width() + 1)
            .max()
            .unwrap_or(0);
        comment_col[lo..hi].fill(col);
    }
    let mut text = String::new();
    let mut last_col = 0;
    for (line, run_col) in lines.iter().zip(comment_col) {
        let code: String = line.cells.iter().map(|c| c.text.as_str()).collect();
        let code = code.trim_end();
        let mut width = 0;
        if !code.is_empty() {
            text.push_str(&INDENT.repeat(line.depth));
            text.push_str(code);
            width = INDENT.len() * line.depth + code.chars().count();
        }
        if let Some(comment) = &line.comment {
            let col = match line.kind {
                Kind::Continuation => last_col,
                _ => run_col.max(width + 1),
            };
            text.push_str(&" ".repeat(col.saturating_sub(width)));
            text.push_str(comment);
            last_col = col;
        }
        text.push('\n');
    }
    text
}
