//! The stages depend on each other one way only: no module of `src/`
//! imports a module that imports it back, directly or through others, and
//! no file does either. Read from the `use` lines and paths of the sources
//! (tests inside a file are left out: they may reach anywhere).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

type Module = Vec<String>;

/// Every file of `src/` as its module path (`src/graph/mod.rs` is
/// `["graph"]`), without the crate roots.
fn modules(src: &Path) -> BTreeMap<Module, PathBuf> {
    let mut out = BTreeMap::new();
    let mut stack = vec![src.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).expect("src is readable") {
            let path = entry.expect("entry").path();
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            if path.extension().is_none_or(|e| e != "rs") {
                continue;
            }
            let rel = path
                .strip_prefix(src)
                .expect("under src")
                .with_extension("");
            let mut module: Module = rel
                .components()
                .map(|c| c.as_os_str().to_string_lossy().into_owned())
                .collect();
            if module.last().is_some_and(|m| m == "mod") {
                module.pop();
            }
            if module != ["lib"] && module != ["main"] {
                out.insert(module, path);
            }
        }
    }
    out
}

/// The code of a file without comments and without its unit tests.
fn code(path: &Path) -> String {
    let text = std::fs::read_to_string(path).expect("source is readable");
    let text = match text.find("#[cfg(test)]\nmod tests") {
        Some(i) => &text[..i],
        None => &text[..],
    };
    text.lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The child modules a file declares (`mod x;`).
fn children(code: &str) -> BTreeSet<String> {
    code.lines()
        .filter_map(|l| {
            let l = l.trim();
            let l = l.strip_prefix("pub ").unwrap_or(l);
            let l = l.strip_prefix("pub(crate) ").unwrap_or(l);
            let name = l.strip_prefix("mod ")?.strip_suffix(';')?;
            Some(name.trim().to_string())
        })
        .collect()
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// Every path the code names that starts with `crate`, `super`, `self` or
/// a child module, as its segments; a `{a, b::c}` group gives one path per
/// member.
fn paths(code: &str, children: &BTreeSet<String>) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let bytes: Vec<char> = code.chars().collect();
    let mut i = 0;
    while i < bytes.len() {
        let at_start = i == 0 || !(is_ident(bytes[i - 1]) || bytes[i - 1] == ':');
        if !at_start || !is_ident(bytes[i]) {
            i += 1;
            continue;
        }
        let mut j = i;
        let mut segments = Vec::new();
        loop {
            let start = j;
            while j < bytes.len() && is_ident(bytes[j]) {
                j += 1;
            }
            segments.push(bytes[start..j].iter().collect::<String>());
            if bytes.get(j) == Some(&':') && bytes.get(j + 1) == Some(&':') {
                j += 2;
                if bytes.get(j).copied().is_some_and(is_ident) {
                    continue;
                }
            }
            break;
        }
        let first = segments[0].as_str();
        let rooted = matches!(first, "crate" | "super" | "self") || children.contains(first);
        let group = bytes.get(j) == Some(&'{');
        if rooted && (segments.len() > 1 || group) {
            if group {
                let end = bytes[j..]
                    .iter()
                    .position(|&c| c == '}')
                    .map_or(bytes.len(), |k| j + k);
                let group: String = bytes[j + 1..end].iter().collect();
                for member in group.split(',') {
                    let head = member.trim().split("::").next().unwrap_or("").trim();
                    let head = head.trim_start_matches('{');
                    if !head.is_empty() && head.chars().all(is_ident) {
                        let mut p = segments.clone();
                        p.push(head.to_string());
                        out.push(p);
                    }
                }
            }
            if segments.len() > 1 {
                out.push(segments);
            }
        }
        i = j.max(i + 1);
    }
    out
}

/// The file module a path leads to, from the file `from`.
fn target(from: &Module, path: &[String], all: &BTreeMap<Module, PathBuf>) -> Option<Module> {
    let mut base: Module = Vec::new();
    let mut rest = path;
    match path[0].as_str() {
        "crate" => rest = &path[1..],
        "super" | "self" => {
            base = from.clone();
            while let Some(seg) = rest.first() {
                match seg.as_str() {
                    "super" => {
                        base.pop();
                    }
                    "self" => {}
                    _ => break,
                }
                rest = &rest[1..];
            }
        }
        _ => base = from.clone(),
    }
    let full: Module = base.into_iter().chain(rest.iter().cloned()).collect();
    (1..=full.len())
        .rev()
        .map(|k| full[..k].to_vec())
        .find(|m| all.contains_key(m))
}

/// The strongly connected components of more than one node (Tarjan).
fn cycles<N: Ord + Clone>(graph: &BTreeMap<N, BTreeSet<N>>) -> Vec<Vec<N>> {
    struct Walk<'g, N> {
        graph: &'g BTreeMap<N, BTreeSet<N>>,
        index: BTreeMap<N, usize>,
        low: BTreeMap<N, usize>,
        stack: Vec<N>,
        found: Vec<Vec<N>>,
    }
    fn visit<N: Ord + Clone>(w: &mut Walk<'_, N>, v: &N) {
        let n = w.index.len();
        w.index.insert(v.clone(), n);
        w.low.insert(v.clone(), n);
        w.stack.push(v.clone());
        for next in w.graph.get(v).into_iter().flatten() {
            if !w.index.contains_key(next) {
                visit(w, next);
                let l = w.low[next].min(w.low[v]);
                w.low.insert(v.clone(), l);
            } else if w.stack.contains(next) {
                let l = w.index[next].min(w.low[v]);
                w.low.insert(v.clone(), l);
            }
        }
        if w.low[v] == w.index[v] {
            let mut component = Vec::new();
            while let Some(top) = w.stack.pop() {
                let done = &top == v;
                component.push(top);
                if done {
                    break;
                }
            }
            if component.len() > 1 {
                component.sort();
                w.found.push(component);
            }
        }
    }
    let mut w = Walk {
        graph,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        found: Vec::new(),
    };
    for v in graph.keys() {
        if !w.index.contains_key(v) {
            visit(&mut w, v);
        }
    }
    w.found
}

