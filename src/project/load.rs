//! Loading: a file and everything it imports, read, parsed and resolved
//! into one set of sources and diagnostics.

use crate::diagnostics::{Diagnostic, Diagnostics};
use crate::model::{Geometry, Model};
use crate::resolve::{self, Checked, LoadOptions};
use crate::source::{identity, Sources};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// What loading found: the sources read (for rendering diagnostics), the
/// diagnostics, and the checked file unless errors prevented it.
pub struct Loaded {
    pub sources: Sources,
    pub diagnostics: Diagnostics,
    pub checked: Option<Checked>,
    /// The file given to load.
    pub path: PathBuf,
}

/// An assembly ready to build, with every file it was made from (sources,
/// packs, meshes) for the build's manifest.
#[derive(Debug)]
pub struct Assembly {
    pub model: Model,
    pub inputs: Vec<PathBuf>,
}

/// Why a loaded file gives no assembly to build.
#[derive(Debug, thiserror::Error)]
pub enum NotAnAssembly {
    #[error("`{}` is a rule pack; give an .asm file with an assembly", .0.display())]
    Pack(PathBuf),
    #[error("`{}` has errors; nothing was built", .0.display())]
    Errors(PathBuf),
}

/// Reads, parses and resolves `path` and what it imports. An I/O failure
/// on the file itself is the only `Err`; everything else is a diagnostic.
pub fn load(path: &Path, options: &LoadOptions) -> std::io::Result<Loaded> {
    load_overlaid(path, options, BTreeMap::new())
}

/// As [`load`], reading `overlay`'s text in place of those files (by
/// canonical path), the root file's included: what an editor has open
/// and unsaved.
pub fn load_overlaid(
    path: &Path,
    options: &LoadOptions,
    overlay: BTreeMap<PathBuf, String>,
) -> std::io::Result<Loaded> {
    let mut sources = Sources::with_overlay(overlay);
    let mut diagnostics = Diagnostics::default();
    let checked = resolve::load_with(path, options, &mut sources, &mut diagnostics)?;
    Ok(Loaded {
        sources,
        diagnostics,
        checked,
        path: path.to_path_buf(),
    })
}

/// As [`load`] for several files checked together (their diagnostics in
/// one list); the `Err` names the file that could not be read.
pub fn load_files(
    paths: &[PathBuf],
    options: &LoadOptions,
) -> Result<Loaded, (PathBuf, std::io::Error)> {
    let mut sources = Sources::new();
    let mut diagnostics = Diagnostics::default();
    let mut checked = None;
    for path in paths {
        checked = resolve::load_with(path, options, &mut sources, &mut diagnostics)
            .map_err(|e| (path.clone(), e))?;
    }
    diagnostics.items = without_repeats(&sources, diagnostics.items);
    Ok(Loaded {
        sources,
        diagnostics,
        checked,
        path: paths.last().cloned().unwrap_or_default(),
    })
}

/// A file checked by itself and imported by another one checked with it
/// (`asmc check shelf.rules tests/a.asm`) is read twice, under two names
/// (`shelf.rules`, `tests/../shelf.rules`): its diagnostics are kept once,
/// under the plainer name.
fn without_repeats(sources: &Sources, items: Vec<Diagnostic>) -> Vec<Diagnostic> {
    let key = |d: &Diagnostic| {
        let file = sources.get(d.primary.span.file);
        (
            identity(&file.path),
            d.primary.span.start,
            d.primary.span.end,
            d.code,
            d.message.clone(),
        )
    };
    let plainness = |d: &Diagnostic| {
        let name = &sources.get(d.primary.span.file).name;
        (name.contains(".."), name.len())
    };
    let mut best: BTreeMap<_, usize> = BTreeMap::new();
    for (i, d) in items.iter().enumerate() {
        best.entry(key(d))
            .and_modify(|kept| {
                if plainness(d) < plainness(&items[*kept]) {
                    *kept = i;
                }
            })
            .or_insert(i);
    }
    let keep: BTreeSet<usize> = best.into_values().collect();
    items
        .into_iter()
        .enumerate()
        .filter(|(i, _)| keep.contains(i))
        .map(|(_, d)| d)
        .collect()
}

/// As [`load`], for text already in memory; `path` places it for relative
/// imports and meshes.
pub fn load_text(path: &Path, text: String) -> Loaded {
    loaded(path, |sources, diagnostics| {
        resolve::load_text(path, text, sources, diagnostics)
    })
}

/// As [`load`], for bytes already in memory (what a fuzzer feeds): text
/// that is not UTF-8 is a diagnostic, as it is from a file.
pub fn load_bytes(path: &Path, bytes: Vec<u8>, options: &LoadOptions) -> Loaded {
    loaded(path, |sources, diagnostics| {
        resolve::load_bytes(path, bytes, options, sources, diagnostics)
    })
}

/// What `resolve` made of one file in memory, with fresh sources.
fn loaded(
    path: &Path,
    resolve: impl FnOnce(&mut Sources, &mut Diagnostics) -> Option<Checked>,
) -> Loaded {
    let mut sources = Sources::new();
    let mut diagnostics = Diagnostics::default();
    let checked = resolve(&mut sources, &mut diagnostics);
    Loaded {
        sources,
        diagnostics,
        checked,
        path: path.to_path_buf(),
    }
}

impl Loaded {
    /// The diagnostics in the order they are shown, duplicates removed.
    pub fn sorted(&self) -> Vec<Diagnostic> {
        self.diagnostics.sorted(&self.sources)
    }

    /// The diagnostics as plain text, as `asmc check` shows them.
    pub fn render_plain(&self) -> String {
        crate::diagnostics::human_report(&self.sorted(), &self.sources, false)
    }

    /// The assembly to build, or why there is none.
    pub fn into_assembly(self) -> Result<Assembly, NotAnAssembly> {
        match self.checked {
            Some(Checked::Assembly(model)) => {
                let mut inputs: Vec<PathBuf> =
                    self.sources.files().map(|f| f.path.clone()).collect();
                for p in &model.parts {
                    if let Geometry::Mesh { path, buffers, .. } = &p.geometry {
                        inputs.push(path.clone());
                        inputs.extend(buffers.iter().cloned());
                    }
                    inputs.extend(p.material.texture.iter().cloned());
                    inputs.extend(p.material.normal_map.iter().cloned());
                }
                Ok(Assembly {
                    model: *model,
                    inputs,
                })
            }
            Some(Checked::Pack { .. }) => Err(NotAnAssembly::Pack(self.path)),
            None => Err(NotAnAssembly::Errors(self.path)),
        }
    }
}
