//! `asmc visibility`, the renderer's pre-screen, as the renderer drives it:
//! one process, frames in, pixel counts out, an error answered without
//! ending the process.

use std::io::Write;
use std::process::{Command, Stdio};

fn run(input: &str) -> (Vec<serde_json::Value>, i32) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_asmc"))
        .arg("visibility")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start asmc visibility");
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let lines = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).expect("each answer is one JSON line"))
        .collect();
    (lines, out.status.code().unwrap())
}

#[test]
fn counts_the_drawer_parts_a_camera_sees_and_answers_errors_in_line() {
    let dir = tempfile::tempdir().unwrap();
    let build = dir.path().join("build");
    let status = Command::new(env!("CARGO_BIN_EXE_asmc"))
        .args([
            "build",
            "examples/drawer/drawer.asm",
            "--samples",
            "1",
            "-o",
        ])
        .arg(&build)
        .status()
        .unwrap();
    assert!(status.success());
    let mesh = |name: &str| build.join("meshes").join(name).display().to_string();
    // The camera 1 m above the origin looking straight down (OpenCV axes:
    // z forward = world -z, y down = world -y) at the drawer's bottom panel
    // (276 x 250 mm, about 55 x 50 px): it shows; the same panel 2 m
    // behind the camera does not.
    let down = "[[1,0,0,0],[0,-1,0,0],[0,0,-1,1],[0,0,0,1]]";
    let behind = "[[1,0,0,0],[0,1,0,0],[0,0,1,3],[0,0,0,1]]";
    let frame = format!(
        r#"{{"width":128,"height":128,"K":[[200,0,64],[0,200,64],[0,0,1]],"world_from_cam":{down},"objects":[{{"id":1,"mesh":"{}"}},{{"id":2,"mesh":"{}","pose":{behind}}}]}}"#,
        mesh("bottom.stl"),
        mesh("bottom.stl"),
    );
    let missing = r#"{"width":8,"height":8,"K":[[8,0,4],[0,8,4],[0,0,1]],"world_from_cam":[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]],"objects":[{"id":7,"mesh":"/no/such/part.stl"}]}"#;
    let (answers, code) = run(&format!("{frame}\nnot json\n\n{missing}\n{frame}\n"));
    assert_eq!(code, 0);
    assert_eq!(answers.len(), 4, "{answers:?}");
    let first = &answers[0]["pixels"];
    assert!(first["1"].as_u64().unwrap() > 100, "{first}");
    assert_eq!(first["2"], 0);
    assert!(answers[1]["error"]
        .as_str()
        .unwrap()
        .starts_with("line 2: "));
    let err = answers[2]["error"].as_str().unwrap();
    assert!(
        err.starts_with("line 4: object 7: ") && err.contains("/no/such/part.stl"),
        "{err}"
    );
    // The cached mesh gives the same count the second time.
    assert_eq!(answers[3], answers[0]);
}
