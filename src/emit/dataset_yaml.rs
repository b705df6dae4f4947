//! `dataset.yaml`: the ultralytics / YOLOv9 dataset file, classes in class
//! index order. The images and labels are what the renderer writes under
//! `dataset/` (the Blender renderer in `render/`).

use crate::graph::ExtendedGraph;
use crate::model::StepLabel;
use std::fmt::Write;

/// Where the renderer is expected to write, relative to the build dir.
pub const DATASET_DIR: &str = "dataset";

pub fn emit(g: &ExtendedGraph, build_id: &str) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# asmc dataset for assembly {}: one class per state",
        quote(&g.assembly)
    );
    // ultralytics ignores keys it does not know; asmc-train compares it
    // with the stamp the renderer leaves in the labels' folder.
    let _ = writeln!(out, "build_id: {}", quote(build_id));
    // No `path`: ultralytics then takes the folder of this file as the
    // root, so `yolo train data=BUILD/dataset.yaml` finds the images from
    // any working directory (a relative `path` would be looked up under
    // its own datasets folder).
    for split in ["train", "val", "test"] {
        let _ = writeln!(out, "{split}: {DATASET_DIR}/images/{split}");
    }
    let _ = writeln!(out, "nc: {}", g.graph.node_count());
    out.push_str("names:\n");
    for s in g.states() {
        let _ = writeln!(out, "  {}: {}", s.index, quote(&s.name));
    }
    let labelled: Vec<_> = g
        .states()
        .filter_map(|s| Some((s.index, s.label.as_ref()?)))
        .collect();
    if !labelled.is_empty() {
        out.push_str("# external labels of states (e.g. IndustReal class ids)\nlabels:\n");
        for (index, label) in labelled {
            let text = match label {
                StepLabel::Int(i) => i.to_string(),
                StepLabel::Text(t) => quote(t),
            };
            let _ = writeln!(out, "  {index}: {text}");
        }
    }
    out
}

/// A YAML double-quoted scalar (JSON strings are valid YAML).
fn quote(s: &str) -> String {
    serde_json::to_string(s).expect("strings serialise")
}
