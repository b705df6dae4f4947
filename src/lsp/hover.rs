//! What an editor shows over a name: the item that defines it as written,
//! what it connects to, and the explanation of a diagnostic under the
//! cursor.

use super::analysis::Analysis;
use super::complete::Block;
use super::index::{Index, Kind, Symbol};
use crate::diagnostics::codes;
use crate::source::{FileId, Span};
use crate::syntax::ast::{self, Body, Item};

/// Markdown for byte `offset` of `file`, if there is anything to say.
pub fn hover(analysis: &Analysis, file: FileId, offset: usize) -> Option<(Span, String)> {
    let mut sections = Vec::new();
    let mut range = None;
    if let Some(o) = analysis.index.at(file, offset) {
        let symbol = &analysis.index.symbols[o.symbol];
        sections.push(describe(analysis, symbol, o.span));
        range = Some(o.span);
    }
    for d in analysis.loaded.sorted() {
        let s = d.primary.span;
        if s.file == file && s.start <= offset && offset <= s.end.max(s.start + 1) {
            if let Some((code, text)) = codes::lookup(d.code.0) {
                sections.push(format!("**{code}**: {}\n\n{}", d.message, text.trim()));
                range.get_or_insert(s);
            }
        }
    }
    if range.is_none() {
        let (span, doc) = material_word(analysis, file, offset)?;
        return Some((span, doc.to_string()));
    }
    Some((range?, sections.join("\n\n---\n\n")))
}

/// The words of a `material` block name no item whose definition a hover
/// could show, so they say what they set (docs/language.md#materials).
const MATERIAL_WORDS: &[(&str, &str)] = &[
    ("material", "**material** `{ colour #rrggbb roughness R texture \"PATH\" normal_map \"PATH\" }`: how the renderer draws the part; what is left out, it chooses (a colour per part type, a random roughness)"),
    ("colour", "**colour** `#rrggbb`: the part's sRGB base colour (`color` is the same word); with a `texture`, the texture is tinted by it"),
    ("roughness", "**roughness** `R`: 0 (mirror-like) to 1 (matte); the renderer varies it by at most 0.05 per image"),
    ("texture", "**texture** `\"PATH\"`: a PNG or JPEG image laid over the part as its colour, box-projected, one image per 25 cm; relative to this file"),
    ("normal_map", "**normal_map** `\"PATH\"`: a tangent-space normal map (PNG or JPEG, OpenGL convention) for surface relief, box-projected like a texture"),
];

fn material_word(analysis: &Analysis, file: FileId, offset: usize) -> Option<(Span, &'static str)> {
    let text = &analysis.source(file).text;
    let is_word = |c: char| c.is_ascii_alphanumeric() || c == '_';
    let start = text[..offset.min(text.len())]
        .rfind(|c| !is_word(c))
        .map_or(0, |i| i + 1);
    let end = text[start..]
        .find(|c| !is_word(c))
        .map_or(text.len(), |i| start + i);
    let word = match &text[start..end] {
        "color" => "colour",
        w => w,
    };
    let (_, doc) = MATERIAL_WORDS.iter().find(|(w, _)| *w == word)?;
    let block = super::complete::block_of(&text[..start]);
    let expected = if word == "material" {
        Block::Part
    } else {
        Block::Material
    };
    (block == expected).then(|| (Span::new(file, start, end), *doc))
}

