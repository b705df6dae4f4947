//! `asmc lsp` driven over stdio as an editor drives it: the handshake,
//! documents opened and edited, the requests an editor sends, shutdown.
//! Paths in the answers are shown as `$ROOT` (the crate) or `$TMP`.

use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{channel, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

mod common;

struct Editor {
    child: Child,
    stdin: ChildStdin,
    incoming: Receiver<Value>,
    next_id: i64,
    /// Notifications read while waiting for a response.
    pending: Vec<Value>,
    redact: Vec<(String, &'static str)>,
}

impl Editor {
    fn start(redact: Vec<(String, &'static str)>) -> Editor {
        let mut child = Command::new(env!("CARGO_BIN_EXE_asmc"))
            .arg("lsp")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start asmc lsp");
        let stdin = child.stdin.take().unwrap();
        let stdout = child.stdout.take().unwrap();
        let (tx, incoming) = channel();
        std::thread::spawn(move || {
            let mut reader = BufReader::new(stdout);
            loop {
                let mut length = None;
                loop {
                    let mut line = String::new();
                    if reader.read_line(&mut line).unwrap_or(0) == 0 {
                        return;
                    }
                    let line = line.trim_end();
                    if line.is_empty() {
                        break;
                    }
                    if let Some(n) = line.strip_prefix("Content-Length: ") {
                        length = Some(n.parse::<usize>().unwrap());
                    }
                }
                let mut body = vec![0; length.expect("a Content-Length header")];
                reader.read_exact(&mut body).unwrap();
                if tx.send(serde_json::from_slice(&body).unwrap()).is_err() {
                    return;
                }
            }
        });
        let mut editor = Editor {
            child,
            stdin,
            incoming,
            next_id: 1,
            pending: Vec::new(),
            redact,
        };
        let init = editor.request(
            "initialize",
            json!({ "processId": null, "rootUri": null, "capabilities": {} }),
        );
        assert_eq!(init["capabilities"]["positionEncoding"], "utf-16");
        editor.notify("initialized", json!({}));
        editor
    }

    fn send(&mut self, message: Value) {
        let body = message.to_string();
        write!(self.stdin, "Content-Length: {}\r\n\r\n{body}", body.len()).unwrap();
        self.stdin.flush().unwrap();
    }

    fn notify(&mut self, method: &str, params: Value) {
        self.send(json!({ "jsonrpc": "2.0", "method": method, "params": params }));
    }

    fn request(&mut self, method: &str, params: Value) -> Value {
        let id = self.next_id;
        self.next_id += 1;
        self.send(json!({ "jsonrpc": "2.0", "id": id, "method": method, "params": params }));
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            let message = self
                .incoming
                .recv_timeout(deadline.saturating_duration_since(Instant::now()))
                .unwrap_or_else(|_| panic!("no answer to `{method}`"));
            if message["id"] == id {
                assert!(
                    message.get("error").is_none(),
                    "`{method}` failed: {message}"
                );
                return self.redacted(message["result"].clone());
            }
            self.pending.push(message);
        }
    }

    /// The next diagnostics published for `uri`, in order of arrival.
    fn diagnostics_for(&mut self, uri: &str) -> Value {
        if let Some(i) = self.pending.iter().position(|m| {
            m["method"] == "textDocument/publishDiagnostics" && m["params"]["uri"] == uri
        }) {
            let m = self.pending.remove(i);
            return self.redacted(m["params"]["diagnostics"].clone());
        }
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            let m = self
                .incoming
                .recv_timeout(deadline.saturating_duration_since(Instant::now()))
                .unwrap_or_else(|_| panic!("no diagnostics for {uri}"));
            if m["method"] == "textDocument/publishDiagnostics" && m["params"]["uri"] == uri {
                return self.redacted(m["params"]["diagnostics"].clone());
            }
            self.pending.push(m);
        }
    }

    /// Every message that arrives within `quiet` of the last one.
    fn drain(&mut self, quiet: Duration) -> Vec<Value> {
        let mut out = std::mem::take(&mut self.pending);
        loop {
            match self.incoming.recv_timeout(quiet) {
                Ok(m) => out.push(m),
                Err(RecvTimeoutError::Timeout) | Err(RecvTimeoutError::Disconnected) => return out,
            }
        }
    }

    fn open(&mut self, uri: &str, text: &str) {
        self.notify(
            "textDocument/didOpen",
            json!({ "textDocument": { "uri": uri, "languageId": "asmc", "version": 1, "text": text } }),
        );
    }

    fn change(&mut self, uri: &str, version: i64, text: &str) {
        self.notify(
            "textDocument/didChange",
            json!({ "textDocument": { "uri": uri, "version": version }, "contentChanges": [{ "text": text }] }),
        );
    }

    fn at(&mut self, method: &str, uri: &str, (line, character): (u32, u32)) -> Value {
        let mut params = json!({
            "textDocument": { "uri": uri },
            "position": { "line": line, "character": character },
        });
        if method == "textDocument/references" {
            params["context"] = json!({ "includeDeclaration": true });
        }
        self.request(method, params)
    }

    fn redacted(&self, mut value: Value) -> Value {
        redact(&mut value, &self.redact);
        value
    }

    fn shutdown(mut self) {
        let answer = self.request("shutdown", Value::Null);
        assert_eq!(answer, Value::Null);
        self.notify("exit", Value::Null);
        let status = self.child.wait().unwrap();
        assert!(status.success(), "asmc lsp exited with {status}");
    }
}

fn redact(value: &mut Value, pairs: &[(String, &'static str)]) {
    match value {
        Value::String(s) => {
            for (from, to) in pairs {
                *s = s.replace(from.as_str(), to);
            }
        }
        Value::Array(items) => items.iter_mut().for_each(|v| redact(v, pairs)),
        Value::Object(map) => map.values_mut().for_each(|v| redact(v, pairs)),
        _ => {}
    }
}

fn uri_of(path: &Path) -> String {
    format!("file://{}", path.display())
}

/// The (line, UTF-16 column) of the `nth` occurrence of `needle` in
/// `text`, plus `shift` characters.
fn find(text: &str, needle: &str, nth: usize, shift: u32) -> (u32, u32) {
    let offset = text
        .match_indices(needle)
        .nth(nth)
        .unwrap_or_else(|| panic!("`{needle}` occurs fewer than {} times", nth + 1))
        .0;
    let before = &text[..offset];
    let line = before.matches('\n').count() as u32;
    let column = before[before.rfind('\n').map_or(0, |i| i + 1)..]
        .encode_utf16()
        .count() as u32;
    (line, column + shift)
}

fn labels(completion: &Value) -> Vec<String> {
    completion
        .as_array()
        .expect("a completion list")
        .iter()
        .map(|i| i["label"].as_str().unwrap().to_string())
        .collect()
}

fn root() -> PathBuf {
    common::root().canonicalize().unwrap()
}

#[test]
fn the_drawer_is_navigated_hovered_completed_and_outlined() {
    let root = root();
    let path = root.join("examples/drawer/drawer.asm");
    let text = std::fs::read_to_string(&path).unwrap();
    let uri = uri_of(&path);
    let mut editor = Editor::start(vec![(root.display().to_string(), "$ROOT")]);
    editor.open(&uri, &text);
    assert_eq!(
        editor.diagnostics_for(&uri),
        json!([]),
        "the drawer checks cleanly"
    );

    // `back` in `mount bottom.rear on back.groove`: the part, as written.
    let hover = editor.at(
        "textDocument/hover",
        &uri,
        find(&text, "on back.groove", 0, 4),
    );
    insta::assert_snapshot!("hover_part", hover["contents"]["value"].as_str().unwrap());
    // `groove` there: the mount, and what fits it.
    let hover = editor.at(
        "textDocument/hover",
        &uri,
        find(&text, "on back.groove", 0, 9),
    );
    insta::assert_snapshot!("hover_mount", hover["contents"]["value"].as_str().unwrap());
    // A rule in the errors block: its definition in the standard pack and
    // the values this assembly sets.
    let hover = editor.at(
        "textDocument/hover",
        &uri,
        find(&text, "std.wrong_location", 0, 5),
    );
    insta::assert_snapshot!("hover_rule", hover["contents"]["value"].as_str().unwrap());
    let hover = editor.at(
        "textDocument/hover",
        &uri,
        find(&text, "after bottom", 0, 7),
    );
    insta::assert_snapshot!("hover_step", hover["contents"]["value"].as_str().unwrap());
    // A material's field says what it sets.
    let hover = editor.at(
        "textDocument/hover",
        &uri,
        find(&text, "material { colour", 0, 12),
    );
    let shown = hover["contents"]["value"].as_str().unwrap();
    assert!(shown.starts_with("**colour** `#rrggbb`"), "{shown}");

    // `p1` of `side[0].p1` is defined in part `side`.
    let def = editor.at(
        "textDocument/definition",
        &uri,
        find(&text, "side[0].p1", 0, 8),
    );
    assert_eq!(def["uri"], "file://$ROOT/examples/drawer/drawer.asm");
    let (line, column) = find(&text, "mount p1:", 0, 6);
    assert_eq!(
        def["range"]["start"],
        json!({ "line": line, "character": column })
    );
    assert_eq!(
        def["range"]["end"],
        json!({ "line": line, "character": column + 2 })
    );

    // Step `dowel_left`: defined once, named once in `front`'s `after`.
    let refs = editor.at(
        "textDocument/references",
        &uri,
        find(&text, "step dowel_left", 0, 5),
    );
    let lines: Vec<u64> = refs
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l["range"]["start"]["line"].as_u64().unwrap())
        .collect();
    assert_eq!(
        lines,
        vec![
            u64::from(find(&text, "step dowel_left", 0, 0).0),
            u64::from(find(&text, "after dowel_left", 0, 0).0)
        ]
    );
    // A connector kind: the mounts of that kind and both connector lines.
    let refs = editor.at(
        "textDocument/references",
        &uri,
        find(&text, "dowel  fits", 0, 0),
    );
    assert_eq!(refs.as_array().unwrap().len(), 4, "{refs}");

    // After `back.`: the back's mounts.
    let mut edited = text.replacen("start back\n", "start back\n  step x { mount back. }\n", 1);
    editor.change(&uri, 2, &edited);
    let completion = editor.at(
        "textDocument/completion",
        &uri,
        find(&edited, "mount back.", 0, 11),
    );
    assert_eq!(
        labels(&completion),
        ["l1", "l2", "r1", "r2", "groove", "sl", "sr"]
    );
    // In the errors block: packs, then the rules of `std`, then their
    // parameters.
    edited = text.replacen("    use std.omission\n", "    use std.\n", 1);
    editor.change(&uri, 3, &edited);
    let completion = editor.at(
        "textDocument/completion",
        &uri,
        find(&edited, "use std.\n", 0, 8),
    );
    assert_eq!(
        labels(&completion),
        [
            "wrong_location",
            "wrong_orientation",
            "omission",
            "similar_part",
            "symmetric_location"
        ]
    );
    edited = text.replacen("with size = 25%", "with size = 25%, ", 1);
    editor.change(&uri, 4, &edited);
    let completion = editor.at(
        "textDocument/completion",
        &uri,
        find(&edited, "25%, ", 0, 5),
    );
    assert_eq!(labels(&completion), ["size", "surface"]);
    let completion = editor.at(
        "textDocument/completion",
        &uri,
        find(&edited, "min_visible 24 ", 0, 15),
    );
    assert!(
        labels(&completion).contains(&"px".to_string()),
        "{completion}"
    );
    editor.change(&uri, 7, &text);

    let symbols = editor.request(
        "textDocument/documentSymbol",
        json!({ "textDocument": { "uri": uri } }),
    );
    insta::assert_snapshot!("outline", outline(&symbols, 0));

    let edits = editor.request("textDocument/formatting", json!({ "textDocument": { "uri": uri }, "options": { "tabSize": 2, "insertSpaces": true } }));
    assert_eq!(edits, json!([]), "the drawer is formatted");

    let tokens = editor.request(
        "textDocument/semanticTokens/full",
        json!({ "textDocument": { "uri": uri } }),
    );
    let data: Vec<u32> = tokens["data"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as u32)
        .collect();
    assert_eq!(data.len() % 5, 0);
    // Decoded to absolute (line, column, length, type, modifiers).
    let (mut line, mut column) = (0, 0);
    let absolute: Vec<[u32; 5]> = data
        .chunks(5)
        .map(|t| {
            if t[0] > 0 {
                column = 0;
            }
            line += t[0];
            column += t[1];
            [line, column, t[2], t[3], t[4]]
        })
        .collect();
    // `std` of `use std` names a pack (namespace, 0); `drawer` is a
    // declaration (modifier bit 0) of a class (1); `back.groove` in the
    // first step is a part (1) and a mount (2), references.
    let (l, c) = find(&text, "use std", 0, 4);
    assert_eq!(absolute[0], [l, c, 3, 0, 0]);
    let (l, c) = find(&text, "assembly drawer", 0, 9);
    assert_eq!(absolute[1], [l, c, 6, 1, 1]);
    let (l, c) = find(&text, "on back.groove", 0, 3);
    assert!(
        absolute.contains(&[l, c, 4, 1, 0]) && absolute.contains(&[l, c + 5, 6, 2, 0]),
        "{absolute:?}"
    );
    editor.shutdown();
}

/// The outline as indented `name (kind)` lines.
fn outline(symbols: &Value, depth: usize) -> String {
    let mut out = String::new();
    for s in symbols.as_array().unwrap() {
        out.push_str(&format!(
            "{}{} ({})\n",
            "  ".repeat(depth),
            s["name"].as_str().unwrap(),
            s["detail"].as_str().unwrap()
        ));
        if let Some(children) = s.get("children") {
            out.push_str(&outline(children, depth + 1));
        }
    }
    out
}

const PACK: &str = "rule loose {\n  category execution\n  message \"{part} is loose\"\n  repair \"tighten {part}\"\n  for site in sites where free(site)\n  place part on site\n}\n";

fn project_with_mistakes() -> (tempfile::TempDir, PathBuf, PathBuf, String) {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().canonicalize().unwrap();
    std::fs::write(root.join("asmc.project"), "").unwrap();
    let asm = "use \"shop.rules\"\n\nassembly shelf {\n  connector peg fits hole\n\n  part board {\n    shape box(300, 12, 100)\n    mount h1: hole at (0, 6, 0) facing +y\n  }\n\n  part pin {\n    shape cylinder(r: 4, h: 15)\n    mount foot: peg at (0, 0, -7.5) facing -z\n  }\n\n  start board\n\n  step one \"Put the pin in\" { mount pni.foot on board.h1 }\n\n  errors {\n    use shop.loose\n  }\n}\n";
    std::fs::write(root.join("shelf.asm"), asm).unwrap();
    let broken_pack = PACK.replace(
        "category execution",
        "category execution\n  param size = 30%\n  param size = 20%",
    );
    std::fs::write(root.join("shop.rules"), &broken_pack).unwrap();
    (
        dir,
        root.join("shelf.asm"),
        root.join("shop.rules"),
        asm.to_string(),
    )
}

#[test]
fn mistakes_are_reported_as_asmc_check_reports_them_and_fixed_by_their_quick_fix() {
    let (dir, asm_path, pack_path, text) = project_with_mistakes();
    let root = dir.path().canonicalize().unwrap();
    let (uri, pack_uri) = (uri_of(&asm_path), uri_of(&pack_path));
    let mut editor = Editor::start(vec![(root.display().to_string(), "$TMP")]);
    editor.open(&uri, &text);
    let diagnostics = editor.diagnostics_for(&uri);
    insta::assert_snapshot!(
        "mistakes_asm",
        serde_json::to_string_pretty(&diagnostics).unwrap()
    );
    // The imported pack's own error is sent for the pack's file.
    let in_pack = editor.diagnostics_for(&pack_uri);
    insta::assert_snapshot!(
        "mistakes_pack",
        serde_json::to_string_pretty(&in_pack).unwrap()
    );

    // The same codes at the same places as `asmc check --format short`.
    let out = Command::new(env!("CARGO_BIN_EXE_asmc"))
        .args(["check", "--format", "short"])
        .arg(&asm_path)
        .current_dir(&root)
        .output()
        .unwrap();
    let short = String::from_utf8(out.stdout).unwrap();
    let mut from_check: Vec<String> = short
        .lines()
        .filter_map(|l| {
            let mut f = l.splitn(4, ':');
            let (file, line, col) = (f.next()?, f.next()?, f.next()?);
            // ` error[asm::code]: message`
            let rest = f.next()?;
            let code = rest.split_once('[')?.1.split_once(']')?.0.to_string();
            Some(format!(
                "{}:{line}:{col} {code}",
                Path::new(file).file_name()?.to_string_lossy()
            ))
        })
        .collect();
    let mut from_lsp: Vec<String> = Vec::new();
    for (name, list) in [("shelf.asm", &diagnostics), ("shop.rules", &in_pack)] {
        for d in list.as_array().unwrap() {
            let start = &d["range"]["start"];
            from_lsp.push(format!(
                "{name}:{}:{} {}",
                start["line"].as_u64().unwrap() + 1,
                start["character"].as_u64().unwrap() + 1,
                d["code"].as_str().unwrap()
            ));
        }
    }
    from_check.sort();
    from_lsp.sort();
    assert_eq!(from_lsp, from_check, "asmc check printed:\n{short}");

    // Hovering the misspelt part shows the code's explanation.
    let at = find(&text, "pni.foot", 0, 1);
    let hover = editor.at("textDocument/hover", &uri, at);
    let shown = hover["contents"]["value"].as_str().unwrap();
    assert!(
        shown.starts_with("**asm::unknown-part**: there is no part `pni`"),
        "{shown}"
    );
    assert!(shown.contains("# asm::unknown-part"), "{shown}");

    // The "did you mean" help is a quick fix; applying it clears the error.
    let range = json!({ "start": { "line": at.0, "character": at.1 }, "end": { "line": at.0, "character": at.1 } });
    let actions = editor.request(
        "textDocument/codeAction",
        json!({ "textDocument": { "uri": uri }, "range": range, "context": { "diagnostics": [] } }),
    );
    assert_eq!(actions.as_array().unwrap().len(), 1, "{actions}");
    assert_eq!(actions[0]["title"], "Change `pni` to `pin`");
    let edit = &actions[0]["edit"]["changes"][&uri][0];
    assert_eq!(edit["newText"], "pin");
    assert_eq!(
        edit["range"]["start"],
        json!({ "line": at.0, "character": at.1 - 1 })
    );
    let fixed = text.replace("pni.foot", "pin.foot");
    editor.change(&uri, 2, &fixed);
    assert_eq!(editor.diagnostics_for(&uri), json!([]));
    assert_eq!(
        editor.diagnostics_for(&pack_uri),
        in_pack,
        "the pack on disk is still wrong"
    );

    // The pack opened and fixed in the editor, unsaved: the assembly's
    // check reads the editor's text, and the pack's diagnostics clear.
    editor.open(&pack_uri, PACK);
    assert_eq!(editor.diagnostics_for(&pack_uri), json!([]));
    // Go to definition crosses into the pack's file.
    let def = editor.at(
        "textDocument/definition",
        &uri,
        find(&fixed, "shop.loose", 0, 6),
    );
    assert_eq!(def["uri"], "file://$TMP/shop.rules");
    assert_eq!(def["range"]["start"], json!({ "line": 0, "character": 5 }));
    // And from the `use` line to the file it imports.
    let def = editor.at("textDocument/definition", &uri, (0, 6));
    assert_eq!(def["uri"], "file://$TMP/shop.rules");
    assert_eq!(def["range"]["start"], json!({ "line": 0, "character": 0 }));
    // A rule's references, asked in its own file, include the assembly's use.
    let refs = editor.at("textDocument/references", &pack_uri, (0, 6));
    let files: Vec<&str> = refs
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l["uri"].as_str().unwrap())
        .collect();
    assert_eq!(files, ["file://$TMP/shelf.asm", "file://$TMP/shop.rules"]);
    editor.shutdown();
}

#[test]
fn typing_is_debounced_and_completion_survives_text_that_does_not_parse() {
    let (dir, asm_path, _, text) = project_with_mistakes();
    let root = dir.path().canonicalize().unwrap();
    let uri = uri_of(&asm_path);
    let mut editor = Editor::start(vec![(root.display().to_string(), "$TMP")]);
    let fixed = text.replace("pni.foot", "pin.foot");
    editor.open(&uri, &fixed);
    editor.diagnostics_for(&uri);
    // Five keystrokes typing `board.`: the text stops parsing at once.
    let typed = "board.";
    let mut version = 2;
    let mut partial = String::new();
    for n in 1..=typed.len() {
        partial = fixed.replacen(
            "  start board\n",
            &format!("  start board\n  step two {{ mount {}\n", &typed[..n]),
            1,
        );
        editor.change(&uri, version, &partial);
        version += 1;
    }
    let completion = editor.at(
        "textDocument/completion",
        &uri,
        find(&partial, "mount board.", 0, 12),
    );
    assert_eq!(
        labels(&completion),
        ["h1"],
        "the mounts of `board` from the last text that parsed"
    );
    let published: Vec<Value> = editor
        .drain(Duration::from_millis(800))
        .into_iter()
        .filter(|m| m["method"] == "textDocument/publishDiagnostics" && m["params"]["uri"] == uri)
        .collect();
    assert!(
        !published.is_empty() && published.len() < typed.len(),
        "{} publishes for {} keystrokes",
        published.len(),
        typed.len()
    );
    let last = &published.last().unwrap()["params"]["diagnostics"];
    assert_eq!(last[0]["code"], "asm::syntax-error", "{last}");

    // A badly spaced file is formatted in one edit; text that does not
    // parse is left alone.
    let messy = fixed.replace("shape box(300, 12, 100)", "shape   box( 300,12 ,100 )");
    editor.change(&uri, version, &messy);
    let edits = editor.request("textDocument/formatting", json!({ "textDocument": { "uri": uri }, "options": { "tabSize": 2, "insertSpaces": true } }));
    assert_eq!(edits.as_array().unwrap().len(), 1);
    assert_eq!(edits[0]["newText"].as_str().unwrap(), fixed);
    editor.change(&uri, version + 1, &partial);
    let edits = editor.request("textDocument/formatting", json!({ "textDocument": { "uri": uri }, "options": { "tabSize": 2, "insertSpaces": true } }));
    assert_eq!(edits, json!([]));
    editor.shutdown();
}

/// What is not LSP ends the server with exit status 2 and the reason.
#[test]
fn messages_that_are_not_lsp_end_the_server_with_the_reason() {
    for (input, reason) in [
        ("Content-Length: 5\r\n\r\n{oops", "malformed LSP payload"),
        ("garbage\r\n\r\n", "malformed header: \"garbage\""),
        ("", "the editor closed the connection before `initialize`"),
    ] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_asmc"))
            .arg("lsp")
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start asmc lsp");
        child
            .stdin
            .take()
            .unwrap()
            .write_all(input.as_bytes())
            .unwrap();
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{input:?}: {stderr}");
        assert!(stderr.contains(reason), "{input:?}: {stderr}");
    }
}
