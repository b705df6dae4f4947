//! Rule packs → `RuleDef`s with their default parameters; then the
//! assembly's `errors` block selects and tunes them.

use super::exprs::{self, Scope};
use super::imports::Pack;
use super::units;
use super::unused_params;
use crate::diagnostics::{codes, suggest, Diagnostic, Diagnostics};
use crate::model::{Action, Expr, ForDef, Model, ParamValue, Piece, RuleDef, Skip, Template, Type};
use crate::source::{Sources, Span};
use crate::syntax::ast::{self, RuleItem};
use std::collections::BTreeMap;

const DEFAULT_CATEGORY: &str = "execution";
const DEFAULT_MESSAGE: &str = "{part} mounted wrongly";
const DEFAULT_REPAIR: &str = "take {part} off and mount it on {expected}";

/// A pack's rules, resolved with their defaults.
pub struct ResolvedPack {
    pub name: String,
    pub rules: Vec<RuleDef>,
    /// Rules the pack defines that have errors of their own (reported in
    /// the pack): selecting one is not a second mistake.
    pub broken: Vec<String>,
    pub used_at: Span,
}

pub fn resolve_pack(pack: &Pack, sources: &Sources, diags: &mut Diagnostics) -> ResolvedPack {
    let mut seen: BTreeMap<&str, Span> = BTreeMap::new();
    let mut rules = Vec::new();
    let mut broken = Vec::new();
    for rule in &pack.rules {
        if let Some(first) = seen.get(rule.name.node.as_str()) {
            diags.push(duplicate("rule", &rule.name, *first));
            continue;
        }
        seen.insert(&rule.name.node, rule.name.span);
        match resolve_rule(&pack.name, rule, sources, diags) {
            Some(def) => rules.push(def),
            None => broken.push(rule.name.node.clone()),
        }
    }
    ResolvedPack {
        name: pack.name.clone(),
        rules,
        broken,
        used_at: pack.used_at,
    }
}

pub fn duplicate(what: &str, name: &ast::Ident, first: Span) -> Diagnostic {
    Diagnostic::error(
        codes::DUPLICATE_NAME,
        name.span,
        format!("{what} `{}` is declared twice", name.node),
    )
    .label("declared again here")
    .with_secondary(first, "first declared here")
    .help(format!("rename one of them; {what} names must be unique"))
}

/// A rule's parameters with their default values, each named once.
fn resolve_params(rule: &ast::Rule, diags: &mut Diagnostics) -> BTreeMap<String, ParamValue> {
    let mut params = BTreeMap::new();
    let mut spans: BTreeMap<&str, Span> = BTreeMap::new();
    for item in &rule.items {
        if let RuleItem::Param(p) = item {
            if let Some(first) = spans.get(p.name.node.as_str()) {
                diags.push(duplicate("parameter", &p.name, *first));
                continue;
            }
            spans.insert(&p.name.node, p.name.span);
            params.insert(p.name.node.clone(), value(&p.value, None));
        }
    }
    params
}

/// A setting a rule has once (`category`, `message`, `repair`), given
/// again at `slot` after `prev`.
fn once(slot: Span, what: &str, prev: Option<Span>, diags: &mut Diagnostics) {
    if let Some(first) = prev {
        diags.push(
            Diagnostic::error(
                codes::DUPLICATE_SETTING,
                slot,
                format!("a rule has one `{what}`"),
            )
            .label("given again here")
            .with_secondary(first, "first given here")
            .help("keep one of them"),
        );
    }
}

