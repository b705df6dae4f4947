//! `asmc build --sequences`: the walks written for the drawer.

mod common;

use serde_json::Value;
use std::collections::BTreeSet;
use std::process::Command;

fn build(out: &std::path::Path, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_asmc"))
        .arg("build")
        .arg(common::root().join("examples/drawer/drawer.asm"))
        .arg("-o")
        .arg(out)
        .args(["--samples", "1", "--no-pictures"])
        .args(extra)
        .output()
        .expect("asmc runs")
}

fn lines(path: &std::path::Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .expect("sequences.jsonl")
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect()
}

#[test]
fn every_error_state_of_the_drawer_is_made_and_repaired_in_some_walk() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = build(dir.path(), &["--sequences", "3", "--hold", "5..9"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    let file = dir.path().join("render/sequences.jsonl");
    let all = lines(&file);
    let manifest: Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("manifest.json")).expect("manifest"))
            .expect("json");
    assert_eq!(all[0]["format"], "asmc-render-sequence/1");
    assert_eq!(all[0]["build_id"], manifest["build_id"]);
    assert_eq!(
        manifest["options"]["sequences"],
        serde_json::json!({"count": 3, "hold": [5, 9]})
    );
    let tables: Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("runtime.json")).expect("tables"))
            .expect("json");
    let classes = tables["classes"].as_array().expect("classes");
    let walks = &all[1..];
    assert!(walks.len() >= 3, "at least the walks asked for");
    assert!(
        stderr.contains(&format!("sequences: {} walks", walks.len())),
        "{stderr}"
    );
    let mut made = BTreeSet::new();
    for w in walks {
        let segs = w["segments"].as_array().expect("segments");
        assert_eq!(segs[0]["state"], "S0", "a walk starts at the start");
        let last = &classes[segs.last().expect("a segment")["class"]
            .as_u64()
            .expect("class") as usize];
        assert!(
            last["next"].as_array().expect("next").is_empty(),
            "and ends at an end: {w}"
        );
        for pair in segs.windows(2) {
            let (a, b) = (
                &classes[pair[0]["class"].as_u64().expect("c") as usize],
                &classes[pair[1]["class"].as_u64().expect("c") as usize],
            );
            assert_eq!(pair[1]["state"], b["state"], "class and state agree");
            assert!((5..=9).contains(&pair[1]["frames"].as_u64().expect("frames")));
            if b["kind"] == "error" {
                // Made in the state the walk is in.
                assert_eq!(b["return_to"], a["index"], "{w}");
                made.insert(b["state"].as_str().expect("id").to_string());
            } else if a["kind"] == "error" {
                // Repaired: undone, or on to the state the step should have reached.
                assert!(
                    b["index"] == a["return_to"] || b["index"] == a["then"],
                    "{w}"
                );
            } else {
                assert!(
                    a["next"].as_array().expect("next").contains(&b["index"]),
                    "a step: {w}"
                );
            }
        }
    }
    let errors: BTreeSet<String> = classes
        .iter()
        .filter(|c| c["kind"] == "error")
        .map(|c| c["state"].as_str().expect("id").to_string())
        .collect();
    assert_eq!(made, errors);

    // The walks do not change the states: the same build id without them,
    // and the same file again.
    let again = tempfile::tempdir().expect("tmp");
    assert!(build(again.path(), &["--sequences", "3", "--hold", "5..9"])
        .status
        .success());
    assert_eq!(
        std::fs::read(&file).expect("a"),
        std::fs::read(again.path().join("render/sequences.jsonl")).expect("b")
    );
    let plain = tempfile::tempdir().expect("tmp");
    assert!(build(plain.path(), &[]).status.success());
    assert!(!plain.path().join("render/sequences.jsonl").exists());
    let plain_manifest: Value = serde_json::from_slice(
        &std::fs::read(plain.path().join("manifest.json")).expect("manifest"),
    )
    .expect("json");
    assert_eq!(plain_manifest["build_id"], manifest["build_id"]);
}

#[test]
fn bad_sequence_options_are_usage_errors() {
    let dir = tempfile::tempdir().expect("tmp");
    for (args, says) in [
        (
            &["--sequences", "2", "--hold", "9..5"][..],
            "write the shorter hold first: 5..9",
        ),
        (
            &["--sequences", "2", "--hold", "0..5"][..],
            "not a frame count from 1",
        ),
        (&["--sequences", "0"][..], "0"),
        (&["--hold", "5..9"][..], "--sequences"),
        (
            &["--sequences", "2", "--shard", "0/2"][..],
            "cannot be used with",
        ),
    ] {
        let out = build(dir.path(), args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(says), "{args:?}: {err}");
    }
}
