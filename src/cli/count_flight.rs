//! `vfmbench count FILE` with `count.mode: flight`: plan the route past the
//! racks (`count::flight::plan_route`), fly it with the counting camera
//! (`count::flight::fly`), build the stock list (`count::flight::stock_list`),
//! score it against the world's boxes (`count::score`) and write
//! `results/<name>/` atomically: stock.csv, sightings.csv, frames.csv,
//! compartments.csv, plots/route.svg, run.json and report.md (schema: the
//! README, "results/inventory_flight/ schema"). Everything but
//! run.json's `flight_seconds` is the same bytes on every run and thread count.

use std::fmt::Write as _;
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{anyhow, Context, Result};
use serde::Serialize;

use crate::config::inventory::Inventory;
use crate::count::flight::{fly, plan_route, stock_list, FlightShot, Route};
use crate::count::score::{
    stock_compartments, stock_rows, summarise_stock, true_text_at, wrong_sightings, StockCompartmentRow, StockRow, StockSummary, TrueBox,
};
use crate::io::write_dir_atomic;
use crate::report::route_plots::{route_figure, RoutePanel};
use crate::report::routes::floor_plan;
use crate::sim::Warehouse;

use super::count::csv_bytes;
use super::shared::bar;

const STOCK_HEADER: [&str; 12] =
    ["text", "rack", "bay", "level", "first_frame", "best_frame", "sightings", "places", "true_rack", "true_bay", "true_level", "correct"];
const FRAME_HEADER: [&str; 16] = [
    "frame",
    "leg_rack",
    "x_m",
    "y_m",
    "z_m",
    "yaw_deg",
    "free",
    "rack",
    "found",
    "compartments_seen",
    "blob_count",
    "label_count",
    "labels_read",
    "new_labels",
    "labels_in_view",
    "wrong_reads",
];
const SIGHTING_HEADER: [&str; 9] = ["frame", "rack", "bay", "level", "text", "true_text", "x_px", "y_px", "area_px"];
const COMPARTMENT_HEADER: [&str; 6] = ["rack", "bay", "level", "true_boxes", "listed", "listed_correct"];

/// One row of `frames.csv`: one rack counted in one frame (a frame that counted
/// no rack has one row with `rack` empty).
#[derive(Debug, Serialize)]
struct FrameRow {
    frame: usize,
    leg_rack: usize,
    x_m: f64,
    y_m: f64,
    z_m: f64,
    yaw_deg: f64,
    free: u8,
    rack: Option<usize>,
    found: Option<u8>,
    compartments_seen: Option<usize>,
    blob_count: Option<usize>,
    label_count: Option<usize>,
    labels_read: Option<usize>,
    /// Labels of this rack first read in this frame.
    new_labels: Option<usize>,
    /// This rack's labels truly in view in this frame (ground truth).
    labels_in_view: Option<usize>,
    wrong_reads: Option<usize>,
}

/// One row of `sightings.csv`: one decoded label in one frame.
#[derive(Debug, Serialize)]
struct SightingRow {
    frame: usize,
    rack: usize,
    bay: Option<usize>,
    level: Option<usize>,
    text: String,
    /// The id on the label lying at the decoded centre; empty if none.
    true_text: String,
    x_px: f64,
    y_px: f64,
    area_px: f64,
}

