//! Completion from the text before the cursor: what may stand there, by
//! the grammar's places, filled with the names the index knows. The text
//! being typed rarely parses, so the place is read from the line and the
//! enclosing block, and the names come from the last index of the file
//! that parsed.

use super::index::{Index, Kind};
use crate::syntax::ast::Unit;
use crate::syntax::walk_code;
use lsp_types::{CompletionItem, CompletionItemKind};

/// The items of each block, as the grammar admits them.
const TOP: &[&str] = &["use", "assembly", "rule"];
const ASSEMBLY: &[&str] = &[
    "title",
    "units",
    "connector",
    "symmetry",
    "part",
    "partition",
    "start",
    "step",
    "errors",
    "render",
    "check",
];
const PART: &[&str] = &["shape", "mesh", "type", "material", "mount"];
pub(super) const MATERIAL: &[&str] = &["colour", "roughness", "texture", "normal_map"];
const STEP: &[&str] = &["mount", "label"];
const ERRORS: &[&str] = &["use", "depth", "indistinguishable", "collision"];
const RENDER: &[&str] = &[
    "camera",
    "image",
    "samples",
    "split",
    "backgrounds",
    "min_visible",
    "seed",
];
const CHECK: &[&str] = &["surface", "sizes", "interpenetration"];
const RULE: &[&str] = &[
    "category",
    "param",
    "message",
    "repair",
    "allow overlap",
    "for",
    "place",
    "swap",
    "add",
    "omit",
    "early",
];
const SHAPES: &[(&str, &str)] = &[
    ("box", "box(, , )"),
    ("cylinder", "cylinder(r: , h: )"),
    ("sphere", "sphere(r: )"),
];
const UNITS: &[Unit] = &[
    Unit::Mm,
    Unit::Cm,
    Unit::M,
    Unit::Deg,
    Unit::Rad,
    Unit::Percent,
    Unit::Px,
];
const AXES: &[&str] = &["+x", "-x", "+y", "-y", "+z", "-z"];

pub fn complete(index: &Index, text: &str, offset: usize) -> Vec<CompletionItem> {
    let before = &text[..offset.min(text.len())];
    let line = &before[before.rfind('\n').map_or(0, |i| i + 1)..];
    let word_len = line
        .chars()
        .rev()
        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
        .count();
    let lead = &line[..line.len() - word_len];
    let words: Vec<&str> = lead.split_whitespace().collect();
    let last = words.last().copied().unwrap_or("");

    if let Some(chain) = lead.strip_suffix('.') {
        return after_dot(index, chain);
    }
    if lead.trim_end().ends_with(|c: char| c.is_ascii_digit()) {
        return UNITS
            .iter()
            .map(|u| item(u.as_str(), CompletionItemKind::UNIT, "unit"))
            .collect();
    }
    if let Some(scope) = rule_being_set(&words) {
        return names(
            index,
            Kind::Param,
            Some(&scope),
            CompletionItemKind::PROPERTY,
        );
    }
    match last {
        "shape" => {
            return SHAPES
                .iter()
                .map(|(label, insert)| CompletionItem {
                    insert_text: Some(insert.to_string()),
                    ..item(label, CompletionItemKind::SNIPPET, "shape")
                })
                .collect()
        }
        "facing" | "about" => {
            return AXES
                .iter()
                .map(|a| item(a, CompletionItemKind::ENUM_MEMBER, "axis"))
                .collect()
        }
        "start" | "on" | "occupies" => return instances(index),
        _ => {}
    }
    // `mesh "car.glb" ` may go on with the node to take from the scene.
    if words.len() == 2 && words[0] == "mesh" && is_gltf_string(last) {
        return vec![item("node", CompletionItemKind::KEYWORD, "glTF node")];
    }
    if words.first() == Some(&"step") && words.contains(&"after") {
        return names(index, Kind::Step, None, CompletionItemKind::EVENT);
    }
    if words.first() == Some(&"connector")
        || (words.first() == Some(&"mount") && last.ends_with(':'))
    {
        return names(
            index,
            Kind::Connector,
            None,
            CompletionItemKind::ENUM_MEMBER,
        );
    }
    match block_of(before) {
        Block::Step if words.first() == Some(&"mount") => instances(index),
        Block::Errors if words.first() == Some(&"use") => {
            names(index, Kind::Pack, None, CompletionItemKind::MODULE)
        }
        // A material's fields share a line: after a field's value comes the next field.
        Block::Material if !MATERIAL.contains(&last) && last != "color" => {
            keywords(Block::Material)
        }
        block if words.is_empty() => keywords(block),
        _ => Vec::new(),
    }
}

/// `"….gltf"` or `"….glb"`, closed, any case.
fn is_gltf_string(word: &str) -> bool {
    let path = word.strip_suffix('"').unwrap_or("");
    path.starts_with('"') && crate::geometry::load::is_gltf(std::path::Path::new(&path[1..]))
}

/// `part.`, `part[1].`, `partition.member.` or `pack.`.
fn after_dot(index: &Index, chain: &str) -> Vec<CompletionItem> {
    let start = chain
        .rfind(|c: char| !(c.is_ascii_alphanumeric() || "_.[]".contains(c)))
        .map_or(0, |i| i + 1);
    let segments: Vec<&str> = chain[start..]
        .split('.')
        .map(|s| s.split('[').next().unwrap_or(s))
        .collect();
    match segments.as_slice() {
        [one] if index.find(Kind::Part, "", one).is_some() => {
            names(index, Kind::Mount, Some(one), CompletionItemKind::FIELD)
        }
        [one] if index.find(Kind::Partition, "", one).is_some() => {
            names(index, Kind::Part, None, CompletionItemKind::CLASS)
        }
        [one] if index.find(Kind::Pack, "", one).is_some() => {
            names(index, Kind::Rule, Some(one), CompletionItemKind::FUNCTION)
        }
        [partition, member] if index.find(Kind::Partition, "", partition).is_some() => {
            names(index, Kind::Mount, Some(member), CompletionItemKind::FIELD)
        }
        _ => Vec::new(),
    }
}

