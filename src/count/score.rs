//! Scoring the counter against ground truth: the one part of `count` that sees it.
//! Per compartment, the true box count beside each counter's count; per decoded
//! label, the id printed on the box whose label lies there; and the summary
//! figures of the report (exact-compartment rate, MAE, total stock error,
//! occupancy precision and recall, label read rate, wrong reads); and for a
//! flight (`flight`), the stock list beside the true boxes: per entry whether
//! the id and the place are right, stock-list precision and recall, "read but
//! misplaced", and wrong reads counted over every sighting.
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

/// The id printed on the label whose projected quad holds image point `p`
/// (ground truth: what a read there should say), if any.
pub fn true_text_at(truth: &[TrueLabel], p: [f64; 2]) -> Option<&str> {
    truth.iter().find(|t| inside(&t.corners, p)).map(|t| t.text.as_str())
}

/// Rows of `labels.csv` for one frame's decoded labels.
pub fn label_rows(frame: &str, rack: usize, reads: &[LabelRead], truth: &[TrueLabel]) -> Vec<LabelRow> {
    reads
        .iter()
        .map(|r| {
            let c = r.code.center();
            let true_text = true_text_at(truth, c).unwrap_or_default().to_string();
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

/// A true box: its printed id and where it stands (ground truth).
#[derive(Debug, Clone, PartialEq)]
pub struct TrueBox {
    pub text: String,
    pub rack: usize,
    pub bay: usize,
    pub level: usize,
}

/// One row of `stock.csv`: a stock-list entry beside the box that carries its id.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StockRow {
    pub text: String,
    pub rack: usize,
    /// Empty when the label lay on the rack face but in no compartment.
    pub bay: Option<usize>,
    pub level: Option<usize>,
    pub first_frame: usize,
    pub best_frame: usize,
    pub sightings: usize,
    /// Distinct (rack, compartment) places its sightings gave.
    pub places: usize,
    /// The box carrying this id; empty if no box does (a wrong read).
    pub true_rack: Option<usize>,
    pub true_bay: Option<usize>,
    pub true_level: Option<usize>,
    /// 1 = the id is a box's and the listed rack and compartment are that box's.
    pub correct: u8,
}

/// Rows of `stock.csv`, in the stock list's order.
pub fn stock_rows(entries: &[super::flight::StockEntry], boxes: &[TrueBox]) -> Vec<StockRow> {
    let by_text: std::collections::BTreeMap<&str, &TrueBox> = boxes.iter().map(|b| (b.text.as_str(), b)).collect();
    entries
        .iter()
        .map(|e| {
            let t = by_text.get(e.text.as_str());
            let correct = t.is_some_and(|t| t.rack == e.rack && e.compartment == Some((t.bay, t.level)));
            StockRow {
                text: e.text.clone(),
                rack: e.rack,
                bay: e.compartment.map(|c| c.0),
                level: e.compartment.map(|c| c.1),
                first_frame: e.first_shot,
                best_frame: e.best_shot,
                sightings: e.sightings,
                places: e.places,
                true_rack: t.map(|t| t.rack),
                true_bay: t.map(|t| t.bay),
                true_level: t.map(|t| t.level),
                correct: u8::from(correct),
            }
        })
        .collect()
}

/// Sightings whose text is not the id printed on the label lying at the decoded
/// centre (`truth`: the labels in view of that sighting's frame). Must be 0.
pub fn wrong_sightings(sightings: &[super::flight::Sighting], truth: &[TrueLabel]) -> usize {
    sightings.iter().filter(|s| true_text_at(truth, s.center) != Some(s.text.as_str())).count()
}

/// The stock list's figures against the true boxes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StockSummary {
    pub true_boxes: usize,
    pub entries: usize,
    /// Entries with a box's id at that box's rack and compartment.
    pub correct: usize,
    /// Entries with a box's id at another place (read but misplaced).
    pub misplaced: usize,
    /// Entries whose text is no box's id.
    pub unknown_ids: usize,
    /// correct / entries (NaN with no entries).
    pub precision: f64,
    /// correct / true boxes (NaN with none).
    pub recall: f64,
    /// (correct + misplaced) / true boxes: read at all.
    pub read_recall: f64,
    pub sightings: usize,
    /// Sightings whose text is not the label's at that place (must be 0).
    pub wrong_reads: usize,
    /// Entries whose sightings gave more than one place, and how many of those the
    /// largest-label rule placed right.
    pub disagreements: usize,
    pub disagreements_right: usize,
    /// True boxes whose label was fully in view (facing the camera, inside the
    /// image, not hidden) in a frame that counted its rack, and of the boxes not
    /// listed at all, how many never were.
    pub in_view_counted: usize,
    pub missed_never_in_view: usize,
}

/// Summary of `rows` (for `true_boxes` boxes); `in_view`: the ids truly in view
/// in a frame that counted their rack; `wrong_reads` and `sightings` over all frames.
pub fn summarise_stock(rows: &[StockRow], boxes: &[TrueBox], in_view: &[String], sightings: usize, wrong_reads: usize) -> StockSummary {
    let ratio = |a: usize, b: usize| if b == 0 { f64::NAN } else { a as f64 / b as f64 };
    let correct = rows.iter().filter(|r| r.correct == 1).count();
    let known = rows.iter().filter(|r| r.true_rack.is_some()).count();
    let listed: std::collections::BTreeSet<&str> = rows.iter().filter(|r| r.true_rack.is_some()).map(|r| r.text.as_str()).collect();
    let seen: std::collections::BTreeSet<&str> = in_view.iter().map(String::as_str).collect();
    let in_view_counted = boxes.iter().filter(|b| seen.contains(b.text.as_str())).count();
    let missed_never_in_view = boxes.iter().filter(|b| !listed.contains(b.text.as_str()) && !seen.contains(b.text.as_str())).count();
    let dis: Vec<&StockRow> = rows.iter().filter(|r| r.places > 1).collect();
    StockSummary {
        true_boxes: boxes.len(),
        entries: rows.len(),
        correct,
        misplaced: known - correct,
        unknown_ids: rows.len() - known,
        precision: ratio(correct, rows.len()),
        recall: ratio(correct, boxes.len()),
        read_recall: ratio(known, boxes.len()),
        sightings,
        wrong_reads,
        disagreements: dis.len(),
        disagreements_right: dis.iter().filter(|r| r.correct == 1).count(),
        in_view_counted,
        missed_never_in_view,
    }
}

/// One compartment's row of the flight's `compartments.csv`: true boxes beside
/// the stock list's entries placed there, and how many of those are right.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StockCompartmentRow {
    pub rack: usize,
    pub bay: usize,
    pub level: usize,
    pub true_boxes: usize,
    pub listed: usize,
    pub listed_correct: usize,
}

