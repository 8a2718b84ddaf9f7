//! The route figures (PNG and SVG through `plots`' renderer and bundled font):
//! predicted vs true paths on the warehouse floor plan, a few routes per
//! figure, and the position error per bin of a per-frame quantity.
//!
//! Must finish on any numbers: axis ranges are finite with `lo < hi`; a
//! non-finite point breaks a path (it is not drawn) and a finite one outside
//! the drawn area is drawn on its edge, so one wild prediction cannot shrink
//! the plan to a dot. Must not compute statistics (`routes` does).

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::plots::{render, DrawResult, Figure, Plot, AXIS_LIMIT};

/// The warehouse seen from above.
#[derive(Debug, Clone, PartialEq)]
pub struct FloorPlan {
    /// Hall size x, y (m); the hall spans `[0, x] × [0, y]`.
    pub hall: [f64; 2],
    /// Rack footprints, four corners each.
    pub racks: Vec<[[f64; 2]; 4]>,
    /// (id, centre x/y, facing direction x/y) of every marker.
    pub markers: Vec<(usize, [f64; 2], [f64; 2])>,
}

/// One route: its true path and each model's predicted path, frames in order.
pub struct RoutePanel {
    pub title: String,
    pub truth: Vec<[f64; 2]>,
    pub models: Vec<(String, Vec<[f64; 2]>)>,
}

/// One model's error per bin: bin positions, median and p95 (m).
pub struct BinnedSeries {
    pub model: String,
    pub at: Vec<f64>,
    pub median: Vec<f64>,
    pub p95: Vec<f64>,
}

/// Colours of the models, in the order the section lists them.
const MODEL_COLOURS: [RGBColor; 5] = [RGBColor(31, 119, 180), RGBColor(214, 39, 40), RGBColor(44, 160, 44), RGBColor(148, 103, 189), RGBColor(255, 127, 14)];
const RACK_GREY: RGBColor = RGBColor(200, 200, 200);
const MARKER_RED: RGBColor = RGBColor(200, 30, 30);
/// Margin (m) drawn around the hall or the true path.
const MARGIN_M: f64 = 1.0;
/// Plot-area width / height a route panel aims at (the hall is 10 × 15 m).
const PANEL_ASPECT: f64 = 0.72;
/// Pixels of one route panel.
const PANEL_PX: (u32, u32) = (540, 760);

fn colour(k: usize) -> RGBColor {
    MODEL_COLOURS[k % MODEL_COLOURS.len()]
}

fn ok(v: f64) -> bool {
    v.is_finite() && v.abs() <= AXIS_LIMIT
}

/// `(lo, hi)` widened to a span the tick search can resolve.
fn padded(lo: f64, hi: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
        return (-1.0, 1.0);
    }
    let pad = (hi - lo).max(lo.abs().max(hi.abs()) * 1e-9).max(1e-9) * 1e-3;
    (lo - pad, hi + pad)
}

/// The drawn area of a route panel: the hall, or the true path's bounding box,
/// with [`MARGIN_M`] around it, widened to [`PANEL_ASPECT`].
fn panel_area(plan: Option<&FloorPlan>, truth: &[[f64; 2]]) -> ([f64; 2], [f64; 2]) {
    let (mut x, mut y) = match plan {
        Some(p) => ([0.0, p.hall[0]], [0.0, p.hall[1]]),
        None => {
            let pts: Vec<&[f64; 2]> = truth.iter().filter(|p| ok(p[0]) && ok(p[1])).collect();
            if pts.is_empty() {
                ([0.0, 1.0], [0.0, 1.0])
            } else {
                let fold = |k: usize, f: fn(f64, f64) -> f64, init: f64| pts.iter().map(|p| p[k]).fold(init, f);
                (
                    [fold(0, f64::min, f64::INFINITY), fold(0, f64::max, f64::NEG_INFINITY)],
                    [fold(1, f64::min, f64::INFINITY), fold(1, f64::max, f64::NEG_INFINITY)],
                )
            }
        }
    };
    x = [x[0] - MARGIN_M, x[1] + MARGIN_M];
    y = [y[0] - MARGIN_M, y[1] + MARGIN_M];
    let (w, h) = (x[1] - x[0], y[1] - y[0]);
    if w / h < PANEL_ASPECT {
        let extra = (h * PANEL_ASPECT - w) / 2.0;
        x = [x[0] - extra, x[1] + extra];
    } else {
        let extra = (w / PANEL_ASPECT - h) / 2.0;
        y = [y[0] - extra, y[1] + extra];
    }
    let (x0, x1) = padded(x[0], x[1]);
    let (y0, y1) = padded(y[0], y[1]);
    ([x0, x1], [y0, y1])
}

