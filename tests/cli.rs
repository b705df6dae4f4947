//! End-to-end tests of the `asmc` binary: exit codes, file and glob
//! arguments, the three output formats of `check`, `explain`, `fmt` and
//! `--help`. Every test runs the real binary in a fresh temporary directory.

use serde_json::Value;
use std::collections::BTreeSet;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use tempfile::TempDir;

/// Checks clean: two parts, one step, `use std`.
const CLEAN: &str = r#"use std

assembly peg_board {
  title "A peg in a board"
  units mm

  connector peg fits hole

  part board {
    shape box(100, 100, 10)
    mount h: hole at (0, 0, 5) facing +z
  }

  part pin {
    shape cylinder(r: 2, h: 20)
    mount p: peg at (0, 0, -10) facing -z
  }

  start board
  step insert "Put the pin in the board" { mount pin.p on board.h }
}
"#;

/// One error: `pni` (line 12, columns 20..23) is not a part; the help
/// suggests `pin`.
const UNKNOWN_PART: &str = r#"assembly a {
  part base {
    shape box(10, 10, 10)
    mount h: hole at (0, 0, 5) facing +z
  }
  part pin {
    shape cylinder(r: 1, h: 4)
    mount p: peg at (0, 0, -2) facing -z
  }
  connector peg fits hole
  start base
  step one { mount pni.p on base.h }
}
"#;

/// Warnings only: `spare` (line 11) is declared but never mounted.
const NEVER_MOUNTED: &str = r#"assembly a {
  connector peg fits hole
  part base {
    shape box(10, 10, 10)
    mount h: hole at (0, 0, 5) facing +z
  }
  part pin {
    shape cylinder(r: 1, h: 4)
    mount p: peg at (0, 0, -2) facing -z
  }
  part spare { shape sphere(r: 1) }
  start base
  step one { mount pin.p on base.h }
}
"#;

/// Two independent errors in one file: both must be reported in one run.
const TWO_ERRORS: &str = r#"assembly a {
  connector peg fits hole
  part base {
    shape box(10, 10, 10)
    mount h: hole at (0, 0, 5) facing +z
  }
  part pin {
    shape cylinder(r: 1, h: 4)
    mount p: peg at (0, 0, -2) facing -z
  }
  start base
  step one { mount pin.q on base.h }
  step two after nowhere { mount pin.p on base.h }
}
"#;

/// `pin` is mounted by two steps; each `mount` line is alone on its line,
/// so its span must end on that line (line 17, `mount pin.p on base.k`).
const MOUNTED_TWICE: &str = r#"assembly a {
  connector peg fits hole
  part base {
    shape box(10, 10, 10)
    mount h: hole at (0, 0, 5) facing +z
    mount k: hole at (0, 0, -5) facing -z
  }
  part pin {
    shape cylinder(r: 1, h: 4)
    mount p: peg at (0, 0, -2) facing -z
  }
  start base
  step one {
    mount pin.p on base.h
  }
  step two {
    mount pin.p on base.k
  }
}
"#;

/// Valid, but not in the canonical layout; holds a comment that `fmt`
/// must keep.
const UNFORMATTED: &str = "assembly a{\n part base{shape box(10,10,10)\nmount h: hole at (0,0,5) facing +z // top\n}\n   start base\n}\n";

const JSON_KEYS: [&str; 9] = [
    "code",
    "column",
    "end_column",
    "end_line",
    "file",
    "help",
    "line",
    "message",
    "severity",
];

/// A temporary directory the binary runs in; files are named relative to it.
struct Sandbox {
    dir: TempDir,
}

impl Sandbox {
    fn new() -> Sandbox {
        Sandbox {
            dir: tempfile::tempdir().expect("temporary directory"),
        }
    }

    fn write(&self, rel: &str, text: impl AsRef<[u8]>) -> PathBuf {
        let path = self.dir.path().join(rel);
        if let Some(parent) = path.parent() {
            fs::create_dir_all(parent).expect("create parent directory");
        }
        fs::write(&path, text).expect("write test file");
        path
    }

    fn read(&self, rel: &str) -> Vec<u8> {
        fs::read(self.dir.path().join(rel)).expect("read test file")
    }

    fn run(&self, args: &[&str]) -> Run {
        let output = Command::new(env!("CARGO_BIN_EXE_asmc"))
            .args(args)
            .current_dir(self.dir.path())
            .env("NO_COLOR", "1")
            .output()
            .expect("run asmc");
        Run::new(args, output)
    }

    /// As [`Sandbox::run`], with `input` on standard input.
    fn run_with_stdin(&self, args: &[&str], input: &str) -> Run {
        use std::io::Write;
        let mut child = Command::new(env!("CARGO_BIN_EXE_asmc"))
            .args(args)
            .current_dir(self.dir.path())
            .env("NO_COLOR", "1")
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("run asmc");
        // A usage error exits before reading: a broken pipe then is fine.
        let _ = child
            .stdin
            .take()
            .expect("stdin")
            .write_all(input.as_bytes());
        Run::new(args, child.wait_with_output().expect("wait for asmc"))
    }
}

