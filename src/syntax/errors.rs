//! Turning pest's furthest-failure report into a diagnostic a person can
//! read: what was expected, in words, pointing at the offending token.

use super::parser::Rule;
use crate::diagnostics::{codes, suggest, Diagnostic};
use crate::source::{FileId, Span};
use pest::error::{ErrorVariant, InputLocation};

pub fn syntax_diagnostic(error: &pest::error::Error<Rule>, file: FileId, text: &str) -> Diagnostic {
    let pos = match error.location {
        InputLocation::Pos(p) => p,
        InputLocation::Span((s, _)) => s,
    };
    let (expected, unexpected) = match &error.variant {
        ErrorVariant::ParsingError {
            positives,
            negatives,
        } => (positives.clone(), negatives.clone()),
        ErrorVariant::CustomError { .. } => (Vec::new(), Vec::new()),
    };
    let found = token_at(text, pos);
    let span = Span::new(file, pos, pos + found.len());
    let mut words: Vec<&str> = expected.iter().map(|r| rule_word(*r)).collect();
    words.sort();
    words.dedup();
    let found_text = if found.is_empty() {
        "the end of the file".to_string()
    } else {
        format!("`{}`", found.escape_debug())
    };
    let message = if words.is_empty() {
        let what: Vec<&str> = unexpected.iter().map(|r| rule_word(*r)).collect();
        format!("unexpected {}", what.join(" or "))
    } else {
        format!("expected {}, found {found_text}", join_or(&words))
    };
    let keywords: Vec<&str> = expected
        .iter()
        .filter_map(|r| rule_word(*r).strip_prefix('`')?.strip_suffix('`'))
        .collect();
    if let Some((message, help)) = positional_arguments(&words, text, pos, found) {
        return Diagnostic::error(codes::SYNTAX_ERROR, span, message)
            .label("a value without its name")
            .help(help);
    }
    let help = if found.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') && !found.is_empty()
    {
        suggest(found, keywords.iter().copied())
    } else if found.is_empty() {
        Some("the file ends early: is a closing `}` or `\"` missing?".to_string())
    } else {
        None
    };
    Diagnostic::error(codes::SYNTAX_ERROR, span, message)
        .label(if found.is_empty() {
            "the file ends here".to_string()
        } else {
            "unexpected here".to_string()
        })
        .maybe_help(help)
}

/// The argument names of the shapes whose arguments are named.
const NAMED_SHAPES: [(&str, &[&str]); 2] = [("cylinder", &["r", "h"]), ("sphere", &["r"])];

