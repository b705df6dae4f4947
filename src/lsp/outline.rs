//! The outline of a file (document symbols) and the names coloured by
//! what they stand for (semantic tokens).

use super::analysis::Analysis;
use super::index::Kind;
use super::position::Lines;
use crate::source::FileId;
use lsp_types::{
    DocumentSymbol, SemanticToken, SemanticTokenModifier, SemanticTokenType, SymbolKind,
};

/// The semantic token types, in the order their indices are sent.
pub const TOKEN_TYPES: &[SemanticTokenType] = &[
    SemanticTokenType::NAMESPACE,
    SemanticTokenType::CLASS,
    SemanticTokenType::PROPERTY,
    SemanticTokenType::ENUM_MEMBER,
    SemanticTokenType::EVENT,
    SemanticTokenType::FUNCTION,
    SemanticTokenType::PARAMETER,
    SemanticTokenType::VARIABLE,
    SemanticTokenType::TYPE,
];
pub const TOKEN_MODIFIERS: &[SemanticTokenModifier] = &[SemanticTokenModifier::DECLARATION];

fn token_type(kind: Kind) -> u32 {
    match kind {
        Kind::Pack => 0,
        Kind::Part | Kind::Assembly => 1,
        Kind::Mount => 2,
        Kind::Connector => 3,
        Kind::Step => 4,
        Kind::Rule => 5,
        Kind::Param => 6,
        Kind::Variable => 7,
        Kind::Partition => 8,
    }
}

fn symbol_kind(kind: Kind) -> SymbolKind {
    match kind {
        Kind::Assembly => SymbolKind::MODULE,
        Kind::Part => SymbolKind::CLASS,
        Kind::Mount => SymbolKind::FIELD,
        Kind::Connector => SymbolKind::ENUM_MEMBER,
        Kind::Partition => SymbolKind::STRUCT,
        Kind::Step => SymbolKind::EVENT,
        Kind::Pack => SymbolKind::PACKAGE,
        Kind::Rule => SymbolKind::FUNCTION,
        Kind::Param => SymbolKind::PROPERTY,
        Kind::Variable => SymbolKind::VARIABLE,
    }
}

/// Every definition in `file`, nested as the items are: an assembly
/// holds its parts, steps, ...; a part its mounts; a rule its parameters.
pub fn document_symbols(analysis: &Analysis, file: FileId, lines: &Lines) -> Vec<DocumentSymbol> {
    let index = &analysis.index;
    let mut defs: Vec<&super::index::Symbol> = index
        .symbols
        .iter()
        .filter(|s| s.def.file == file && s.kind != Kind::Pack)
        .collect();
    defs.sort_by_key(|s| (s.item.start, std::cmp::Reverse(s.item.end)));
    // Each symbol goes into the innermost earlier one whose item holds it.
    let mut roots: Vec<DocumentSymbol> = Vec::new();
    let mut stack: Vec<(usize, DocumentSymbol)> = Vec::new();
    for s in defs {
        while let Some((end, _)) = stack.last() {
            if s.item.start < *end {
                break;
            }
            close(&mut stack, &mut roots);
        }
        #[allow(deprecated)] // `deprecated` is a required field of the type
        let symbol = DocumentSymbol {
            name: s.name.clone(),
            detail: Some(s.kind.as_str().to_string()),
            kind: symbol_kind(s.kind),
            tags: None,
            deprecated: None,
            range: lines.range(s.item.start, s.item.end),
            selection_range: lines.range(s.def.start, s.def.end),
            children: None,
        };
        stack.push((s.item.end, symbol));
    }
    while !stack.is_empty() {
        close(&mut stack, &mut roots);
    }
    roots
}

fn close(stack: &mut Vec<(usize, DocumentSymbol)>, roots: &mut Vec<DocumentSymbol>) {
    let (_, done) = stack.pop().expect("close is called on a non-empty stack");
    match stack.last_mut() {
        Some((_, parent)) => parent.children.get_or_insert_with(Vec::new).push(done),
        None => roots.push(done),
    }
}

/// Every name of `file` with its kind, as the protocol's relative tokens.
pub fn semantic_tokens(analysis: &Analysis, file: FileId, lines: &Lines) -> Vec<SemanticToken> {
    let mut out = Vec::new();
    let (mut line, mut column) = (0, 0);
    for o in analysis
        .index
        .occurrences
        .iter()
        .filter(|o| o.span.file == file)
    {
        if o.span.is_empty() {
            continue;
        }
        let start = lines.position(o.span.start);
        let end = lines.position(o.span.end);
        if end.line != start.line {
            continue;
        }
        let delta_line = start.line - line;
        let delta_start = if delta_line == 0 {
            start.character - column
        } else {
            start.character
        };
        out.push(SemanticToken {
            delta_line,
            delta_start,
            length: end.character - start.character,
            token_type: token_type(analysis.index.symbols[o.symbol].kind),
            token_modifiers_bitset: u32::from(o.is_def),
        });
        (line, column) = (start.line, start.character);
    }
    out
}
