//! `asmc eval --prev-state predecessor` on the drawer's graph: the
//! previous state fed for each labelled state is the documented one
//! (src/runtime/prev_state.rs, docs/design.md#evaluation), checked against
//! the edges of the build's graph.json.

mod common;

use asmc::runtime::prev_state::{
    fnv1a64, predecessor_for, predecessors, PrevStateFeeder, PrevStateProtocol,
};
use asmc::runtime::tables::RuntimeTables;
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::Command;

/// Builds the drawer into `dir` and returns its tables and graph.json.
fn drawer_in(dir: &tempfile::TempDir) -> (RuntimeTables, Value) {
    common::asmc_ok(
        Command::new(env!("CARGO_BIN_EXE_asmc"))
            .arg("build")
            .arg(common::root().join("examples/drawer/drawer.asm"))
            .arg("-o")
            .arg(dir.path())
            .args(["--samples", "1", "--no-pictures"]),
    );
    let tables = RuntimeTables::load(&dir.path().join("runtime.json")).expect("tables");
    let graph: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("graph.json")).unwrap())
            .expect("graph.json");
    (tables, graph)
}

/// Per class index, the `from` of the graph's step edges into a correct
/// state and of its error edges into an error state.
fn sources(tables: &RuntimeTables, graph: &Value) -> Vec<BTreeSet<usize>> {
    let index: BTreeMap<&str, usize> = tables
        .classes
        .iter()
        .map(|c| (c.state.as_str(), c.index))
        .collect();
    let mut out = vec![BTreeSet::new(); tables.num_classes()];
    for e in graph["edges"].as_array().expect("edges") {
        let (from, to) = (
            index[e["from"].as_str().expect("from")],
            index[e["to"].as_str().expect("to")],
        );
        let into_error = tables.classes[to].is_error();
        match e["kind"].as_str() {
            Some("step") if !into_error => {
                out[to].insert(from);
            }
            Some("error") if into_error => {
                out[to].insert(from);
            }
            _ => {}
        }
    }
    out
}

/// What `predecessor` feeds one image of `class` named `stem`.
fn fed(tables: &RuntimeTables, stem: &str, class: usize) -> Option<usize> {
    let mut f = PrevStateFeeder::new(&PrevStateProtocol::Predecessor, tables).expect("feeder");
    f.next(stem, Some(class)).expect("fed")
}

#[test]
fn predecessor_feeds_the_documented_states_on_the_drawer() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (tables, graph) = drawer_in(&dir);
    let sources = sources(&tables, &graph);
    let mut several = 0;
    for c in &tables.classes {
        let want: Vec<usize> = sources[c.index].iter().copied().collect();
        let stems: Vec<String> = (0..40).map(|i| format!("{}_{i:05}", c.state)).collect();
        let got: BTreeSet<usize> = stems
            .iter()
            .map(|s| fed(&tables, s, c.index).expect("a one-hot state"))
            .collect();
        if want.is_empty() {
            // Only the start has no way in: it is fed itself.
            assert_eq!(c.index, tables.start, "{} has no predecessor", c.state);
            assert_eq!(got, BTreeSet::from([c.index]));
            continue;
        }
        // Always a correct state: the one before the step, or for an error
        // the state the error was made in.
        for &p in &got {
            assert!(
                !tables.classes[p].is_error(),
                "{} fed the error {}",
                c.state,
                tables.classes[p].state
            );
        }
        // The rule: candidate fnv1a64(stem) mod n, candidates in class order.
        for s in &stems {
            let pick = want[(fnv1a64(s.as_bytes()) % want.len() as u64) as usize];
            assert_eq!(fed(&tables, s, c.index), Some(pick), "{} {s}", c.state);
        }
        // Forty images of a state cycle through all its predecessors.
        assert_eq!(got, sources[c.index], "{}", c.state);
        several += usize::from(want.len() > 1);
    }
    assert!(several > 0, "the drawer has states with several ways in");

    // Spot checks on the drawer: bottom is the first step, left and right
    // follow it, left+right has both as a way in, and an error made in a
    // state is fed that state (in the drawer each error has one origin, the
    // state its repair returns to).
    let by_name = |n: &str| {
        tables
            .classes
            .iter()
            .find(|c| c.name == n)
            .unwrap_or_else(|| panic!("the drawer has `{n}`"))
            .index
    };
    assert_eq!(fed(&tables, "any", by_name("bottom")), Some(tables.start));
    assert_eq!(
        fed(&tables, "any", by_name("left")),
        Some(by_name("bottom"))
    );
    let both: BTreeSet<Option<usize>> = ["img_00000", "img_00001", "img_00002", "img_00003"]
        .iter()
        .map(|s| fed(&tables, s, by_name("left+right")))
        .collect();
    assert_eq!(
        both,
        BTreeSet::from([Some(by_name("left")), Some(by_name("right"))])
    );
    assert_eq!(
        fed(&tables, "any", by_name("symmetric_location(left) in right")),
        Some(by_name("right"))
    );
    for e in tables.classes.iter().filter(|c| c.is_error()) {
        assert_eq!(fed(&tables, "any", e.index), e.return_to, "{}", e.name);
    }
}

