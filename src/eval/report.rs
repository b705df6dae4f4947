//! The result of an evaluation: JSON for tools, a table for people.

use std::fmt;
use std::str::FromStr;

use serde::Serialize;

/// Which reference implementation the numbers reproduce.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Convention {
    /// pycocotools' `COCOeval` (101 recall points, mean of the samples,
    /// maxDets 100).
    Coco,
    /// The YOLOv5/v8/v9 validators' `ap_per_class` (101-point interpolation
    /// integrated with the trapezoid rule).
    Yolo,
}

impl Convention {
    pub fn as_str(self) -> &'static str {
        match self {
            Convention::Coco => "coco",
            Convention::Yolo => "yolo",
        }
    }
}

impl fmt::Display for Convention {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Convention {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "coco" => Ok(Convention::Coco),
            "yolo" => Ok(Convention::Yolo),
            other => Err(format!(
                "unknown convention `{other}`: expected `coco` or `yolo`"
            )),
        }
    }
}

/// How the detector's output was decoded by `asmc eval --model`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Decoding {
    /// One class per anchor, its best (the runtime's decoder).
    SingleLabel,
    /// Every class above the threshold per anchor (the YOLOv8/v9
    /// validators' multi-label NMS).
    MultiLabel,
}

impl Decoding {
    pub fn as_str(self) -> &'static str {
        match self {
            Decoding::SingleLabel => "single-label",
            Decoding::MultiLabel => "multi-label",
        }
    }
}

/// How `asmc eval --model` ran the detector for a report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModelRun {
    pub decoding: Decoding,
    /// Whether the model takes a previous state.
    pub state_aware: bool,
    /// The previous-state protocol fed (`self`, `predecessor`, `none`,
    /// `labels:FILE`); `None` when the model is not state-aware.
    pub prev_state: Option<String>,
}

impl ModelRun {
    /// `single-label decoding, previous state: self`, for table headers.
    pub fn describe(&self) -> String {
        match &self.prev_state {
            Some(p) => format!("{} decoding, previous state: {p}", self.decoding.as_str()),
            None => format!(
                "{} decoding; the model is not state-aware (no previous state fed)",
                self.decoding.as_str()
            ),
        }
    }
}

/// The AP of one class that has ground truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClassAp {
    pub class: usize,
    /// The state name, when class names were given.
    pub name: Option<String>,
    pub ap50: f64,
    pub ap50_95: f64,
    /// Ground-truth boxes of the class.
    pub labels: usize,
    /// Predicted boxes of the class, before any per-image cap.
    pub predictions: usize,
}

/// What `asmc eval` prints; serialises to the JSON of issue 7.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalReport {
    pub convention: Convention,
    pub map50: f64,
    pub map50_95: f64,
    /// The classes that count in the mean (those with ground truth), by index.
    pub per_class: Vec<ClassAp>,
    pub images: usize,
    /// With `--model`: the decoding and the previous state fed.
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub model_run: Option<ModelRun>,
}

impl EvalReport {
    /// Both conventions average over the classes with ground truth.
    pub(crate) fn from_classes(
        convention: Convention,
        mut per_class: Vec<ClassAp>,
        images: usize,
    ) -> Self {
        per_class.sort_by_key(|c| c.class);
        let n = per_class.len().max(1) as f64;
        EvalReport {
            convention,
            map50: per_class.iter().map(|c| c.ap50).sum::<f64>() / n,
            map50_95: per_class.iter().map(|c| c.ap50_95).sum::<f64>() / n,
            per_class,
            images,
            model_run: None,
        }
    }

    /// The report of a model run.
    pub fn with_model_run(mut self, run: ModelRun) -> Self {
        self.model_run = Some(run);
        self
    }

    /// `mAP (COCO / pycocotools convention) over N images`.
    pub(crate) fn title(&self) -> String {
        format!(
            "mAP ({} convention) over {} images",
            match self.convention {
                Convention::Coco => "COCO / pycocotools",
                Convention::Yolo => "YOLO / ap_per_class",
            },
            self.images
        )
    }

