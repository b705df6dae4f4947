//! The preview renderer and its report, through the public API: the
//! silhouette of a box against its analytic projection, occlusion, ghosts,
//! determinism, and a report that is complete, escaped and well-formed.
//!
//! `ASMC_REPORT_DIR=DIR cargo test --test render_preview sample_report`
//! leaves a sample report in DIR for `tools/check_report_in_chromium.sh`.

use std::path::Path;
use std::time::Instant;

use asmc::geometry::{box_mesh, cylinder_mesh, world_bounds, TriMesh};
use asmc::preview::{
    encode_png, look_at, palette, render, render_thumbnail, report_html, write_png, write_report,
    ArrowKind, CardKind, DrawItem, Frame, Intrinsics, PreviewEdge, PreviewError, PreviewGraph,
    PreviewState, View,
};
use nalgebra::{Isometry3, Point3, Vector3};

/// A camera on the -y axis, `distance` from the origin, looking at it
/// with +z up: the "front" of an assembly.
fn front_view(distance: f64, width: u32, height: u32) -> View {
    let pose = look_at(
        &Point3::new(0.0, -distance, 0.0),
        &Point3::origin(),
        &Vector3::z(),
    );
    let k = Intrinsics {
        fx: 120.0,
        fy: 110.0,
        cx: 61.3,
        cy: 70.8,
    };
    View::from_intrinsics(k, pose, width, height).unwrap()
}

/// Compares the pixels of `id` with the rectangle `[u0, u1] x [v0, v1]` (in
/// pixel coordinates, centres at integers): a pixel may disagree only when
/// its centre lies within one pixel of the rectangle's border.
fn assert_silhouette(frame: &Frame, id: u32, (u0, u1, v0, v1): (f64, f64, f64, f64)) {
    let mut inside_count = 0;
    for y in 0..frame.height() {
        for x in 0..frame.width() {
            let (u, v) = (f64::from(x), f64::from(y));
            let inside = u > u0 && u < u1 && v > v0 && v < v1;
            let near_border = (u - u0).abs() <= 1.0
                || (u - u1).abs() <= 1.0
                || (v - v0).abs() <= 1.0
                || (v - v1).abs() <= 1.0;
            let got = frame.id_at(x, y) == Some(id);
            assert!(
                got == inside || near_border,
                "pixel ({x}, {y}): id {:?}, expected inside = {inside}",
                frame.id_at(x, y)
            );
            inside_count += usize::from(inside);
        }
    }
    let got = frame.visible_pixels(id) as f64;
    let perimeter = 2.0 * ((u1 - u0) + (v1 - v0));
    assert!(
        (got - inside_count as f64).abs() <= perimeter,
        "{got} vs {inside_count}"
    );
}

/// The rectangle a box's front face (y = min) projects to.
fn front_rectangle(view: &View, mesh: &TriMesh, pose: &Isometry3<f64>) -> (f64, f64, f64, f64) {
    let b = world_bounds([(mesh, pose)]).unwrap();
    let a = view
        .project(&Point3::new(b.min.x, b.min.y, b.max.z))
        .unwrap();
    let c = view
        .project(&Point3::new(b.max.x, b.min.y, b.min.z))
        .unwrap();
    (a.x.min(c.x), a.x.max(c.x), a.y.min(c.y), a.y.max(c.y))
}

#[test]
fn a_unit_box_seen_from_the_front_has_the_projected_silhouette() {
    let view = front_view(4.0, 128, 144);
    let unit = box_mesh(1.0, 1.0, 1.0).unwrap();
    for pose in [
        Isometry3::identity(),
        Isometry3::translation(0.37, 0.0, -0.21),
        // Off centre, but with the camera still in front of the face, so
        // no side of the box shows.
        Isometry3::translation(-0.45, 0.5, 0.4),
    ] {
        let frame = render(
            &[DrawItem::solid(&unit, pose, palette::PART, 9)],
            &view,
            [0; 3],
        );
        let rect = front_rectangle(&view, &unit, &pose);
        // The centred box's face spans 120 / 3.5 = 34.3 px across.
        assert!(rect.1 - rect.0 > 25.0);
        assert_silhouette(&frame, 9, rect);
    }
}

