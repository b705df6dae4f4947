//! How fast `asmc lsp` answers an editor: a keystroke in the drawer (the
//! changed text, then a hover, which needs the file checked again) and the
//! same on a generated 10,000-line assembly. Targets: < 20 ms and
//! < 200 ms. The server runs in process on an in-memory connection, the
//! path an editor's messages take minus the pipe.
//!
//! Run: `cargo bench --bench lsp` (add `-- --quick` for a fast figure).

mod front_end;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use lsp_server::{Connection, Message, Notification, Request, RequestId};
use serde_json::json;
use std::path::{Path, PathBuf};

struct Editor {
    connection: Connection,
    next: i32,
}

impl Editor {
    fn start() -> (Editor, std::thread::JoinHandle<()>) {
        let (server, client) = Connection::memory();
        let thread = std::thread::spawn(move || asmc::lsp::serve(server).expect("the server runs"));
        let mut editor = Editor {
            connection: client,
            next: 1,
        };
        editor.request("initialize", json!({ "capabilities": {} }));
        editor.notify("initialized", json!({}));
        (editor, thread)
    }

    fn notify(&self, method: &str, params: serde_json::Value) {
        let n = Notification::new(method.into(), params);
        self.connection
            .sender
            .send(Message::Notification(n))
            .unwrap();
    }

    fn request(&mut self, method: &str, params: serde_json::Value) -> serde_json::Value {
        let id = RequestId::from(self.next);
        self.next += 1;
        let r = Request::new(id.clone(), method.into(), params);
        self.connection.sender.send(Message::Request(r)).unwrap();
        loop {
            match self.connection.receiver.recv().unwrap() {
                Message::Response(r) if r.id == id => return r.response_result.expect("an answer"),
                _ => {}
            }
        }
    }

    fn stop(mut self, thread: std::thread::JoinHandle<()>) {
        self.request("shutdown", serde_json::Value::Null);
        self.notify("exit", serde_json::Value::Null);
        thread.join().unwrap();
    }
}

fn uri(path: &Path) -> String {
    format!("file://{}", path.display())
}

/// A keystroke: the text with one more space at the end of the file, then
/// a hover on the first part's name.
fn bench_keystrokes(c: &mut Criterion) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let drawer = root.join("examples/drawer/drawer.asm");
    let big = std::env::temp_dir().join("asmc-lsp-bench-10k.asm");
    std::fs::write(&big, front_end::generate(10_000)).unwrap();
    let mut group = c.benchmark_group("lsp_keystroke");
    for (name, path, needle) in [
        ("drawer", &drawer, "part back"),
        ("tower_10k", &big, "part base"),
    ] {
        let text = std::fs::read_to_string(path).unwrap();
        let line = text[..text.find(needle).unwrap()].matches('\n').count();
        let (mut editor, thread) = Editor::start();
        let uri = uri(path);
        editor.notify(
            "textDocument/didOpen",
            json!({ "textDocument": { "uri": uri, "languageId": "asmc", "version": 1, "text": text } }),
        );
        let mut version = 1;
        group.bench_function(BenchmarkId::new("change_then_hover", name), |b| {
            b.iter(|| {
                version += 1;
                let typed = format!("{text}{}", " ".repeat(version % 2));
                editor.notify(
                    "textDocument/didChange",
                    json!({ "textDocument": { "uri": uri, "version": version }, "contentChanges": [{ "text": typed }] }),
                );
                let hover = editor.request(
                    "textDocument/hover",
                    json!({ "textDocument": { "uri": uri }, "position": { "line": line, "character": 8 } }),
                );
                assert!(hover["contents"]["value"].as_str().is_some(), "no hover: {hover}");
            })
        });
        editor.stop(thread);
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = front_end::criterion();
    targets = bench_keystrokes
}
criterion_main!(benches);
