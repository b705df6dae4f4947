//! Helpers shared by the integration tests.
#![allow(dead_code)]

use asmc::diagnostics::Diagnostics;
use asmc::project;
use asmc::resolve::{Checked, LoadOptions};
use std::path::{Path, PathBuf};

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Checks one file from the repository; returns the outcome and the
/// diagnostics rendered as plain text with paths relative to the root.
pub fn check(rel: &str) -> (Option<Checked>, Diagnostics, String) {
    let root = root();
    std::env::set_current_dir(&root).expect("cd to the crate root");
    let loaded = project::load(Path::new(rel), &LoadOptions::default()).expect("fixture readable");
    let text = loaded.render_plain();
    (loaded.checked, loaded.diagnostics, text)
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

/// How the steps of [`pegs`] may go.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum PegOrder {
    /// Every step right after the start: 2^n correct states.
    AnyOrder,
    /// Each step after the one before: n + 1 correct states.
    OneAfterAnother,
}

/// A base with a row of `n` holes 12 mm apart, a peg for each, `spares`
/// unused instances, and the standard rules when `std_rules`.
pub fn pegs(n: usize, order: PegOrder, spares: usize, std_rules: bool) -> String {
    let mut text = String::from(if std_rules { "use std\n\n" } else { "" });
    text += "assembly row {\n  units mm\n  connector peg fits hole\n  part base {\n    shape box(1000, 40, 10)\n";
    for i in 0..n {
        text += &format!(
            "    mount h{i}: hole at ({}, 0, 5) facing +z\n",
            i as f64 * 12.0 - 480.0
        );
    }
    text += &format!(
        "  }}\n  part peg[{n}] {{\n    shape box(4, 6, 10)\n    mount p: peg at (0, 0, -5) facing -z\n  }}\n"
    );
    if spares > 0 {
        text += &format!("  part spare[{spares}] {{ shape sphere(r: 1) }}\n");
    }
    text += "  start base\n";
    for i in 0..n {
        let after = match (order, i) {
            (PegOrder::OneAfterAnother, 1..) => format!("s{}", i - 1),
            _ => "start".to_string(),
        };
        text += &format!("  step s{i} after {after} {{ mount peg[{i}].p on base.h{i} }}\n");
    }
    text + "}\n"
}

/// Runs `asmc` with these arguments and returns its output, failing the
/// test with asmc's stderr when it does not succeed.
pub fn asmc_ok(args: &mut std::process::Command) -> std::process::Output {
    let out = args.output().expect("asmc runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}