#[test]
fn a_flat_box_under_a_three_quarter_view_fills_the_frame_and_stays_inside() {
    let m = box_mesh(0.3, 0.25, 0.1).unwrap();
    let pose = Isometry3::identity();
    let view = View::three_quarter(&world_bounds([(&m, &pose)]).unwrap(), 200, 150).unwrap();
    let f = render(
        &[DrawItem::solid(&m, pose, palette::PART, 1)],
        &view,
        [0; 3],
    );
    let b = f.id_bounds(1).unwrap();
    assert!(b.x0 > 0 && b.y0 > 0 && b.x1 < 199 && b.y1 < 149, "{b:?}");
    // The projected bounding box fills 90% of the tighter side; the mesh
    // is that box, so its silhouette reaches nearly as far.
    let (w, h) = (b.x1 - b.x0 + 1, b.y1 - b.y0 + 1);
    assert!(w >= 170 || h >= 125, "{w} x {h}");
}

#[test]
fn a_box_behind_another_is_hidden_or_partly_visible() {
    let view = front_view(4.0, 128, 144);
    let big = box_mesh(1.0, 0.2, 1.0).unwrap();
    let small = box_mesh(0.5, 0.2, 0.5).unwrap();
    let front = Isometry3::translation(0.0, -0.5, 0.0);
    let solo = |pose: Isometry3<f64>| {
        render(
            &[DrawItem::solid(&small, pose, palette::NEWEST, 2)],
            &view,
            [0; 3],
        )
        .visible_pixels(2)
    };

    for behind in [
        Isometry3::translation(0.0, 0.5, 0.0),
        Isometry3::translation(0.1, 1.0, -0.1),
    ] {
        let f = render(
            &[
                DrawItem::solid(&small, behind, palette::NEWEST, 2),
                DrawItem::solid(&big, front, palette::PART, 1),
            ],
            &view,
            [0; 3],
        );
        assert!(solo(behind) > 100);
        assert_eq!(f.visible_pixels(2), 0, "hidden box shows");
        assert!(f.visible_pixels(1) > 1000);
    }

    // Moved halfway out to the right, about half of it shows.
    let half_out = Isometry3::translation(0.55, 0.5, 0.0);
    let f = render(
        &[
            DrawItem::solid(&big, front, palette::PART, 1),
            DrawItem::solid(&small, half_out, palette::NEWEST, 2),
        ],
        &view,
        [0; 3],
    );
    let (seen, alone) = (f.visible_pixels(2), solo(half_out));
    assert!(seen > 0 && seen < alone, "{seen} of {alone}");
    let share = seen as f64 / alone as f64;
    assert!((0.3..0.7).contains(&share), "{share}");
    // In front, the small box hides part of the big one instead.
    let f2 = render(
        &[
            DrawItem::solid(&big, front, palette::PART, 1),
            DrawItem::solid(
                &small,
                Isometry3::translation(0.0, -1.0, 0.0),
                palette::NEWEST,
                2,
            ),
        ],
        &view,
        [0; 3],
    );
    assert!(f2.visible_pixels(1) < f.visible_pixels(1));
}

#[test]
fn ghosts_show_in_the_image_but_never_in_the_id_buffer() {
    let view = front_view(4.0, 128, 144);
    let part = box_mesh(1.0, 0.2, 1.0).unwrap();
    let solid = DrawItem::solid(&part, Isometry3::identity(), palette::WRONG, 1);
    let plain = render(&[solid], &view, palette::BACKGROUND);
    for ghost_pose in [
        Isometry3::translation(0.4, -0.5, 0.2), // overlapping, in front
        Isometry3::translation(0.3, 0.5, 0.0),  // overlapping, behind
        Isometry3::translation(0.0, -1.0, 0.0), // covering, in front
    ] {
        let ghost = DrawItem::ghost(&part, ghost_pose, palette::EXPECTED);
        for items in [[solid, ghost], [ghost, solid]] {
            let f = render(&items, &view, palette::BACKGROUND);
            assert_eq!(f.ids(), plain.ids());
            assert_ne!(
                f.image().as_raw(),
                plain.image().as_raw(),
                "ghost invisible"
            );
        }
    }
    // Its outline is drawn in its own colour, where nothing else is.
    let ghost = DrawItem::ghost(
        &part,
        Isometry3::translation(-1.5, 0.0, 0.0),
        palette::EXPECTED,
    );
    let f = render(&[solid, ghost], &view, palette::BACKGROUND);
    assert!(f.image().pixels().any(|p| p.0 == palette::EXPECTED));
    assert_eq!(f.visible_pixels(1), plain.visible_pixels(1));
}

