//! The language fixtures (tests/fixtures/language), the shipped packs and the bundled examples all
//! check clean: no error and no warning.

mod common;

fn assert_clean(rel: &str) {
    let (checked, diags, text) = common::check(rel);
    assert!(diags.items.is_empty(), "{rel} is not clean:\n{text}");
    assert!(checked.is_some(), "{rel} gave no model");
}

#[test]
fn language_examples_check_clean() {
    let files = common::files("tests/fixtures/language", &["asm", "rules"]);
    assert!(
        files.len() >= 5,
        "the language fixtures are missing: {files:?}"
    );
    for f in files {
        assert_clean(&f);
    }
}

#[test]
fn rule_packs_check_clean() {
    for f in common::files("rules", &["rules"]) {
        assert_clean(&f);
    }
}

#[test]
fn bundled_examples_check_clean() {
    let files = common::files("examples", &["asm"]);
    assert!(files.len() >= 2, "examples missing: {files:?}");
    for f in files {
        assert_clean(&f);
    }
}

#[test]
fn std_pack_has_the_five_rules_of_the_method() {
    let (checked, _, text) = common::check("rules/std.rules");
    let Some(asmc::resolve::Checked::Pack { name, rules }) = checked else {
        panic!("std.rules is not a clean pack:\n{text}");
    };
    assert_eq!(name, "std");
    let names: Vec<&str> = rules.iter().map(|r| r.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "wrong_location",
            "wrong_orientation",
            "omission",
            "similar_part",
            "symmetric_location"
        ]
    );
}

#[test]
fn drawer_model_is_resolved_in_metres() {
    let (checked, _, text) = common::check("tests/fixtures/language/drawer.asm");
    let Some(asmc::resolve::Checked::Assembly(model)) = checked else {
        panic!("drawer does not resolve:\n{text}");
    };
    let names: Vec<&str> = model.instances.iter().map(|i| i.name.as_str()).collect();
    assert_eq!(
        names,
        ["back", "side[0]", "side[1]", "screw[0]", "screw[1]"]
    );
    let side = &model.parts[1];
    assert_eq!(side.type_name, "panel");
    let p1 = &side.mounts[0];
    assert!((p1.origin.y - -0.125).abs() < 1e-12 && (p1.origin.z - -0.025).abs() < 1e-12);
    assert_eq!(p1.facing, nalgebra::Vector3::new(0.0, -1.0, 0.0));
    // screw_left comes after left; right after the step before it (left).
    let after: Vec<Vec<usize>> = model.steps.iter().map(|s| s.after.clone()).collect();
    assert_eq!(after, [vec![], vec![0], vec![0], vec![1]]);
    // No errors block: all five std rules run.
    assert_eq!(model.rules.len(), 5);
    assert!(model.fits("tip", "hole") && !model.fits("hole", "tip"));
}

#[test]
fn errors_block_selects_and_tunes_rules() {
    let (checked, _, text) = common::check("tests/fixtures/language/errors_block.asm");
    let Some(asmc::resolve::Checked::Assembly(model)) = checked else {
        panic!("errors_block does not resolve:\n{text}");
    };
    let wl = model
        .rules
        .iter()
        .find(|r| r.name == "wrong_location")
        .expect("selected");
    assert_eq!(wl.params["radius"], asmc::model::ParamValue::Fraction(0.15));
    assert_eq!(model.rules.len(), 5);
}

#[test]
fn new_actions_check_their_operands_where_they_are_written() {
    let text = "rule s { swap part with expected }\n\
                rule a { add part on part }\n\
                rule f { for x in placed where fits(x, expected)  add x on expected }\n";
    let loaded = asmc::project::load_text(std::path::Path::new("t.rules"), text.to_string());
    let found: Vec<(String, &str, String)> = loaded
        .diagnostics
        .items
        .iter()
        .map(|d| {
            let span = d.primary.span;
            (
                d.code.to_string(),
                &text[span.start..span.end],
                d.message.clone(),
            )
        })
        .collect();
    assert_eq!(
        found,
        [
            (
                "asm::type-mismatch".into(),
                "expected",
                "expected a part, found a mount".into()
            ),
            (
                "asm::type-mismatch".into(),
                "part",
                "expected a mount, found a part".into()
            ),
        ],
        "{}",
        loaded.render_plain()
    );
}