/// One `for` clause: its source must be a list; its variable joins
/// `scope` for the clauses and the action after it.
fn resolve_for(
    f: &ast::ForClause,
    after_action: bool,
    scope: &mut Scope<'_>,
    diags: &mut Diagnostics,
) -> Option<ForDef> {
    if after_action {
        diags.push(
            Diagnostic::error(
                codes::RULE_ACTION,
                f.span,
                "`for` must come before the rule's action",
            )
            .label("after the action")
            .help("move the `for` clause above `place` or `omit`"),
        );
    }
    let source = exprs::resolve(&f.source, scope, diags);
    let elem = match source.as_ref().map(|s| &s.ty) {
        Some(Type::List(t)) => Some((**t).clone()),
        Some(other) => {
            diags.push(
                Diagnostic::error(codes::TYPE_MISMATCH, f.source.span, format!("`for` ranges over a list, but this is {}", other.describe()))
                    .label("not a list")
                    .help("write a generator like `sites`, `spares`, `mirrored(expected)` or a list `[90deg, 270deg]`"),
            );
            None
        }
        None => None,
    };
    if scope.fors.iter().any(|(n, _)| *n == f.var.node) {
        diags.push(
            Diagnostic::error(
                codes::DUPLICATE_NAME,
                f.var.span,
                format!("`{}` is already a `for` variable of this rule", f.var.node),
            )
            .label("declared again")
            .help("give each `for` variable its own name"),
        );
    }
    scope
        .fors
        .push((f.var.node.clone(), elem.clone().unwrap_or(Type::Any)));
    let filter = f.filter.as_ref().and_then(|w| {
        let e = exprs::resolve(w, scope, diags)?;
        exprs::expect(&e, &Type::Bool, diags)?;
        Some(e)
    });
    let (Some(source), Some(_)) = (source, elem) else {
        return None;
    };
    Some(ForDef {
        var: f.var.node.clone(),
        source,
        filter,
    })
}

fn resolve_rule(
    pack: &str,
    rule: &ast::Rule,
    sources: &Sources,
    diags: &mut Diagnostics,
) -> Option<RuleDef> {
    let errors_before = diags.count(crate::diagnostics::Severity::Error);
    let mut category: Option<&ast::Ident> = None;
    let mut message: Option<&ast::Spanned<String>> = None;
    let mut repair: Option<&ast::Spanned<String>> = None;
    let mut allow_overlap = false;
    let mut action_at: Option<Span> = None;
    // Parameters first: expressions anywhere in the rule may name them.
    let params = resolve_params(rule, diags);
    let mut scope = Scope {
        fors: Vec::new(),
        params: &params,
    };
    let mut fors = Vec::new();
    let mut action = None;
    for item in &rule.items {
        match item {
            RuleItem::Category(c) => {
                once(c.span, "category", category.map(|c| c.span), diags);
                category = Some(c);
            }
            RuleItem::Message(m) => {
                once(m.span, "message", message.map(|m| m.span), diags);
                message = Some(m);
            }
            RuleItem::Repair(r) => {
                once(r.span, "repair", repair.map(|r| r.span), diags);
                repair = Some(r);
            }
            RuleItem::AllowOverlap(_) => allow_overlap = true,
            RuleItem::Param(_) => {}
            RuleItem::For(f) => {
                fors.extend(resolve_for(f, action_at.is_some(), &mut scope, diags));
            }
            RuleItem::Place(p) => {
                let a = resolve_place(p, &scope, diags);
                one_action(p.span, a, &mut action_at, &mut action, diags);
            }
            RuleItem::Swap(s) => {
                let what = typed(&s.what, &Type::Part, &scope, diags);
                let with = typed(&s.with, &Type::Part, &scope, diags);
                let a = what
                    .zip(with)
                    .map(|(what, with)| Action::Swap { what, with });
                one_action(s.span, a, &mut action_at, &mut action, diags);
            }
            RuleItem::Add(a) => {
                let what = typed(&a.what, &Type::Part, &scope, diags);
                let on = typed(&a.on, &Type::Mount, &scope, diags);
                let act = what.zip(on).map(|(what, on)| Action::Add { what, on });
                one_action(a.span, act, &mut action_at, &mut action, diags);
            }
            RuleItem::Omit(o) => {
                let a = resolve_skip(o.skip.as_ref(), diags).map(Action::Omit);
                one_action(o.span, a, &mut action_at, &mut action, diags);
            }
            RuleItem::Early(span) => {
                one_action(
                    *span,
                    Some(Action::Early),
                    &mut action_at,
                    &mut action,
                    diags,
                );
            }
        }
    }
    if action_at.is_none() {
        diags.push(
            Diagnostic::error(
                codes::RULE_ACTION,
                rule.name.span,
                format!("rule `{}` has no action", rule.name.node),
            )
            .label("this rule does nothing")
            .help("end the rule with an action: `place PART on MOUNT`, `swap PART with PART`, `add PART on MOUNT`, `omit` or `early`"),
        );
    }
    let message = template(message, DEFAULT_MESSAGE, &scope, sources, diags);
    let repair = template(repair, DEFAULT_REPAIR, &scope, sources, diags);
    if diags.count(crate::diagnostics::Severity::Error) > errors_before {
        return None;
    }
    let def = RuleDef {
        pack: pack.to_string(),
        name: rule.name.node.clone(),
        category: category
            .map(|c| c.node.clone())
            .unwrap_or_else(|| DEFAULT_CATEGORY.into()),
        params,
        message,
        repair,
        allow_overlap,
        fors,
        action: action?,
        span: rule.span,
    };
    unused_params::check(rule, &def, diags);
    Some(def)
}

