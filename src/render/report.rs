//! `index.html` of `asmc preview`: the state graph as inline SVG, then a
//! card per state with its thumbnail, message and repair steps. One
//! self-contained file (inline CSS, no scripts, fonts or network), every
//! string escaped, markup balanced (XHTML-style `/>` on void elements),
//! and the same graph always gives the same bytes.

use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::error::RenderError;
use super::html::{escape, is_safe_relative_path, url_path};
use super::layout::layout_graph;
use super::svg::{anchor, graph_svg};

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StateKind {
    Correct,
    Error,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EdgeKind {
    Step,
    Error,
    Repair,
}

/// One state as the report shows it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct PreviewState {
    pub id: String,
    pub name: String,
    pub kind: StateKind,
    /// What went wrong (error states).
    pub message: Option<String>,
    /// How to get back on track, one instruction per entry.
    pub repair: Vec<String>,
    /// The thumbnail's file name, relative to the report folder.
    pub thumbnail: String,
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct PreviewEdge {
    pub from: String,
    pub to: String,
    pub kind: EdgeKind,
    /// The step, rule or repair instruction of the edge.
    pub label: String,
}

/// Everything the report shows, in display order.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct PreviewGraph {
    pub assembly: String,
    pub states: Vec<PreviewState>,
    pub edges: Vec<PreviewEdge>,
}

impl PreviewGraph {
    /// State id → position, checking that ids are unique, that every edge
    /// joins two states and that thumbnails stay inside the report folder.
    pub fn index(&self) -> Result<BTreeMap<&str, usize>, RenderError> {
        let mut index = BTreeMap::new();
        for (i, s) in self.states.iter().enumerate() {
            if index.insert(s.id.as_str(), i).is_some() {
                return Err(RenderError::DuplicateState { id: s.id.clone() });
            }
            if !is_safe_relative_path(&s.thumbnail) {
                return Err(RenderError::BadThumbnail {
                    id: s.id.clone(),
                    path: s.thumbnail.clone(),
                });
            }
        }
        for (i, e) in self.edges.iter().enumerate() {
            for (end, id) in [("from", &e.from), ("to", &e.to)] {
                if !index.contains_key(id.as_str()) {
                    return Err(RenderError::UnknownState {
                        index: i,
                        end,
                        id: id.clone(),
                    });
                }
            }
        }
        Ok(index)
    }
}

