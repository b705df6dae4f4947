//! Function calls in rule expressions: the function looked up, positional
//! and named arguments matched to its parameters, their types checked, and
//! the constant arguments of `range` checked before any build.

use super::types::{expect, mismatch};
use crate::diagnostics::{codes, suggest, Diagnostic, Diagnostics};
use crate::model::{range_values, Expr, ExprKind, Func, ParamValue, RangeError, Type, MAX_RANGE};
use crate::source::Span;
use crate::syntax::ast;
use std::collections::BTreeMap;

pub fn lookup(name: &ast::Ident, diags: &mut Diagnostics) -> Option<Func> {
    if let Some((func, _)) = Func::ALL.iter().find(|(_, n)| *n == name.node) {
        return Some(*func);
    }
    let known: Vec<&str> = Func::ALL.iter().map(|(_, n)| *n).collect();
    diags.push(
        Diagnostic::error(
            codes::UNKNOWN_FUNCTION,
            name.span,
            format!("there is no function `{}`", name.node),
        )
        .label("unknown function")
        .help(
            suggest(&name.node, known.iter().copied())
                .unwrap_or_else(|| format!("the functions are {}", known.join(", "))),
        ),
    );
    None
}

/// The argument written for each parameter of `func`: the positional ones,
/// then one slot per named argument of [`Func::named`], `None` where it is
/// left to its default. Every misplaced, unknown or repeated argument is
/// reported.
pub fn match_args<'a>(
    func: Func,
    name: &ast::Ident,
    args: &'a [ast::Arg],
    span: Span,
    diags: &mut Diagnostics,
) -> Option<Vec<Option<&'a ast::Expr>>> {
    let named = func.named();
    let positional = func.signature().0.len();
    let mut slots: Vec<Option<&ast::Expr>> = vec![None; positional + named.len()];
    let mut given = 0;
    let mut first_named: Option<Span> = None;
    let mut seen: BTreeMap<&str, Span> = BTreeMap::new();
    let mut ok = true;
    for arg in args {
        let Some(arg_name) = &arg.name else {
            if let Some(first) = first_named {
                diags.push(positional_after_named(&name.node, arg.value.span, first));
                ok = false;
            } else if given < positional {
                slots[given] = Some(&arg.value);
            }
            given += 1;
            continue;
        };
        first_named.get_or_insert(arg_name.span);
        let Some(k) = named.iter().position(|n| n.name == arg_name.node) else {
            diags.push(unknown_argument(func, &name.node, arg_name));
            ok = false;
            continue;
        };
        if let Some(first) = seen.insert(&arg_name.node, arg_name.span) {
            diags.push(
                Diagnostic::error(
                    codes::DUPLICATE_SETTING,
                    arg_name.span,
                    format!("`{}` is given twice in this call", arg_name.node),
                )
                .label("given again here")
                .with_secondary(first, "first given here")
                .help("keep one of them"),
            );
            ok = false;
            continue;
        }
        slots[positional + k] = Some(&arg.value);
    }
    if given != positional {
        diags.push(
            Diagnostic::error(
                codes::WRONG_ARITY,
                span,
                format!(
                    "`{}` takes {}, but {} given",
                    name.node,
                    plural(positional, "argument"),
                    plural_was(given)
                ),
            )
            .label("wrong number of arguments")
            .help(format!("write `{}`", usage(func))),
        );
        ok = false;
    }
    ok.then_some(slots)
}

fn positional_after_named(func: &str, at: Span, first_named: Span) -> Diagnostic {
    Diagnostic::error(
        codes::WRONG_ARITY,
        at,
        format!("a positional argument of `{func}` comes after a named one"),
    )
    .label("positional argument")
    .with_secondary(first_named, "named argument before it")
    .help("write the positional arguments first, then the named ones")
}

fn unknown_argument(func: Func, func_name: &str, arg: &ast::Ident) -> Diagnostic {
    let names: Vec<&str> = func.named().iter().map(|n| n.name).collect();
    let help = if names.is_empty() {
        format!("`{func_name}` takes no named arguments")
    } else {
        suggest(&arg.node, names.iter().copied()).unwrap_or_else(|| {
            let listed: Vec<String> = names.iter().map(|n| format!("`{n}:`")).collect();
            format!("its named arguments are {}", listed.join(", "))
        })
    };
    Diagnostic::error(
        codes::UNKNOWN_ARGUMENT,
        arg.span,
        format!("`{func_name}` has no argument `{}`", arg.node),
    )
    .label("unknown argument")
    .help(help)
}

/// How a call of `func` is written, for the arity help.
fn usage(func: Func) -> &'static str {
    match func {
        Func::Mirrored => "mirrored(MOUNT, tolerance: 2%)",
        Func::Compatible => "compatible(MOUNT, MOUNT)",
        Func::Free => "free(MOUNT)",
        Func::Distance => "distance(MOUNT, MOUNT)",
        Func::Similar => "similar(PART, PART, size: 30%, surface: 5%)",
        Func::Fits => "fits(PART, MOUNT)",
        Func::Range => "range(FROM, TO, STEP)",
    }
}