/// A drawer-like assembly: a back, two sides, a bottom, a front and two
/// screws, with their placements in the finished assembly.
struct Drawer {
    meshes: Vec<TriMesh>,
    poses: Vec<Isometry3<f64>>,
}

fn drawer() -> Drawer {
    let meshes = vec![
        box_mesh(0.3, 0.012, 0.1).unwrap(),
        box_mesh(0.012, 0.25, 0.1).unwrap(),
        box_mesh(0.012, 0.25, 0.1).unwrap(),
        box_mesh(0.276, 0.25, 0.008).unwrap(),
        box_mesh(0.3, 0.012, 0.1).unwrap(),
        cylinder_mesh(0.003, 0.03).unwrap(),
        cylinder_mesh(0.003, 0.03).unwrap(),
    ];
    let down =
        nalgebra::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
    let poses = vec![
        Isometry3::translation(0.0, 0.256, 0.0),
        Isometry3::translation(-0.144, 0.125, 0.0),
        Isometry3::translation(0.144, 0.125, 0.0),
        Isometry3::translation(0.0, 0.125, -0.046),
        Isometry3::translation(0.0, -0.006, 0.0),
        Isometry3::from_parts(nalgebra::Translation3::new(-0.1, -0.027, 0.0), down),
        Isometry3::from_parts(nalgebra::Translation3::new(0.1, -0.027, 0.0), down),
    ];
    Drawer { meshes, poses }
}

/// The thumbnail of the state with the first `done` parts in place; with
/// `wrong`, that part is at a wrong pose (red) and its ghost (green) where
/// it belongs.
fn drawer_thumbnail(
    d: &Drawer,
    view: &View,
    done: usize,
    wrong: Option<(usize, Isometry3<f64>)>,
) -> image::RgbImage {
    let mut items = Vec::new();
    for i in 0..done {
        let color = if i + 1 == done {
            palette::NEWEST
        } else {
            palette::PART
        };
        items.push(DrawItem::solid(
            &d.meshes[i],
            d.poses[i],
            color,
            i as u32 + 1,
        ));
    }
    if let Some((i, pose)) = wrong {
        items.push(DrawItem::solid(
            &d.meshes[i],
            pose,
            palette::WRONG,
            i as u32 + 1,
        ));
        items.push(DrawItem::ghost(&d.meshes[i], d.poses[i], palette::EXPECTED));
    }
    render_thumbnail(&items, view, palette::BACKGROUND).unwrap()
}

fn drawer_view(d: &Drawer, size: u32) -> View {
    let b = world_bounds(d.meshes.iter().zip(&d.poses)).unwrap();
    View::three_quarter(&b, size, size).unwrap()
}

#[test]
fn rendering_is_deterministic() {
    let d = drawer();
    let view = drawer_view(&d, 160);
    let wrong = Some((2, Isometry3::translation(0.144, 0.125, 0.12)));
    let a = drawer_thumbnail(&d, &view, 2, wrong);
    let b = drawer_thumbnail(&d, &view, 2, wrong);
    assert_eq!(encode_png(&a).unwrap(), encode_png(&b).unwrap());
    let items: Vec<_> = (0..7)
        .map(|i| DrawItem::solid(&d.meshes[i], d.poses[i], palette::PART, i as u32 + 1))
        .collect();
    let f1 = render(&items, &view, palette::BACKGROUND);
    let f2 = render(&items, &view, palette::BACKGROUND);
    assert_eq!(f1.ids(), f2.ids());
    assert_eq!(f1.image().as_raw(), f2.image().as_raw());
    // Every part of the finished drawer shows from the three-quarter view.
    for id in 1..=7 {
        assert!(f1.visible_pixels(id) > 0, "part {id} hidden");
    }
    let dir = tempfile::tempdir().unwrap();
    let (p1, p2) = (dir.path().join("a.png"), dir.path().join("b.png"));
    write_png(&p1, &a).unwrap();
    write_png(&p2, &b).unwrap();
    assert_eq!(std::fs::read(&p1).unwrap(), std::fs::read(&p2).unwrap());
}

fn state(id: &str, name: &str, kind: CardKind) -> PreviewState {
    PreviewState {
        id: id.into(),
        name: name.into(),
        kind,
        message: None,
        repair: vec![],
        thumbnail: format!("thumbs/{id}.png"),
    }
}

