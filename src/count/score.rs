//! Scoring the counter against ground truth: the one part of `count` that sees it.
//! Per compartment, the true box count beside each counter's count; per decoded
//! label, the id printed on the box whose label lies there; and the summary
//! figures of the report (exact-compartment rate, MAE, total stock error,
//! occupancy precision and recall, label read rate, wrong reads).
//!
//! Must not: count (it compares what the counter reported with the truth it is given).

use serde::Serialize;

use super::{LabelRead, RackOutcome};

/// One compartment's row of `counts.csv`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CompartmentRow {
    pub rack: usize,
    pub bay: usize,
    pub level: usize,
    pub true_boxes: usize,
    /// 1 = the compartment was in view (its rack's marker found and the
    /// compartment inside the frame).
    pub seen: u8,
    pub blob_count: Option<usize>,
    pub label_count: Option<usize>,
    /// max(blob, label): blobs undercount (touching boxes merge), labels can only
    /// miss, so the larger is the better guess.
    pub fused_count: Option<usize>,
}

/// A label that should be readable: its text and its corners in the frame.
#[derive(Debug, Clone, PartialEq)]
pub struct TrueLabel {
    pub text: String,
    pub corners: [[f64; 2]; 4],
}

/// One row of `labels.csv`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LabelRow {
    pub frame: String,
    pub rack: usize,
    pub text: String,
    /// The id printed on the box whose label lies at the decoded centre; empty if none.
    pub true_text: String,
    pub x_min: f64,
    pub y_min: f64,
    pub x_max: f64,
    pub y_max: f64,
}

/// Rows for one rack: `truth[bay][level]` true counts.
pub fn rack_rows(rack: usize, outcome: &RackOutcome, truth: &[Vec<usize>]) -> Vec<CompartmentRow> {
    let mut rows = Vec::new();
    for (bay, col) in truth.iter().enumerate() {
        for (level, &t) in col.iter().enumerate() {
            let c = match outcome {
                RackOutcome::Counted(rc) => rc.compartments.iter().find(|c| c.bay == bay && c.level == level && c.seen),
                RackOutcome::NotFound => None,
            };
            rows.push(CompartmentRow {
                rack,
                bay,
                level,
                true_boxes: t,
                seen: u8::from(c.is_some()),
                blob_count: c.map(|c| c.blobs),
                label_count: c.map(|c| c.labels),
                fused_count: c.map(|c| c.blobs.max(c.labels)),
            });
        }
    }
    rows
}

fn inside(q: &[[f64; 2]; 4], p: [f64; 2]) -> bool {
    // Convex quad: p on the same side of all four edges.
    let mut sign = 0.0f64;
    for k in 0..4 {
        let (a, b) = (q[k], q[(k + 1) % 4]);
        let cr = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]);
        if cr != 0.0 {
            if sign != 0.0 && cr.signum() != sign {
                return false;
            }
            sign = cr.signum();
        }
    }
    true
}

/// Rows of `labels.csv` for one frame's decoded labels.
pub fn label_rows(frame: &str, rack: usize, reads: &[LabelRead], truth: &[TrueLabel]) -> Vec<LabelRow> {
    reads
        .iter()
        .map(|r| {
            let c = r.code.center();
            let true_text = truth.iter().find(|t| inside(&t.corners, c)).map(|t| t.text.clone()).unwrap_or_default();
            let b = r.code.bounds();
            LabelRow { frame: frame.to_string(), rack, text: r.code.text.clone(), true_text, x_min: b[0], y_min: b[1], x_max: b[2], y_max: b[3] }
        })
        .collect()
}

/// One counter's figures over the compartments it saw.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CounterSummary {
    pub counter: String,
    pub compartments_seen: usize,
    pub exact: usize,
    pub exact_pct: f64,
    pub mae: f64,
    /// Σ counted − Σ true over the seen compartments.
    pub total_error: i64,
    pub occupancy_precision: f64,
    pub occupancy_recall: f64,
}