/// A path as drawable pieces: broken at non-finite points, finite points
/// clamped into the area.
fn pieces(path: &[[f64; 2]], x: [f64; 2], y: [f64; 2]) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    for p in path {
        if p[0].is_finite() && p[1].is_finite() {
            if let Some(cur) = out.last_mut() {
                cur.push((p[0].clamp(x[0], x[1]), p[1].clamp(y[0], y[1])));
            }
        } else if out.last().is_some_and(|c| !c.is_empty()) {
            out.push(Vec::new());
        }
    }
    out.retain(|c| !c.is_empty());
    out
}

fn draw_route<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, plan: Option<&FloorPlan>, panel: &RoutePanel) -> DrawResult<DB> {
    let (x, y) = panel_area(plan, &panel.truth);
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(44)
        .build_cartesian_2d(x[0]..x[1], y[0]..y[1])?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .light_line_style(RGBColor(240, 240, 240))
        .draw()?;
    if let Some(p) = plan {
        chart.draw_series(p.racks.iter().map(|r| Polygon::new(r.iter().map(|c| (c[0], c[1])).collect::<Vec<_>>(), RACK_GREY.filled())))?;
        chart.draw_series(std::iter::once(Rectangle::new([(0.0, 0.0), (p.hall[0], p.hall[1])], BLACK.stroke_width(2))))?;
        chart.draw_series(p.markers.iter().map(|(_, c, _)| Rectangle::new([(c[0] - 0.08, c[1] - 0.08), (c[0] + 0.08, c[1] + 0.08)], MARKER_RED.filled())))?;
        let label = TextStyle::from(("sans-serif", 12).into_font()).color(&MARKER_RED).pos(Pos::new(HPos::Center, VPos::Center));
        chart.draw_series(p.markers.iter().map(|(id, c, n)| Text::new(id.to_string(), (c[0] + n[0] * 0.4, c[1] + n[1] * 0.4), label.clone())))?;
    }
    for (k, (name, path)) in panel.models.iter().enumerate() {
        let c = colour(k);
        let mut first = true;
        for piece in pieces(path, x, y) {
            // A dot per frame too: a model repeating one position draws no line.
            chart.draw_series(piece.iter().map(|&q| Circle::new(q, 2, c.mix(0.6).filled())))?;
            let series = chart.draw_series(LineSeries::new(piece, c.mix(0.75).stroke_width(1)))?;
            if first {
                series.label(name.as_str()).legend(move |(px, py)| PathElement::new([(px, py), (px + 20, py)], c.stroke_width(2)));
                first = false;
            }
        }
    }
    let truth = pieces(&panel.truth, x, y);
    let mut first = true;
    for piece in &truth {
        let series = chart.draw_series(LineSeries::new(piece.iter().copied(), BLACK.stroke_width(2)))?;
        if first {
            series.label("true path").legend(|(px, py)| PathElement::new([(px, py), (px + 20, py)], BLACK.stroke_width(2)));
            first = false;
        }
    }
    if let Some(&start) = truth.first().and_then(|p| p.first()) {
        chart.draw_series(std::iter::once(Circle::new(start, 5, BLACK.filled())))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperMiddle)
        .label_font(("sans-serif", 13))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .draw()?;
    Ok(())
}

struct Routes<'a> {
    title: &'a str,
    plan: Option<&'a FloorPlan>,
    panels: &'a [RoutePanel],
    shape: (usize, usize),
}

impl Plot for Routes<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let inner = root.titled(self.title, ("sans-serif", 22))?;
        for (a, p) in inner.split_evenly(self.shape).iter().zip(self.panels) {
            draw_route(a, self.plan, p)?;
        }
        Ok(())
    }
}

/// Up to four routes (two per row) on the floor plan (or without one).
pub fn route_figure(title: &str, plan: Option<&FloorPlan>, panels: &[RoutePanel]) -> Result<Figure, String> {
    let cols = panels.len().clamp(1, 2);
    let rows = panels.len().div_ceil(cols).max(1);
    render(cols as u32 * PANEL_PX.0, rows as u32 * PANEL_PX.1 + 44, &Routes { title, plan, panels, shape: (rows, cols) })
}

struct ErrorVs<'a> {
    title: &'a str,
    axis: &'a str,
    series: &'a [BinnedSeries],
    counts: bool,
}