fn mm(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

fn frame_rows(shots: &[FlightShot], stock: &[StockRow], world: &Warehouse) -> Vec<FrameRow> {
    // Ground truth (which rack a printed id is on), for the `labels_in_view` column.
    let ids: Vec<(String, usize)> = world.boxes.iter().map(|b| (b.stock_id(), b.rack)).collect();
    let rack_of: std::collections::BTreeMap<&str, usize> = ids.iter().map(|(t, r)| (t.as_str(), *r)).collect();
    let mut out = Vec::new();
    for f in shots {
        let p = &f.shot.pose;
        let base = |rack: Option<usize>| FrameRow {
            frame: f.shot.index,
            leg_rack: f.shot.leg_rack,
            x_m: mm(p.position.x),
            y_m: mm(p.position.y),
            z_m: mm(p.position.z),
            yaw_deg: mm(p.yaw_deg()),
            free: u8::from(f.shot.free),
            rack,
            found: None,
            compartments_seen: None,
            blob_count: None,
            label_count: None,
            labels_read: None,
            new_labels: None,
            labels_in_view: None,
            wrong_reads: None,
        };
        if f.racks.is_empty() {
            out.push(base(None));
        }
        for r in &f.racks {
            let own: Vec<_> = f.sightings.iter().filter(|s| s.rack == r.rack).cloned().collect();
            let new = stock.iter().filter(|e| e.first_frame == f.shot.index && own.iter().any(|s| s.text == e.text)).count();
            let in_view = f.labels_in_view.iter().filter(|l| rack_of.get(l.text.as_str()) == Some(&r.rack)).count();
            out.push(FrameRow {
                found: Some(u8::from(r.found)),
                compartments_seen: Some(r.compartments_seen),
                blob_count: Some(r.blob_count),
                label_count: Some(r.label_count),
                labels_read: Some(r.labels_read),
                new_labels: Some(new),
                labels_in_view: Some(in_view),
                wrong_reads: Some(wrong_sightings(&own, &f.labels_in_view)),
                ..base(Some(r.rack))
            });
        }
    }
    out
}

/// Run flight mode. `racks`: the racks the route passes and the frames count.
pub fn run(inv: &Inventory, path: &Path, file_arg: &str, racks: &[usize], racks_given: bool, results: &Path, quiet: bool) -> Result<ExitCode> {
    let flight = inv.count.flight.clone().ok_or_else(|| anyhow!("count.mode: flight without flight settings"))?;
    let world = crate::count::survey::build_world(inv.seed, &inv.world).context("building the world")?;
    let route: Route = plan_route(&world, &inv.count, &flight, racks);
    let t0 = Instant::now();
    let pb = bar(route.shots.len() as u64, quiet, "flight");
    let shots = fly(&world, &inv.world, &inv.count, &flight, &route, racks, &|| pb.inc(1));
    pb.finish_and_clear();
    let secs = t0.elapsed().as_secs_f64();

    let all_sightings: Vec<_> = shots.iter().flat_map(|s| s.sightings.iter().cloned()).collect();
    let entries = stock_list(&all_sightings);
    let boxes: Vec<TrueBox> =
        world.boxes.iter().filter(|b| racks.contains(&b.rack)).map(|b| TrueBox { text: b.stock_id(), rack: b.rack, bay: b.bay, level: b.level }).collect();
    let stock = stock_rows(&entries, &boxes);
    let wrong: usize = shots.iter().map(|s| wrong_sightings(&s.sightings, &s.labels_in_view)).sum();
    let in_view: Vec<String> = shots.iter().flat_map(|s| s.counted_labels_in_view.iter().cloned()).collect();
    let summary = summarise_stock(&stock, &boxes, &in_view, all_sightings.len(), wrong);
    let counts = world.box_counts();
    let truth: Vec<Vec<Vec<usize>>> = counts.iter().enumerate().map(|(r, c)| if racks.contains(&r) { c.clone() } else { Vec::new() }).collect();
    let compartments = stock_compartments(&stock, &truth);
    let frames = frame_rows(&shots, &stock, &world);
    let sightings: Vec<SightingRow> = shots
        .iter()
        .flat_map(|f| {
            f.sightings.iter().map(|s| SightingRow {
                frame: s.shot,
                rack: s.rack,
                bay: s.compartment.map(|c| c.0),
                level: s.compartment.map(|c| c.1),
                text: s.text.clone(),
                true_text: true_text_at(&f.labels_in_view, s.center).unwrap_or_default().to_string(),
                x_px: mm(s.center[0]),
                y_px: mm(s.center[1]),
                area_px: mm(s.area_px),
            })
        })
        .collect();

    let mut files: Vec<(String, Vec<u8>)> = vec![
        ("stock.csv".into(), csv_bytes(&stock, &STOCK_HEADER)?),
        ("sightings.csv".into(), csv_bytes(&sightings, &SIGHTING_HEADER)?),
        ("frames.csv".into(), csv_bytes(&frames, &FRAME_HEADER)?),
        ("compartments.csv".into(), csv_bytes(&compartments, &COMPARTMENT_HEADER)?),
    ];
    let plan = floor_plan(&world);
    let dots: Vec<[f64; 2]> = route.shots.iter().map(|s| [s.pose.position.x, s.pose.position.y]).collect();
    let panel = RoutePanel {
        title: format!("{} frames, route {:.1} m", route.shots.len(), route.length_m),
        truth: route.path.clone(),
        models: vec![("frames".into(), dots)],
    };
    let fig = route_figure(&format!("Flight route: {} (black: the route; dots: the frames)", inv.name), Some(&plan), &[panel])
        .map_err(|e| anyhow!("route plot: {e}"))?;
    files.push(("plots/route.svg".into(), fig.svg.into_bytes()));

    let exact = compartments.iter().filter(|c| c.listed == c.true_boxes && c.listed == c.listed_correct).count();
    let not_free = route.shots.iter().filter(|s| !s.free).count();
    let racks_never_found: Vec<usize> = racks.iter().copied().filter(|r| !shots.iter().any(|s| s.racks.iter().any(|x| x.rack == *r && x.found))).collect();
    let file_name = path.file_name().map_or_else(|| file_arg.to_string(), |f| f.to_string_lossy().into_owned());
    let racks_arg = if racks_given { format!(" --racks {}", racks.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(",")) } else { String::new() };
    let command = format!("vfmbench count {file_name}{racks_arg}");
    let run = serde_json::json!({
        "inventory": inv,
        "racks": racks,
        "route": {
            "frames": route.shots.len(),
            "frames_not_free": not_free,
            "length_m": mm(route.length_m),
            "blocked_transits": route.blocked_transits,
        },
        "racks_never_found": racks_never_found,
        "stock": summary,
        "compartments": compartments.len(),
        "compartments_exact": exact,
        "flight_seconds": secs,
    });
    files.push(("run.json".into(), (serde_json::to_string_pretty(&run)? + "\n").into_bytes()));
    files.push(("report.md".into(), report(inv, &command, &route, &summary, &stock, &compartments, exact, &racks_never_found).into_bytes()));
    let dir = results.join(&inv.name);
    write_dir_atomic(&dir, &files).with_context(|| format!("writing {}", dir.display()))?;
    say!(
        "{}: {} frames, stock list {} entries: {} right (precision {:.3}, recall {:.3}), {} misplaced, {} wrong reads",
        dir.display(),
        route.shots.len(),
        summary.entries,
        summary.correct,
        summary.precision,
        summary.recall,
        summary.misplaced,
        summary.wrong_reads
    );
    Ok(ExitCode::SUCCESS)
}

#[allow(clippy::too_many_arguments)]
fn report(
    inv: &Inventory,
    command: &str,
    route: &Route,
    s: &StockSummary,
    stock: &[StockRow],
    comps: &[StockCompartmentRow],
    exact: usize,
    never_found: &[usize],
) -> String {
    let c = &inv.count;
    let f = c.flight.clone().unwrap_or_default();
    let pct = |v: f64| if v.is_finite() { format!("{:.1} %", 100.0 * v) } else { "–".into() };
    let mut o = String::new();
    let _ = writeln!(o, "# Product counter, flight mode: {}\n", inv.name);
    let _ = writeln!(o, "Made by `{command}`.\n");
    let _ = writeln!(
        o,
        "Route: a pass along every rack face, {} m from it and {} m up, looking straight at it; frames at most {} m apart ({} frames, {} inside a rack or wall and not taken; route {:.1} m with the transits, {} transit(s) blocked). Counting camera {} × {} px, {}° horizontal field of view. In every frame, both counters run for each rack whose marker the map puts in the image within {} m; each decoded label is placed by the homography of the marker of the rack it was read on, never by its id. A text read in several frames is listed once, at the place given by the frame where its label is largest.\n",
        c.standoff_m,
        c.height_m,
        f.spacing_m,
        route.shots.len(),
        route.shots.iter().filter(|x| !x.free).count(),
        route.length_m,
        route.blocked_transits,
        c.camera.resolution_px[0],
        c.camera.resolution_px[1],
        c.camera.hfov_deg,
        f.range_m
    );
    let _ = writeln!(o, "![route](plots/route.svg)\n");
    let _ = writeln!(o, "| figure | value |\n|---|---|");
    let rows: [(&str, String); 12] = [
        ("true boxes", s.true_boxes.to_string()),
        ("stock-list entries", s.entries.to_string()),
        ("right id at the right rack and compartment", s.correct.to_string()),
        ("**precision** (right / entries)", pct(s.precision)),
        ("**recall** (right / true boxes)", pct(s.recall)),
        ("read but misplaced", s.misplaced.to_string()),
        ("entries with no box's id", s.unknown_ids.to_string()),
        ("sightings (labels decoded, all frames)", s.sightings.to_string()),
        ("**wrong reads** (sightings not the label there; must be 0)", s.wrong_reads.to_string()),
        ("entries whose sightings disagree on the place / placed right", format!("{} / {}", s.disagreements, s.disagreements_right)),
        ("boxes whose label was fully in view of a counted rack's frame", s.in_view_counted.to_string()),
        ("boxes not listed that were never in view", s.missed_never_in_view.to_string()),
    ];
    for (k, v) in rows {
        let _ = writeln!(o, "| {k} | {v} |");
    }
    let _ = writeln!(o, "\nCompartments whose listed boxes are exactly their boxes: {exact} of {}.\n", comps.len());
    if !never_found.is_empty() {
        let _ = writeln!(o, "Racks whose marker no frame found: {never_found:?}.\n");
    }
    let misplaced: Vec<&StockRow> = stock.iter().filter(|r| r.correct == 0).collect();
    if !misplaced.is_empty() {
        let _ = writeln!(o, "## Entries not right\n\n| text | listed rack | bay | level | true rack | bay | level | sightings | places |\n|---|---|---|---|---|---|---|---|---|");
        let v = |x: Option<usize>| x.map_or("–".to_string(), |x| x.to_string());
        for r in misplaced {
            let _ = writeln!(
                o,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                r.text,
                r.rack,
                v(r.bay),
                v(r.level),
                v(r.true_rack),
                v(r.true_bay),
                v(r.true_level),
                r.sightings,
                r.places
            );
        }
        let _ = writeln!(o);
    }
    let missed: Vec<&StockCompartmentRow> = comps.iter().filter(|c| c.listed_correct < c.true_boxes).collect();
    if !missed.is_empty() {
        let _ = writeln!(
            o,
            "## Compartments with boxes not listed right\n\n| rack | bay | level | true boxes | listed | listed right |\n|---|---|---|---|---|---|"
        );
        for c in missed {
            let _ = writeln!(o, "| {} | {} | {} | {} | {} | {} |", c.rack, c.bay, c.level, c.true_boxes, c.listed, c.listed_correct);
        }
    }
    o
}
