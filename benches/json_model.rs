//! The peer of `asmc check` in the parse benchmark (benches/compile.py): reads
//! the JSON form of a generated assembly (benches/gen_assembly.py --json) with
//! serde_json into typed structures that hold what the `.asm` holds, and
//! prints their sizes so the work cannot be skipped.
//!
//! `cargo run --release --example json_model -- FILE.json`

use serde::Deserialize;
use std::collections::BTreeMap;
use std::process::ExitCode;

#[derive(Deserialize)]
#[allow(dead_code)] // Read to be measured, not used.
struct Assembly {
    name: String,
    title: String,
    units: String,
    connectors: Vec<(String, String)>,
    parts: Vec<Part>,
    start: String,
    steps: Vec<Step>,
    errors: Vec<ErrorUse>,
}

#[derive(Deserialize)]
#[allow(dead_code)]
struct Part {
    name: String,
    count: Option<usize>,
    #[serde(rename = "type")]
    type_name: Option<String>,
    shape: Option<Shape>,
    mesh: Option<String>,
    mounts: Vec<Mount>,
}

#[derive(Deserialize)]
#[serde(rename_all = "lowercase")]
#[allow(dead_code)]
enum Shape {
    Box([f64; 3]),
    Cylinder([f64; 2]),
}

#[derive(Deserialize)]
#[allow(dead_code)]
struct Mount {
    id: String,
    kind: String,
    at: [f64; 3],
    facing: String,
}

#[derive(Deserialize)]
#[allow(dead_code)]
struct Step {
    id: String,
    after: Vec<String>,
    mount: Vec<Mating>,
}

#[derive(Deserialize)]
#[allow(dead_code)]
struct Mating {
    moving: String,
    target: String,
}

#[derive(Deserialize)]
#[allow(dead_code)]
struct ErrorUse {
    rule: String,
    with: BTreeMap<String, String>,
}

fn main() -> ExitCode {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: json_model FILE.json");
        return ExitCode::from(2);
    };
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: cannot read `{path}`: {e}");
            return ExitCode::from(2);
        }
    };
    let a: Assembly = match serde_json::from_str(&text) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("error: `{path}` is not an assembly: {e}");
            return ExitCode::from(1);
        }
    };
    let mounts: usize = a.parts.iter().map(|p| p.mounts.len()).sum();
    println!(
        "{}: {} parts, {mounts} mounts, {} steps, {} bytes",
        a.name,
        a.parts.len(),
        a.steps.len(),
        text.len()
    );
    ExitCode::SUCCESS
}