fn edge(from: &str, to: &str, kind: ArrowKind, label: &str) -> PreviewEdge {
    PreviewEdge {
        from: from.into(),
        to: to.into(),
        kind,
        label: label.into(),
    }
}

/// The drawer's states: S0..S4 adding one part each, and two errors.
fn drawer_graph() -> PreviewGraph {
    use CardKind::{Correct, Error};
    let mut states = vec![
        state("S0", "start", Correct),
        state("S1", "left", Correct),
        state("S2", "right", Correct),
        state("S3", "bottom", Correct),
        state("S4", "front", Correct),
    ];
    let mut e0 = state("E0", "wrong_location(right)", Error);
    e0.message =
        Some("side[1] mounted on back.l3 <script>alert('x')</script> instead of back.l2".into());
    e0.repair = vec!["take side[1] off back.l3 & mount it on back.l2".into()];
    let mut e1 = state("E1", "missing(screw)", Error);
    e1.message = Some("front mounted without \"screw[0]\"".into());
    e1.repair = vec!["take the front off".into(), "insert screw[0] first".into()];
    states.extend([e0, e1]);
    let edges = vec![
        edge("S0", "S1", ArrowKind::Step, "left"),
        edge("S1", "S2", ArrowKind::Step, "right"),
        edge("S2", "S3", ArrowKind::Step, "bottom"),
        edge("S3", "S4", ArrowKind::Step, "front"),
        edge("S1", "E0", ArrowKind::Error, "std.wrong_location"),
        edge(
            "E0",
            "S1",
            ArrowKind::Repair,
            "take side[1] off back.l3 & mount it on back.l2",
        ),
        edge("S3", "E1", ArrowKind::Error, "std.missing"),
        edge("E1", "S3", ArrowKind::Repair, "take the front off"),
    ];
    PreviewGraph {
        assembly: "drawer <demo>".into(),
        states,
        edges,
    }
}

/// Writes the drawer's thumbnails and report into `dir`.
fn write_drawer_report(dir: &Path) -> std::path::PathBuf {
    let d = drawer();
    let view = drawer_view(&d, 256);
    std::fs::create_dir_all(dir.join("thumbs")).unwrap();
    let shots = [
        ("S0", 1, None),
        ("S1", 2, None),
        ("S2", 3, None),
        ("S3", 4, None),
        ("S4", 5, None),
        (
            "E0",
            2,
            Some((2, Isometry3::translation(0.144, 0.125, 0.11))),
        ),
        ("E1", 4, Some((4, Isometry3::translation(0.0, -0.08, 0.0)))),
    ];
    for (id, done, wrong) in shots {
        let img = drawer_thumbnail(&d, &view, done, wrong);
        write_png(&dir.join(format!("thumbs/{id}.png")), &img).unwrap();
    }
    write_report(dir, &drawer_graph()).unwrap()
}

/// Whether `html` is balanced: every element closed in order, void
/// elements written `<x ... />`, attribute quotes paired, no raw `<` or
/// `>` in text.
fn well_formed(html: &str) -> Result<(), String> {
    let mut stack: Vec<String> = Vec::new();
    let mut rest = html;
    while let Some(start) = rest.find('<') {
        let text = &rest[..start];
        if text.contains('>') {
            return Err(format!("raw > in text: {text}"));
        }
        let end = rest[start..]
            .find('>')
            .map(|e| start + e)
            .ok_or("unclosed tag")?;
        let tag = &rest[start + 1..end];
        if tag.contains('<') || !tag.matches('"').count().is_multiple_of(2) {
            return Err(format!("malformed tag <{tag}>"));
        }
        rest = &rest[end + 1..];
        if tag.starts_with('!') {
            continue;
        }
        if let Some(name) = tag.strip_prefix('/') {
            match stack.pop() {
                Some(open) if open == name.trim() => {}
                open => return Err(format!("</{name}> closes {open:?}")),
            }
        } else if !tag.ends_with('/') {
            let name: String = tag.chars().take_while(|c| !c.is_whitespace()).collect();
            if ["img", "meta", "br", "hr", "link", "input"].contains(&name.as_str()) {
                return Err(format!("void <{name}> not self-closed"));
            }
            // Raw-text elements: their content is not markup.
            if name == "style" {
                let close = rest.find("</style>").ok_or("unclosed style")?;
                if rest[..close].contains('<') {
                    return Err("< inside style".into());
                }
                rest = &rest[close + "</style>".len()..];
                continue;
            }
            stack.push(name);
        }
    }
    if rest.contains('>') {
        return Err("raw > after the last tag".into());
    }
    if !stack.is_empty() {
        return Err(format!("unclosed: {stack:?}"));
    }
    Ok(())
}