    /// `0 start`: the class index and, when known, the state's name.
    pub(crate) fn row_label(c: &ClassAp) -> String {
        match &c.name {
            Some(name) => format!("{} {}", c.class, name),
            None => c.class.to_string(),
        }
    }

    /// Fills in `name` from a class-index-ordered list (dataset.yaml's
    /// `names`, or runtime.json's classes); classes beyond it keep none.
    pub fn with_class_names(mut self, names: &[String]) -> Self {
        for c in &mut self.per_class {
            c.name = names.get(c.class).cloned();
        }
        self
    }

    pub fn to_json(&self) -> String {
        // A report holds only numbers and strings: serialising cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// A fixed-width table in the spirit of the paper's table 4, one row per
    /// class and an `all` row.
    pub fn to_table(&self) -> String {
        let label = Self::row_label;
        let width = label_width(&self.per_class);
        let mut out = format!("{}\n", self.title());
        if let Some(run) = &self.model_run {
            out.push_str(&format!("{}\n", run.describe()));
        }
        let header = format!(
            "{:<width$}  {:>8}  {:>11}  {:>7}  {:>8}\n",
            "class (state)", "labels", "predictions", "mAP50", "mAP50-95"
        );
        out.push_str(&header);
        out.push_str(&format!("{}\n", "-".repeat(header.trim_end().len())));
        for c in &self.per_class {
            out.push_str(&format!(
                "{:<width$}  {:>8}  {:>11}  {:>7.3}  {:>8.3}\n",
                label(c),
                c.labels,
                c.predictions,
                c.ap50,
                c.ap50_95
            ));
        }
        let labels: usize = self.per_class.iter().map(|c| c.labels).sum();
        let predictions: usize = self.per_class.iter().map(|c| c.predictions).sum();
        out.push_str(&format!(
            "{:<width$}  {:>8}  {:>11}  {:>7.3}  {:>8.3}\n",
            "all", labels, predictions, self.map50, self.map50_95
        ));
        out
    }
}

/// The width of the class column: the longest row label or its header.
pub(crate) fn label_width(classes: &[ClassAp]) -> usize {
    classes
        .iter()
        .map(|c| EvalReport::row_label(c).chars().count())
        .chain(["class (state)".len()])
        .max()
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report() -> EvalReport {
        EvalReport::from_classes(
            Convention::Coco,
            vec![
                ClassAp {
                    class: 2,
                    name: None,
                    ap50: 0.5,
                    ap50_95: 0.25,
                    labels: 3,
                    predictions: 4,
                },
                ClassAp {
                    class: 0,
                    name: None,
                    ap50: 1.0,
                    ap50_95: 0.75,
                    labels: 1,
                    predictions: 1,
                },
            ],
            7,
        )
    }

    #[test]
    fn json_has_the_fields_of_issue_7() {
        let r = report().with_class_names(&["start".to_string()]);
        let v: serde_json::Value = serde_json::from_str(&r.to_json()).expect("valid JSON");
        assert_eq!(v["convention"], "coco");
        assert_eq!(v["map50"], 0.75);
        assert_eq!(v["map50_95"], 0.5);
        assert_eq!(v["images"], 7);
        assert_eq!(v["per_class"][0]["class"], 0);
        assert_eq!(v["per_class"][0]["name"], "start");
        assert!(v["per_class"][1]["name"].is_null());
        let keys: Vec<&String> = v["per_class"][1]
            .as_object()
            .expect("object")
            .keys()
            .collect();
        assert_eq!(keys.len(), 6);
    }

    #[test]
    fn table_lists_classes_and_all() {
        let table = report()
            .with_class_names(&["start".into(), "x".into(), "wrong_location(left)".into()])
            .to_table();
        assert!(table.contains("0 start"), "{table}");
        assert!(table.contains("2 wrong_location(left)"), "{table}");
        let last = table.lines().last().expect("rows");
        assert!(last.starts_with("all"), "{table}");
        assert!(last.contains("0.750") && last.contains("0.500"), "{table}");
    }

    #[test]
    fn convention_parses() {
        assert_eq!("yolo".parse::<Convention>(), Ok(Convention::Yolo));
        assert!("voc".parse::<Convention>().is_err());
    }
}
