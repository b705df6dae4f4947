//! The rule interpreter: a valid assembly (one of the rule-pack test
//! assemblies under rules/tests) importing a mutated `.rules` file, through
//! checking and, when the pack checks, error-state generation with a small
//! state limit and the runtime tables built from the graph.
//!
//! A pack that checks must never fail at build time (docs/language.md:
//! "a rule that checks never fails at build time"), so a `Rule` or `Mesh`
//! build error is a finding, as is a panic.
#![no_main]

use asmc::emit::runtime_json;
use asmc::generate::{BuildError, BuildOptions};
use asmc::project::{self, Assembly, Silent};
use asmc::resolve::LoadOptions;
use asmc::runtime::tables::RuntimeTables;
use libfuzzer_sys::fuzz_target;
use std::path::PathBuf;
use std::sync::OnceLock;

/// The assemblies, each with its `use` line pointing at `fuzz.rules`.
const ASSEMBLIES: [(&str, &str); 4] = [
    ("std/drawer.asm", "use std"),
    ("std/confusion.asm", "use std"),
    ("std/partition.asm", "use std"),
    ("extra/extra_turns.asm", "use \"../../extra.rules\""),
];
/// Meshes the assemblies name, copied next to them.
const MESHES: [&str; 1] = ["extra/keyed_peg.stl"];
/// Small enough that one input generates in milliseconds; a pack that
/// makes more error states than this hits the limit, which is fine.
const MAX_STATES: usize = 64;

struct Workspace {
    dir: PathBuf,
    assemblies: Vec<PathBuf>,
}

fn workspace() -> &'static Workspace {
    static WS: OnceLock<Workspace> = OnceLock::new();
    WS.get_or_init(|| {
        let tests = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../rules/tests");
        let dir = std::env::temp_dir().join(format!("asmc-fuzz-rules-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("create the fuzz workspace");
        let mut assemblies = Vec::new();
        for (rel, use_line) in ASSEMBLIES {
            let text = std::fs::read_to_string(tests.join(rel)).expect("read a test assembly");
            assert!(text.contains(use_line), "{rel} no longer has `{use_line}`");
            let text = text.replacen(use_line, "use \"fuzz.rules\"", 1);
            let name = rel.replace('/', "_");
            let path = dir.join(name);
            std::fs::write(&path, text).expect("write a test assembly");
            assemblies.push(path);
        }
        for rel in MESHES {
            let name = rel.rsplit('/').next().unwrap_or(rel);
            std::fs::copy(tests.join(rel), dir.join(name)).expect("copy a mesh");
        }
        Workspace { dir, assemblies }
    })
}

fuzz_target!(|data: &[u8]| {
    let ws = workspace();
    std::fs::write(ws.dir.join("fuzz.rules"), data).expect("write the pack");
    let assembly = &ws.assemblies[data.len() % ws.assemblies.len()];
    let loaded = project::load(assembly, &LoadOptions::default()).expect("assembly readable");
    let Ok(Assembly { model, .. }) = loaded.into_assembly() else {
        return;
    };
    let options = BuildOptions {
        max_states: MAX_STATES,
    };
    match project::generate(&model, &options, &mut Silent) {
        Ok(g) => {
            // Any id: the tables carry it, the loader does not read it.
            let json = runtime_json::emit(&model, &g, false, "fuzz");
            if let Err(e) = RuntimeTables::from_json(&json) {
                panic!("the built runtime tables do not load: {e}\n{json}");
            }
        }
        Err(BuildError::TooManyStates { .. } | BuildError::TooManyPoses { .. }) => {}
        Err(e) => panic!("a pack that checks failed to build: {e}"),
    }
});
