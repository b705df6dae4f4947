//! The rule interpreter. A rule runs once for every correct edge `u -> v`
//! (and, in a chain, for a step done on an error state standing in for `u`):
//! its `for` clauses range over their product, the `where` filters prune,
//! and the action turns each binding into a candidate error state. No rule
//! is written here; they all come from rule packs.

mod actions;
pub mod context;
mod eval;
mod plan;
mod skips;
pub mod value;

pub use context::{Before, EdgeContext};

use crate::graph::config::Configuration;
use crate::graph::Cause;
use crate::model::{Action, Piece, RuleDef, Skip, Template};
use eval::Env;
use value::Value;

/// What one binding of a rule produced.
#[derive(Debug, Clone)]
pub enum Generated {
    Candidate {
        config: Configuration,
        cause: Cause,
        allow_overlap: bool,
    },
    /// The action made no sense for this binding (placing a part twice,
    /// say); kept so that `graph.json` can list it.
    NotApplicable { cause: Cause, why: String },
}

/// Runs `rule` on the edge of `cx`.
pub fn run_rule(rule: &RuleDef, cx: &EdgeContext) -> Result<Vec<Generated>, String> {
    let mut env = Env {
        cx,
        rule,
        fors: Vec::new(),
        next: None,
    };
    let mut out = Vec::new();
    bind(&mut env, 0, &mut out)?;
    Ok(out)
}

/// Binds the `depth`-th `for` variable to each element that passes its
/// filter, then the next; at the bottom, runs the action.
fn bind(env: &mut Env, depth: usize, out: &mut Vec<Generated>) -> Result<(), String> {
    let Some(clause) = env.rule.fors.get(depth) else {
        return act(env, out);
    };
    let items = match plan::near_sites(env, clause, depth) {
        Some(items) => items,
        None => match env.eval(&clause.source)? {
            Value::List(items) => items,
            _ => return Err(format!("`for {}` does not range over a list", clause.var)),
        },
    };
    for item in items {
        env.fors.push(item);
        let keep = match &clause.filter {
            Some(f) => env.truth(f)?,
            None => true,
        };
        if keep {
            bind(env, depth + 1, out)?;
        }
        env.fors.pop();
    }
    Ok(())
}

fn act(env: &mut Env, out: &mut Vec<Generated>) -> Result<(), String> {
    let cx = env.cx;
    match &env.rule.action {
        Action::Place {
            what,
            on,
            turned,
            turned_about,
            flipped,
        } => {
            let Value::Part(part) = env.eval(what)? else {
                return Err("`place` needs a part".into());
            };
            let Value::Mount(site) = env.eval(on)? else {
                return Err("`place … on` needs a mount".into());
            };
            let angle = match turned.as_ref().map(|t| env.eval(t)).transpose()? {
                Some(Value::Angle(a)) => a,
                Some(other) => return Err(format!("`turned` needs an angle, got {other:?}")),
                None => 0.0,
            };
            let turn = actions::Turn {
                angle,
                about: *turned_about,
            };
            let cause = cause(env, Some(cx.model.mount_name(site)));
            let placed = actions::place(cx, &part, site, turn, *flipped);
            out.push(generated(env, cause, placed));
        }
        Action::Swap { what, with } => {
            let (part, other) = (env.part(what, "swap")?, env.part(with, "swap … with")?);
            let (site, swapped) = match actions::swap(cx, &part, &other) {
                Ok(s) => (Some(cx.model.mount_name(s.site)), Ok(s.config)),
                Err(why) => (None, Err(why)),
            };
            let cause = cause(env, site);
            out.push(generated(env, cause, swapped));
        }
        Action::Add { what, on } => {
            let part = env.part(what, "add")?;
            let Value::Mount(site) = env.eval(on)? else {
                return Err("`add … on` needs a mount".into());
            };
            let cause = cause(env, Some(cx.model.mount_name(site)));
            out.push(generated(env, cause, actions::add(cx, &part, site)));
        }
        Action::Omit(Skip::Count(1)) => {
            let done = skips::omit(cx).into_iter().map(|(s, c)| (s, Ok(c)));
            skipped(env, Ok(done.collect()), out);
        }
        Action::Omit(Skip::Count(n)) => skipped(env, skips::omit_count(cx, *n), out),
        Action::Omit(Skip::Until { step, .. }) => skipped(env, skips::omit_until(cx, step), out),
        Action::Early => skipped(env, Ok(skips::early(cx)), out),
    }
    Ok(())
}

/// A candidate, or a `not_applicable` saying why there is none.
fn generated(env: &Env, cause: Cause, config: Result<Configuration, String>) -> Generated {
    match config {
        Ok(config) => Generated::Candidate {
            config,
            cause,
            allow_overlap: env.rule.allow_overlap,
        },
        Err(why) => Generated::NotApplicable { cause, why },
    }
}

/// The steps a skipping action did in `u`, each with `next` naming it;
/// `Err` when the action found no step to do at all.
fn skipped(env: &mut Env, done: Result<Vec<skips::Done>, String>, out: &mut Vec<Generated>) {
    let done = match done {
        Ok(done) => done,
        Err(why) => {
            let cause = cause(env, None);
            out.push(Generated::NotApplicable { cause, why });
            return;
        }
    };
    for (step, config) in done {
        env.next = Some(step);
        let cause = cause(env, None);
        env.next = None;
        out.push(generated(env, cause, config));
    }
}

fn cause(env: &Env, site: Option<String>) -> Cause {
    let cx = env.cx;
    let first = &cx.step().matings[0];
    Cause {
        rule: env.rule.qualified(),
        category: env.rule.category.clone(),
        step: cx.step().id.clone(),
        part: cx.group_value().name,
        site,
        expected: Some(cx.model.mount_name(first.target)),
        message: render(env, &env.rule.message),
        repair: render(env, &env.rule.repair),
    }
}

/// A template with its holes filled; a hole that cannot be evaluated here
/// (none, after resolve) reads as `?`.
fn render(env: &Env, t: &Template) -> String {
    t.pieces
        .iter()
        .map(|p| match p {
            Piece::Text(s) => s.clone(),
            Piece::Hole(e) => env
                .eval(e)
                .map(|v| env.display(&v))
                .unwrap_or_else(|_| "?".into()),
        })
        .collect()
}
