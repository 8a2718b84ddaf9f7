//! `vfmbench count FILE`: survey every rack of the inventory file's world with the
//! counting camera (`count::survey`), count each with both counters, score them
//! against the world's ground truth (`count::score`) and write
//! `results/<name>/` atomically: counts.csv, labels.csv, frames/, figure6/,
//! run.json and report.md, and the resolution × stand-off grid (`count::grid`):
//! grid.csv and plots/{read_rate,blob_accuracy}.svg (schema: README.md, "The product counter").
//! An inventory file with `count.mode: flight` goes to `count_flight` instead
//! (the stock list from one flight; `--figure6` is refused there).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{anyhow, bail, Context, Result};

use crate::config::inventory;
use crate::count::grid::{run_grid, GridPoint};
use crate::count::score::{label_rows, rack_rows, summarise, summarise_labels, CompartmentRow, LabelRow};
use crate::count::survey::{build_world, survey};
use crate::count::RackOutcome;
use crate::io::write_dir_atomic;
use crate::report::count_plots::{rate_plot, RateSeries};

use super::shared::{bar, resolve_experiment};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Inventory YAML (e.g. experiments/inventory.yaml), or a bare name looked up in experiments/.
    file: String,
    /// Write the Figure 6 panels (a)–(h) of this rack (marker id) into figure6/
    /// (survey mode; default 0).
    #[arg(long, value_name = "RACK")]
    figure6: Option<usize>,
    /// Results root: the run writes DIR/<name>/.
    #[arg(long, value_name = "DIR", default_value = "results")]
    results: PathBuf,
    /// Survey (or, in flight mode, fly past and count) only these racks
    /// (comma-separated marker ids); default all.
    #[arg(long, value_name = "IDS", value_delimiter = ',')]
    racks: Option<Vec<usize>>,
}

fn png(img: &image::DynamicImage) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png).map_err(|e| anyhow!("encoding a PNG: {e}"))?;
    Ok(out)
}

pub(super) fn csv_bytes<T: serde::Serialize>(rows: &[T], header: &[&str]) -> Result<Vec<u8>> {
    let mut w = csv::WriterBuilder::new().has_headers(!rows.is_empty()).from_writer(Vec::new());
    if rows.is_empty() {
        w.write_record(header)?;
    }
    for r in rows {
        w.serialize(r)?;
    }
    w.into_inner().map_err(|e| anyhow!("writing CSV: {e}"))
}

const COUNT_HEADER: [&str; 8] = ["rack", "bay", "level", "true_boxes", "seen", "blob_count", "label_count", "fused_count"];
const GRID_HEADER: [&str; 14] = [
    "width_px",
    "height_px",
    "megapixels",
    "standoff_m",
    "racks",
    "racks_found",
    "labels_in_view",
    "labels_read",
    "read_rate_pct",
    "wrong_reads",
    "compartments_seen",
    "blob_exact",
    "blob_exact_pct",
    "label_exact_pct",
];
type Pick = fn(&GridPoint) -> f64;
const GRID_PLOTS: [(&str, &str, &str, Pick); 2] = [
    ("read_rate", "Label read rate", "labels read right / in view (%)", |p| p.read_rate_pct),
    ("blob_accuracy", "Blob counter: compartments exact", "exact compartments / seen (%)", |p| p.blob_exact_pct),
];
const LABEL_HEADER: [&str; 8] = ["frame", "rack", "text", "true_text", "x_min", "y_min", "x_max", "y_max"];

