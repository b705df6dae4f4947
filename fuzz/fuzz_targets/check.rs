//! The front end on any bytes: what `asmc check` and `asmc fmt` run, in
//! memory. The bytes are checked both as an assembly (`.asm`) and as a
//! rule pack (`.rules`), from a folder that does not exist, so relative
//! meshes and imports are missing (a diagnostic) rather than read.
//!
//! Beyond "no panic, no hang": every span lies inside its file on
//! character boundaries, the renderers accept every diagnostic, a model
//! comes exactly when there is no error, and the formatter's output of a
//! clean file checks clean again.
#![no_main]

use asmc::diagnostics::{github_annotations, human_report, json_report, Diagnostics, Severity};
use asmc::project;
use asmc::resolve::Checked;
use asmc::source::Sources;
use libfuzzer_sys::fuzz_target;
use std::path::Path;

const MAX_RENDERED: usize = 200;

fn check(path: &Path, bytes: Vec<u8>) -> (Option<Checked>, Diagnostics, Sources) {
    let loaded = project::load_bytes(path, bytes, &Default::default());
    let (checked, diags, sources) = (loaded.checked, loaded.diagnostics, loaded.sources);
    for d in &diags.items {
        for label in std::iter::once(&d.primary).chain(&d.secondary) {
            let text = &sources.get(label.span.file).text;
            let span = label.span;
            assert!(
                span.start <= span.end && span.end <= text.len(),
                "{}: span {}..{} outside a file of {} bytes",
                d.code,
                span.start,
                span.end,
                text.len()
            );
            assert!(
                text.is_char_boundary(span.start),
                "{}: span cuts a character",
                d.code
            );
        }
    }
    let sorted = diags.sorted(&sources);
    // Rendering is linear in the diagnostics; thousands of them (a mutated
    // `part screw[8000]` warns for each unmounted screw) only slow the
    // harness under the sanitizer past its hang limit.
    let shown = &sorted[..sorted.len().min(MAX_RENDERED)];
    let _ = human_report(shown, &sources, false);
    let _ = github_annotations(shown, &sources);
    let json = json_report(shown, &sources);
    assert!(
        json.starts_with('{'),
        "--format json is not an object: {json}"
    );
    let errors = diags.count(Severity::Error);
    assert_eq!(
        checked.is_some(),
        errors == 0,
        "a model must come exactly when there is no error ({errors} errors)"
    );
    (checked, diags, sources)
}

fuzz_target!(|data: &[u8]| {
    for name in [
        "/nonexistent-asmc-fuzz/input.asm",
        "/nonexistent-asmc-fuzz/input.rules",
    ] {
        let path = Path::new(name);
        let (checked, _, _) = check(path, data.to_vec());
        let Ok(text) = std::str::from_utf8(data) else {
            continue;
        };
        // Formatting must keep a clean file clean.
        if let (Some(_), Ok(formatted)) = (&checked, asmc::fmt::format_source(text)) {
            let twice = asmc::fmt::format_source(&formatted);
            assert!(
                matches!(&twice, Ok(t) if *t == formatted),
                "formatting is not idempotent:\n{formatted}\n{twice:?}"
            );
            let (again, diags, sources) = check(path, formatted.clone().into_bytes());
            assert!(
                again.is_some(),
                "the formatted file has errors:\n{formatted}\n{}",
                human_report(&diags.sorted(&sources), &sources, false)
            );
        }
    }
});
