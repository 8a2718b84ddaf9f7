//! The resolution × stand-off grid (`count.grid`, issue 12 §3): the survey of a
//! few racks repeated at each (counting-camera resolution, stand-off) pair, each
//! scored as the main survey is, for the report's plots of label read rate and
//! blob-count accuracy against resolution and stand-off.
//!
//! Must not: write files or draw (the CLI writes the CSV, `report::count_plots`
//! draws), or change the main survey's settings.

use serde::Serialize;

use crate::sim::settings::WorldConfig;
use crate::sim::Warehouse;

use super::score::{label_rows, rack_rows, summarise, summarise_labels};
use super::settings::CountConfig;
use super::survey::survey;
use super::RackOutcome;

/// One grid point's figures (a row of `grid.csv`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GridPoint {
    pub width_px: u32,
    pub height_px: u32,
    pub megapixels: f64,
    pub standoff_m: f64,
    pub racks: usize,
    pub racks_found: usize,
    pub labels_in_view: usize,
    pub labels_read: usize,
    /// NaN (empty in the CSV) when no label is in view.
    pub read_rate_pct: f64,
    pub wrong_reads: usize,
    pub compartments_seen: usize,
    pub blob_exact: usize,
    /// NaN when no compartment is seen.
    pub blob_exact_pct: f64,
    pub label_exact_pct: f64,
}

/// Survey `cfg.grid.racks` at every grid point (resolutions outer, stand-offs
/// inner), the rest of `cfg` as given. `on_frame` ticks once per frame.
pub fn run_grid(world: &Warehouse, world_cfg: &WorldConfig, cfg: &CountConfig, on_frame: &(dyn Fn() + Sync)) -> Vec<GridPoint> {
    let g = &cfg.grid;
    let mut out = Vec::new();
    if g.racks.is_empty() {
        return out;
    }
    for &res in &g.resolutions_px {
        for &standoff_m in &g.standoffs_m {
            let mut c = cfg.clone();
            c.camera.resolution_px = res;
            c.standoff_m = standoff_m;
            let frames = survey(world, world_cfg, &c, &g.racks, None, on_frame);
            let (mut rows, mut labels, mut in_view, mut found) = (Vec::new(), Vec::new(), Vec::new(), 0);
            for f in &frames {
                rows.extend(rack_rows(f.rack, &f.outcome, &f.truth));
                in_view.extend(f.own_labels_in_view.iter().cloned());
                if let RackOutcome::Counted(rc) = &f.outcome {
                    found += 1;
                    labels.extend(label_rows("", f.rack, &rc.labels, &f.labels_in_view));
                }
            }
            let s = summarise(&rows);
            let l = summarise_labels(&labels, &in_view);
            let pick = |name: &str| s.iter().find(|x| x.counter == name);
            let blobs = pick("blobs");
            out.push(GridPoint {
                width_px: res[0],
                height_px: res[1],
                megapixels: f64::from(res[0]) * f64::from(res[1]) / 1e6,
                standoff_m,
                racks: frames.len(),
                racks_found: found,
                labels_in_view: l.in_view,
                labels_read: l.read_right,
                read_rate_pct: l.read_rate_pct,
                wrong_reads: l.wrong_reads,
                compartments_seen: blobs.map_or(0, |b| b.compartments_seen),
                blob_exact: blobs.map_or(0, |b| b.exact),
                blob_exact_pct: blobs.map_or(f64::NAN, |b| b.exact_pct),
                label_exact_pct: pick("labels").map_or(f64::NAN, |b| b.exact_pct),
            });
        }
    }
    out
}
