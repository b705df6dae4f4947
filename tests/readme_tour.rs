//! The README's "5-minute tour" runs as written: every `asmc` line of its
//! shell block, in a copy of the folders it names, with the exit status a
//! reader is told to expect; `ls` shows what its comment lists; and the
//! report printed under the block is what `asmc check` prints.

use std::path::Path;
use std::process::Command;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("create folder");
    for entry in std::fs::read_dir(from).expect("read folder") {
        let entry = entry.expect("entry");
        let target = to.join(entry.file_name());
        if entry.file_type().expect("type").is_dir() {
            copy_tree(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), &target).expect("copy file");
        }
    }
}

/// The code blocks of the tour section, in order.
fn tour_blocks() -> Vec<String> {
    let readme = std::fs::read_to_string(root().join("README.md")).expect("README.md");
    let start = readme.find("## A 5-minute tour").expect("the tour section");
    let section = &readme[start..];
    let section = &section[..section[3..].find("\n## ").map_or(section.len(), |i| i + 3)];
    section
        .split("```")
        .skip(1)
        .step_by(2)
        .map(|b| b.split_once('\n').map_or("", |(_, body)| body).to_string())
        .collect()
}

#[test]
fn the_readme_tour_runs_as_written() {
    let blocks = tour_blocks();
    let (commands, report) = (&blocks[0], &blocks[1]);
    let dir = tempfile::tempdir().expect("tempdir");
    for folder in ["examples", "rules", "tests/fixtures/check"] {
        copy_tree(&root().join(folder), &dir.path().join(folder));
    }
    let bin = dir.path().join("bin");
    std::fs::create_dir(&bin).expect("bin");
    std::os::unix::fs::symlink(env!("CARGO_BIN_EXE_asmc"), bin.join("asmc")).expect("link");
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let mut ran = 0;
    for line in commands.lines() {
        let (command, comment) = line.split_once(" #").unwrap_or((line, ""));
        let command = command.trim();
        if command.is_empty() || command.starts_with("cargo ") || command.starts_with("alias ") {
            continue;
        }
        let out = Command::new("sh")
            .args(["-c", command])
            .current_dir(dir.path())
            .env("PATH", &path)
            .env("NO_COLOR", "1")
            .output()
            .expect("run the line");
        let stdout = String::from_utf8_lossy(&out.stdout);
        let expected = if comment.contains("mistake") { 1 } else { 0 };
        assert_eq!(
            out.status.code(),
            Some(expected),
            "`{command}`\n{stdout}\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        if let Some(listed) = command.strip_prefix("ls ") {
            for name in comment.split_whitespace() {
                let name = name.trim_end_matches('/');
                assert!(
                    dir.path().join(listed.trim()).join(name).exists(),
                    "`{command}` shows no {name}"
                );
            }
        }
        if comment.contains("mistake") {
            let trimmed = |t: &str| t.lines().map(str::trim_end).collect::<Vec<_>>().join("\n");
            assert_eq!(
                trimmed(&stdout),
                trimmed(report),
                "the README's report differs from what `{command}` prints"
            );
        }
        ran += 1;
    }
    assert!(ran >= 7, "only {ran} tour lines ran");
}