/// `use pack.rule with a = 1, ` → `pack.rule`, whose parameters may follow.
fn rule_being_set(words: &[&str]) -> Option<String> {
    let with = words.iter().rposition(|w| *w == "with")?;
    let rule = words.get(with.checked_sub(1)?)?;
    let tail = &words[with + 1..];
    // Right after `with`, or after a complete `name = value,`.
    let open = tail.is_empty() || tail.last().is_some_and(|w| w.ends_with(','));
    open.then(|| rule.trim_end_matches(',').to_string())
}

fn instances(index: &Index) -> Vec<CompletionItem> {
    let mut out = names(index, Kind::Part, None, CompletionItemKind::CLASS);
    out.extend(names(
        index,
        Kind::Partition,
        None,
        CompletionItemKind::MODULE,
    ));
    out
}

fn names(
    index: &Index,
    kind: Kind,
    scope: Option<&str>,
    as_kind: CompletionItemKind,
) -> Vec<CompletionItem> {
    let mut seen = std::collections::BTreeSet::new();
    index
        .of_kind(kind, scope)
        .filter(|s| seen.insert(s.name.clone()))
        .map(|s| item(&s.name, as_kind, kind.as_str()))
        .collect()
}

fn item(label: &str, kind: CompletionItemKind, detail: &str) -> CompletionItem {
    CompletionItem {
        label: label.to_string(),
        kind: Some(kind),
        detail: Some(detail.to_string()),
        ..Default::default()
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Block {
    Top,
    Assembly,
    Part,
    Material,
    Step,
    Errors,
    Render,
    Check,
    Rule,
    Other,
}

fn keywords(block: Block) -> Vec<CompletionItem> {
    let words = match block {
        Block::Top => TOP,
        Block::Assembly => ASSEMBLY,
        Block::Part => PART,
        Block::Material => MATERIAL,
        Block::Step => STEP,
        Block::Errors => ERRORS,
        Block::Render => RENDER,
        Block::Check => CHECK,
        Block::Rule => RULE,
        Block::Other => &[],
    };
    words
        .iter()
        .map(|w| item(w, CompletionItemKind::KEYWORD, "keyword"))
        .collect()
}

/// The block the end of `text` is in, by its unclosed braces (strings
/// and comments skipped) and the keyword that opened the innermost one.
pub(super) fn block_of(text: &str) -> Block {
    let mut open: Vec<usize> = Vec::new();
    walk_code(text, |i, b| {
        match b {
            b'{' => open.push(i),
            b'}' => {
                open.pop();
            }
            _ => {}
        }
        true
    });
    let Some(&brace) = open.last() else {
        return Block::Top;
    };
    let header = &text[text[..brace].rfind(['\n', '{', '}']).map_or(0, |i| i + 1)..brace];
    match header.split_whitespace().next().unwrap_or("") {
        "assembly" => Block::Assembly,
        "part" => Block::Part,
        "material" => Block::Material,
        "step" => Block::Step,
        "errors" => Block::Errors,
        "render" => Block::Render,
        "check" => Block::Check,
        "rule" => Block::Rule,
        _ => Block::Other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_block_is_read_past_strings_and_comments() {
        let text = "assembly a {\n  part p {\n    mesh \"{x\" // }\n";
        assert_eq!(block_of(text), Block::Part);
        assert_eq!(block_of("assembly a {\n  part p { }\n"), Block::Assembly);
        assert_eq!(block_of("rule r {\n /* } */ "), Block::Rule);
        assert_eq!(block_of(""), Block::Top);
        assert_eq!(
            block_of("part p {\n  material { colour #aabbcc "),
            Block::Material
        );
    }

    /// What completion offers at the end of `text`, in a file of no names.
    fn labels(text: &str) -> Vec<String> {
        complete(&Index::default(), text, text.len())
            .into_iter()
            .map(|c| c.label)
            .collect()
    }

    #[test]
    fn threshold_settings_are_offered_in_their_blocks() {
        assert_eq!(labels("assembly a {\n  check {\n    "), CHECK);
        assert_eq!(labels("assembly a {\n  errors {\n    "), ERRORS);
        assert!(labels("assembly a {\n  ").contains(&"check".to_string()));
    }

    #[test]
    fn a_gltf_mesh_offers_node() {
        let part = "assembly a {\n  part p {\n    mesh ";
        assert_eq!(labels(&format!("{part}\"car.GLB\" ")), ["node"]);
        assert_eq!(labels(&format!("{part}\"m/car.gltf\" no")), ["node"]);
        assert!(labels(&format!("{part}\"car.stl\" ")).is_empty());
    }

    #[test]
    fn a_material_offers_its_fields_after_a_value() {
        let text = "assembly a {\n  part p {\n    material { colour #aabbcc ";
        assert_eq!(labels(text), MATERIAL);
        assert_eq!(labels(&format!("{text}rough")), MATERIAL);
        assert!(labels(&format!("{text}roughness ")).is_empty());
        assert!(labels("assembly a {\n  part p {\n    ").contains(&"material".to_string()));
    }

    #[test]
    fn an_errors_block_offers_its_settings_beside_use() {
        let text = "assembly a {\n  errors {\n    ";
        let all = ["use", "depth", "indistinguishable", "collision"];
        assert_eq!(labels(text), all);
        assert_eq!(labels(&format!("{text}depth 2\n    ")), all);
    }
}