/// `cylinder(2, 30)`: a number where an argument's name belongs. Says that
/// the arguments are named and shows the call with the names, instead of
/// suggesting the name as a spelling of the number.
fn positional_arguments(
    words: &[&str],
    text: &str,
    pos: usize,
    found: &str,
) -> Option<(String, String)> {
    if !matches!(words, ["`r`"] | ["`h`"])
        || !found.starts_with(|c: char| c.is_ascii_digit() || c == '-' || c == '+' || c == '.')
    {
        return None;
    }
    let line_start = text[..pos].rfind('\n').map_or(0, |i| i + 1);
    let open = line_start + text[line_start..pos].rfind('(')?;
    let shape = text[..open]
        .trim_end()
        .rsplit(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .next()?;
    let (_, names) = NAMED_SHAPES.iter().find(|(s, _)| *s == shape)?;
    let message = format!("the arguments of `{shape}` are named");
    let inside = &text[open + 1..];
    let args: Vec<&str> = inside[..inside.find([')', '\n']).unwrap_or(inside.len())]
        .split(',')
        .map(str::trim)
        .collect();
    // The user's values under their names, where every value is there.
    let named: Vec<String> = if args.len() == names.len() && args.iter().all(|a| !a.is_empty()) {
        names
            .iter()
            .zip(&args)
            .map(|(n, a)| match a.split_once(':') {
                Some(_) => a.to_string(),
                None => format!("{n}: {a}"),
            })
            .collect()
    } else {
        names.iter().map(|n| format!("{n}: …")).collect()
    };
    let help = format!("write `{shape}({})`", named.join(", "));
    Some((message, help))
}

/// The word or symbol starting at `pos`: an identifier, a number, or one
/// character.
fn token_at(text: &str, pos: usize) -> &str {
    let rest = &text[pos.min(text.len())..];
    // A signed axis or number reads as one token: `+y`, `-12`.
    let sign = usize::from(
        rest.starts_with(['+', '-']) && rest[1..].starts_with(|c: char| c.is_ascii_alphanumeric()),
    );
    let word_len: usize = sign
        + rest[sign..]
            .char_indices()
            .take_while(|(_, c)| c.is_ascii_alphanumeric() || *c == '_' || *c == '.')
            .map(|(_, c)| c.len_utf8())
            .sum::<usize>();
    if word_len > 0 {
        return &rest[..word_len];
    }
    match rest.chars().next() {
        Some(c) => &rest[..c.len_utf8()],
        None => "",
    }
}

fn join_or(words: &[&str]) -> String {
    match words {
        [] => String::new(),
        [one] => one.to_string(),
        [init @ .., last] => format!("{} or {last}", init.join(", ")),
    }
}

/// What a grammar rule is called in a syntax error. One arm per rule of
/// the grammar, kept in one table (and so longer than a function should
/// be) so that a new grammar rule has one place to be named.
fn rule_word(r: Rule) -> &'static str {
    use Rule::*;
    match r {
        EOI => "the end of the file",
        ident => "a name",
        number | int => "a number",
        unit => "a unit",
        length_unit => "a length unit (`mm`, `cm` or `m`)",
        qty => "a quantity",
        string | string_body => "a string",
        axis => "an axis (`+x`, `-x`, `+y`, `-y`, `+z` or `-z`)",
        plane_ax => "a plane axis (`x`, `y` or `z`)",
        vec3 => "a vector `(x, y, z)`",
        inst => "a part name",
        mref => "a mount reference like `part.mount`",
        file => "a file",
        use_line | kw_use => "`use`",
        assembly | kw_assembly => "`assembly`",
        title | kw_title => "`title`",
        units | kw_units => "`units`",
        connector | kw_connector => "`connector`",
        symmetry | kw_symmetry => "`symmetry`",
        part | kw_part => "`part`",
        count => "an instance count `[N]`",
        shape | kw_shape => "`shape`",
        box_shape | kw_box => "`box`",
        cylinder_shape | kw_cylinder => "`cylinder`",
        sphere_shape | kw_sphere => "`sphere`",
        mesh | kw_mesh => "`mesh`",
        kw_node => "`node`",
        type_decl | kw_type => "`type`",
        material | kw_material => "`material`",
        m_colour | kw_colour => "`colour`",
        hex_colour => "a colour like `#8b5a2b`",
        m_roughness | kw_roughness => "`roughness`",
        m_texture | kw_texture => "`texture`",
        m_normal_map | kw_normal_map => "`normal_map`",
        mount | kw_mount | mating => "`mount`",
        partition | kw_partition => "`partition`",
        start | kw_start => "`start`",
        start_rot | kw_rotated => "`rotated`",
        step | kw_step => "`step`",
        after | kw_after => "`after`",
        turned | place_turned | kw_turned => "`turned`",
        occupies | kw_occupies => "`occupies`",
        label | kw_label => "`label`",
        errors | kw_errors => "`errors`",
        errors_use => "`use`",
        e_indistinguishable | kw_indistinguishable => "`indistinguishable`",
        e_collision | kw_collision => "`collision`",
        rule_use => "a rule like `std.omission`",
        param_set => "a parameter `name = value`",
        render | kw_render => "`render`",
        r_camera | kw_camera => "`camera`",
        camera_block => "camera intrinsics `{ fx … }`",
        cam_param | cam_key => "`fx`, `fy`, `cx` or `cy`",
        cam_size | kw_size => "`size`",
        r_image | kw_image => "`image`",
        r_samples | kw_samples => "`samples`",
        r_split | kw_split => "`split`",
        split_part => "a split like `70% train`",
        r_backgrounds | kw_backgrounds => "`backgrounds`",
        r_min_visible | kw_min_visible => "`min_visible`",
        r_seed | kw_seed => "`seed`",
        check | kw_check => "`check`",
        c_surface | kw_surface => "`surface`",
        c_sizes | kw_sizes => "`sizes`",
        c_interpenetration | kw_interpenetration => "`interpenetration`",
        kw_or => "`or`",
        kw_to => "`to`",
        rule | kw_rule => "`rule`",
        category | kw_category => "`category`",
        param | kw_param => "`param`",
        message | kw_message => "`message`",
        repair | kw_repair => "`repair`",
        allow_overlap | kw_allow => "`allow`",
        kw_overlap => "`overlap`",
        for_clause | kw_for => "`for`",
        kw_in => "`in`",
        kw_where => "`where`",
        place | kw_place => "`place`",
        place_flipped | kw_flipped => "`flipped`",
        omit | kw_omit => "`omit`",
        omit_count => "a number of steps",
        omit_until | kw_until => "`until`",
        swap | kw_swap => "`swap`",
        add | kw_add => "`add`",
        early | kw_early => "`early`",
        kw_std => "`std`",
        kw_fits => "`fits`",
        kw_plane => "`plane`",
        kw_r => "`r`",
        kw_h => "`h`",
        kw_at => "`at`",
        kw_facing => "`facing`",
        kw_roll => "`roll`",
        kw_about => "`about`",
        kw_on => "`on`",
        kw_with => "`with`",
        kw_x => "`x`",
        kw_per => "`per`",
        kw_state => "`state`",
        value | value_list => "a value",
        expr | call | list | path => "an expression",
        named_arg => "a named argument like `size: 20%`",
        op_not => "`not`",
        op_or => "`or`",
        op_and => "`and`",
        op_eq | op_ne | op_le | op_ge | op_lt | op_gt => "a comparison",
        _ => "more input",
    }
}
