//! What `asmc eval` prints for one image set ([`SetReport`]), and for the
//! synthetic and the real test set of `--real` ([`TestSets`]): two
//! sections, never pooled, as the paper reports renders and photos apart.

use std::path::PathBuf;

use serde::Serialize;

use super::report::EvalReport;
use super::side_by_side::SideBySide;

/// The figures of one image set: one report, or one per previous-state
/// protocol side by side.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum SetReport {
    Single(EvalReport),
    Protocols(SideBySide),
}

impl SetReport {
    /// One report as it is; several side by side.
    pub fn new(mut reports: Vec<EvalReport>) -> Self {
        if reports.len() == 1 {
            SetReport::Single(reports.remove(0))
        } else {
            SetReport::Protocols(SideBySide::new(reports))
        }
    }

    pub fn to_table(&self) -> String {
        match self {
            SetReport::Single(r) => r.to_table(),
            SetReport::Protocols(s) => s.to_table(),
        }
    }

    pub fn to_json(&self) -> String {
        // Numbers and strings only: serialising cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }
}

/// One test set and the folder of its images, which the table names.
#[derive(Debug, Clone, PartialEq)]
pub struct TestSet {
    pub images: PathBuf,
    pub report: SetReport,
}

/// `asmc eval --real`: the synthetic test set (`--images`, when given) and
/// the real one (`REAL/images/test`).
#[derive(Debug, Clone, PartialEq)]
pub struct TestSets {
    pub synthetic: Option<TestSet>,
    pub real: TestSet,
}

/// The JSON form: each set's report under its name, `synthetic` null when
/// only the real set was evaluated.
#[derive(Serialize)]
struct TestSetsJson<'a> {
    synthetic: Option<&'a SetReport>,
    real: &'a SetReport,
}

impl TestSets {
    pub fn to_json(&self) -> String {
        let json = TestSetsJson {
            synthetic: self.synthetic.as_ref().map(|s| &s.report),
            real: &self.real.report,
        };
        // Numbers and strings only: serialising cannot fail.
        serde_json::to_string_pretty(&json).unwrap_or_default()
    }

    /// Each set's table under a line naming it and its folder.
    pub fn to_table(&self) -> String {
        let section = |name: &str, set: &TestSet| {
            format!(
                "{name} test set: {}\n{}",
                set.images.display(),
                set.report.to_table()
            )
        };
        let real = section("real", &self.real);
        match &self.synthetic {
            Some(s) => format!("{}\n{real}", section("synthetic", s)),
            None => real,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::{ClassAp, Convention};

    fn report(ap: f64, images: usize) -> EvalReport {
        EvalReport::from_classes(
            Convention::Coco,
            vec![ClassAp {
                class: 0,
                name: Some("start".into()),
                ap50: ap,
                ap50_95: ap,
                labels: 2,
                predictions: 2,
            }],
            images,
        )
    }

    #[test]
    fn each_set_has_its_own_section_and_key() {
        let sets = TestSets {
            synthetic: Some(TestSet {
                images: "syn/images/test".into(),
                report: SetReport::new(vec![report(1.0, 8)]),
            }),
            real: TestSet {
                images: "real/images/test".into(),
                report: SetReport::new(vec![report(0.25, 3)]),
            },
        };
        let table = sets.to_table();
        let real_at = table.find("real test set: real/images/test").expect("real");
        let syn_at = table
            .find("synthetic test set: syn/images/test")
            .expect("syn");
        assert!(syn_at < real_at, "{table}");
        assert!(table[syn_at..real_at].contains("over 8 images"), "{table}");
        assert!(table[real_at..].contains("over 3 images"), "{table}");
        let v: serde_json::Value = serde_json::from_str(&sets.to_json()).expect("JSON");
        assert_eq!(v["synthetic"]["map50"], 1.0);
        assert_eq!(v["real"]["map50"], 0.25);
        assert_eq!(v["real"]["images"], 3);
        let only_real = TestSets {
            synthetic: None,
            ..sets
        };
        let v: serde_json::Value = serde_json::from_str(&only_real.to_json()).expect("JSON");
        assert!(v["synthetic"].is_null());
        assert!(!only_real.to_table().contains("synthetic"));
    }
}
