//! Paths in sources stay inside the project directory unless
//! `--allow-outside` is given (docs/language.md, `asmc explain
//! outside-project`), through every command that reads sources.

use std::path::Path;
use std::process::{Command, Output};

const TETRAHEDRON: &str = "solid t\n\
facet normal 0 0 -1\nouter loop\nvertex 0 0 0\nvertex 0 10 0\nvertex 10 0 0\nendloop\nendfacet\n\
facet normal 0 -1 0\nouter loop\nvertex 0 0 0\nvertex 10 0 0\nvertex 0 0 10\nendloop\nendfacet\n\
facet normal -1 0 0\nouter loop\nvertex 0 0 0\nvertex 0 0 10\nvertex 0 10 0\nendloop\nendfacet\n\
facet normal 1 1 1\nouter loop\nvertex 10 0 0\nvertex 0 10 0\nvertex 0 0 10\nendloop\nendfacet\n\
endsolid t\n";

fn assembly(use_line: &str, mesh: &str) -> String {
    format!(
        "{use_line}\nassembly a {{\n  connector peg fits hole\n  part base {{\n    mesh \"{mesh}\"\n    \
         mount h: hole at (0, 0, 5) facing +z\n  }}\n  part peg {{\n    shape cylinder(r: 1, h: 4)\n    \
         mount foot: peg at (0, 0, -2) facing -z\n  }}\n  start base\n  \
         step s \"Insert the peg\" {{ mount peg.foot on base.h }}\n}}\n"
    )
}

fn asmc(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_asmc"))
        .args(args)
        .current_dir(dir)
        .env("NO_COLOR", "1")
        .output()
        .expect("run asmc")
}

#[track_caller]
fn expect(out: &Output, code: i32, stdout_has: &str) {
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert_eq!(
        out.status.code(),
        Some(code),
        "stdout:\n{stdout}\nstderr:\n{stderr}"
    );
    assert!(
        stdout.contains(stdout_has) || stderr.contains(stdout_has),
        "`{stdout_has}` not in\n{stdout}\n{stderr}"
    );
}

/// A folder with `proj/main.asm` naming `mesh`, and `outside.stl` and
/// `outside.rules` beside `proj/`.
fn project(use_line: &str, mesh: &str) -> tempfile::TempDir {
    let tmp = tempfile::tempdir().expect("temporary directory");
    std::fs::create_dir_all(tmp.path().join("proj/meshes")).expect("mkdir");
    std::fs::write(tmp.path().join("outside.stl"), TETRAHEDRON).expect("write");
    std::fs::write(tmp.path().join("proj/meshes/inside.stl"), TETRAHEDRON).expect("write");
    std::fs::write(
        tmp.path().join("outside.rules"),
        "rule skip_it { category execution omit }\n",
    )
    .expect("write");
    std::fs::write(tmp.path().join("proj/main.asm"), assembly(use_line, mesh)).expect("write");
    tmp
}

#[test]
fn a_path_inside_the_project_builds() {
    let tmp = project("use std", "meshes/../meshes/inside.stl");
    expect(
        &asmc(tmp.path(), &["build", "proj/main.asm", "-o", "out"]),
        0,
        "built a",
    );
}

#[test]
fn every_command_that_reads_sources_refuses_a_mesh_outside_unless_allowed() {
    let tmp = project("use std", "../outside.stl");
    let code = "asm::outside-project";
    expect(&asmc(tmp.path(), &["check", "proj/main.asm"]), 1, code);
    expect(
        &asmc(tmp.path(), &["build", "proj/main.asm", "-o", "out"]),
        1,
        code,
    );
    assert!(!tmp.path().join("out").exists(), "a refused build wrote");
    expect(&asmc(tmp.path(), &["graph", "proj/main.asm"]), 1, code);
    expect(
        &asmc(tmp.path(), &["preview", "proj/main.asm", "-o", "pv"]),
        1,
        code,
    );
    let allowed = ["--allow-outside"];
    expect(
        &asmc(
            tmp.path(),
            &[&["check", "proj/main.asm"][..], &allowed].concat(),
        ),
        0,
        "0 errors",
    );
    expect(
        &asmc(
            tmp.path(),
            &[&["build", "proj/main.asm", "-o", "out"][..], &allowed].concat(),
        ),
        0,
        "built a",
    );
    expect(
        &asmc(
            tmp.path(),
            &[&["graph", "proj/main.asm"][..], &allowed].concat(),
        ),
        0,
        "digraph",
    );
}

#[test]
fn absolute_and_climbing_imports_are_refused() {
    let tmp = project("use \"../outside.rules\"", "meshes/inside.stl");
    expect(
        &asmc(tmp.path(), &["check", "proj/main.asm"]),
        1,
        "`..` climbs out of the project",
    );
    let abs = tmp.path().join("outside.rules");
    let tmp2 = project(&format!("use \"{}\"", abs.display()), "meshes/inside.stl");
    expect(
        &asmc(tmp2.path(), &["check", "proj/main.asm"]),
        1,
        "an absolute path",
    );
    expect(
        &asmc(tmp2.path(), &["check", "--allow-outside", "proj/main.asm"]),
        0,
        "0 errors",
    );
}

#[cfg(unix)]
#[test]
fn a_symbolic_link_out_of_the_project_is_refused() {
    let tmp = project("use std", "meshes/link.stl");
    std::os::unix::fs::symlink(
        tmp.path().join("outside.stl"),
        tmp.path().join("proj/meshes/link.stl"),
    )
    .expect("symlink");
    expect(
        &asmc(tmp.path(), &["check", "proj/main.asm"]),
        1,
        "a symbolic link leads out of the project",
    );
    expect(
        &asmc(tmp.path(), &["check", "--allow-outside", "proj/main.asm"]),
        0,
        "0 errors",
    );
}

#[test]
fn a_marker_file_makes_its_folder_the_project() {
    let tmp = project("use \"../outside.rules\"", "meshes/inside.stl");
    let run = || asmc(tmp.path(), &["check", "proj/main.asm"]);
    expect(&run(), 1, "asm::outside-project");
    std::fs::write(tmp.path().join("asmc.project"), "").expect("marker");
    expect(&run(), 0, "0 errors");
}

#[test]
fn pack_tests_take_allow_outside_too() {
    let tmp = tempfile::tempdir().expect("temporary directory");
    std::fs::create_dir_all(tmp.path().join("packs/tests")).expect("mkdir");
    std::fs::write(
        tmp.path().join("packs/mine.rules"),
        "rule skip_it { category execution omit }\n",
    )
    .expect("write");
    std::fs::write(
        tmp.path().join("packs/tests/t.asm"),
        assembly("use \"../mine.rules\"", "t.stl"),
    )
    .expect("write");
    std::fs::write(tmp.path().join("packs/tests/t.stl"), TETRAHEDRON).expect("write");
    let refused = asmc(tmp.path(), &["test", "packs/tests"]);
    expect(&refused, 1, "asm::outside-project");
    let allowed = asmc(tmp.path(), &["test", "packs/tests", "--allow-outside"]);
    expect(&allowed, 1, "NEW");
    assert!(
        !String::from_utf8_lossy(&allowed.stdout).contains("BROKEN"),
        "{}",
        String::from_utf8_lossy(&allowed.stdout)
    );
}
