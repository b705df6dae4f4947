//! An interrupted `asmc build` leaves the previous complete build or the
//! new one, never a mix, and the manifest says which: the binary is killed
//! at several points of a build of the drawer with many render jobs, and
//! the directory checked against its manifest each time.

use sha2::{Digest, Sha256};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Waits until the build starts writing (its staging folder appears
/// beside `out`; a killed run's may be there already) or ends.
fn writing_starts(child: &mut std::process::Child, out: &Path) -> Instant {
    let parent = out.parent().expect("parent");
    let staging = parent.join(format!(
        ".{}.asmc-stage-{}",
        out.file_name().expect("name").to_string_lossy(),
        child.id()
    ));
    loop {
        if staging.exists() || child.try_wait().expect("poll").is_some() {
            return Instant::now();
        }
        std::thread::sleep(Duration::from_micros(200));
    }
}

fn drawer() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/drawer/drawer.asm")
}

/// Render jobs per state of the new build: some 100 MB of jobs (about 75
/// bytes an image), so that writing takes long enough to be interrupted at
/// chosen points.
const SAMPLES: u32 = 15000;

fn build(out: &Path, samples: u32) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_asmc"))
        .args(["build", "--samples", &samples.to_string(), "-o"])
        .arg(out)
        .arg(drawer())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start asmc build")
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Every file under `dir`, relative.
fn files(dir: &Path) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("read dir").flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).expect("below dir");
                out.insert(rel.display().to_string());
            }
        }
    }
    out
}

/// Checks `out` against its manifest: every listed output with its hash,
/// nothing else but the manifest and the user's file. Returns the build id.
#[track_caller]
fn consistent_build(out: &Path) -> String {
    let text = std::fs::read_to_string(out.join("manifest.json")).expect("a manifest");
    let m: serde_json::Value = serde_json::from_str(&text).expect("a complete manifest");
    let mut expected: BTreeSet<String> = ["manifest.json".into(), "notes.txt".into()].into();
    for o in m["outputs"].as_array().expect("outputs") {
        let path = o["path"].as_str().expect("path");
        let bytes = std::fs::read(out.join(path)).unwrap_or_else(|e| panic!("{path}: {e}"));
        assert_eq!(
            bytes.len() as u64,
            o["bytes"].as_u64().expect("bytes"),
            "{path}"
        );
        assert_eq!(hex(&Sha256::digest(&bytes)), o["sha256"], "{path}: hash");
        expected.insert(path.to_string());
    }
    assert_eq!(files(out), expected, "files beside the manifest's");
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).expect("the user's file"),
        "mine\n"
    );
    m["build_id"].as_str().expect("build id").to_string()
}

#[test]
fn a_killed_build_leaves_the_old_build_or_the_new_one() {
    let tmp = tempfile::tempdir().expect("temporary directory");
    let out = tmp.path().join("build");
    assert!(build(&out, 1).wait().expect("wait").success());
    std::fs::write(out.join("notes.txt"), "mine\n").expect("the user's file");
    let old = consistent_build(&out);

    // A whole run of the new build, its writing timed, to place the kills.
    let scratch = tmp.path().join("scratch");
    let mut child = build(&scratch, SAMPLES);
    let writing = writing_starts(&mut child, &scratch);
    assert!(child.wait().expect("wait").success());
    let write_time = writing.elapsed();
    std::fs::write(scratch.join("notes.txt"), "mine\n").expect("write");
    let new = consistent_build(&scratch);
    assert_ne!(old, new, "different samples, different builds");
    std::fs::remove_dir_all(&scratch).expect("remove scratch");

    let mut seen = BTreeSet::new();
    let mut interrupted = 0;
    for percent in [0u32, 25, 50, 75, 90, 95, 98, 100, 105, 200] {
        let mut child = build(&out, SAMPLES);
        let writing = writing_starts(&mut child, &out);
        std::thread::sleep((write_time * percent / 100).saturating_sub(writing.elapsed()));
        let _ = child.kill();
        let status = child.wait().expect("wait");
        interrupted += usize::from(!status.success());
        let id = consistent_build(&out);
        assert!(
            id == old || id == new,
            "killed at {percent}% of writing: build id {id} is neither the old nor the new build"
        );
        let which = if id == old { "old" } else { "new" };
        eprintln!("killed at {percent}% of writing ({status}): the {which} build");
        seen.insert(which);
        // Back to the old build for the next kill, when it got through.
        if id == new {
            assert!(build(&out, 1).wait().expect("wait").success());
            assert_eq!(consistent_build(&out), old);
        }
    }
    assert!(seen.contains("old"), "no kill landed before the swap");
    assert!(
        interrupted >= 5,
        "only {interrupted} kills interrupted a build"
    );

    // The next complete build tidies what the killed ones left beside it.
    assert!(build(&out, SAMPLES).wait().expect("wait").success());
    assert_eq!(consistent_build(&out), new);
    let beside: Vec<String> = std::fs::read_dir(tmp.path())
        .expect("read tmp")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(beside, ["build"], "left beside the build directory");
}