/// `truth[rack][bay][level]` true counts (`Warehouse::box_counts`) beside the
/// stock list's entries.
pub fn stock_compartments(rows: &[StockRow], truth: &[Vec<Vec<usize>>]) -> Vec<StockCompartmentRow> {
    let mut out = Vec::new();
    for (rack, bays) in truth.iter().enumerate() {
        for (bay, levels) in bays.iter().enumerate() {
            for (level, &t) in levels.iter().enumerate() {
                let here = rows.iter().filter(|r| r.rack == rack && r.bay == Some(bay) && r.level == Some(level));
                let (listed, right) = here.fold((0, 0), |(n, k), r| (n + 1, k + usize::from(r.correct)));
                out.push(StockCompartmentRow { rack, bay, level, true_boxes: t, listed, listed_correct: right });
            }
        }
    }
    out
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

    fn tb(text: &str, rack: usize, bay: usize, level: usize) -> TrueBox {
        TrueBox { text: text.into(), rack, bay, level }
    }

    fn entry(text: &str, rack: usize, comp: Option<(usize, usize)>, places: usize) -> crate::count::flight::StockEntry {
        crate::count::flight::StockEntry { text: text.into(), rack, compartment: comp, first_shot: 0, best_shot: 1, sightings: places, places }
    }

    #[test]
    fn stock_list_precision_and_recall_on_a_hand_made_list() {
        // Five true boxes; the list has 3 right, 1 misplaced (right id, wrong
        // bay), 1 unknown id; 1 box is not listed.
        let boxes = [tb("000000", 0, 0, 0), tb("000100", 0, 0, 1), tb("001000", 0, 1, 0), tb("011000", 1, 1, 0), tb("012100", 1, 2, 1)];
        let entries = [
            entry("000000", 0, Some((0, 0)), 1),
            entry("000100", 0, Some((0, 1)), 2),
            entry("001000", 0, Some((2, 0)), 2),
            entry("011000", 1, Some((1, 0)), 1),
            entry("999999", 1, Some((1, 0)), 1),
        ];
        let rows = stock_rows(&entries, &boxes);
        assert_eq!(rows.iter().map(|r| r.correct).collect::<Vec<_>>(), [1, 1, 0, 1, 0]);
        assert_eq!((rows[2].true_bay, rows[4].true_rack), (Some(1), None));
        let in_view = ["000000".to_string(), "000100".into(), "001000".into(), "011000".into()];
        let s = summarise_stock(&rows, &boxes, &in_view, 9, 0);
        assert_eq!((s.entries, s.correct, s.misplaced, s.unknown_ids), (5, 3, 1, 1));
        assert!((s.precision - 3.0 / 5.0).abs() < 1e-12 && (s.recall - 3.0 / 5.0).abs() < 1e-12 && (s.read_recall - 4.0 / 5.0).abs() < 1e-12);
        assert_eq!((s.disagreements, s.disagreements_right), (2, 1));
        assert_eq!((s.in_view_counted, s.missed_never_in_view), (4, 1));
        // Per compartment: rack 0 bay 2 level 0 holds no box but one (wrong) entry.
        let truth = vec![vec![vec![1, 1], vec![1, 0], vec![0, 0]], vec![vec![0, 0], vec![1, 0], vec![0, 1]]];
        let c = stock_compartments(&rows, &truth);
        assert_eq!(c.len(), 12);
        let at = |r: usize, b: usize, l: usize| c.iter().find(|x| (x.rack, x.bay, x.level) == (r, b, l)).map(|x| (x.true_boxes, x.listed, x.listed_correct));
        assert_eq!(at(0, 2, 0), Some((0, 1, 0)));
        assert_eq!(at(1, 1, 0), Some((1, 2, 1)));
        assert_eq!(at(1, 2, 1), Some((1, 0, 0)));
        // A sighting whose text differs from the label at its centre is a wrong read.
        let truth_labels = [TrueLabel { text: "000000".into(), corners: [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]] }];
        let sight =
            |text: &str, c: [f64; 2]| crate::count::flight::Sighting { shot: 0, rack: 0, compartment: None, text: text.into(), center: c, area_px: 1.0 };
        assert_eq!(wrong_sightings(&[sight("000000", [5.0, 5.0])], &truth_labels), 0);
        assert_eq!(wrong_sightings(&[sight("000001", [5.0, 5.0]), sight("000000", [50.0, 5.0])], &truth_labels), 2);
        assert!(summarise_stock(&[], &[], &[], 0, 0).precision.is_nan());
    }
}