impl Plot for ErrorVs<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let xs = self.series.iter().flat_map(|s| s.at.iter().copied()).filter(|&v| ok(v));
        let (xlo, xhi) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
        let (x0, x1) = if xlo.is_finite() { padded(xlo - 0.5, xhi + 0.5) } else { (0.0, 1.0) };
        let ymax = self.series.iter().flat_map(|s| s.median.iter().chain(&s.p95).copied()).filter(|&v| ok(v)).fold(0.0f64, f64::max);
        let (y0, y1) = padded(0.0, if ymax > 0.0 { ymax * 1.1 } else { 1.0 });
        let mut chart = ChartBuilder::on(root)
            .caption(self.title, ("sans-serif", 20))
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        let counts = self.counts;
        let x_fmt = move |v: &f64| {
            if counts {
                if (v - v.round()).abs() < 1e-9 {
                    format!("{}", v.round())
                } else {
                    String::new()
                }
            } else {
                format!("{v:.1}")
            }
        };
        chart
            .configure_mesh()
            .x_desc(self.axis)
            .y_desc("position error (m)")
            .x_label_formatter(&x_fmt)
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        for (k, s) in self.series.iter().enumerate() {
            let c = colour(k);
            let med: Vec<(f64, f64)> = s.at.iter().zip(&s.median).filter(|(a, m)| ok(**a) && ok(**m)).map(|(&a, &m)| (a, m)).collect();
            let p95: Vec<(f64, f64)> = s.at.iter().zip(&s.p95).filter(|(a, m)| ok(**a) && ok(**m)).map(|(&a, &m)| (a, m)).collect();
            chart
                .draw_series(LineSeries::new(med.iter().copied(), c.stroke_width(2)))?
                .label(format!("{} median", s.model))
                .legend(move |(px, py)| PathElement::new([(px, py), (px + 20, py)], c.stroke_width(2)));
            chart.draw_series(med.iter().map(|&p| Circle::new(p, 4, c.filled())))?;
            chart.draw_series(LineSeries::new(p95.iter().copied(), c.mix(0.5).stroke_width(1)))?;
            chart
                .draw_series(p95.iter().map(|&p| TriangleMarker::new(p, 6, c.filled())))?
                .label(format!("{} p95", s.model))
                .legend(move |(px, py)| TriangleMarker::new((px + 10, py), 6, c.filled()));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(("sans-serif", 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.3))
            .draw()?;
        Ok(())
    }
}

/// Median and p95 of the position error per bin, one line pair per model;
/// `counts`: the bins are integers (label only whole numbers).
pub fn error_vs_figure(title: &str, axis: &str, series: &[BinnedSeries], counts: bool) -> Result<Figure, String> {
    render(900, 600, &ErrorVs { title, axis, series, counts })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_break_at_non_finite_points_and_clamp_to_the_area() {
        let path = [[1.0, 1.0], [f64::NAN, 0.0], [2.0, 50.0], [3.0, 3.0], [f64::INFINITY, 1.0]];
        assert_eq!(pieces(&path, [0.0, 10.0], [0.0, 15.0]), vec![vec![(1.0, 1.0)], vec![(2.0, 15.0), (3.0, 3.0)]]);
        assert!(pieces(&[[f64::NAN, 1.0]], [0.0, 1.0], [0.0, 1.0]).is_empty());
    }

    #[test]
    fn panel_areas_are_finite_ordered_and_keep_the_aspect() {
        let plan = FloorPlan { hall: [10.0, 15.0], racks: vec![], markers: vec![] };
        let (x, y) = panel_area(Some(&plan), &[[1e308, 0.0]]);
        assert!(x[0] <= -1.0 && x[1] >= 11.0 && y[0] <= -1.0 && y[1] >= 16.0, "{x:?} {y:?}");
        assert!(((x[1] - x[0]) / (y[1] - y[0]) - PANEL_ASPECT).abs() < 1e-3);
        for truth in [vec![], vec![[f64::NAN, 1.0]], vec![[1e14, 1e14]], vec![[2.0, 3.0], [2.0, 3.0]]] {
            let (x, y) = panel_area(None, &truth);
            assert!(x[0] < x[1] && y[0] < y[1] && x.iter().chain(&y).all(|v| v.is_finite()), "{truth:?}: {x:?} {y:?}");
        }
    }

    #[test]
    fn hostile_figures_finish() {
        let plan = FloorPlan { hall: [10.0, 15.0], racks: vec![[[1.0, 1.0], [2.0, 1.0], [2.0, 2.0], [1.0, 2.0]]], markers: vec![(0, [1.5, 2.0], [0.0, 1.0])] };
        let panels = [
            RoutePanel { title: "a".into(), truth: vec![[1.0, 1.0], [1.05, 1.0]], models: vec![("m".into(), vec![[1e308, f64::NAN], [-1e308, 2.0]])] },
            RoutePanel { title: "empty".into(), truth: vec![], models: vec![] },
        ];
        for plan in [Some(&plan), None] {
            let fig = route_figure("t", plan, &panels).unwrap();
            assert!(fig.png.starts_with(b"\x89PNG") && fig.svg.contains("true path"));
        }
        let series = [
            BinnedSeries { model: "m".into(), at: vec![1.0, 2.0], median: vec![f64::NAN, 1e308], p95: vec![0.1, f64::INFINITY] },
            BinnedSeries { model: "empty".into(), at: vec![], median: vec![], p95: vec![] },
        ];
        for counts in [true, false] {
            let fig = error_vs_figure("t", "x", &series, counts).unwrap();
            assert!(fig.svg.contains("m median") && fig.svg.contains("empty p95"));
        }
    }
}