/// Summaries of the blob, label and fused counters.
pub fn summarise(rows: &[CompartmentRow]) -> Vec<CounterSummary> {
    type Pick = fn(&CompartmentRow) -> Option<usize>;
    let counters: [(&str, Pick); 3] = [("blobs", |r| r.blob_count), ("labels", |r| r.label_count), ("fused", |r| r.fused_count)];
    counters
        .iter()
        .map(|(name, pick)| {
            let seen: Vec<(usize, usize)> = rows.iter().filter_map(|r| pick(r).map(|c| (c, r.true_boxes))).collect();
            let n = seen.len();
            let exact = seen.iter().filter(|(c, t)| c == t).count();
            let abs: usize = seen.iter().map(|(c, t)| c.abs_diff(*t)).sum();
            let total: i64 = seen.iter().map(|&(c, t)| c as i64 - t as i64).sum();
            let tp = seen.iter().filter(|(c, t)| *c > 0 && *t > 0).count();
            let fp = seen.iter().filter(|(c, t)| *c > 0 && *t == 0).count();
            let fne = seen.iter().filter(|(c, t)| *c == 0 && *t > 0).count();
            let ratio = |a: usize, b: usize| if b == 0 { f64::NAN } else { a as f64 / b as f64 };
            CounterSummary {
                counter: name.to_string(),
                compartments_seen: n,
                exact,
                exact_pct: 100.0 * ratio(exact, n),
                mae: ratio(abs, n),
                total_error: total,
                occupancy_precision: ratio(tp, tp + fp),
                occupancy_recall: ratio(tp, tp + fne),
            }
        })
        .collect()
}

/// Label reading figures: of the labels in view, how many were read right; and
/// every decoded text that is not the id printed there (must be zero).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LabelSummary {
    pub in_view: usize,
    pub read_right: usize,
    pub read_rate_pct: f64,
    pub wrong_reads: usize,
}

/// `in_view`: the ids of the labels that should be read (each frame's own rack's
/// labels in view). A read counts as right once per id; any decoded text that is
/// not the id printed where it was decoded is a wrong read.
pub fn summarise_labels(rows: &[LabelRow], in_view: &[String]) -> LabelSummary {
    let want: std::collections::BTreeSet<&str> = in_view.iter().map(String::as_str).collect();
    let right: std::collections::BTreeSet<&str> =
        rows.iter().filter(|r| r.text == r.true_text && want.contains(r.true_text.as_str())).map(|r| r.true_text.as_str()).collect();
    let wrong = rows.iter().filter(|r| r.text != r.true_text).count();
    LabelSummary {
        in_view: want.len(),
        read_right: right.len(),
        read_rate_pct: if want.is_empty() { f64::NAN } else { 100.0 * right.len() as f64 / want.len() as f64 },
        wrong_reads: wrong,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(t: usize, b: Option<usize>, l: Option<usize>) -> CompartmentRow {
        CompartmentRow {
            rack: 0,
            bay: 0,
            level: 0,
            true_boxes: t,
            seen: u8::from(b.is_some()),
            blob_count: b,
            label_count: l,
            fused_count: b.zip(l).map(|(b, l)| b.max(l)),
        }
    }

    #[test]
    fn summaries_count_only_seen_compartments() {
        let rows = [row(2, Some(2), Some(2)), row(3, Some(1), Some(3)), row(0, Some(0), Some(0)), row(4, None, None)];
        let s = summarise(&rows);
        assert_eq!(s[0].counter, "blobs");
        assert_eq!((s[0].compartments_seen, s[0].exact), (3, 2));
        assert!((s[0].mae - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(s[0].total_error, -2);
        assert_eq!((s[1].exact, s[1].total_error), (3, 0));
        assert_eq!((s[1].occupancy_precision, s[1].occupancy_recall), (1.0, 1.0));
    }

    #[test]
    fn a_wrong_text_is_a_wrong_read() {
        let rows = vec![
            LabelRow { frame: "f".into(), rack: 0, text: "000000".into(), true_text: "000000".into(), x_min: 0.0, y_min: 0.0, x_max: 1.0, y_max: 1.0 },
            LabelRow { frame: "f".into(), rack: 0, text: "000001".into(), true_text: "".into(), x_min: 0.0, y_min: 0.0, x_max: 1.0, y_max: 1.0 },
        ];
        let s = summarise_labels(&rows, &["000000".to_string(), "000002".to_string()]);
        assert_eq!((s.read_right, s.wrong_reads), (1, 1));
        assert!((s.read_rate_pct - 50.0).abs() < 1e-12);
    }
}