fn two_actions(span: Span, first: Span) -> Diagnostic {
    Diagnostic::error(codes::RULE_ACTION, span, "a rule has exactly one action")
        .label("second action")
        .with_secondary(first, "first action")
        .help("split the rule in two, one per action")
}

/// Records the rule's action at `span`; a rule has one.
fn one_action(
    span: Span,
    resolved: Option<Action>,
    action_at: &mut Option<Span>,
    action: &mut Option<Action>,
    diags: &mut Diagnostics,
) {
    if let Some(first) = *action_at {
        diags.push(two_actions(span, first));
    }
    *action_at = Some(span);
    *action = resolved;
}

/// An expression that must have type `want`.
fn typed(e: &ast::Expr, want: &Type, scope: &Scope, diags: &mut Diagnostics) -> Option<Expr> {
    let e = exprs::resolve(e, scope, diags)?;
    exprs::expect(&e, want, diags)?;
    Some(e)
}

fn resolve_skip(skip: Option<&ast::Skip>, diags: &mut Diagnostics) -> Option<Skip> {
    match skip {
        None => Some(Skip::Count(1)),
        Some(ast::Skip::Count(n)) if n.node == 0 => {
            diags.push(
                Diagnostic::error(codes::RULE_ACTION, n.span, "`omit 0` skips no step")
                    .label("zero steps")
                    .help("write `omit` to skip the step, or `omit N` to skip N steps in a row"),
            );
            None
        }
        Some(ast::Skip::Count(n)) => {
            Some(Skip::Count(usize::try_from(n.node).unwrap_or(usize::MAX)))
        }
        Some(ast::Skip::Until(step)) => Some(Skip::Until {
            step: step.node.clone(),
            span: step.span,
        }),
    }
}

/// Every `omit until STEP` of the selected rules must name a step of the
/// assembly; a pack alone cannot know its steps.
pub fn check_skipped_steps(rules: &[RuleDef], model: &Model, diags: &mut Diagnostics) {
    let ids = || model.steps.iter().map(|s| s.id.as_str());
    for rule in rules {
        let Action::Omit(Skip::Until { step, span }) = &rule.action else {
            continue;
        };
        if ids().any(|id| id == step) {
            continue;
        }
        let known: Vec<&str> = ids().collect();
        diags.push(
            Diagnostic::error(
                codes::UNKNOWN_STEP,
                *span,
                format!(
                    "rule `{}` skips until step `{step}`, but assembly `{}` has no step `{step}`",
                    rule.qualified(),
                    model.name
                ),
            )
            .label("unknown step")
            .help(
                suggest(step, known.iter().copied())
                    .unwrap_or_else(|| format!("its steps are {}", known.join(", "))),
            ),
        );
    }
}