fn file_graph() -> BTreeMap<Module, BTreeSet<Module>> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let all = modules(&src);
    let mut graph = BTreeMap::new();
    for (module, path) in &all {
        let code = code(path);
        let kids = children(&code);
        let deps: BTreeSet<Module> = paths(&code, &kids)
            .iter()
            .filter_map(|p| target(module, p, &all))
            .filter(|t| t != module)
            .collect();
        graph.insert(module.clone(), deps);
    }
    graph
}

#[test]
fn no_module_imports_one_that_imports_it_back() {
    let mut stages: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (from, deps) in file_graph() {
        let entry = stages.entry(from[0].clone()).or_default();
        entry.extend(
            deps.into_iter()
                .map(|d| d[0].clone())
                .filter(|d| *d != from[0]),
        );
    }
    let found = cycles(&stages);
    assert!(found.is_empty(), "modules in a circle: {found:?}");
}

#[test]
fn no_file_imports_one_that_imports_it_back() {
    let found: Vec<Vec<String>> = cycles(&file_graph())
        .into_iter()
        .map(|c| c.iter().map(|m| m.join("/")).collect())
        .collect();
    assert!(found.is_empty(), "files in a circle: {found:?}");
}

#[test]
fn the_reader_sees_the_imports_it_must() {
    // The check is only as good as its reading of the sources: it must see
    // an import that is there, and find a circle where there is one.
    let graph = file_graph();
    let emit: Module = vec!["emit".into(), "graph_json".into()];
    assert!(
        graph[&emit].iter().any(|d| d[0] == "model"),
        "emit/graph_json reads the model: {:?}",
        graph[&emit]
    );
    let mut toy = BTreeMap::new();
    toy.insert("a", BTreeSet::from(["b"]));
    toy.insert("b", BTreeSet::from(["c"]));
    toy.insert("c", BTreeSet::from(["a"]));
    assert_eq!(cycles(&toy), vec![vec!["a", "b", "c"]]);
}