pub fn run(a: Args, quiet: bool) -> Result<ExitCode> {
    let path = resolve_experiment(&a.file)?;
    let inv = inventory::load(&path)?;
    let n_racks = crate::sim::world::marker_count(&inv.world);
    let racks: Vec<usize> = a.racks.clone().unwrap_or_else(|| (0..n_racks).collect());
    if racks.is_empty() || racks.iter().any(|&r| r >= n_racks) {
        bail!("--racks must list rack ids in 0–{}", n_racks - 1);
    }
    if inv.count.mode == "flight" {
        if a.figure6.is_some() {
            bail!("--figure6 applies to count.mode: survey; {} sets count.mode: flight", path.display());
        }
        return super::count_flight::run(&inv, &path, &a.file, &racks, a.racks.is_some(), &a.results, quiet);
    }
    let figure6 = a.figure6.unwrap_or(0);
    if figure6 >= n_racks {
        bail!("--figure6 {} is not a rack: the racks are 0–{}", figure6, n_racks - 1);
    }
    let world = build_world(inv.seed, &inv.world).context("building the world")?;
    let t0 = Instant::now();
    let g = &inv.count.grid;
    let grid_frames = if g.racks.is_empty() { 0 } else { g.racks.len() * g.resolutions_px.len() * g.standoffs_m.len() };
    let pb = bar((racks.len() + grid_frames) as u64, quiet, "count");
    let frames = survey(&world, &inv.world, &inv.count, &racks, Some(figure6), &|| pb.inc(1));
    let secs = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let grid = run_grid(&world, &inv.world, &inv.count, &|| pb.inc(1));
    pb.finish_and_clear();
    let grid_secs = t1.elapsed().as_secs_f64();

    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    let mut counts: Vec<CompartmentRow> = Vec::new();
    let mut labels: Vec<LabelRow> = Vec::new();
    let (mut in_view, mut not_found): (Vec<String>, Vec<usize>) = (Vec::new(), Vec::new());
    for f in &frames {
        let name = format!("frames/rack_{:02}.png", f.rack);
        files.push((name.clone(), png(&image::DynamicImage::ImageRgb8(f.image.clone()))?));
        counts.extend(rack_rows(f.rack, &f.outcome, &f.truth));
        match &f.outcome {
            RackOutcome::Counted(rc) => {
                labels.extend(label_rows(&name, f.rack, &rc.labels, &f.labels_in_view));
                in_view.extend(f.own_labels_in_view.iter().cloned());
                if let Some(p) = &rc.panels {
                    for (stem, img) in p.named() {
                        files.push((format!("figure6/{stem}.png"), png(&img)?));
                    }
                }
            }
            RackOutcome::NotFound => {
                not_found.push(f.rack);
                in_view.extend(f.own_labels_in_view.iter().cloned());
            }
        }
    }
    let summary = summarise(&counts);
    let lsum = summarise_labels(&labels, &in_view);
    files.push(("counts.csv".into(), csv_bytes(&counts, &COUNT_HEADER)?));
    files.push(("labels.csv".into(), csv_bytes(&labels, &LABEL_HEADER)?));
    if !grid.is_empty() {
        files.push(("grid.csv".into(), csv_bytes(&grid, &GRID_HEADER)?));
        for (stem, title, y_desc, pick) in GRID_PLOTS {
            let series: Vec<RateSeries> = g
                .standoffs_m
                .iter()
                .map(|&d| RateSeries {
                    name: format!("{d} m stand-off"),
                    points: grid.iter().filter(|p| p.standoff_m == d).map(|p| (p.megapixels, pick(p))).collect(),
                })
                .collect();
            let title = format!("{title}, racks {:?}", g.racks);
            let fig = rate_plot(&title, y_desc, &series).map_err(|e| anyhow!("{stem}: {e}"))?;
            files.push((format!("plots/{stem}.svg"), fig.svg.into_bytes()));
        }
    }
    let run = serde_json::json!({
        "inventory": inv,
        "racks": racks,
        "racks_not_found": not_found,
        "counters": summary,
        "labels": lsum,
        "survey_seconds": secs,
        "grid_seconds": grid_secs,
    });
    files.push(("run.json".into(), (serde_json::to_string_pretty(&run)? + "\n").into_bytes()));
    let file_name = path.file_name().map_or_else(|| a.file.clone(), |f| f.to_string_lossy().into_owned());
    let racks_arg = a.racks.as_ref().map_or(String::new(), |r| format!(" --racks {}", r.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(",")));
    let command = format!("vfmbench count {file_name} --figure6 {figure6}{racks_arg}");
    files.push(("report.md".into(), report(&inv, &command, &counts, &summary, &lsum, &not_found, figure6, secs, &grid).into_bytes()));
    let dir = a.results.join(&inv.name);
    write_dir_atomic(&dir, &files).with_context(|| format!("writing {}", dir.display()))?;
    say!("{}: {} racks, labels read {}/{} ({} wrong)", dir.display(), frames.len(), lsum.read_right, lsum.in_view, lsum.wrong_reads);
    for s in &summary {
        say!("  {:<7} exact {:>3}/{:<3} ({:.1} %)  MAE {:.3}  stock error {:+}", s.counter, s.exact, s.compartments_seen, s.exact_pct, s.mae, s.total_error);
    }
    Ok(ExitCode::SUCCESS)
}