fn resolve_place(p: &ast::Place, scope: &Scope, diags: &mut Diagnostics) -> Option<Action> {
    let what = exprs::resolve(&p.what, scope, diags);
    let on = exprs::resolve(&p.on, scope, diags);
    let turned = p.turned.as_ref().map(|t| exprs::resolve(t, scope, diags));
    let what = what?;
    let on = on?;
    exprs::expect(&what, &Type::Part, diags)?;
    exprs::expect(&on, &Type::Mount, diags)?;
    let turned = match turned {
        Some(t) => {
            let t = t?;
            exprs::expect(&t, &Type::Angle, diags)?;
            Some(t)
        }
        None => None,
    };
    Some(Action::Place {
        what,
        on,
        turned,
        turned_about: p
            .turned_about
            .as_ref()
            .map_or((1, 2), |a| (a.node.sign, a.node.axis)),
        flipped: p.flipped.as_ref().map(|a| (a.node.sign, a.node.axis)),
    })
}

/// Parses `{name}` holes. Holes are found in the raw source text, so that
/// each one gets its exact span; escapes apply only to the text between.
fn template(
    text: Option<&ast::Spanned<String>>,
    default: &str,
    scope: &Scope,
    sources: &Sources,
    diags: &mut Diagnostics,
) -> Template {
    let Some(text) = text else {
        return parse_default(default, scope);
    };
    let raw_full = sources.text(text.span);
    let raw = &raw_full[1..raw_full.len() - 1];
    let base = text.span.start + 1;
    let mut pieces = Vec::new();
    let mut literal = String::new();
    let mut i = 0;
    let bytes = raw.as_bytes();
    while i < raw.len() {
        match (bytes[i], bytes.get(i + 1)) {
            (b'{', Some(b'{')) | (b'}', Some(b'}')) => {
                literal.push(bytes[i] as char);
                i += 2;
            }
            (b'{', _) => {
                let Some(close) = raw[i..].find('}') else {
                    diags.push(
                        Diagnostic::error(
                            codes::UNKNOWN_PLACEHOLDER,
                            span_at(text.span, base + i, 1),
                            "`{` opens a placeholder that is never closed",
                        )
                        .label("unclosed")
                        .help("close it with `}`, or write `{{` for a literal brace"),
                    );
                    return Template::default();
                };
                let inner = &raw[i + 1..i + close];
                let start = base + i + 1;
                if let Some(expr) =
                    hole(inner, span_at(text.span, start, inner.len()), scope, diags)
                {
                    if !literal.is_empty() {
                        pieces.push(Piece::Text(unescape(&std::mem::take(&mut literal))));
                    }
                    pieces.push(Piece::Hole(expr));
                }
                i += close + 1;
            }
            (b'}', _) => {
                diags.push(
                    Diagnostic::error(
                        codes::UNKNOWN_PLACEHOLDER,
                        span_at(text.span, base + i, 1),
                        "`}` without a `{` before it",
                    )
                    .label("stray brace")
                    .help("write `}}` for a literal brace"),
                );
                i += 1;
            }
            _ => {
                let ch = raw[i..].chars().next().unwrap_or(' ');
                literal.push(ch);
                i += ch.len_utf8();
            }
        }
    }
    if !literal.is_empty() {
        pieces.push(Piece::Text(unescape(&literal)));
    }
    Template { pieces }
}

fn span_at(like: Span, start: usize, len: usize) -> Span {
    Span::new(like.file, start, start + len)
}

fn unescape(raw: &str) -> String {
    raw.replace("\\\"", "\"")
        .replace("\\n", "\n")
        .replace("\\\\", "\\")
}

