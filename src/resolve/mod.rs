//! The resolve stage: AST → `Model`. Follows `use` imports, binds every
//! name, normalises units, opens meshes, and reports every semantic error
//! it finds in one run.

mod ancestry;
mod assembly;
mod calls;
mod confine;
mod connectors;
pub use confine::{project_dir, LoadOptions, PROJECT_MARKER};
mod exprs;
mod imports;
mod lints;
pub use imports::{builtin_source, MAX_SOURCE_BYTES, STD_RULES};
mod materials;
mod meshes;
mod parts;
mod render;
pub use render::MAX_SAMPLES;
mod rules;
mod steps;
mod thresholds;
mod types;
mod units;
mod unused_params;

use crate::diagnostics::{codes, Diagnostic, Diagnostics};
use crate::model::{Model, RuleDef};
use crate::source::{Sources, Span};
use crate::syntax::ast::Body;
use std::path::Path;

/// What a checked file turned out to be.
#[derive(Debug)]
pub enum Checked {
    Assembly(Box<Model>),
    /// A rule pack on its own, with its rules' defaults.
    Pack {
        name: String,
        rules: Vec<RuleDef>,
    },
}

/// Reads, parses and resolves the file at `path` and everything it
/// imports, with paths confined to the project directory. I/O failure on
/// the file itself is the only `Err`; everything else is a diagnostic.
/// `None` when errors prevent a model.
pub fn load(
    path: &Path,
    sources: &mut Sources,
    diags: &mut Diagnostics,
) -> std::io::Result<Option<Checked>> {
    load_with(path, &LoadOptions::default(), sources, diags)
}

/// As `load`, with `options`.
pub fn load_with(
    path: &Path,
    options: &LoadOptions,
    sources: &mut Sources,
    diags: &mut Diagnostics,
) -> std::io::Result<Option<Checked>> {
    let errors_before = diags.count(crate::diagnostics::Severity::Error);
    let id = imports::read_source(sources, path, path.display().to_string(), diags)?;
    if diags.count(crate::diagnostics::Severity::Error) > errors_before {
        return Ok(None);
    }
    Ok(resolve_file(id, path, options, sources, diags))
}

/// As `load`, for bytes already in memory (what a fuzzer feeds): text
/// that is not UTF-8 is a diagnostic, as it is from a file. `path` places
/// the file for relative imports and meshes.
pub fn load_bytes(
    path: &Path,
    bytes: Vec<u8>,
    options: &LoadOptions,
    sources: &mut Sources,
    diags: &mut Diagnostics,
) -> Option<Checked> {
    let errors_before = diags.count(crate::diagnostics::Severity::Error);
    let id = imports::add_source(sources, path, path.display().to_string(), bytes, diags);
    if diags.count(crate::diagnostics::Severity::Error) > errors_before {
        return None;
    }
    resolve_file(id, path, options, sources, diags)
}

/// As `load`, for text already in memory; `path` places it for relative
/// imports and meshes.
pub fn load_text(
    path: &Path,
    text: String,
    sources: &mut Sources,
    diags: &mut Diagnostics,
) -> Option<Checked> {
    let id = sources.add(path.display().to_string(), path, text);
    resolve_file(id, path, &LoadOptions::default(), sources, diags)
}

/// `None` when the file, or anything it imports, has an error.
fn resolve_file(
    id: crate::source::FileId,
    path: &Path,
    options: &LoadOptions,
    sources: &mut Sources,
    diags: &mut Diagnostics,
) -> Option<Checked> {
    let errors_before = diags.count(crate::diagnostics::Severity::Error);
    let reach = confine::Reach::for_root(path, options);
    let checked = resolve_parsed(id, path, &reach, sources, diags)?;
    (diags.count(crate::diagnostics::Severity::Error) == errors_before).then_some(checked)
}

fn resolve_parsed(
    id: crate::source::FileId,
    path: &Path,
    reach: &confine::Reach,
    sources: &mut Sources,
    diags: &mut Diagnostics,
) -> Option<Checked> {
    let file = imports::parse(sources, id, diags)?;
    let is_pack = path.extension().is_some_and(|e| e == "rules");
    match (&file.body, is_pack) {
        (Body::Assembly(a), false) => {
            assembly::resolve_assembly(&file, a, path, reach, sources, diags)
                .map(|m| Checked::Assembly(Box::new(m)))
        }
        (Body::Rules(rules), true) => {
            let name = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let pack = imports::Pack {
                name: name.clone(),
                file: id,
                rules: rules.clone(),
                used_at: file.span,
            };
            let mut importer = imports::Importer::new(sources, diags, reach, path);
            importer.import_all(&file.uses, path);
            let resolved = rules::resolve_pack(&pack, sources, diags);
            Some(Checked::Pack {
                name,
                rules: resolved.rules,
            })
        }
        (Body::Assembly(a), true) => {
            diags.push(
                Diagnostic::error(
                    codes::WRONG_FILE_KIND,
                    a.name.span,
                    "a `.rules` file holds rules, not an assembly",
                )
                .label("assembly in a rule pack")
                .help("rename the file to `.asm`"),
            );
            None
        }
        (Body::Rules(rules), false) => {
            let span = rules
                .first()
                .map(|r| r.name.span)
                .unwrap_or(Span::new(id, 0, 0));
            let what = if rules.is_empty() {
                "nothing"
            } else {
                "rules but no assembly"
            };
            diags.push(
                Diagnostic::error(
                    codes::WRONG_FILE_KIND,
                    span,
                    format!("this `.asm` file holds {what}"),
                )
                .label("expected `assembly NAME { … }`")
                .help("an `.asm` file holds one assembly; put rules in a `.rules` file"),
            );
            None
        }
    }
}
