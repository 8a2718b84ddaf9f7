//! The published values of Ekici et al. (2023) as data, and the tolerances a
//! reproduction is held to. The files live in `paper_tables/` and are compiled
//! into the binary, so `report` and `verify` need nothing but a results folder;
//! `--tolerances FILE` reads another tolerance file instead.

use std::collections::BTreeMap;

use serde::Deserialize;

use crate::dataset::Target;

/// One printed row of Tables 2–5.
#[derive(Debug, Clone, PartialEq)]
pub struct PublishedRow {
    /// The paper's model label: AdaBoost, MLP, K-NN, RF, XGBoost.
    pub model: String,
    pub train_s: f64,
    pub test_s: f64,
    /// As printed (units: see `paper_tables/errata.md`; metres for x, y, z, degrees for yaw).
    pub mae: f64,
    pub r2: f64,
}

/// One of Tables 2–5.
#[derive(Debug, Clone, PartialEq)]
pub struct PublishedTable {
    pub number: u8,
    pub target: Target,
    /// In the paper's printed order.
    pub rows: Vec<PublishedRow>,
}

/// One row of Table 6.
#[derive(Debug, Clone, PartialEq)]
pub struct Table6Row {
    pub reference: String,
    pub method: String,
    pub x_m: Option<f64>,
    pub y_m: Option<f64>,
    pub z_m: Option<f64>,
    pub area_m2: f64,
    pub min_error_xy_cm: f64,
    pub error_per_area: f64,
}

const TABLES: [(u8, Target, &str); 4] = [
    (2, Target::X, include_str!("../../paper_tables/table2_x.csv")),
    (3, Target::Y, include_str!("../../paper_tables/table3_y.csv")),
    (4, Target::Z, include_str!("../../paper_tables/table4_z.csv")),
    (5, Target::Yaw, include_str!("../../paper_tables/table5_yaw.csv")),
];
const TABLE6: &str = include_str!("../../paper_tables/table6_comparison.csv");
/// The tolerances the default reproduction is held to.
pub const TOLERANCES: &str = include_str!("../../paper_tables/tolerances.yaml");

fn num(s: &str, what: &str) -> Result<f64, String> {
    s.trim().parse().map_err(|_| format!("{what}: {s:?} is not a number"))
}

/// Tables 2–5.
pub fn published_tables() -> Result<Vec<PublishedTable>, String> {
    TABLES
        .iter()
        .map(|&(number, target, text)| {
            let mut rows = Vec::new();
            for (i, line) in text.lines().enumerate().skip(1).filter(|(_, l)| !l.trim().is_empty()) {
                let f: Vec<&str> = line.split(',').collect();
                let at = format!("paper_tables table {number} line {}", i + 1);
                if f.len() != 5 {
                    return Err(format!("{at}: expected 5 fields (model,train_s,test_s,mae,r2)"));
                }
                rows.push(PublishedRow {
                    model: f[0].to_string(),
                    train_s: num(f[1], &at)?,
                    test_s: num(f[2], &at)?,
                    mae: num(f[3], &at)?,
                    r2: num(f[4], &at)?,
                });
            }
            Ok(PublishedTable { number, target, rows })
        })
        .collect()
}

/// Table 6.
pub fn table6() -> Result<Vec<Table6Row>, String> {
    let opt = |s: &str, at: &str| if s.trim().is_empty() { Ok(None) } else { num(s, at).map(Some) };
    TABLE6
        .lines()
        .enumerate()
        .skip(1)
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, line)| {
            let f: Vec<&str> = line.split(',').collect();
            let at = format!("paper_tables table 6 line {}", i + 1);
            if f.len() != 8 {
                return Err(format!("{at}: expected 8 fields"));
            }
            Ok(Table6Row {
                reference: f[0].to_string(),
                method: f[1].to_string(),
                x_m: opt(f[2], &at)?,
                y_m: opt(f[3], &at)?,
                z_m: opt(f[4], &at)?,
                area_m2: num(f[5], &at)?,
                min_error_xy_cm: num(f[6], &at)?,
                error_per_area: num(f[7], &at)?,
            })
        })
        .collect()
}

/// A cell whose tolerance differs from the default, with why.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellTolerance {
    pub r2: f64,
    pub reason: String,
}

/// `paper_tables/tolerances.yaml`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tolerances {
    /// Allowed |ΔR²| for every cell not listed in `cells`.
    pub default_r2: f64,
    /// Whether each table's ranking of models by R² must match the paper's.
    pub ranking_must_match: bool,
    /// Which run entry (`models[].name`) stands for each published row label.
    pub compare: BTreeMap<String, String>,
    /// Per target (`x`, `y`, `z`, `yaw`), per published label.
    #[serde(default)]
    pub cells: BTreeMap<String, BTreeMap<String, CellTolerance>>,
}

