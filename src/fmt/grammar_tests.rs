//! The formatter against the grammar: the facts about `grammar/asm.pest`
//! that `tokens` relies on, read from the grammar itself, so that a grammar
//! change the formatter does not follow fails here, before any file uses
//! it; and the formatter's tokens of every source file in the repository
//! are tokens of the grammar.

use super::tokens::{Tokens, STRUCTURAL, WHOLE};
use crate::syntax::parser::{AsmParser, Rule};
use pest::Parser;
use pest_meta::ast::{Expr, Rule as GrammarRule, RuleType};
use std::collections::{BTreeMap, BTreeSet};

struct Grammar {
    rules: BTreeMap<String, GrammarRule>,
}

/// What the rules reachable from `file` match outside the tokens of the
/// parse tree (its leaves, and the rules kept whole).
#[derive(Default)]
struct Outside {
    /// Text matched between tokens other than WHITESPACE and COMMENT: the
    /// literals, or what else matches text there.
    literals: BTreeSet<String>,
    /// Rules whose pair may have no inner pair although it can have some.
    structural: BTreeSet<String>,
    /// Compound-atomic rules: one token, with inner pairs.
    whole: BTreeSet<String>,
    /// Rules that never have an inner pair (so are a token) but can match
    /// whitespace or comments inside their text.
    gappy_tokens: BTreeSet<String>,
    visited: BTreeSet<String>,
}

impl Grammar {
    fn read() -> Self {
        let text = include_str!("../../grammar/asm.pest");
        let pairs = pest_meta::parser::parse(pest_meta::parser::Rule::grammar_rules, text)
            .expect("grammar/asm.pest parses");
        let rules = pest_meta::parser::consume_rules(pairs).expect("grammar/asm.pest is valid");
        Grammar {
            rules: rules.into_iter().map(|r| (r.name.clone(), r)).collect(),
        }
    }

    fn silent(&self, name: &str) -> Option<&Expr> {
        self.rules
            .get(name)
            .filter(|r| r.ty == RuleType::Silent)
            .map(|r| &r.expr)
    }

    /// A built-in rule (ANY, ASCII_DIGIT ...) has no pair, except EOI.
    fn has_pair(&self, name: &str) -> bool {
        self.rules
            .get(name)
            .map_or(name == "EOI", |r| r.ty != RuleType::Silent)
    }

    /// `expr` can match without producing a pair.
    fn may_be_pairless(&self, expr: &Expr) -> bool {
        match expr {
            Expr::Ident(name) => match self.silent(name) {
                Some(body) => self.may_be_pairless(body),
                None => !self.has_pair(name),
            },
            Expr::Seq(a, b) => self.may_be_pairless(a) && self.may_be_pairless(b),
            Expr::Choice(a, b) => self.may_be_pairless(a) || self.may_be_pairless(b),
            Expr::RepOnce(e) | Expr::Push(e) => self.may_be_pairless(e),
            Expr::RepExact(e, n) | Expr::RepMin(e, n) | Expr::RepMinMax(e, n, _) => {
                *n == 0 || self.may_be_pairless(e)
            }
            _ => true,
        }
    }

    /// `expr` never produces a pair.
    fn never_pairs(&self, expr: &Expr) -> bool {
        match expr {
            Expr::Ident(name) => match self.silent(name) {
                Some(body) => self.never_pairs(body),
                None => !self.has_pair(name),
            },
            Expr::Seq(a, b) | Expr::Choice(a, b) => self.never_pairs(a) && self.never_pairs(b),
            // Literals and lookaheads make no pair.
            other => repeated(other).is_none_or(|e| self.never_pairs(e)),
        }
    }

    /// Walks rule `name`, met where implicit whitespace applies.
    fn rule(&self, name: &str, out: &mut Outside) {
        if !out.visited.insert(name.to_string()) {
            return;
        }
        let Some(rule) = self.rules.get(name) else {
            if !matches!(name, "SOI" | "EOI") {
                out.literals.insert(name.to_string()); // ANY, ASCII_DIGIT ...
            }
            return;
        };
        match rule.ty {
            RuleType::Atomic => {}
            RuleType::CompoundAtomic => {
                out.whole.insert(name.to_string());
            }
            RuleType::Silent => self.expr(&rule.expr, out),
            RuleType::Normal | RuleType::NonAtomic if self.never_pairs(&rule.expr) => {
                // A leaf whatever it matches, so a token (`op_eq`): only a
                // choice of literals holds no whitespace.
                if !is_literal_choice(&rule.expr) {
                    out.gappy_tokens.insert(name.to_string());
                }
            }
            RuleType::Normal | RuleType::NonAtomic => {
                if self.may_be_pairless(&rule.expr) {
                    out.structural.insert(name.to_string());
                }
                self.expr(&rule.expr, out);
            }
        }
    }