#[allow(clippy::too_many_arguments)]
fn report(
    inv: &inventory::Inventory,
    command: &str,
    rows: &[CompartmentRow],
    summary: &[crate::count::score::CounterSummary],
    l: &crate::count::score::LabelSummary,
    not_found: &[usize],
    fig: usize,
    secs: f64,
    grid: &[GridPoint],
) -> String {
    let mut s = String::new();
    let c = &inv.count;
    let _ = writeln!(s, "# Product counter: {}\n", inv.name);
    let _ = writeln!(s, "Made by `{command}`. The positioning camera of the experiments (320 × 240) gives a label module 0.2 px and reads no label; see the README's section \"The product counter\" for the camera the counter needs.\n");
    let _ = writeln!(
        s,
        "Survey: one frame per rack, {} m from its face, {} m up; counting camera {} × {} px, {}° horizontal field of view; labels {} × {} mm Data Matrix.\n",
        c.standoff_m,
        c.height_m,
        c.camera.resolution_px[0],
        c.camera.resolution_px[1],
        c.camera.hfov_deg,
        inv.world.label_size_m[0] * 1e3,
        inv.world.label_size_m[1] * 1e3
    );
    let _ = writeln!(s, "| counter | compartments seen | exact | exact % | MAE | total stock error | occupancy precision | occupancy recall |\n|---|---|---|---|---|---|---|---|");
    for x in summary {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.1} | {:.3} | {:+} | {:.3} | {:.3} |",
            x.counter, x.compartments_seen, x.exact, x.exact_pct, x.mae, x.total_error, x.occupancy_precision, x.occupancy_recall
        );
    }
    let _ = writeln!(
        s,
        "\nLabels: {} of the {} labels in view read right ({:.1} %), wrong reads: {} (must be 0).\n",
        l.read_right, l.in_view, l.read_rate_pct, l.wrong_reads
    );
    if !not_found.is_empty() {
        let _ = writeln!(s, "Racks whose marker was not found (their compartments are \"not seen\", never zero): {not_found:?}\n");
    }
    let _ =
        writeln!(s, "## Failure cases (a counter's count differs from the truth)\n\n| rack | bay | level | true | blobs | labels |\n|---|---|---|---|---|---|");
    let fmt = |v: Option<usize>| v.map_or("–".to_string(), |v| v.to_string());
    for r in rows.iter().filter(|r| r.seen == 1 && (r.blob_count != Some(r.true_boxes) || r.label_count != Some(r.true_boxes))) {
        let _ = writeln!(s, "| {} | {} | {} | {} | {} | {} |", r.rack, r.bay, r.level, r.true_boxes, fmt(r.blob_count), fmt(r.label_count));
    }
    let _ = writeln!(s, "\n## Figure 6 counterpart (rack {fig})\n");
    for (k, stem) in ["a_marker", "b_mask", "c_masked", "d_gray", "e_threshold", "f_blur", "g_close", "h_blobs"].iter().enumerate() {
        let _ = writeln!(s, "{}. ![{stem}](figure6/{stem}.png)", (b'a' + k as u8) as char);
    }
    if !grid.is_empty() {
        let g = &c.grid;
        let _ = writeln!(
            s,
            "\n## Read rate and blob-count accuracy against resolution and stand-off\n\nRacks {:?}, each grid point a survey of them as above with that resolution and stand-off ([grid.csv](grid.csv)).\n\n![label read rate](plots/read_rate.svg)\n\n![blob-count accuracy](plots/blob_accuracy.svg)\n\n| resolution | MP | stand-off (m) | racks found | labels read / in view | wrong | label counter exact % | blob counter exact % |\n|---|---|---|---|---|---|---|---|",
            g.racks
        );
        let pct = |v: f64| if v.is_finite() { format!("{v:.1}") } else { "–".into() };
        for p in grid {
            let _ = writeln!(
                s,
                "| {} × {} | {:.2} | {} | {}/{} | {}/{} | {} | {} | {} |",
                p.width_px,
                p.height_px,
                p.megapixels,
                p.standoff_m,
                p.racks_found,
                p.racks,
                p.labels_read,
                p.labels_in_view,
                p.wrong_reads,
                pct(p.label_exact_pct),
                pct(p.blob_exact_pct)
            );
        }
    }
    let _ = writeln!(s, "\nSurvey time: {secs:.1} s (render + both counters, all racks).");
    s
}
