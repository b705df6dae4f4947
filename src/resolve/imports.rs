//! Reading source files and following `use` lines to rule packs.

use super::confine::Reach;
use crate::diagnostics::{codes, Diagnostic, Diagnostics};
use crate::input::ReadError;
use crate::source::{identity, FileId, Sources, Span};
use crate::syntax::ast::{self, Body, UseTarget};
use crate::syntax::parse_file;
use std::path::{Path, PathBuf};

/// The standard pack, compiled in so that `use std` works wherever the
/// binary is.
pub const STD_RULES: &str = include_str!("../../rules/std.rules");
const STD_NAME: &str = "<std>/std.rules";

/// The text of a pack compiled into asmc, for the source path it was
/// loaded under (`use std` reads no file).
pub fn builtin_source(path: &Path) -> Option<&'static str> {
    (path == Path::new(STD_NAME)).then_some(STD_RULES)
}

/// A parsed rule pack, named after its file stem (`std` for the shipped
/// one).
#[derive(Debug, Clone)]
pub struct Pack {
    pub name: String,
    pub file: FileId,
    pub rules: Vec<ast::Rule>,
    /// The `use` line that first imported it.
    pub used_at: Span,
}

/// Source files larger than this are refused rather than read.
pub const MAX_SOURCE_BYTES: u64 = 64 << 20;

/// Reads a file into `sources` (the overlay's text where it has one).
/// Text that is not UTF-8 is kept (lossily) so the diagnostic can point at
/// the first bad byte.
pub fn read_source(
    sources: &mut Sources,
    path: &Path,
    name: String,
    diags: &mut Diagnostics,
) -> std::io::Result<FileId> {
    if let Some(text) = sources.overlaid(path) {
        let bytes = text.as_bytes().to_vec();
        return Ok(add_source(sources, path, name, bytes, diags));
    }
    let bytes = crate::input::read_capped(path, MAX_SOURCE_BYTES).map_err(|e| match e {
        ReadError::TooLarge { .. } => std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!(
                "larger than {} MiB; no source file is this big",
                MAX_SOURCE_BYTES >> 20
            ),
        ),
        ReadError::Io(e) => e,
    })?;
    Ok(add_source(sources, path, name, bytes, diags))
}

pub(super) fn add_source(
    sources: &mut Sources,
    path: &Path,
    name: String,
    bytes: Vec<u8>,
    diags: &mut Diagnostics,
) -> FileId {
    match String::from_utf8(bytes) {
        Ok(text) => sources.add(name, path, text),
        Err(e) => {
            let bad = e.utf8_error().valid_up_to();
            let text = String::from_utf8_lossy(e.as_bytes()).into_owned();
            let id = sources.add(name, path, text);
            diags.push(
                Diagnostic::error(
                    codes::NOT_UTF8,
                    Span::new(id, bad, bad + '\u{FFFD}'.len_utf8()),
                    "this file is not UTF-8 text",
                )
                .label("invalid byte here")
                .help("save the file as UTF-8; binary files cannot be checked"),
            );
            id
        }
    }
}

/// Parses a file already in `sources`; a syntax error becomes a diagnostic.
pub fn parse(sources: &Sources, id: FileId, diags: &mut Diagnostics) -> Option<ast::File> {
    match parse_file(id, &sources.get(id).text) {
        Ok((file, value_errors)) => {
            diags.extend(value_errors);
            Some(file)
        }
        Err(d) => {
            diags.push(d);
            None
        }
    }
}

/// Follows `use` lines depth-first. Packs come out in import order, each
/// once; a cycle or a missing file is a diagnostic at the `use` line.
pub struct Importer<'a> {
    pub sources: &'a mut Sources,
    pub diags: &'a mut Diagnostics,
    pub packs: Vec<Pack>,
    reach: &'a Reach,
    /// The files being imported, outermost first: identity, and the name
    /// shown to users.
    stack: Vec<(PathBuf, String)>,
}