/// The typed call of `func` with its arguments resolved; omitted named
/// arguments take their defaults.
pub fn typed(
    func: Func,
    slots: Vec<Option<Expr>>,
    span: Span,
    diags: &mut Diagnostics,
) -> Option<(ExprKind, Type)> {
    let (params, ret) = func.signature();
    let named = func.named();
    let mut args = Vec::with_capacity(slots.len());
    for (k, slot) in slots.into_iter().enumerate() {
        match slot {
            Some(arg) => args.push(arg),
            None => {
                let default = named[k - params.len()].default;
                args.push(Expr {
                    kind: ExprKind::Literal(ParamValue::Fraction(default)),
                    ty: Type::Fraction,
                    span,
                });
            }
        }
    }
    if func == Func::Range {
        let elem = range_type(&args, diags)?;
        check_constant_range(&args, &elem, span, diags)?;
        return Some((ExprKind::Call(func, args), Type::List(Box::new(elem))));
    }
    let mut ok = true;
    for (arg, want) in args.iter().zip(&params) {
        ok &= expect(arg, want, diags).is_some();
    }
    for (arg, n) in args[params.len()..].iter().zip(named) {
        if !arg.ty.is_length_like() {
            let help = format!(
                "`{}` is a fraction of the state's extent like `{}%`, or a length like `5mm`",
                n.name,
                (n.default * 100.0).round()
            );
            diags.push(mismatch(arg, &Type::Fraction, &help));
            ok = false;
        }
    }
    ok.then_some((ExprKind::Call(func, args), ret))
}

/// The element type of `range(FROM, TO, STEP)`: three numbers, angles or
/// lengths (fractions of the extent count as lengths, and stay fractions
/// when all three are).
fn range_type(args: &[Expr], diags: &mut Diagnostics) -> Option<Type> {
    let first = &args[0];
    if !matches!(
        first.ty,
        Type::Number | Type::Angle | Type::Length | Type::Fraction
    ) {
        diags.push(mismatch(
            first,
            &Type::Angle,
            "`range` counts in numbers, angles or lengths, like `range(45deg, 360deg, 45deg)`",
        ));
        return None;
    }
    for arg in &args[1..] {
        if !arg.ty.compatible(&first.ty) {
            diags.push(mismatch(
                arg,
                &first.ty,
                "`range`'s three arguments have one unit",
            ));
            return None;
        }
    }
    Some(if args.iter().all(|a| a.ty == Type::Fraction) {
        Type::Fraction
    } else if first.ty.is_length_like() {
        Type::Length
    } else {
        first.ty.clone()
    })
}

/// With constant arguments, the range's problems show while checking; with
/// parameters, when the rule runs.
fn check_constant_range(
    args: &[Expr],
    elem: &Type,
    span: Span,
    diags: &mut Diagnostics,
) -> Option<()> {
    let constant = |e: &Expr| match &e.kind {
        ExprKind::Literal(
            ParamValue::Number(x)
            | ParamValue::Angle(x)
            | ParamValue::Length(x)
            | ParamValue::Fraction(x),
        ) => Some(*x),
        _ => None,
    };
    let step = constant(&args[2]);
    if step.is_some_and(|s| s.is_nan() || s <= 0.0) {
        diags.push(
            Diagnostic::error(
                codes::BAD_RANGE,
                args[2].span,
                "the step of `range` must be greater than zero",
            )
            .label("not a positive step")
            .help("count upwards with a positive step, like `range(45deg, 360deg, 45deg)`"),
        );
        return None;
    }
    // A length and a fraction only compare once the state's extent is known.
    let one_unit = args.iter().all(|a| a.ty == args[0].ty);
    let (Some(from), Some(to), Some(step), true) =
        (constant(&args[0]), constant(&args[1]), step, one_unit)
    else {
        return Some(());
    };
    match range_values(from, to, step) {
        Ok(_) => Some(()),
        Err(RangeError::Step) => None,
        Err(RangeError::TooLong(count)) => {
            diags.push(
                Diagnostic::error(
                    codes::BAD_RANGE,
                    span,
                    format!("this `range` has {count} elements; at most {MAX_RANGE} are allowed"),
                )
                .label(format!("too many {}", plural_of(elem)))
                .help("take a larger step or a shorter span"),
            );
            None
        }
    }
}

fn plural_of(t: &Type) -> &'static str {
    match t {
        Type::Angle => "angles",
        Type::Number => "numbers",
        _ => "lengths",
    }
}

fn plural(n: usize, word: &str) -> String {
    if n == 1 {
        format!("1 {word}")
    } else {
        format!("{n} {word}s")
    }
}

fn plural_was(n: usize) -> String {
    if n == 1 {
        "1 was".into()
    } else {
        format!("{n} were")
    }
}
