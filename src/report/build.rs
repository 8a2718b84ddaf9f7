//! `vfmbench report` and `vfmbench verify`: read a run folder, compare it with
//! the published tables, write `report.md`, `report.csv` and `plots/` (with
//! held-out flights also the route section and figures of `routes`).

use std::collections::BTreeMap;
use std::path::Path;

use crate::dataset::Target;
use crate::io::write_atomic;

use super::compare::{compare, Comparison};
use super::files::read_record;
use super::markdown::{report_csv, report_md};
use super::paper::{published_tables, table6, Tolerances};
use super::plots::{r2_bars, scatter, scatter_grid, Scatter};

/// The test rows' truth and predictions per target, read from `predictions.csv`.
pub type ReadPredictions = BTreeMap<Target, (Vec<f64>, Vec<(String, Vec<f64>)>)>;

/// Parse the text of a run's `predictions.csv`; `path` names it in errors.
pub fn parse_predictions(text: &str, path: &Path) -> Result<ReadPredictions, String> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().ok_or_else(|| format!("{}: empty", path.display()))?.split(',').collect();
    if header.len() < 4 || header[..3] != ["row", "flight", "step"] {
        return Err(format!("{}: not a vfmbench predictions file (header must start row,flight,step)", path.display()));
    }
    // Column j → (target, None = truth | Some(model)), or None for a per-frame
    // column that is no prediction (`routes` reads those by name).
    let mut cols: Vec<Option<(Target, Option<String>)>> = Vec::new();
    let mut current: Option<Target> = None;
    // The per-frame context columns (`files::CONTEXT_COLUMNS`) are no model's predictions.
    for h in &header[3..] {
        if super::files::CONTEXT_COLUMNS.contains(h) {
            cols.push(None);
            continue;
        }
        if let Some(t) = h.strip_suffix("_true").and_then(Target::from_name) {
            current = Some(t);
            cols.push(Some((t, None)));
            continue;
        }
        let t = current.ok_or_else(|| format!("{}: column `{h}` before any `<target>_true`", path.display()))?;
        let model =
            h.strip_prefix(&format!("{}_", t.name())).ok_or_else(|| format!("{}: column `{h}` does not belong to target {}", path.display(), t.name()))?;
        cols.push(Some((t, Some(model.to_string()))));
    }
    let mut out: ReadPredictions = BTreeMap::new();
    for (t, m) in cols.iter().flatten() {
        let e = out.entry(*t).or_default();
        if let Some(m) = m {
            e.1.push((m.clone(), Vec::new()));
        }
    }
    for (i, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != header.len() {
            return Err(format!("{}:{}: expected {} fields, found {}", path.display(), i + 2, header.len(), f.len()));
        }
        let mut model_idx: BTreeMap<Target, usize> = BTreeMap::new();
        for (j, col) in cols.iter().enumerate() {
            let Some((t, m)) = col else { continue };
            let v: f64 = f[j + 3].parse().map_err(|_| format!("{}:{}: `{}` is not a number", path.display(), i + 2, f[j + 3]))?;
            let e = out.get_mut(t).expect("created above");
            match m {
                None => e.0.push(v),
                Some(_) => {
                    let k = model_idx.entry(*t).or_insert(0);
                    e.1[*k].1.push(v);
                    *k += 1;
                }
            }
        }
    }
    Ok(out)
}

fn figure_number(t: Target) -> u8 {
    match t {
        Target::X => 7,
        Target::Y => 8,
        Target::Z => 9,
        Target::Yaw => 10,
    }
}

fn quantity(t: Target) -> String {
    format!("{} ({})", t.name(), if t == Target::Yaw { "°" } else { "m" })
}

/// Load the tolerances: a file if given, else the compiled-in ones.
pub fn load_tolerances(path: Option<&Path>) -> Result<Tolerances, String> {
    match path {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| format!("{}: cannot read: {e}", p.display()))?;
            Tolerances::parse(&text, &p.display().to_string())
        }
        None => Tolerances::builtin(),
    }
}

/// Compare the run in `dir` with the paper.
pub fn comparison(dir: &Path, tol: &Tolerances) -> Result<(crate::eval::RunRecord, Comparison), String> {
    let rec = read_record(dir)?;
    let tables = published_tables()?;
    let cmp = compare(&rec, &tables, tol);
    Ok((rec, cmp))
}

/// What `report` wrote.
pub struct Written {
    pub files: Vec<String>,
    pub failures: Vec<String>,
}