/// The class of the one box the echo model wrote for an image, if any.
fn echoed(dir: &Path, stem: &str) -> Option<usize> {
    let text = std::fs::read_to_string(dir.join(format!("{stem}.txt"))).expect("predictions");
    text.lines()
        .next()
        .map(|l| l.split_whitespace().next().unwrap().parse().unwrap())
}

/// End to end: `asmc eval --prev-state all` runs a model that echoes its
/// previous-state input as the class of its one box
/// (tests/fixtures/prev_state_echo.onnx, tools/make_prev_state_echo.py),
/// over one image of every drawer state; each protocol's predictions name
/// what it fed.
#[test]
fn eval_feeds_each_protocol_s_states_to_the_model() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (tables, graph) = drawer_in(&dir);
    let sources = sources(&tables, &graph);
    let (images, labels) = (dir.path().join("images"), dir.path().join("labels"));
    std::fs::create_dir_all(&images).unwrap();
    std::fs::create_dir_all(&labels).unwrap();
    let frame = image::RgbImage::from_pixel(16, 16, image::Rgb([90, 120, 150]));
    let stems: Vec<String> = (0..tables.num_classes())
        .map(|c| format!("{c:03}"))
        .collect();
    for (c, stem) in stems.iter().enumerate() {
        frame.save(images.join(format!("{stem}.png"))).unwrap();
        std::fs::write(
            labels.join(format!("{stem}.txt")),
            format!("{c} 0.5 0.5 0.5 0.5\n"),
        )
        .unwrap();
    }
    // A background image after the state 5 one: it gets what that one got.
    frame.save(images.join("005b.png")).unwrap();
    let out = dir.path().join("predictions");
    common::asmc_ok(
        Command::new(env!("CARGO_BIN_EXE_asmc"))
            .arg("eval")
            .arg("--model")
            .arg(common::root().join("tests/fixtures/prev_state_echo.onnx"))
            .arg("--tables")
            .arg(dir.path().join("runtime.json"))
            .args(["--prev-state", "all", "--format", "json"])
            .arg("--images")
            .arg(&images)
            .arg("--labels")
            .arg(&labels)
            .arg("--predictions")
            .arg(&out)
            .arg("--plots")
            .arg(dir.path().join("plots")),
    );
    let pred = predecessors(&tables);
    for (c, stem) in stems.iter().enumerate() {
        assert_eq!(echoed(&out.join("self"), stem), Some(c), "self, {stem}");
        let fed = echoed(&out.join("predecessor"), stem).expect("a state");
        assert_eq!(fed, predecessor_for(&pred, c, stem), "predecessor, {stem}");
        assert!(
            sources[c].contains(&fed) || (c == tables.start && fed == c),
            "{stem}: {fed} is no way into {}",
            tables.classes[c].state
        );
        assert_eq!(echoed(&out.join("none"), stem), None, "none, {stem}");
    }
    for protocol in ["self", "predecessor", "none"] {
        // --plots: one folder of figures per protocol.
        let plots = dir.path().join("plots").join(protocol);
        for f in ["confusion.png", "confusion.csv", "pr.svg", "pr.csv"] {
            assert!(plots.join(f).is_file(), "{protocol}: no {f}");
        }
        let dir = out.join(protocol);
        assert_eq!(echoed(&dir, "005b"), echoed(&dir, "005"), "{protocol}");
    }
}