/// The default texts name `part` and `expected`, which every rule has.
fn parse_default(text: &str, scope: &Scope) -> Template {
    let mut pieces = Vec::new();
    let mut rest = text;
    while let Some(open) = rest.find('{') {
        let close = open + rest[open..].find('}').unwrap_or(rest.len() - open);
        if open > 0 {
            pieces.push(Piece::Text(rest[..open].to_string()));
        }
        let mut sink = Diagnostics::default();
        if let Some(e) = hole(&rest[open + 1..close], Span::default(), scope, &mut sink) {
            pieces.push(Piece::Hole(e));
        }
        rest = &rest[(close + 1).min(rest.len())..];
    }
    if !rest.is_empty() {
        pieces.push(Piece::Text(rest.to_string()));
    }
    Template { pieces }
}

fn hole(
    inner: &str,
    span: Span,
    scope: &Scope,
    diags: &mut Diagnostics,
) -> Option<crate::model::Expr> {
    let names: Vec<&str> = inner.split('.').map(str::trim).collect();
    if names
        .iter()
        .any(|n| n.is_empty() || !n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'))
    {
        diags.push(
            Diagnostic::error(
                codes::UNKNOWN_PLACEHOLDER,
                span,
                format!("`{{{inner}}}` is not a placeholder"),
            )
            .label("not a name")
            .help("a placeholder is a name in the rule, like `{part}`, `{site}` or `{next.part}`"),
        );
        return None;
    }
    let mut offset = span.start;
    let segments: Vec<ast::Ident> = inner
        .split('.')
        .map(|seg| {
            let s = Span::new(span.file, offset, offset + seg.len());
            offset += seg.len() + 1;
            ast::Spanned::new(seg.trim().to_string(), s)
        })
        .collect();
    let expr = ast::Expr {
        kind: ast::ExprKind::Path(segments),
        span,
    };
    let mut local = Diagnostics::default();
    let resolved = exprs::resolve(&expr, scope, &mut local);
    for mut d in local.items {
        d.code = codes::UNKNOWN_PLACEHOLDER;
        d.message = format!("placeholder `{{{inner}}}`: {}", d.message);
        diags.push(d);
    }
    resolved
}

/// A parameter value as written; `bare_length` gives bare numbers a length
/// unit (the assembly's), where a length is expected.
pub fn value(v: &ast::Value, bare_length: Option<f64>) -> ParamValue {
    match v {
        ast::Value::Qty(q) => units::value(q, bare_length),
        ast::Value::List(items, _) => {
            ParamValue::List(items.iter().map(|i| value(i, bare_length)).collect())
        }
        ast::Value::Str(s) => ParamValue::Text(s.node.clone()),
        ast::Value::Ident(i) => ParamValue::Name(i.node.clone()),
    }
}

/// The rules that run for an assembly: all of every imported pack when its
/// `errors` blocks name none (it has none, or they only hold settings such
/// as `depth`), else those the blocks name, tuned by `with`.
pub fn select(
    packs: &[ResolvedPack],
    errors: &[&ast::Errors],
    length_scale: f64,
    diags: &mut Diagnostics,
) -> Vec<RuleDef> {
    // Blocks of settings alone (`errors { collision 2mm }`) tune the
    // checks, not the choice of rules.
    if errors.iter().all(|e| e.uses.is_empty()) {
        return packs.iter().flat_map(|p| p.rules.iter().cloned()).collect();
    }
    let mut chosen: Vec<RuleDef> = Vec::new();
    let mut chosen_at: BTreeMap<String, Span> = BTreeMap::new();
    for u in errors.iter().flat_map(|e| &e.uses) {
        let Some(pack) = packs.iter().find(|p| p.name == u.pack.node) else {
            let names: Vec<&str> = packs.iter().map(|p| p.name.as_str()).collect();
            let help = suggest(&u.pack.node, names.iter().copied()).unwrap_or_else(|| {
                if u.pack.node == "std" {
                    "add `use std` at the top of the file".to_string()
                } else {
                    format!("import the pack with `use \"{}.rules\"`", u.pack.node)
                }
            });
            diags.push(
                Diagnostic::error(
                    codes::UNKNOWN_RULE,
                    u.pack.span,
                    format!("no rule pack `{}` is imported", u.pack.node),
                )
                .label("unknown pack")
                .help(help),
            );
            continue;
        };
        let Some(rule) = pack.rules.iter().find(|r| r.name == u.rule.node) else {
            if pack.broken.contains(&u.rule.node) {
                continue;
            }
            let names: Vec<&str> = pack.rules.iter().map(|r| r.name.as_str()).collect();
            diags.push(
                Diagnostic::error(
                    codes::UNKNOWN_RULE,
                    u.rule.span,
                    format!("pack `{}` has no rule `{}`", pack.name, u.rule.node),
                )
                .label("unknown rule")
                .help(
                    suggest(&u.rule.node, names.iter().copied()).unwrap_or_else(|| {
                        if names.is_empty() {
                            format!("`{}` defines no rules", pack.name)
                        } else {
                            format!("its rules are {}", names.join(", "))
                        }
                    }),
                ),
            );
            continue;
        };
        let key = rule.qualified();
        if let Some(first) = chosen_at.get(&key) {
            diags.push(
                Diagnostic::error(
                    codes::DUPLICATE_NAME,
                    u.span,
                    format!("rule `{key}` is selected twice"),
                )
                .label("selected again")
                .with_secondary(*first, "first selected here")
                .help("select each rule once, with all its parameters"),
            );
            continue;
        }
        let mut rule = rule.clone();
        for p in &u.params {
            override_param(&mut rule, p, length_scale, diags);
        }
        chosen_at.insert(key, u.span);
        chosen.push(rule);
    }
    chosen
}

fn override_param(
    rule: &mut RuleDef,
    p: &ast::ParamSet,
    length_scale: f64,
    diags: &mut Diagnostics,
) {
    let Some(default) = rule.params.get(&p.name.node) else {
        let names: Vec<&str> = rule.params.keys().map(String::as_str).collect();
        let help = if names.is_empty() {
            format!("rule `{}` has no parameters", rule.qualified())
        } else {
            suggest(&p.name.node, names.iter().copied())
                .unwrap_or_else(|| format!("its parameters are {}", names.join(", ")))
        };
        diags.push(
            Diagnostic::error(
                codes::UNKNOWN_PARAM,
                p.name.span,
                format!(
                    "rule `{}` has no parameter `{}`",
                    rule.qualified(),
                    p.name.node
                ),
            )
            .label("unknown parameter")
            .help(help),
        );
        return;
    };
    let wants_length = default.ty().is_length_like();
    let v = value(&p.value, wants_length.then_some(length_scale));
    if !v.ty().compatible(&default.ty()) {
        diags.push(
            Diagnostic::error(
                codes::WRONG_UNIT,
                p.value.span(),
                format!(
                    "parameter `{}` is {}, not {}",
                    p.name.node,
                    default.ty().describe(),
                    v.ty().describe()
                ),
            )
            .label(format!("expected {}", default.ty().describe()))
            .help(example_of(default)),
        );
        return;
    }
    rule.params.insert(p.name.node.clone(), v);
}

fn example_of(default: &ParamValue) -> String {
    match default {
        ParamValue::Length(_) | ParamValue::Fraction(_) => {
            "write a length like `15mm` or a fraction of the extent like `20%`".into()
        }
        ParamValue::Angle(_) => "write an angle like `90deg`".into(),
        ParamValue::List(_) => "write a list like `[90deg, 270deg]`".into(),
        ParamValue::Number(_) => "write a plain number".into(),
        ParamValue::Text(_) | ParamValue::Name(_) => "write a string or a name".into(),
    }
}
