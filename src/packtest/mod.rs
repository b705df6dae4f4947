//! Rule-pack tests (`asmc test`): a test is a fixture assembly; its
//! expected error states live in a snapshot beside it (`NAME.snap`). A run
//! compares, writes `NAME.snap.new` where they differ, and `accept` turns
//! the new snapshots into the expected ones — the review loop of
//! `cargo insta`.

mod snapshot;

pub use snapshot::render;

use crate::generate::BuildOptions;
use crate::project::{self, Silent};
use crate::resolve::LoadOptions;
use std::path::{Path, PathBuf};

#[derive(Debug)]
pub enum Outcome {
    /// The snapshot matches.
    Passed,
    /// No snapshot yet; the new one is written as `.snap.new`.
    New { snapshot: String },
    /// The snapshot differs; the new one is written as `.snap.new`.
    Changed { expected: String, actual: String },
    /// The fixture does not compile.
    Broken { message: String },
}

#[derive(Debug)]
pub struct TestResult {
    pub fixture: PathBuf,
    pub outcome: Outcome,
}

pub fn snapshot_path(fixture: &Path) -> PathBuf {
    fixture.with_extension("snap")
}

pub fn pending_path(fixture: &Path) -> PathBuf {
    fixture.with_extension("snap.new")
}

/// Every `.asm` under `dir`, sorted.
pub fn fixtures(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    crate::input::files_under(dir, &["asm"])
}

/// Compiles one fixture to its snapshot text.
pub fn actual(fixture: &Path, options: &LoadOptions) -> Result<String, String> {
    let loaded = project::load(fixture, options).map_err(|e| e.to_string())?;
    let shown = loaded.render_plain();
    let assembly = loaded.into_assembly().map_err(|_| shown)?;
    let graph = project::generate(&assembly.model, &BuildOptions::default(), &mut Silent)
        .map_err(|e| e.to_string())?;
    let name = fixture
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    Ok(render(&name, &graph))
}

/// Runs one test; writes or removes its `.snap.new`.
pub fn run(fixture: &Path, options: &LoadOptions) -> std::io::Result<TestResult> {
    let pending = pending_path(fixture);
    let outcome = match actual(fixture, options) {
        Err(message) => Outcome::Broken { message },
        Ok(actual) => match std::fs::read_to_string(snapshot_path(fixture)) {
            Ok(expected) if expected == actual => Outcome::Passed,
            Ok(expected) => Outcome::Changed { expected, actual },
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Outcome::New { snapshot: actual },
            Err(e) => return Err(e),
        },
    };
    match &outcome {
        Outcome::New { snapshot: text } | Outcome::Changed { actual: text, .. } => {
            crate::atomic::write_atomic(&pending, text.as_bytes())?
        }
        Outcome::Passed if pending.exists() => std::fs::remove_file(&pending)?,
        _ => {}
    }
    Ok(TestResult {
        fixture: fixture.to_path_buf(),
        outcome,
    })
}

/// Makes the pending snapshot of `fixture` the expected one. False when
/// there is none.
pub fn accept(fixture: &Path) -> std::io::Result<bool> {
    let pending = pending_path(fixture);
    if !pending.exists() {
        return Ok(false);
    }
    std::fs::rename(&pending, snapshot_path(fixture))?;
    Ok(true)
}
