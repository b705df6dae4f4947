//! Helpers shared by the integration tests.
#![allow(dead_code)]

use asmc::diagnostics::{render_human, Diagnostics};
use asmc::resolve::{self, Checked};
use asmc::syntax::Sources;
use std::path::{Path, PathBuf};

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Checks one file from the repository; returns the outcome and the
/// diagnostics rendered as plain text with paths relative to the root.
pub fn check(rel: &str) -> (Option<Checked>, Diagnostics, String) {
    let root = root();
    std::env::set_current_dir(&root).expect("cd to the crate root");
    let mut sources = Sources::new();
    let mut diags = Diagnostics::default();
    let checked =
        resolve::load(Path::new(rel), &mut sources, &mut diags).expect("fixture readable");
    let sorted = diags.sorted(&sources);
    let text = render_human(&sorted, &sources, false);
    (checked, diags, text)
}

/// Every file under `dir` (relative to the root) with one of `exts`, sorted.
pub fn files(dir: &str, exts: &[&str]) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![root().join(dir)];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| exts.iter().any(|e| x == *e)) {
                out.push(p.strip_prefix(root()).unwrap().display().to_string());
            }
        }
    }
    out.sort();
    out
}