    /// Walks `expr`, which is matched outside tokens.
    fn expr(&self, expr: &Expr, out: &mut Outside) {
        match expr {
            Expr::Str(s) | Expr::Insens(s) => {
                out.literals.insert(s.clone());
            }
            Expr::Ident(name) => self.rule(name, out),
            Expr::PosPred(_) | Expr::NegPred(_) => {} // they consume nothing
            Expr::Seq(a, b) | Expr::Choice(a, b) => {
                self.expr(a, out);
                self.expr(b, out);
            }
            other => match repeated(other) {
                Some(e) => self.expr(e, out),
                None => {
                    // A range, PEEK, a skip: text no list of literals names.
                    out.literals.insert(format!("{other:?}"));
                }
            },
        }
    }

    /// The literals of the choice `fmt_punct`.
    fn punctuation(&self) -> BTreeSet<String> {
        let mut out = Outside::default();
        self.expr(&self.rules["fmt_punct"].expr, &mut out);
        out.literals
    }
}

/// What an option, a repetition or a push matches, its one operand.
fn repeated(expr: &Expr) -> Option<&Expr> {
    match expr {
        Expr::Opt(e)
        | Expr::Rep(e)
        | Expr::RepOnce(e)
        | Expr::RepExact(e, _)
        | Expr::RepMin(e, _)
        | Expr::RepMax(e, _)
        | Expr::RepMinMax(e, _, _)
        | Expr::Push(e) => Some(e),
        _ => None,
    }
}

fn is_literal_choice(expr: &Expr) -> bool {
    match expr {
        Expr::Str(_) | Expr::Insens(_) => true,
        Expr::Choice(a, b) => is_literal_choice(a) && is_literal_choice(b),
        _ => false,
    }
}

fn names(rules: &[Rule]) -> BTreeSet<String> {
    rules.iter().map(|r| format!("{r:?}")).collect()
}

#[test]
fn the_formatter_knows_what_a_file_holds_between_tokens() {
    let grammar = Grammar::read();
    let mut outside = Outside::default();
    grammar.rule("file", &mut outside);
    let punctuation = grammar.punctuation();
    assert_eq!(
        outside.literals, punctuation,
        "the rules of a file match this text outside tokens; fmt_punct must list exactly these"
    );
    assert!(
        punctuation.iter().all(|p| p.chars().count() == 1),
        "a TokKind::Punct is one character: {punctuation:?}"
    );
    assert_eq!(
        outside.structural,
        names(STRUCTURAL),
        "rules whose pair may have no inner pair: fmt::tokens::STRUCTURAL"
    );
    assert_eq!(
        outside.whole,
        names(WHOLE),
        "compound-atomic rules: fmt::tokens::WHOLE"
    );
    assert!(
        outside.gappy_tokens.is_empty(),
        "leaf rules that may hold whitespace or comments, make them atomic: {:?}",
        outside.gappy_tokens
    );
}

/// The formatter's token texts of `text`, or `None` if it does not parse.
fn token_texts(text: &str) -> Option<Vec<&str>> {
    let root = AsmParser::parse(Rule::file, text).ok()?.next()?;
    let tokens = Tokens::of(text, root).expect("every gap of a parsed file is known");
    Some(tokens.token_texts(text))
}

/// The formatter's tokens are the grammar's: written with one space
/// between each, they parse to the same tokens. A token cut in two (a
/// literal of two characters taken as two) or two taken as one would not.
#[test]
fn repository_sources_spaced_out_parse_to_the_same_tokens() {
    let root = env!("CARGO_MANIFEST_DIR");
    let mut parsed = 0;
    for dir in ["examples", "rules", "tests/fixtures", "fuzz/corpus"] {
        for ext in ["asm", "rules"] {
            let pattern = format!("{root}/{dir}/**/*.{ext}");
            for path in glob::glob(&pattern).expect("a valid pattern").flatten() {
                let Ok(text) = std::fs::read_to_string(&path) else {
                    continue; // the fixture for the not-UTF-8 diagnostic
                };
                let Some(toks) = token_texts(&text) else {
                    continue; // a syntax error fixture
                };
                let spaced = toks.join(" ");
                assert_eq!(
                    token_texts(&spaced).as_ref(),
                    Some(&toks),
                    "{}: spaced out, its tokens are others",
                    path.display()
                );
                parsed += 1;
            }
        }
    }
    assert!(parsed >= 60, "only {parsed} source files found");
}