/// Widest bound a cell may have without a written reason.
pub const MAX_PLAIN_TOLERANCE: f64 = 0.05;

impl Tolerances {
    /// Parse and check a tolerance file.
    pub fn parse(text: &str, source: &str) -> Result<Tolerances, String> {
        let t: Tolerances = serde_saphyr::from_str(text).map_err(|e| format!("{source}: {e}"))?;
        if !(t.default_r2 > 0.0 && t.default_r2 <= MAX_PLAIN_TOLERANCE) {
            return Err(format!("{source}: default_r2 = {} must be in (0, {MAX_PLAIN_TOLERANCE}]", t.default_r2));
        }
        for (target, cells) in &t.cells {
            if Target::from_name(target).is_none() {
                return Err(format!("{source}: cells.{target}: not a target (x, y, z, yaw)"));
            }
            for (label, c) in cells {
                if !t.compare.contains_key(label) {
                    return Err(format!(
                        "{source}: cells.{target}.{label}: no such published row (compare lists: {})",
                        t.compare.keys().cloned().collect::<Vec<_>>().join(", ")
                    ));
                }
                if !(c.r2 > 0.0 && c.r2 <= 1.0) {
                    return Err(format!("{source}: cells.{target}.{label}.r2 = {} must be in (0, 1]", c.r2));
                }
                if c.r2 > MAX_PLAIN_TOLERANCE && c.reason.trim().is_empty() {
                    return Err(format!("{source}: cells.{target}.{label}: a bound wider than {MAX_PLAIN_TOLERANCE} needs a reason"));
                }
            }
        }
        Ok(t)
    }

    /// The compiled-in `paper_tables/tolerances.yaml`.
    pub fn builtin() -> Result<Tolerances, String> {
        Self::parse(TOLERANCES, "paper_tables/tolerances.yaml")
    }

    /// The bound for one cell.
    pub fn for_cell(&self, target: Target, label: &str) -> (f64, Option<&str>) {
        match self.cells.get(target.name()).and_then(|c| c.get(label)) {
            Some(c) => (c.r2, Some(c.reason.as_str())),
            None => (self.default_r2, None),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn published_tables_are_the_papers() {
        let t = published_tables().unwrap();
        assert_eq!(t.len(), 4);
        assert_eq!(t[0].rows[0], PublishedRow { model: "AdaBoost".into(), train_s: 20.441, test_s: 0.258, mae: 0.105, r2: 0.991 });
        assert_eq!(t[3].target, Target::Yaw);
        assert_eq!(t[3].rows[4].model, "K-NN");
        assert_eq!(t[3].rows[4].r2, 0.762);
        for tb in &t {
            assert_eq!(tb.rows.len(), 5);
        }
        let t6 = table6().unwrap();
        assert_eq!(t6.last().unwrap().reference, "Proposed Method");
        assert_eq!(t6.last().unwrap().min_error_xy_cm, 15.20);
        assert_eq!(t6[0].z_m, None);
    }

    #[test]
    fn builtin_tolerances_are_valid() {
        let t = Tolerances::builtin().unwrap();
        assert!(t.default_r2 <= MAX_PLAIN_TOLERANCE);
        for label in ["AdaBoost", "MLP", "K-NN", "RF", "XGBoost"] {
            assert!(t.compare.contains_key(label), "{label}");
        }
    }

    #[test]
    fn tolerance_rules() {
        let base = "default_r2: 0.02\nranking_must_match: false\ncompare: {RF: random_forest}\n";
        assert!(Tolerances::parse(base, "t").is_ok());
        assert!(Tolerances::parse(&base.replace("0.02", "0.2"), "t").unwrap_err().contains("default_r2"));
        let wide = format!("{base}cells:\n  z:\n    RF: {{r2: 0.1, reason: ''}}\n");
        assert!(Tolerances::parse(&wide, "t").unwrap_err().contains("needs a reason"));
        let ok = format!("{base}cells:\n  z:\n    RF: {{r2: 0.1, reason: see docs}}\n");
        let t = Tolerances::parse(&ok, "t").unwrap();
        assert_eq!(t.for_cell(Target::Z, "RF"), (0.1, Some("see docs")));
        assert_eq!(t.for_cell(Target::X, "RF"), (0.02, None));
        let bad_target = format!("{base}cells:\n  roll:\n    RF: {{r2: 0.01, reason: x}}\n");
        assert!(Tolerances::parse(&bad_target, "t").unwrap_err().contains("not a target"));
        let bad_label = format!("{base}cells:\n  x:\n    SVM: {{r2: 0.01, reason: x}}\n");
        assert!(Tolerances::parse(&bad_label, "t").unwrap_err().contains("no such published row"));
        assert!(Tolerances::parse("default_r2: 0.02\n", "t").is_err());
    }
}
