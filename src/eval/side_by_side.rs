//! Several reports of one image set side by side: `asmc eval --model
//! --prev-state all` evaluates a state-aware model once per previous-state
//! protocol and prints each protocol's mAP in its own columns.

use serde::Serialize;

use super::report::{label_width, Convention, Decoding, EvalReport};

/// The reports of one image set under several protocols, in the order
/// they were asked for.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SideBySide {
    pub convention: Convention,
    pub images: usize,
    /// `single-label` or `multi-label`, the same for every protocol.
    pub decoding: Option<Decoding>,
    /// One report per protocol, each naming its `prev_state`.
    pub protocols: Vec<EvalReport>,
}

impl SideBySide {
    /// Reports of the same labels; the first one's convention and image
    /// count stand for all.
    pub fn new(protocols: Vec<EvalReport>) -> Self {
        let first = protocols.first();
        SideBySide {
            convention: first.map_or(Convention::Coco, |r| r.convention),
            images: first.map_or(0, |r| r.images),
            decoding: first.and_then(|r| r.model_run.as_ref().map(|m| m.decoding)),
            protocols,
        }
    }

    pub fn to_json(&self) -> String {
        // Numbers and strings only: serialising cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// One row per class and an `all` row; per protocol an mAP50 and an
    /// mAP50-95 column under the protocol's name.
    pub fn to_table(&self) -> String {
        let Some(first) = self.protocols.first() else {
            return String::new();
        };
        let width = label_width(&first.per_class);
        let names: Vec<String> = self
            .protocols
            .iter()
            .map(|r| {
                r.model_run
                    .as_ref()
                    .and_then(|m| m.prev_state.clone())
                    .unwrap_or_else(|| "-".into())
            })
            .collect();
        let col = names
            .iter()
            .map(|n| n.chars().count())
            .max()
            .unwrap_or(0)
            .max(17);
        let mut out = format!("{}\n", first.title());
        if let Some(d) = self.decoding {
            out.push_str(&format!(
                "{} decoding; mAP50 / mAP50-95 per previous-state protocol\n",
                d.as_str()
            ));
        }
        let mut header = format!("{:<width$}  {:>8}", "previous state", "");
        for n in &names {
            header.push_str(&format!("  {n:>col$}"));
        }
        out.push_str(header.trim_end());
        out.push('\n');
        let mut sub = format!("{:<width$}  {:>8}", "class (state)", "labels");
        for _ in &names {
            sub.push_str(&format!("  {:>col$}", "mAP50  mAP50-95"));
        }
        out.push_str(&format!("{sub}\n{}\n", "-".repeat(sub.len())));
        let pair = |ap50: f64, ap50_95: f64| format!("{ap50:.3}  {ap50_95:>8.3}");
        for c in &first.per_class {
            let mut row = format!("{:<width$}  {:>8}", EvalReport::row_label(c), c.labels);
            for r in &self.protocols {
                let cell = r
                    .per_class
                    .iter()
                    .find(|o| o.class == c.class)
                    .map_or_else(|| "-".into(), |o| pair(o.ap50, o.ap50_95));
                row.push_str(&format!("  {cell:>col$}"));
            }
            out.push_str(&format!("{row}\n"));
        }
        let labels: usize = first.per_class.iter().map(|c| c.labels).sum();
        let mut all = format!("{:<width$}  {:>8}", "all", labels);
        for r in &self.protocols {
            all.push_str(&format!("  {:>col$}", pair(r.map50, r.map50_95)));
        }
        out.push_str(&format!("{all}\n"));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::{ClassAp, ModelRun};

    fn report(prev: &str, ap: f64) -> EvalReport {
        EvalReport::from_classes(
            Convention::Yolo,
            vec![ClassAp {
                class: 1,
                name: Some("left".into()),
                ap50: ap,
                ap50_95: ap / 2.0,
                labels: 4,
                predictions: 9,
            }],
            4,
        )
        .with_model_run(ModelRun {
            decoding: Decoding::MultiLabel,
            state_aware: true,
            prev_state: Some(prev.into()),
        })
    }

    #[test]
    fn each_protocol_has_its_columns() {
        let s = SideBySide::new(vec![report("self", 0.9), report("predecessor", 0.5)]);
        let table = s.to_table();
        assert!(table.contains("multi-label decoding"), "{table}");
        let header = table.lines().nth(2).expect("header");
        assert!(
            header.contains("self") && header.contains("predecessor"),
            "{table}"
        );
        assert!(header.find("self") < header.find("predecessor"), "{table}");
        let row = table
            .lines()
            .find(|l| l.starts_with("1 left"))
            .expect("row");
        assert!(
            row.contains("0.900     0.450") && row.contains("0.500     0.250"),
            "{table}"
        );
        assert!(
            table.lines().last().expect("all").starts_with("all"),
            "{table}"
        );
        let v: serde_json::Value = serde_json::from_str(&s.to_json()).expect("JSON");
        assert_eq!(v["decoding"], "multi-label");
        assert_eq!(v["convention"], "yolo");
        assert_eq!(v["protocols"][1]["prev_state"], "predecessor");
        assert_eq!(v["protocols"][1]["map50"], 0.5);
        assert_eq!(v["protocols"][0]["state_aware"], true);
    }
}
