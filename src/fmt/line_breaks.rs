//! Puts items on lines: blocks and their bodies, blank lines, and where
//! each comment goes (the rules are in the module doc of `fmt`).

use super::align::{render, Kind, Line};
use super::spacing::join;
use super::tokens::{Comment, Tok, TokKind, Tokens};
use crate::syntax::parser::Rule;
use pest::iterators::Pair;

/// Rules printed as `HEADER {`, one item per line, `}`.
fn is_block(rule_kind: Rule) -> bool {
    matches!(
        rule_kind,
        Rule::assembly
            | Rule::part
            | Rule::step
            | Rule::errors
            | Rule::render
            | Rule::check
            | Rule::rule
    )
}

/// One item, printed: its own lines, and the comments from between its
/// tokens that are printed on their own lines before it.
struct ItemOut<'l> {
    lines: Vec<Line>,
    /// Printed as a block: header, body, `}`.
    block: bool,
    inner_comments: &'l [Comment],
    rule_kind: Rule,
}

/// A line that goes before an item, or at the end of a block.
struct Leading {
    text: String,
    blank_before: bool,
}

/// The lines of one block body (or of the file) as they are written.
struct Body<'o> {
    out: &'o mut Vec<Line>,
    /// Something is written: a blank line may now separate entries.
    started: bool,
}

impl Body<'_> {
    fn put(&mut self, blank_before: bool, lines: impl IntoIterator<Item = Line>) {
        if blank_before && self.started {
            self.out.push(Line::blank());
        }
        self.out.extend(lines);
        self.started = true;
    }
}

pub struct Layout<'s> {
    src: &'s str,
    tokens: &'s Tokens,
}

impl<'s> Layout<'s> {
    pub fn new(src: &'s str, tokens: &'s Tokens) -> Self {
        Layout { src, tokens }
    }

    /// The whole file, from its `file` pair.
    pub fn file(&self, root: Pair<'s, Rule>) -> String {
        let items: Vec<Pair<'s, Rule>> = root
            .into_inner()
            .filter(|p| p.as_rule() != Rule::EOI)
            .collect();
        let mut lines = Vec::new();
        self.items(0, self.src.len(), items, 0, false, &mut lines);
        render(lines)
    }

    /// Where the last token of `pair` ends. A rule's span runs on over the
    /// whitespace and comments pest skipped before an optional part that was
    /// not there (`start back // note` spans the comment).
    fn end_of(&self, pair: &Pair<'s, Rule>) -> usize {
        let span = pair.as_span();
        self.tokens
            .toks_in(span.start(), span.end())
            .last()
            .map_or(span.start(), |t| t.end)
    }

    fn blank_between(&self, from: usize, to: usize) -> bool {
        self.src[from..to].matches('\n').count() >= 2
    }

    fn push_line(out: &mut Vec<Line>, depth: usize, text: &str) {
        out.push(Line::new(depth, text.to_string(), Kind::Other));
    }

    /// The items of a block body (`lo..hi` lies between its braces) or of
    /// the file. `after_header`: `out` ends with the block's header line, so
    /// a line comment right after `{` stays on it.
    fn items(
        &self,
        lo: usize,
        hi: usize,
        items: Vec<Pair<'s, Rule>>,
        depth: usize,
        after_header: bool,
        out: &mut Vec<Line>,
    ) {
        let mut body = Body {
            out,
            started: false,
        };
        let indented = |text: &str| Line::new(depth, text.to_string(), Kind::Other);
        let mut prev_end = lo;
        let mut line_open = after_header;
        let mut prev: Option<(Rule, bool)> = None; // rule, printed as a block
        let mut items = items.into_iter();
        loop {
            let item = items.next();
            let next_start = item.as_ref().map_or(hi, |p| p.as_span().start());
            let (mut leading, cursor) =
                self.gap_comments(prev_end, next_start, line_open, body.out);

            let Some(item) = item else {
                for c in leading {
                    body.put(c.blank_before, [indented(&c.text)]);
                }
                return;
            };

            let item_end = self.end_of(&item);
            let printed = self.item(item, depth);
            let multiline = printed.block;
            // Comments from inside the item join the ones before it, glued
            // to the item: a blank line the author left before the item goes
            // before them.
            let mut item_blank = self.blank_between(cursor, next_start);
            for c in printed.inner_comments {
                leading.push(Leading {
                    text: c.text(self.src),
                    blank_before: std::mem::take(&mut item_blank),
                });
            }
            // The blank line the style asks for goes before the item's
            // leading comments.
            // Steps may be grouped without blank lines.
            let mut forced = prev.is_some_and(|(prev_rule, prev_multi)| {
                let steps = prev_rule == Rule::step && printed.rule_kind == Rule::step;
                (!steps && (prev_multi || multiline))
                    || (prev_rule == Rule::use_line && printed.rule_kind != Rule::use_line)
            });
            for c in leading {
                let forced_here = std::mem::take(&mut forced); // first entry only
                body.put(forced_here || c.blank_before, [indented(&c.text)]);
            }
            body.put(item_blank || forced, printed.lines);
            line_open = true;
            prev = Some((printed.rule_kind, multiline));
            prev_end = item_end;
        }
    }

