//! Whether a model was trained on the build whose tables it runs with
//! (docs/formats.md#provenance). `asmc-train` writes the build id of its
//! tables into the ONNX model's metadata; a model of another build may
//! still have the same number of classes (so it loads) while its class 3
//! is another state. A mismatch of class counts is an error elsewhere
//! (in the backend's checks of the model's outputs); this is the quieter
//! case.

use super::tables::{short_id, RuntimeTables};
use std::path::Path;

/// The ONNX `metadata_props` key `asmc-train` writes.
pub const METADATA_KEY: &str = "asmc_build_id";

/// `Ok(None)` when the model and the tables name the same build; a
/// warning when they name different builds; with `strict`, the reason for
/// refusing that and a model or tables that name none (nothing to check).
pub fn check(
    model: &Path,
    model_build: Option<&str>,
    tables: &RuntimeTables,
    strict: bool,
) -> Result<Option<String>, String> {
    let problem = match (model_build, tables.build_id.as_deref()) {
        (Some(m), Some(t)) if m == t => return Ok(None),
        (Some(m), Some(t)) => format!(
            "it was trained on build {} but the tables are of build {}: class numbers may name other states \
             (export the model again against these tables, or use the tables of its build)",
            short_id(m),
            short_id(t)
        ),
        // Models exported before build ids, or by other tools, and
        // hand-written tables: nothing to compare, which only --strict
        // turns into a refusal.
        _ if !strict => return Ok(None),
        (None, _) => format!(
            "it carries no build id (`{METADATA_KEY}` in its metadata), so it cannot be checked against \
             the tables; export it with asmc-train"
        ),
        (Some(_), None) => "the tables carry no build id, so the model cannot be checked against them; \
             rebuild them with asmc build"
            .to_string(),
    };
    if strict {
        Err(format!("{problem}; refused because of --strict"))
    } else {
        Ok(Some(format!(
            "model {}: {problem}; --strict refuses this",
            model.display()
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tables(build_id: Option<&str>) -> RuntimeTables {
        let mut t = RuntimeTables::load(Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/fixtures/runtime/runtime.json"
        )))
        .unwrap();
        t.build_id = build_id.map(str::to_string);
        t
    }

    #[test]
    fn the_same_build_passes_and_another_warns_or_is_refused() {
        let m = Path::new("m.onnx");
        let t = tables(Some("aaaaaaaaaaaaaaaa"));
        assert_eq!(check(m, Some("aaaaaaaaaaaaaaaa"), &t, true).unwrap(), None);
        let warning = check(m, Some("bbbbbbbbbbbbbbbb"), &t, false)
            .unwrap()
            .unwrap();
        assert!(
            warning.contains("build bbbbbbbbbbbb but the tables are of build aaaaaaaaaaaa"),
            "{warning}"
        );
        let refused = check(m, Some("bbbbbbbbbbbbbbbb"), &t, true).unwrap_err();
        assert!(refused.contains("--strict"), "{refused}");
    }

    #[test]
    fn nothing_to_compare_is_silent_unless_strict() {
        let m = Path::new("m.onnx");
        assert_eq!(check(m, None, &tables(Some("aa")), false).unwrap(), None);
        assert_eq!(check(m, Some("aa"), &tables(None), false).unwrap(), None);
        let e = check(m, None, &tables(Some("aa")), true).unwrap_err();
        assert!(e.contains("carries no build id"), "{e}");
        let e = check(m, Some("aa"), &tables(None), true).unwrap_err();
        assert!(e.contains("tables carry no build id"), "{e}");
    }
}