impl<'a> Importer<'a> {
    pub fn new(
        sources: &'a mut Sources,
        diags: &'a mut Diagnostics,
        reach: &'a Reach,
        root: &Path,
    ) -> Self {
        Importer {
            sources,
            diags,
            packs: Vec::new(),
            reach,
            stack: vec![(identity(root), root.display().to_string())],
        }
    }

    pub fn import_all(&mut self, uses: &[ast::Use], from: &Path) {
        for u in uses {
            self.import(u, from);
        }
    }

    /// The source of the pack `u` imports: the compiled-in standard pack,
    /// or the file at `path`; `None` (reported) when it cannot be read.
    fn pack_source(&mut self, u: &ast::Use, path: &Path, display: &str) -> Option<FileId> {
        if matches!(u.target.node, UseTarget::Std) {
            Some(match self.sources.find(path) {
                Some(id) => id,
                None => add_source(
                    self.sources,
                    path,
                    display.to_string(),
                    STD_RULES.as_bytes().to_vec(),
                    self.diags,
                ),
            })
        } else {
            match read_source(self.sources, path, display.to_string(), self.diags) {
                Ok(id) => Some(id),
                Err(e) => {
                    let why = match e.kind() {
                        std::io::ErrorKind::NotFound => "no such file".to_string(),
                        _ => e.to_string(),
                    };
                    self.diags.push(
                        Diagnostic::error(codes::USE_MISSING, u.target.span, format!("cannot read rule pack `{display}`: {why}"))
                            .label("imported here")
                            .help("paths in `use` are relative to the importing file; `use std` imports the standard pack"),
                    );
                    None
                }
            }
        }
    }

    fn import(&mut self, u: &ast::Use, from: &Path) {
        let (path, display) = match &u.target.node {
            UseTarget::Std => (PathBuf::from(STD_NAME), STD_NAME.to_string()),
            UseTarget::Path(p) => {
                let dir = from.parent().unwrap_or(Path::new(""));
                match self.reach.resolve(dir, p) {
                    Ok(joined) => (joined.clone(), joined.display().to_string()),
                    Err(why) => {
                        self.diags
                            .push(why.diagnostic("rule pack", p, u.target.span));
                        return;
                    }
                }
            }
        };
        let key = identity(&path);
        if let Some(pos) = self.stack.iter().position(|(p, _)| *p == key) {
            let chain: Vec<&str> = self.stack[pos..]
                .iter()
                .map(|(_, name)| name.as_str())
                .chain(std::iter::once(display.as_str()))
                .collect();
            self.diags.push(
                Diagnostic::error(
                    codes::USE_CYCLE,
                    u.target.span,
                    "rule packs import each other in a cycle",
                )
                .label("this import closes the cycle")
                .help(format!(
                    "the chain is {}; remove one of these `use` lines",
                    chain.join(" -> ")
                )),
            );
            return;
        }
        if self
            .packs
            .iter()
            .any(|p| identity(&self.sources.get(p.file).path) == key)
        {
            return;
        }
        let Some(id) = self.pack_source(u, &path, &display) else {
            return;
        };
        let Some(file) = parse(self.sources, id, self.diags) else {
            return;
        };
        let rules = match file.body {
            Body::Rules(rules) => rules,
            Body::Assembly(a) => {
                self.diags.push(
                    Diagnostic::error(
                        codes::WRONG_FILE_KIND,
                        u.target.span,
                        "`use` imports rule packs, but this file holds an assembly",
                    )
                    .label("not a rule pack")
                    .with_secondary(a.name.span, "the assembly is here")
                    .help("move the rules into a `.rules` file and import that"),
                );
                return;
            }
        };
        self.stack.push((key, display));
        self.import_all(&file.uses, &path);
        self.stack.pop();
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        self.packs.push(Pack {
            name,
            file: id,
            rules,
            used_at: u.target.span,
        });
    }
}