const STYLE: &str = "\
body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,sans-serif;margin:0;color:#222;background:#fafafa}
header{padding:16px 24px 4px}
h1{font-size:22px;margin:0 0 4px}
header p{margin:0;color:#555}
.legend span{display:inline-block;margin-right:14px}
.swatch{display:inline-block;width:12px;height:12px;border-radius:3px;vertical-align:-1px;margin-right:4px}
.graph-wrap{overflow:auto;margin:8px 24px;border:1px solid #ddd;background:#fff}
svg.graph{display:block;font-size:12px}
.node rect{stroke-width:1.5}
.node.correct rect{fill:#eef7ee;stroke:#2e7d32}
.node.error rect{fill:#fdecea;stroke:#c62828}
.node text.id{font-weight:bold}
.node text.name{fill:#444}
a:hover .node rect{stroke-width:3}
.edge{fill:none;stroke-width:1.5}
.edge.step{stroke:#555}
.edge.error{stroke:#c62828}
.edge.repair{stroke:#2e7d32;stroke-dasharray:5 4}
.head.step{fill:#555}
.head.error{fill:#c62828}
.head.repair{fill:#2e7d32}
main{display:flex;flex-wrap:wrap;gap:16px;padding:8px 24px 24px}
.card{background:#fff;border:1px solid #ddd;border-left:6px solid #2e7d32;border-radius:6px;padding:10px 14px;width:300px}
.card.error{border-left-color:#c62828}
.card:target{outline:3px solid #1f77b4}
.card h2{font-size:15px;margin:0 0 8px;word-break:break-word}
.card h3{font-size:13px;margin:8px 0 2px}
.card img{display:block;width:256px;max-width:100%;height:auto;border:1px solid #eee;background:#fff}
.card p,.card li{font-size:13px;word-break:break-word}
.card ol,.card ul{margin:2px 0;padding-left:20px}
.message{color:#b71c1c}
footer{padding:0 24px 24px;color:#777;font-size:12px}
";

/// The whole report page.
pub fn report_html(graph: &PreviewGraph) -> Result<String, RenderError> {
    let index = graph.index()?;
    let layout = layout_graph(graph)?;
    let errors = graph
        .states
        .iter()
        .filter(|s| s.kind == StateKind::Error)
        .count();
    let title = escape(&graph.assembly);
    let mut h = String::new();
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\" />\n");
    h.push_str("<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\" />\n");
    let _ = writeln!(h, "<title>asmc preview: {title}</title>");
    let _ = writeln!(h, "<style>\n{STYLE}</style>\n</head>\n<body>");
    let _ = writeln!(
        h,
        "<header>\n<h1>{title}</h1>\n<p>{} correct states, {errors} error states, {} edges</p>",
        graph.states.len() - errors,
        graph.edges.len()
    );
    h.push_str(
        "<p class=\"legend\"><span><i class=\"swatch\" style=\"background:#eef7ee;border:1px solid #2e7d32\"></i>correct state</span>\
<span><i class=\"swatch\" style=\"background:#fdecea;border:1px solid #c62828\"></i>error state</span>\
<span>thumbnails: wrong part red, where it belongs green</span>\
<span>dashed: repair</span></p>\n</header>\n",
    );
    let _ = writeln!(
        h,
        "<nav class=\"graph-wrap\">\n{}\n</nav>",
        graph_svg(graph, &layout)
    );
    h.push_str("<main>\n");
    for (i, s) in graph.states.iter().enumerate() {
        card(&mut h, graph, &index, i, s);
    }
    h.push_str("</main>\n<footer>generated by asmc preview</footer>\n</body>\n</html>\n");
    Ok(h)
}

fn card(
    h: &mut String,
    graph: &PreviewGraph,
    index: &BTreeMap<&str, usize>,
    i: usize,
    s: &PreviewState,
) {
    let class = match s.kind {
        StateKind::Correct => "correct",
        StateKind::Error => "error",
    };
    let (id, name) = (escape(&s.id), escape(&s.name));
    let _ = writeln!(
        h,
        "<section class=\"card {class}\" id=\"{}\">\n<h2>{id} <small>{class}</small> {name}</h2>",
        anchor(i)
    );
    let _ = writeln!(
        h,
        "<img src=\"{}\" alt=\"state {id}: {name}\" />",
        escape(&url_path(&s.thumbnail))
    );
    if let Some(m) = &s.message {
        let _ = writeln!(h, "<p class=\"message\">{}</p>", escape(m));
    }
    if !s.repair.is_empty() {
        h.push_str("<h3>Repair</h3>\n<ol class=\"repair\">\n");
        for r in &s.repair {
            let _ = writeln!(h, "<li>{}</li>", escape(r));
        }
        h.push_str("</ol>\n");
    }
    let link = |other: &str| {
        let at = index.get(other).copied().unwrap_or(i);
        format!("<a href=\"#{}\">{}</a>", anchor(at), escape(other))
    };
    let what = |kind: EdgeKind| match kind {
        EdgeKind::Step => "step",
        EdgeKind::Error => "error",
        EdgeKind::Repair => "repair",
    };
    let label = |l: &str| {
        if l.is_empty() {
            String::new()
        } else {
            format!(" <q>{}</q>", escape(l))
        }
    };
    let outgoing: Vec<String> = graph
        .edges
        .iter()
        .filter(|e| e.from == s.id)
        .map(|e| {
            format!(
                "<li>{}{} → {}</li>",
                what(e.kind),
                label(&e.label),
                link(&e.to)
            )
        })
        .collect();
    let incoming: Vec<String> = graph
        .edges
        .iter()
        .filter(|e| e.to == s.id)
        .map(|e| {
            format!(
                "<li>{} ← {}{}</li>",
                link(&e.from),
                what(e.kind),
                label(&e.label)
            )
        })
        .collect();
    for (heading, items) in [("Next", outgoing), ("Reached from", incoming)] {
        if !items.is_empty() {
            let _ = writeln!(h, "<h3>{heading}</h3>\n<ul>\n{}\n</ul>", items.join("\n"));
        }
    }
    h.push_str("</section>\n");
}

/// Writes `index.html` for `graph` into `dir` (created if missing),
/// atomically, and returns its path. Thumbnails are the caller's to write
/// (see [`super::write_png`]), at the paths the states name.
pub fn write_report(dir: &Path, graph: &PreviewGraph) -> Result<PathBuf, RenderError> {
    let html = report_html(graph)?;
    let path = dir.join("index.html");
    let io = |source| RenderError::Write {
        path: path.clone(),
        source,
    };
    std::fs::create_dir_all(dir).map_err(io)?;
    crate::atomic::write_atomic(&path, html.as_bytes()).map_err(io)?;
    Ok(path)
}