/// One finished run of the binary.
struct Run {
    args: String,
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

impl Run {
    fn new(args: &[&str], output: Output) -> Run {
        Run {
            args: args.join(" "),
            code: output.status.code(),
            stdout: String::from_utf8_lossy(&output.stdout).into_owned(),
            stderr: String::from_utf8_lossy(&output.stderr).into_owned(),
        }
    }

    #[track_caller]
    fn expect_code(&self, code: i32) -> &Run {
        assert_eq!(
            self.code,
            Some(code),
            "`asmc {}` exited with {:?}, expected {code}\n--- stdout\n{}\n--- stderr\n{}",
            self.args,
            self.code,
            self.stdout,
            self.stderr
        );
        self
    }

    #[track_caller]
    fn json(&self) -> Vec<Value> {
        let doc: Value = serde_json::from_str(&self.stdout).unwrap_or_else(|e| {
            panic!(
                "`asmc {}` did not print JSON ({e}):\n{}",
                self.args, self.stdout
            )
        });
        let obj = doc.as_object().expect("the JSON document is an object");
        assert_eq!(
            obj.keys().map(String::as_str).collect::<Vec<_>>(),
            ["diagnostics"],
            "the document holds only `diagnostics`"
        );
        let items = doc["diagnostics"]
            .as_array()
            .expect("`diagnostics` is an array")
            .clone();
        for d in &items {
            let keys: BTreeSet<&str> = d
                .as_object()
                .expect("a diagnostic is an object")
                .keys()
                .map(String::as_str)
                .collect();
            assert_eq!(keys, JSON_KEYS.into_iter().collect(), "keys of {d}");
        }
        items
    }
}

fn manifest_dir() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Every code that has an explanation file, as `asm::NAME`, sorted.
fn documented_codes() -> Vec<String> {
    let mut codes: Vec<String> = fs::read_dir(manifest_dir().join("docs/codes"))
        .expect("docs/codes exists")
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .map(|p| {
            format!(
                "asm::{}",
                p.file_stem().unwrap_or_default().to_string_lossy()
            )
        })
        .collect();
    codes.sort();
    codes
}

// ---- exit codes --------------------------------------------------------

#[test]
fn clean_file_exits_0_and_prints_no_diagnostic() {
    let sb = Sandbox::new();
    sb.write("clean.asm", CLEAN);
    let run = sb.run(&["check", "clean.asm"]);
    run.expect_code(0);
    assert!(
        run.stdout.trim().is_empty(),
        "no report expected:\n{}",
        run.stdout
    );
    assert!(
        run.stderr.contains("0 errors, 0 warnings"),
        "summary missing:\n{}",
        run.stderr
    );
    assert!(sb
        .run(&["check", "--format", "json", "clean.asm"])
        .expect_code(0)
        .json()
        .is_empty());
    let github = sb.run(&["check", "--format", "github", "clean.asm"]);
    assert!(github.expect_code(0).stdout.is_empty());
}

#[test]
fn error_exits_1_with_code_and_help_in_the_human_report() {
    let sb = Sandbox::new();
    sb.write("bad.asm", UNKNOWN_PART);
    let run = sb.run(&["check", "bad.asm"]);
    run.expect_code(1);
    assert!(run.stdout.contains("asm::unknown-part"), "{}", run.stdout);
    assert!(
        run.stdout.contains("there is no part `pni`"),
        "{}",
        run.stdout
    );
    assert!(run.stdout.contains("did you mean `pin`?"), "{}", run.stdout);
    assert!(
        run.stdout.contains("bad.asm:12:20"),
        "the report points at the name:\n{}",
        run.stdout
    );
    assert!(run.stderr.contains("1 error"), "{}", run.stderr);
    // Without a terminal the report carries no colour codes.
    assert!(
        !run.stdout.contains('\u{1b}'),
        "ANSI escapes in piped output:\n{}",
        run.stdout
    );
}

#[test]
fn warnings_exit_0_unless_denied() {
    let sb = Sandbox::new();
    sb.write("warn.asm", NEVER_MOUNTED);
    let run = sb.run(&["check", "warn.asm"]);
    run.expect_code(0);
    assert!(
        run.stdout.contains("asm::never-mounted"),
        "the warning is still shown:\n{}",
        run.stdout
    );
    sb.run(&["check", "--deny", "warnings", "warn.asm"])
        .expect_code(1);
    sb.run(&[
        "check", "warn.asm", "--deny", "warnings", "--format", "json",
    ])
    .expect_code(1);
    let items = sb
        .run(&["check", "--format", "json", "warn.asm"])
        .expect_code(0)
        .json();
    assert_eq!(items.len(), 1, "{items:?}");
    assert_eq!(items[0]["severity"], "warning");
    assert_eq!(items[0]["code"], "asm::never-mounted");
    assert_eq!(items[0]["line"], 11);
    // A clean file stays clean under --deny warnings.
    sb.write("clean.asm", CLEAN);
    sb.run(&["check", "--deny", "warnings", "clean.asm"])
        .expect_code(0);
}

#[test]
fn missing_file_exits_2() {
    let sb = Sandbox::new();
    let run = sb.run(&["check", "no_such_file.asm"]);
    run.expect_code(2);
    assert!(
        run.stderr.contains("no_such_file.asm"),
        "the error names the file:\n{}",
        run.stderr
    );
    // One unreadable file among good ones is still an I/O failure.
    sb.write("clean.asm", CLEAN);
    sb.run(&["check", "clean.asm", "no_such_file.asm"])
        .expect_code(2);
    sb.run(&["fmt", "no_such_file.asm"]).expect_code(2);
}

#[test]
fn glob_matching_nothing_exits_2() {
    let sb = Sandbox::new();
    sb.write("clean.asm", CLEAN);
    let run = sb.run(&["check", "nowhere/*.asm"]);
    run.expect_code(2);
    assert!(
        run.stderr.contains("nowhere/*.asm"),
        "the error names the pattern:\n{}",
        run.stderr
    );
    sb.run(&["check", "*.rules"]).expect_code(2);
    sb.run(&["fmt", "--check", "nowhere/*.asm"]).expect_code(2);
}

#[test]
fn bad_arguments_exit_2() {
    let sb = Sandbox::new();
    sb.write("clean.asm", CLEAN);
    for args in [
        &["check"][..],
        &["check", "--bogus", "clean.asm"],
        &["check", "--format", "xml", "clean.asm"],
        &["check", "--deny", "errors", "clean.asm"],
        &["frobnicate"],
        &[],
        &["explain"],
        &["fmt"],
    ] {
        let run = sb.run(args);
        run.expect_code(2);
        assert!(
            !run.stderr.is_empty(),
            "`asmc {}` says nothing on stderr",
            args.join(" ")
        );
    }
}

// ---- several files and globs -------------------------------------------

#[test]
fn several_files_are_checked_in_one_run() {
    let sb = Sandbox::new();
    sb.write("clean.asm", CLEAN);
    sb.write("bad.asm", UNKNOWN_PART);
    sb.write("warn.asm", NEVER_MOUNTED);
    let run = sb.run(&[
        "check",
        "--format",
        "json",
        "clean.asm",
        "bad.asm",
        "warn.asm",
    ]);
    let items = run.expect_code(1).json();
    let files: Vec<&str> = items.iter().filter_map(|d| d["file"].as_str()).collect();
    assert_eq!(files, ["bad.asm", "warn.asm"], "{items:?}");
    let human = sb.run(&["check", "clean.asm", "warn.asm"]);
    human.expect_code(0);
    assert!(human.stderr.contains("checked 2 files"), "{}", human.stderr);
}

#[test]
fn errors_in_every_file_are_reported_not_just_the_first_file() {
    let sb = Sandbox::new();
    sb.write("bad.asm", UNKNOWN_PART);
    sb.write("twice.asm", MOUNTED_TWICE);
    for order in [["bad.asm", "twice.asm"], ["twice.asm", "bad.asm"]] {
        let run = sb.run(&["check", "--format", "json", order[0], order[1]]);
        let files: BTreeSet<String> = run
            .expect_code(1)
            .json()
            .iter()
            .filter_map(|d| d["file"].as_str().map(str::to_string))
            .collect();
        assert_eq!(
            files,
            ["bad.asm".to_string(), "twice.asm".to_string()].into(),
            "`asmc check {} {}` reports only the first file with errors",
            order[0],
            order[1]
        );
    }
}

#[test]
fn globs_expand_to_every_matching_file() {
    let sb = Sandbox::new();
    sb.write("dir/a.asm", CLEAN);
    sb.write("dir/b.asm", CLEAN);
    sb.write("dir/notes.txt", "not an assembly");
    let run = sb.run(&["check", "dir/*.asm"]);
    run.expect_code(0);
    assert!(run.stderr.contains("checked 2 files"), "{}", run.stderr);

    sb.write("dir/c.asm", UNKNOWN_PART);
    let items = sb
        .run(&["check", "--format", "json", "dir/*.asm"])
        .expect_code(1)
        .json();
    assert_eq!(items.len(), 1, "{items:?}");
    assert_eq!(items[0]["file"], "dir/c.asm");

    // A pattern over directories, as in `asmc check 'examples/*/*.asm'`.
    sb.write("more/x/one.asm", CLEAN);
    sb.write("more/y/two.asm", CLEAN);
    let nested = sb.run(&["check", "more/*/*.asm", "dir/a.asm"]);
    nested.expect_code(0);
    assert!(
        nested.stderr.contains("checked 3 files"),
        "{}",
        nested.stderr
    );
}

#[test]
fn a_file_named_twice_is_checked_once() {
    let sb = Sandbox::new();
    sb.write("dir/c.asm", UNKNOWN_PART);
    let items = sb
        .run(&["check", "--format", "json", "dir/c.asm", "dir/*.asm"])
        .expect_code(1)
        .json();
    assert_eq!(items.len(), 1, "{items:?}");
}

#[test]
fn a_directory_stands_for_its_asm_and_rules_files() {
    let sb = Sandbox::new();
    sb.write("proj/a.asm", CLEAN);
    sb.write("proj/sub/b.asm", CLEAN);
    sb.write(
        "proj/extra.rules",
        "rule quarter_turn {\n  category execution\n  for angle in [90deg, 270deg]\n  place part on expected turned angle\n}\n",
    );
    let run = sb.run(&["check", "proj"]);
    run.expect_code(0);
    assert!(run.stderr.contains("checked 3 files"), "{}", run.stderr);
}

#[test]
fn the_bundled_examples_check_clean_through_the_binary() {
    let examples = manifest_dir().join("examples");
    if !examples.is_dir() {
        return;
    }
    let output = Command::new(env!("CARGO_BIN_EXE_asmc"))
        .args(["check", "--deny", "warnings", "examples/*/*.asm"])
        .current_dir(manifest_dir())
        .output()
        .expect("run asmc");
    Run::new(&["check", "--deny", "warnings", "examples/*/*.asm"], output).expect_code(0);
}

// ---- --format json -----------------------------------------------------

#[test]
fn json_has_the_documented_keys_and_the_exact_position() {
    let sb = Sandbox::new();
    sb.write("bad.asm", UNKNOWN_PART);
    let items = sb
        .run(&["check", "--format", "json", "bad.asm"])
        .expect_code(1)
        .json();
    assert_eq!(items.len(), 1, "{items:?}");
    let d = &items[0];
    assert_eq!(d["code"], "asm::unknown-part");
    assert_eq!(d["severity"], "error");
    assert_eq!(d["message"], "there is no part `pni`");
    assert_eq!(d["file"], "bad.asm");
    // `  step one { mount pni.p on base.h }`: `pni` is columns 20..23.
    assert_eq!(
        (&d["line"], &d["column"]),
        (&Value::from(12), &Value::from(20))
    );
    assert_eq!(
        (&d["end_line"], &d["end_column"]),
        (&Value::from(12), &Value::from(23))
    );
    assert_eq!(d["help"], "did you mean `pin`?");
}

#[test]
fn json_collects_every_error_sorted_by_position() {
    let sb = Sandbox::new();
    sb.write("two.asm", TWO_ERRORS);
    let items = sb
        .run(&["check", "--format", "json", "two.asm"])
        .expect_code(1)
        .json();
    let found: Vec<(&str, u64)> = items
        .iter()
        .map(|d| {
            (
                d["code"].as_str().unwrap_or(""),
                d["line"].as_u64().unwrap_or(0),
            )
        })
        .collect();
    assert!(found.contains(&("asm::unknown-mount", 12)), "{found:?}");
    assert!(found.contains(&("asm::unknown-step", 13)), "{found:?}");
    let lines: Vec<u64> = found.iter().map(|(_, l)| *l).collect();
    let mut sorted = lines.clone();
    sorted.sort();
    assert_eq!(lines, sorted, "diagnostics are sorted by position");
}

#[test]
fn json_help_is_null_when_there_is_none() {
    let sb = Sandbox::new();
    // `pzzzzzzzzz` is close to no part name: no suggestion can be made.
    sb.write("bad.asm", UNKNOWN_PART.replace("pni.p", "pzzzzzzzzz.p"));
    let items = sb
        .run(&["check", "--format", "json", "bad.asm"])
        .expect_code(1)
        .json();
    let d = items
        .iter()
        .find(|d| d["code"] == "asm::unknown-part")
        .expect("unknown-part reported");
    assert!(d["help"].is_null(), "{d}");
}

#[test]
fn json_span_of_a_mount_line_ends_on_that_line() {
    let sb = Sandbox::new();
    sb.write("twice.asm", MOUNTED_TWICE);
    let items = sb
        .run(&["check", "--format", "json", "twice.asm"])
        .expect_code(1)
        .json();
    let d = items
        .iter()
        .find(|d| d["code"] == "asm::mounted-twice")
        .expect("mounted-twice reported");
    // `    mount pin.p on base.k` is line 17, columns 5..26.
    assert_eq!(
        (&d["line"], &d["column"]),
        (&Value::from(17), &Value::from(5)),
        "{d}"
    );
    assert_eq!(
        (&d["end_line"], &d["end_column"]),
        (&Value::from(17), &Value::from(26)),
        "the span runs past the `mount` line into the whitespace after it: {d}"
    );
}

#[test]
fn json_points_at_the_first_byte_that_is_not_utf8() {
    let sb = Sandbox::new();
    sb.write("latin1.asm", b"assembly a {\n  title \"caf\xe9\"\n}\n");
    let items = sb
        .run(&["check", "--format", "json", "latin1.asm"])
        .expect_code(1)
        .json();
    assert_eq!(items.len(), 1, "{items:?}");
    let d = &items[0];
    assert_eq!(d["code"], "asm::not-utf8");
    assert_eq!(
        (&d["line"], &d["column"]),
        (&Value::from(2), &Value::from(13)),
        "{d}"
    );
    assert_eq!(d["end_line"], 2, "{d}");
    assert!(
        d["end_column"].as_u64() > d["column"].as_u64(),
        "the span of the bad byte is empty: {d}"
    );
}

// ---- --format github ---------------------------------------------------

#[test]
fn github_lines_are_workflow_commands_with_the_position() {
    let sb = Sandbox::new();
    sb.write("bad.asm", UNKNOWN_PART);
    sb.write("warn.asm", NEVER_MOUNTED);
    let run = sb.run(&["check", "--format", "github", "bad.asm"]);
    run.expect_code(1);
    let lines: Vec<&str> = run.stdout.lines().collect();
    assert_eq!(
        lines.len(),
        1,
        "one line per diagnostic, help escaped into it:\n{}",
        run.stdout
    );
    assert!(
        lines[0].starts_with("::error file=bad.asm,line=12,col=20"),
        "{}",
        lines[0]
    );
    assert!(lines[0].contains("endLine=12,endColumn=23"), "{}", lines[0]);
    assert!(
        lines[0].contains("::there is no part `pni`"),
        "{}",
        lines[0]
    );
    assert!(
        lines[0].contains("asm%3A%3Aunknown-part"),
        "`:` in a property is escaped: {}",
        lines[0]
    );
    assert!(
        lines[0].contains("%0Ahelp: did you mean `pin`?"),
        "newline escaped: {}",
        lines[0]
    );
    let warn = sb.run(&["check", "--format", "github", "warn.asm"]);
    warn.expect_code(0);
    assert!(
        warn.stdout
            .starts_with("::warning file=warn.asm,line=11,col=3"),
        "{}",
        warn.stdout
    );
}

// ---- standard input, short and SARIF output ------------------------------

/// An editor checks its unsaved buffer: `-` reads standard input, and
/// `--stdin-filename` names it in the diagnostics and places its imports.
#[test]
fn check_reads_standard_input_under_the_name_given() {
    let sb = Sandbox::new();
    sb.write(
        "sub/shelf.rules",
        "rule upside_down {\n  category execution\n  message \"{part} upside down\"\n  repair \"turn {part} over\"\n  place part on expected flipped about +x\n}\n",
    );
    let run = sb.run_with_stdin(
        &[
            "check",
            "-",
            "--stdin-filename",
            "sub/edited.asm",
            "--format",
            "short",
        ],
        UNKNOWN_PART,
    );
    run.expect_code(1);
    assert_eq!(
        run.stdout,
        "sub/edited.asm:12:20: error[asm::unknown-part]: there is no part `pni`\n"
    );
    // Imports are found beside the name given, not beside the shell.
    let importing = CLEAN.replace("use std", "use std\nuse \"shelf.rules\"");
    let placed = sb.run_with_stdin(
        &["check", "-", "--stdin-filename", "sub/edited.asm"],
        &importing,
    );
    placed.expect_code(0);
    let unplaced = sb.run_with_stdin(&["check", "-"], &importing);
    unplaced.expect_code(1);
    assert!(
        unplaced.stdout.contains("asm::use-missing"),
        "{}",
        unplaced.stdout
    );
    let clean = sb.run_with_stdin(&["check", "-"], CLEAN);
    clean.expect_code(0);
    let mixed = sb.run_with_stdin(&["check", "-", "sub/shelf.rules"], CLEAN);
    mixed.expect_code(2);
    assert!(
        mixed.stderr.contains("must be the only file"),
        "{}",
        mixed.stderr
    );
}

/// A pack checked beside the assembly that imports it is read twice, as
/// `shelf.rules` and `tests/../shelf.rules`: its errors are reported once,
/// under its own name.
#[test]
fn a_pack_checked_with_its_importer_is_reported_once() {
    let sb = Sandbox::new();
    sb.write("asmc.project", "");
    sb.write(
        "shelf.rules",
        "rule upside_down {\n  category execution\n  message \"{part} upside down on {nowhere}\"\n  repair \"turn {part} over\"\n  place part on expected flipped about +x\n}\n",
    );
    sb.write(
        "tests/a.asm",
        CLEAN.replace("use std", "use std\nuse \"../shelf.rules\""),
    );
    for order in [
        ["tests/a.asm", "shelf.rules"],
        ["shelf.rules", "tests/a.asm"],
    ] {
        let run = sb.run(&["check", order[0], order[1], "--format", "short"]);
        run.expect_code(1);
        assert_eq!(
            run.stdout,
            "shelf.rules:3:35: error[asm::unknown-placeholder]: placeholder `{nowhere}`: `nowhere` names nothing in this rule\n",
            "{order:?}"
        );
    }
}

/// SARIF for code scanning: one result per diagnostic at its exact region,
/// each rule described once.
#[test]
fn check_writes_sarif() {
    let sb = Sandbox::new();
    sb.write("bad.asm", UNKNOWN_PART);
    let run = sb.run(&["check", "bad.asm", "--format", "sarif"]);
    run.expect_code(1);
    let log: Value = serde_json::from_str(&run.stdout).expect("SARIF is JSON");
    assert_eq!(log["version"], "2.1.0");
    let sarif_run = &log["runs"][0];
    assert_eq!(sarif_run["tool"]["driver"]["name"], "asmc");
    assert_eq!(
        sarif_run["tool"]["driver"]["rules"][0]["id"],
        "asm::unknown-part"
    );
    let result = &sarif_run["results"][0];
    assert_eq!(result["ruleId"], "asm::unknown-part");
    assert_eq!(result["level"], "error");
    let loc = &result["locations"][0]["physicalLocation"];
    assert_eq!(loc["artifactLocation"]["uri"], "bad.asm");
    assert_eq!(
        (
            loc["region"]["startLine"].clone(),
            loc["region"]["startColumn"].clone(),
            loc["region"]["endColumn"].clone()
        ),
        (12.into(), 20.into(), 23.into())
    );
    assert!(result["message"]["text"]
        .as_str()
        .unwrap_or("")
        .contains("help: did you mean `pin`?"));
}

#[test]
fn completions_and_man_pages_come_from_the_real_flags() {
    let sb = Sandbox::new();
    let bash = sb.run(&["completions", "bash"]);
    bash.expect_code(0);
    assert!(
        bash.stdout.contains("--stdin-filename"),
        "the check flags are completed"
    );
    sb.run(&["completions", "tcsh"]).expect_code(2);
    let man = sb.run(&["man"]);
    man.expect_code(0);
    assert!(man.stdout.contains(".TH asmc 1"), "{}", man.stdout);
    sb.run(&["man", "--out", "pages"]).expect_code(0);
    assert!(sb.dir.path().join("pages/asmc-check.1").is_file());
}

// ---- explain -----------------------------------------------------------

#[test]
fn explain_prints_the_markdown_with_or_without_the_prefix() {
    let sb = Sandbox::new();
    let doc =
        fs::read_to_string(manifest_dir().join("docs/codes/unknown-part.md")).expect("doc exists");
    let full = sb.run(&["explain", "asm::unknown-part"]);
    full.expect_code(0);
    assert_eq!(full.stdout.trim_end(), doc.trim_end());
    assert!(
        full.stdout.starts_with("# asm::unknown-part"),
        "{}",
        full.stdout
    );
    let bare = sb.run(&["explain", "unknown-part"]);
    bare.expect_code(0);
    assert_eq!(bare.stdout, full.stdout);
}

#[test]
fn explain_unknown_code_exits_2_with_a_suggestion() {
    let sb = Sandbox::new();
    let run = sb.run(&["explain", "unknown-prat"]);
    run.expect_code(2);
    assert!(
        run.stderr.contains("did you mean `unknown-part`?"),
        "{}",
        run.stderr
    );
    assert!(run.stdout.is_empty());
    let far = sb.run(&["explain", "asm::no-such-thing-at-all"]);
    far.expect_code(2);
    assert!(
        far.stderr.contains("--list"),
        "points at --list: {}",
        far.stderr
    );
}

#[test]
fn explain_list_names_every_documented_code_once() {
    let sb = Sandbox::new();
    let run = sb.run(&["explain", "--list"]);
    run.expect_code(0);
    let listed: Vec<String> = run
        .stdout
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .map(str::to_string)
        .collect();
    let mut sorted = listed.clone();
    sorted.sort();
    assert_eq!(
        sorted,
        documented_codes(),
        "--list and docs/codes/ disagree"
    );
    for line in run.stdout.lines() {
        assert!(
            line.split_whitespace().count() > 1,
            "no summary on `{line}`"
        );
    }
    // Every listed code can be explained.
    for code in &listed {
        sb.run(&["explain", code]).expect_code(0);
    }
}

// ---- fmt ---------------------------------------------------------------

#[test]
fn fmt_check_reports_and_leaves_the_file_alone() {
    let sb = Sandbox::new();
    sb.write("messy.asm", UNFORMATTED);
    let run = sb.run(&["fmt", "--check", "messy.asm"]);
    run.expect_code(1);
    assert!(
        run.stdout.contains("messy.asm"),
        "names the file: {}",
        run.stdout
    );
    assert_eq!(
        sb.read("messy.asm"),
        UNFORMATTED.as_bytes(),
        "--check changed the file"
    );
}

#[test]
fn fmt_rewrites_then_check_passes_and_a_second_fmt_changes_nothing() {
    let sb = Sandbox::new();
    sb.write("messy.asm", UNFORMATTED);
    sb.run(&["fmt", "messy.asm"]).expect_code(0);
    let once = sb.read("messy.asm");
    assert_ne!(once, UNFORMATTED.as_bytes());
    let text = String::from_utf8(once.clone()).expect("UTF-8 out");
    assert!(text.contains("// top"), "the comment is kept:\n{text}");
    assert!(
        text.contains("  part base {\n    shape box(10, 10, 10)\n"),
        "canonical layout:\n{text}"
    );
    sb.run(&["fmt", "--check", "messy.asm"]).expect_code(0);
    sb.run(&["fmt", "messy.asm"]).expect_code(0);
    assert_eq!(sb.read("messy.asm"), once, "fmt is not idempotent");
    // The formatted file still checks clean.
    sb.run(&["check", "messy.asm"]).expect_code(0);
}

#[test]
fn fmt_check_passes_on_formatted_files_and_globs() {
    let sb = Sandbox::new();
    sb.write("d/clean.asm", CLEAN);
    sb.write("d/messy.asm", UNFORMATTED);
    let run = sb.run(&["fmt", "--check", "d/*.asm"]);
    run.expect_code(1);
    assert!(
        run.stdout.contains("messy.asm") && !run.stdout.contains("clean.asm"),
        "{}",
        run.stdout
    );
    sb.run(&["fmt", "d/*.asm"]).expect_code(0);
    sb.run(&["fmt", "--check", "d/*.asm"]).expect_code(0);
    assert_eq!(
        sb.read("d/clean.asm"),
        CLEAN.as_bytes(),
        "a formatted file was rewritten"
    );
}

#[test]
fn fmt_leaves_a_file_that_does_not_parse_untouched() {
    let sb = Sandbox::new();
    let broken = "assembly {\n  part x { shape box(1, 1, 1) }\n";
    sb.write("broken.asm", broken);
    let run = sb.run(&["fmt", "broken.asm"]);
    run.expect_code(1);
    assert!(run.stderr.contains("asm::syntax-error"), "{}", run.stderr);
    assert_eq!(sb.read("broken.asm"), broken.as_bytes());
    sb.write("latin1.asm", b"assembly a { title \"caf\xe9\" }\n");
    sb.run(&["fmt", "latin1.asm"]).expect_code(1);
    assert_eq!(sb.read("latin1.asm"), b"assembly a { title \"caf\xe9\" }\n");
}

/// Format-on-save: `fmt -` prints the canonical text of standard input; a
/// buffer that does not parse gives its diagnostic and no text, so the
/// editor keeps what it has.
#[test]
fn fmt_formats_standard_input_to_standard_output() {
    let sb = Sandbox::new();
    sb.write("messy.asm", UNFORMATTED);
    sb.run(&["fmt", "messy.asm"]).expect_code(0);
    let canonical = String::from_utf8(sb.read("messy.asm")).expect("UTF-8");
    let run = sb.run_with_stdin(&["fmt", "-"], UNFORMATTED);
    run.expect_code(0);
    assert_eq!(run.stdout, canonical);
    let check = sb.run_with_stdin(
        &["fmt", "--check", "-", "--stdin-filename", "m.asm"],
        UNFORMATTED,
    );
    check.expect_code(1);
    assert_eq!(check.stdout, "would reformat m.asm\n");
    sb.run_with_stdin(&["fmt", "--check", "-"], &canonical)
        .expect_code(0);
    let broken = sb.run_with_stdin(&["fmt", "-", "--stdin-filename", "b.asm"], "assembly {\n");
    broken.expect_code(1);
    assert!(broken.stdout.is_empty(), "{}", broken.stdout);
    assert!(broken.stderr.contains("b.asm"), "{}", broken.stderr);
}

// ---- help --------------------------------------------------------------

#[test]
fn help_names_the_subcommands() {
    let sb = Sandbox::new();
    let run = sb.run(&["--help"]);
    run.expect_code(0);
    for word in ["check", "fmt", "explain", "Usage"] {
        assert!(
            run.stdout.contains(word),
            "`{word}` missing from --help:\n{}",
            run.stdout
        );
    }
    let version = sb.run(&["--version"]);
    version.expect_code(0);
    assert!(
        version.stdout.contains(env!("CARGO_PKG_VERSION")),
        "{}",
        version.stdout
    );
}

#[test]
fn check_help_names_its_options() {
    let sb = Sandbox::new();
    let run = sb.run(&["check", "--help"]);
    run.expect_code(0);
    for word in [
        "--format", "--deny", "human", "json", "github", "warnings", "FILES",
    ] {
        assert!(
            run.stdout.contains(word),
            "`{word}` missing from check --help:\n{}",
            run.stdout
        );
    }
    let fmt = sb.run(&["fmt", "--help"]);
    fmt.expect_code(0);
    assert!(fmt.stdout.contains("--check"), "{}", fmt.stdout);
    let explain = sb.run(&["explain", "--help"]);
    explain.expect_code(0);
    assert!(explain.stdout.contains("--list"), "{}", explain.stdout);
}

/// `asmc graph | head -c 10`: the reader hangs up after a few bytes; asmc
/// must end without a panic message.
#[test]
fn a_closed_stdout_ends_the_command_quietly() {
    use std::io::Read;
    use std::process::Stdio;
    let mut child = Command::new(env!("CARGO_BIN_EXE_asmc"))
        .args(["graph", "--format", "json"])
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/toy_car/toy_car.asm"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("asmc starts");
    let mut first = [0u8; 10];
    child
        .stdout
        .take()
        .expect("stdout is piped")
        .read_exact(&mut first)
        .expect("asmc writes the graph");
    let output = child.wait_with_output().expect("asmc ends");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!stderr.contains("panicked"), "stderr: {stderr}");
    assert_ne!(output.status.code(), Some(101), "a panic's exit code");
}