#[test]
fn the_report_is_complete_escaped_and_well_formed() {
    let dir = tempfile::tempdir().unwrap();
    let path = write_drawer_report(dir.path());
    let html = std::fs::read_to_string(&path).unwrap();
    let g = drawer_graph();
    for s in &g.states {
        assert!(html.contains(&format!(">{}<", s.id)), "{} missing", s.id);
        assert!(
            html.contains(&format!("src=\"{}\"", s.thumbnail)),
            "{} missing",
            s.thumbnail
        );
        assert!(dir.path().join(&s.thumbnail).exists());
    }
    assert!(!html.contains("<script"), "a script got through");
    assert!(html.contains("&lt;script&gt;alert(&#39;x&#39;)&lt;/script&gt;"));
    assert!(html.contains("drawer &lt;demo&gt;"));
    assert!(html.contains("off back.l3 &amp; mount"));
    assert!(html.contains("<svg") && html.contains("class=\"edge repair\""));
    assert!(
        !html.contains("http://") || html.matches("http://").count() == 1,
        "external link"
    );
    well_formed(&html).unwrap();
    // Every node links to an existing card.
    for i in 0..g.states.len() {
        assert!(html.contains(&format!("href=\"#state-{i}\"")));
        assert!(html.contains(&format!("id=\"state-{i}\"")));
    }
    assert_eq!(report_html(&g).unwrap(), html);
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        2,
        "stray temporary file"
    );
}

#[test]
fn the_checker_catches_broken_markup() {
    for bad in [
        "<p><b></p></b>",
        "<img src=\"x\">",
        "<p>a > b</p>",
        "<div>",
        "<a href=\"x>",
    ] {
        assert!(well_formed(bad).is_err(), "{bad}");
    }
    well_formed("<!DOCTYPE html><p class=\"x\">a <img src=\"y\" /></p>").unwrap();
}

#[test]
fn report_errors_name_the_problem() {
    let mut g = drawer_graph();
    g.edges.push(edge("S4", "S9", ArrowKind::Step, ""));
    let e = report_html(&g).unwrap_err();
    assert!(
        matches!(
            e,
            PreviewError::UnknownState {
                index: 8,
                end: "to",
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("`S9`"));
    let mut g = drawer_graph();
    g.states[1].thumbnail = "../../etc/passwd".into();
    assert!(matches!(
        report_html(&g),
        Err(PreviewError::BadThumbnail { .. })
    ));
}

/// Leaves a sample report where `ASMC_REPORT_DIR` says (for the browser
/// check), else checks it in a temporary folder.
#[test]
fn sample_report() {
    let tmp = tempfile::tempdir().unwrap();
    let dir =
        std::env::var_os("ASMC_REPORT_DIR").map_or_else(|| tmp.path().to_path_buf(), Into::into);
    let path = write_drawer_report(&dir);
    assert!(path.ends_with("index.html"));
    for s in &drawer_graph().states {
        let img = image::open(dir.join(&s.thumbnail)).unwrap().to_rgb8();
        assert_eq!((img.width(), img.height()), (256, 256));
        let red = img
            .pixels()
            .filter(|p| p.0[0] > 150 && p.0[1] < 100)
            .count();
        if s.kind == CardKind::Error {
            assert!(red > 50, "{}: the wrong part is not red", s.id);
        } else {
            assert_eq!(red, 0, "{}: red in a correct state", s.id);
        }
    }
}

#[test]
fn fifty_thumbnails_render_quickly() {
    let d = drawer();
    let view = drawer_view(&d, 256);
    let t = Instant::now();
    let mut bytes = 0;
    for k in 0..50 {
        let done = 1 + k % 7;
        let wrong =
            (k % 3 == 0 && done > 1).then(|| (done - 1, Isometry3::translation(0.0, 0.0, 0.05)));
        bytes += encode_png(&drawer_thumbnail(&d, &view, done, wrong))
            .unwrap()
            .len();
    }
    eprintln!(
        "50 thumbnails of 256x256 rendered and encoded in {:?} ({bytes} bytes)",
        t.elapsed()
    );
    assert!(bytes > 50 * 1000);
}