fn describe(analysis: &Analysis, symbol: &Symbol, at: Span) -> String {
    let index = &analysis.index;
    let written = code_block(analysis.sources().text(symbol.item));
    let title = format!("{} `{}`", symbol.kind.as_str(), symbol.qualified());
    match symbol.kind {
        Kind::Mount => {
            let kind = kind_within(index, symbol.item);
            let fits = kind
                .as_deref()
                .map(|k| fits_line(index, k))
                .unwrap_or_default();
            format!("{title}\n\n{written}{fits}")
        }
        Kind::Connector => format!("{title}\n\n{}", fits_line(index, &symbol.name).trim_start()),
        Kind::Pack => {
            let rules: Vec<String> = index
                .of_kind(Kind::Rule, Some(&symbol.name))
                .map(|r| format!("`{}`", r.name))
                .collect();
            let path = &analysis.source(symbol.def.file).path;
            format!(
                "{title} — `{}`\n\nrules: {}",
                path.display(),
                if rules.is_empty() {
                    "none".into()
                } else {
                    rules.join(", ")
                }
            )
        }
        Kind::Rule | Kind::Param => {
            let set = settings_at(analysis, at);
            format!("{title}\n\n{written}{set}")
        }
        _ => format!("{title}\n\n{written}"),
    }
}

fn code_block(text: &str) -> String {
    format!("```asmc\n{}\n```\n", dedent(text))
}

/// The block's lines with the indentation of its first line's column
/// removed from the others, as the author sees them.
fn dedent(text: &str) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let common = lines
        .iter()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.len() - l.trim_start().len())
        .min()
        .unwrap_or(0);
    let closing = lines.last().map_or(0, |l| l.len() - l.trim_start().len());
    let cut = common.min(closing);
    lines
        .iter()
        .enumerate()
        .map(|(i, l)| {
            if i == 0 {
                l.to_string()
            } else {
                l.get(cut..).unwrap_or(l.trim_start()).to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The connector kind named inside a mount's line.
fn kind_within(index: &Index, item: Span) -> Option<String> {
    index
        .occurrences
        .iter()
        .find(|o| {
            o.span.file == item.file
                && item.start <= o.span.start
                && o.span.end <= item.end
                && index.symbols[o.symbol].kind == Kind::Connector
        })
        .map(|o| index.symbols[o.symbol].name.clone())
}

/// The connector kinds that fit `kind` (either way round) and the mounts
/// of those kinds.
fn fits_line(index: &Index, kind: &str) -> String {
    let mut partners = Vec::new();
    for ast in index.files.values() {
        let Body::Assembly(a) = &ast.body else {
            continue;
        };
        for item in &a.items {
            if let Item::Connector(c) = item {
                if c.from.node == kind {
                    partners.push(c.to.node.clone());
                } else if c.to.node == kind {
                    partners.push(c.from.node.clone());
                }
            }
        }
    }
    if partners.is_empty() {
        return format!("\nno `connector` line names `{kind}`: nothing fits it");
    }
    let mounts: Vec<String> = index
        .of_kind(Kind::Mount, None)
        .filter(|m| kind_within(index, m.item).is_some_and(|k| partners.contains(&k)))
        .map(|m| format!("`{}`", m.qualified()))
        .collect();
    let kinds: Vec<String> = partners.iter().map(|k| format!("`{k}`")).collect();
    format!(
        "\nfits {}{}",
        kinds.join(", "),
        if mounts.is_empty() {
            String::new()
        } else {
            format!(": {}", mounts.join(", "))
        }
    )
}

/// At a rule or parameter named in an assembly's `errors` block, the
/// values that `use` line sets.
fn settings_at(analysis: &Analysis, at: Span) -> String {
    let Some(ast) = analysis.index.files.get(&at.file) else {
        return String::new();
    };
    let Body::Assembly(a) = &ast.body else {
        return String::new();
    };
    for item in &a.items {
        let Item::Errors(e) = item else { continue };
        for u in &e.uses {
            if u.span.start <= at.start && at.end <= u.span.end {
                return with_values(analysis, u);
            }
        }
    }
    String::new()
}

fn with_values(analysis: &Analysis, u: &ast::RuleUse) -> String {
    if u.params.is_empty() {
        return "\nused here with its defaults".into();
    }
    let set: Vec<String> = u
        .params
        .iter()
        .map(|p| format!("`{}`", analysis.sources().text(p.span)))
        .collect();
    format!("\nused here with {}", set.join(", "))
}