#[test]
fn serve_refuses_an_unguarded_remote_listener_and_an_empty_token() {
    let sb = Sandbox::new();
    let base = ["serve", "--tables", "t.json", "--model", "m.onnx"];
    let remote = [&base[..], &["--listen", "0.0.0.0:0", "--allow-remote"]].concat();
    let run = sb.run(&remote);
    run.expect_code(2);
    assert!(
        run.stderr.contains("needs a token") && run.stderr.contains("--token-file"),
        "{}",
        run.stderr
    );
    let run = sb.run(&[&base[..], &["--token", ""]].concat());
    run.expect_code(2);
    assert!(run.stderr.contains("empty"), "{}", run.stderr);
    sb.write("token.txt", "\n");
    let run = sb.run(&[&remote[..], &["--token-file", "token.txt"]].concat());
    run.expect_code(2);
    assert!(run.stderr.contains("empty"), "{}", run.stderr);
    // With a token from a file it gets as far as the (missing) tables.
    sb.write("token.txt", "s3cret\n");
    let run = sb.run(&[&remote[..], &["--token-file", "token.txt"]].concat());
    run.expect_code(2);
    assert!(run.stderr.contains("t.json"), "{}", run.stderr);
}

/// Files a pull request can contain must not hang asmc: a mesh that is a
/// FIFO, links that lead a directory walk in circles, a previous build's
/// manifest that is a link to `/dev/zero`.
#[cfg(unix)]
#[test]
fn fifos_link_loops_and_endless_files_do_not_hang() {
    let sb = Sandbox::new();
    let dir = sb.dir.path();
    sb.write(
        "a/box.asm",
        "assembly a {\n  units mm\n  part base { mesh \"base.stl\" }\n  start base\n}\n",
    );
    let fifo = std::ffi::CString::new(dir.join("a/base.stl").to_str().unwrap()).unwrap();
    // SAFETY: a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(fifo.as_ptr(), 0o600) }, 0);
    std::os::unix::fs::symlink(dir.join("a"), dir.join("a/loop")).unwrap();
    std::os::unix::fs::symlink(dir, dir.join("a/up")).unwrap();
    let run = sb.run(&["check", "a"]);
    run.expect_code(1);
    assert!(run.stdout.contains("not a regular file"), "{}", run.stdout);
    assert!(run.stderr.contains("checked 1 file"), "{}", run.stderr);
    let run = sb.run(&["test", "a"]);
    assert!(run.stdout.contains("BROKEN"), "{}", run.stdout);
    // A build directory whose manifest is a link to an endless file.
    sb.write(
        "b.asm",
        "assembly b {\n  units mm\n  part base { shape box(10, 10, 10) }\n  start base\n}\n",
    );
    fs::create_dir(dir.join("out")).unwrap();
    std::os::unix::fs::symlink("/dev/zero", dir.join("out/manifest.json")).unwrap();
    let run = sb.run(&["build", "b.asm", "-o", "out", "--samples", "1"]);
    assert!(run.code.is_some(), "{}", run.stderr);
}