    /// Sorts the comments in `from..to`, the gap after the previous item
    /// (or after `{`), into those that end the line `out` ends with
    /// (`line_open`: that line is the previous item's or the header's), which
    /// are written at once, and those that go on lines of their own before
    /// the next item, which are returned. Also returns where the last
    /// comment ends.
    fn gap_comments(
        &self,
        from: usize,
        to: usize,
        line_open: bool,
        out: &mut Vec<Line>,
    ) -> (Vec<Leading>, usize) {
        let mut leading = Vec::new();
        let mut cursor = from;
        // The trailing comment written last: its column in the source, its
        // line's depth, and where it ends in the source.
        let mut trailing: Option<(usize, usize, usize)> = None;
        for c in self.tokens.comments_in(from, to) {
            let text = c.text(self.src);
            let same_line = !self.src[from..c.start].contains('\n');
            match out.last_mut() {
                Some(last) if same_line && !c.block && line_open && last.comment.is_none() => {
                    last.comment = Some(text);
                    trailing = Some((self.column(c.start), last.depth, c.end));
                }
                _ => match trailing {
                    Some((src_col, depth, end)) if self.continues(end, c, src_col) => {
                        out.push(Line::continuation(depth, text));
                        trailing = Some((src_col, depth, c.end));
                    }
                    _ => {
                        leading.push(Leading {
                            text,
                            blank_before: self.blank_between(cursor, c.start),
                        });
                        trailing = None;
                    }
                },
            }
            cursor = c.end;
        }
        (leading, cursor)
    }

    /// A line comment on the line after a trailing comment that ends at
    /// `prev_end`, starting in the same column, continues it:
    ///
    /// ```text
    /// param surface = 5%  // mean distance after
    ///                     // alignment / diagonal
    /// ```
    fn continues(&self, prev_end: usize, c: &Comment, col: usize) -> bool {
        let between = &self.src[prev_end..c.start];
        !c.block
            && between.matches('\n').count() == 1
            && between.chars().all(|ch| ch.is_whitespace())
            && self.column(c.start) == col
    }

    /// Characters between the start of the line and `pos`.
    fn column(&self, pos: usize) -> usize {
        let line_start = self.src[..pos].rfind('\n').map_or(0, |k| k + 1);
        self.src[line_start..pos].chars().count()
    }

    fn item(&self, pair: Pair<'s, Rule>, depth: usize) -> ItemOut<'s> {
        let rule_kind = pair.as_rule();
        let (start, end) = (pair.as_span().start(), self.end_of(&pair));
        let toks = self.tokens.toks_in(start, end);
        let open = toks.iter().position(|t| t.kind == TokKind::Punct('{'));
        let close_is_brace = toks.last().is_some_and(|t| t.kind == TokKind::Punct('}'));
        let (Some(open), true, true) = (open, close_is_brace, is_block(rule_kind)) else {
            return self.line_item(rule_kind, start, end, depth);
        };
        let (open_tok, close_tok) = (toks[open], toks[toks.len() - 1]);
        let body: Vec<Pair<'s, Rule>> = pair
            .into_inner()
            .filter(|p| p.as_span().start() >= open_tok.end)
            .collect();
        if self.stays_on_one_line(rule_kind, &body, start, end) {
            return self.line_item(rule_kind, start, end, depth);
        }

        let header = join(self.src, &toks[..open]);
        let body_comments = self.tokens.comments_in(open_tok.end, close_tok.start);
        let mut lines = Vec::new();
        if body.is_empty() && body_comments.is_empty() {
            let line = Line::new(depth, format!("{header} {{}}"), Kind::Item(rule_kind));
            lines.push(line);
        } else {
            Self::push_line(&mut lines, depth, &format!("{header} {{"));
            self.items(
                open_tok.end,
                close_tok.start,
                body,
                depth + 1,
                true,
                &mut lines,
            );
            Self::push_line(&mut lines, depth, "}");
        }
        ItemOut {
            block: lines.len() > 1,
            lines,
            inner_comments: self.tokens.comments_in(start, open_tok.start),
            rule_kind,
        }
    }

    /// A `step` or `part` keeps the one-line form `step s { mount a.m on
    /// b.n }`, `part p { shape sphere(r: 1) }` when it holds exactly one
    /// item (for a step: a mating), was written on one line, and has no
    /// comment inside.
    fn stays_on_one_line(
        &self,
        rule_kind: Rule,
        body: &[Pair<'s, Rule>],
        start: usize,
        end: usize,
    ) -> bool {
        let one = match (rule_kind, body) {
            (Rule::step, [only]) => only.as_rule() == Rule::mating,
            (Rule::part, [_]) => true,
            _ => false,
        };
        one && !self.src[start..end].contains('\n')
            && self.tokens.comments_in(start, end).is_empty()
    }

    /// An item on one line; a `for` clause that the author broke before
    /// `where`, `and` or `or` keeps those breaks, its further lines two
    /// levels deeper.
    fn line_item(&self, rule_kind: Rule, start: usize, end: usize, depth: usize) -> ItemOut<'s> {
        let toks = self.tokens.toks_in(start, end);
        let mut pieces: Vec<&[Tok]> = Vec::new();
        let mut from = 0;
        if rule_kind == Rule::for_clause {
            for k in 1..toks.len() {
                let breaks = matches!(
                    toks[k].kind,
                    TokKind::Atom(Rule::kw_where | Rule::op_and | Rule::op_or)
                ) && self.src[toks[k - 1].end..toks[k].start].contains('\n');
                if breaks {
                    pieces.push(&toks[from..k]);
                    from = k;
                }
            }
        }
        pieces.push(&toks[from..]);
        let lines: Vec<Line> = if let [one] = pieces[..] {
            vec![Line::new(depth, join(self.src, one), Kind::Item(rule_kind))]
        } else {
            pieces
                .iter()
                .enumerate()
                .map(|(k, piece)| {
                    let depth = if k == 0 { depth } else { depth + 2 };
                    Line::new(depth, join(self.src, piece), Kind::Other)
                })
                .collect()
        };
        ItemOut {
            lines,
            block: false,
            inner_comments: self.tokens.comments_in(start, end),
            rule_kind,
        }
    }
}