/// Read the `summary.csv` of the tracking run folder `dir` (`vfmbench track`'s
/// `results/tracking`) for Table 6's fused row.
pub fn read_tracking(dir: &Path) -> Result<Vec<super::tracking::SummaryLine>, String> {
    let path = dir.join("summary.csv");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: cannot read the tracking summary ({e}); run `vfmbench track` first", path.display()))?;
    super::tracking::parse_summary(&text, &path)
}

/// Write `report.md`, `report.csv` and the figures into the run folder `dir`;
/// with `baseline`, also a section setting this run beside that run's folder;
/// with `tracking` (a `vfmbench track` folder), Table 6's fused row. Both are
/// read before anything is written.
pub fn write_report(dir: &Path, tol: &Tolerances, baseline: Option<&Path>, tracking: Option<&Path>) -> Result<Written, String> {
    let (rec, cmp) = comparison(dir, tol)?;
    let tracking = tracking.map(read_tracking).transpose()?;
    let other = baseline.map(|b| read_record(b).map(|r| (r, b.display().to_string()))).transpose()?;
    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    let mut figures: Vec<(String, String)> = Vec::new();
    // predictions.csv is read once: the figures here, the routes below.
    let preds_path = dir.join("predictions.csv");
    let preds_text =
        if preds_path.exists() { Some(std::fs::read_to_string(&preds_path).map_err(|e| format!("{}: cannot read: {e}", preds_path.display()))?) } else { None };
    if let Some(text) = &preds_text {
        let preds = parse_predictions(text, &preds_path)?;
        for (t, (truth, models)) in &preds {
            // The best by R² among the models whose R² is defined.
            let Some(best) = rec.results.iter().filter(|r| r.target == t.name() && !r.holdout.r2.is_nan()).max_by(|a, b| a.holdout.r2.total_cmp(&b.holdout.r2))
            else {
                continue;
            };
            let Some((_, best_pred)) = models.iter().find(|(m, _)| *m == best.model) else { continue };
            let fig = scatter(&Scatter {
                title: format!("{} prediction with {} (cf. paper Figure {})", t.name(), best.model, figure_number(*t)),
                quantity: quantity(*t),
                actual: truth,
                predicted: best_pred,
            })?;
            let stem = format!("plots/fig{}_{}_best", figure_number(*t), t.name());
            figures.push((format!("Figure {} counterpart: {} with {}", figure_number(*t), t.name(), best.model), format!("{stem}.png")));
            files.push((format!("{stem}.png"), fig.png));
            files.push((format!("{stem}.svg"), fig.svg.into_bytes()));
            let panels: Vec<Scatter> = models.iter().map(|(m, p)| Scatter { title: m.clone(), quantity: quantity(*t), actual: truth, predicted: p }).collect();
            let grid = scatter_grid(&format!("{}: predicted vs actual, every model (test rows)", t.name()), &panels)?;
            let stem = format!("plots/{}_all_models", t.name());
            figures.push((format!("{}: every model", t.name()), format!("{stem}.png")));
            files.push((format!("{stem}.png"), grid.png));
            files.push((format!("{stem}.svg"), grid.svg.into_bytes()));
        }
    }
    if !cmp.cells.is_empty() {
        let bars = r2_bars(&cmp)?;
        figures.push(("R², vfmbench vs published".into(), "plots/r2_vs_paper.png".into()));
        files.push(("plots/r2_vs_paper.png".into(), bars.png));
        files.push(("plots/r2_vs_paper.svg".into(), bars.svg.into_bytes()));
    }
    let mut md = report_md(&rec, &cmp, &table6()?, &figures, tracking.as_deref());
    // Held-out flights only: route statistics and figures (nothing for a random split).
    if super::routes::applies(&rec) {
        let (record_file, preds_file) = (dir.join("run.json").display().to_string(), preds_path.display().to_string());
        if let Some(out) =
            super::routes::routes_section(&rec, &record_file, preds_text.as_deref().map(|t| (t, preds_file.as_str()))).map_err(|e| e.to_string())?
        {
            md.push_str(&out.markdown);
            files.extend(out.files);
        }
    }
    if let Some((o, name)) = &other {
        md.push_str(&super::versus::baseline_section(&rec, o, name));
    }
    if let Some(section) = super::implementations::section(&rec, preds_text.as_deref()) {
        md.push_str(&section);
    }
    files.push(("report.md".into(), md.into_bytes()));
    files.push(("report.csv".into(), report_csv(&cmp).into_bytes()));
    for (name, bytes) in &files {
        write_atomic(&dir.join(name), bytes).map_err(|e| format!("{}: cannot write: {e}", dir.join(name).display()))?;
    }
    Ok(Written { files: files.into_iter().map(|f| f.0).collect(), failures: cmp.failures() })
}
