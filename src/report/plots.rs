//! Figures, as PNG and SVG (plotters): predicted vs actual with the fitted
//! regression line — the counterparts of the paper's Figures 7–10 — and a bar
//! chart of R², ours vs published; and the renderer (`render`, `Plot`) the
//! route figures (`route_plots`) draw through, so every figure shares one font
//! set-up and encoder.
//!
//! Text is drawn with the bundled DejaVu Sans (`assets/fonts`, Bitstream Vera
//! licence) through plotters' pure-Rust `ab_glyph` backend, so no system font or
//! C library is needed; PNGs are encoded with the `image` crate the rest of
//! vfmbench uses (plotters' own encoder would pull a second `image` version).
//!
//! Must finish on any numbers a results folder holds: axis bounds are always
//! finite with `lo < hi` (plotters' tick search never ends on an infinite or
//! empty range). Non-finite values and those beyond ±[`AXIS_LIMIT`] are not
//! drawn and the legend counts them; an empty series gives an empty panel that
//! says `n = 0`. Figures of ordinary data are unchanged by these rules.

use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::eval::metrics::{r2, regression_line};

use super::compare::Comparison;

const FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        // The bundled font is valid; if registration failed, text would be missing, not wrong.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// A figure rendered both ways.
pub struct Figure {
    pub png: Vec<u8>,
    pub svg: String,
}

pub(super) type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// Something that can draw itself on any plotters backend.
pub(super) trait Plot {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>;
}

/// Draw `plot` to a PNG (via an RGB buffer and `image`) and to an SVG string.
pub(super) fn render(width: u32, height: u32, plot: &impl Plot) -> Result<Figure, String> {
    register_font();
    let mut buf = vec![0u8; (width * height * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        plot.draw(&root).map_err(|e| format!("drawing the figure: {e}"))?;
        root.present().map_err(|e| format!("drawing the figure: {e}"))?;
    }
    let img = image::RgbImage::from_raw(width, height, buf).ok_or("figure buffer has the wrong size")?;
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png).map_err(|e| format!("encoding PNG: {e}"))?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
        plot.draw(&root).map_err(|e| format!("drawing the SVG: {e}"))?;
        root.present().map_err(|e| format!("drawing the SVG: {e}"))?;
    }
    Ok(Figure { png, svg })
}
/// What one scatter panel shows.
pub struct Scatter<'a> {
    pub title: String,
    /// e.g. `x (m)`.
    pub quantity: String,
    pub actual: &'a [f64],
    pub predicted: &'a [f64],
}

/// Values beyond ±`AXIS_LIMIT` (positions are metres, yaw degrees) are not
/// drawn: an axis that wide says nothing, and one of ±1e308 has no finite width.
pub const AXIS_LIMIT: f64 = 1e15;

/// The pairs a panel can draw (both values finite and within ±[`AXIS_LIMIT`]),
/// as two columns, and how many rows it cannot.
fn drawable(actual: &[f64], predicted: &[f64]) -> (Vec<f64>, Vec<f64>, usize) {
    let ok = |v: f64| v.is_finite() && v.abs() <= AXIS_LIMIT;
    let (xs, ys): (Vec<f64>, Vec<f64>) = actual.iter().zip(predicted).filter(|(&a, &p)| ok(a) && ok(p)).map(|(&a, &p)| (a, p)).unzip();
    let skipped = actual.len().max(predicted.len()) - xs.len();
    (xs, ys, skipped)
}

/// Square axis bounds around `a` and `b` (finite values, as [`drawable`] gives):
/// always finite with `lo < hi` by a margin the tick search can resolve, also for
/// no value at all or a single repeated one.
fn bounds(a: &[f64], b: &[f64]) -> (f64, f64) {
    if a.is_empty() && b.is_empty() {
        return (-1.0, 1.0);
    }
    let lo = a.iter().chain(b).copied().fold(f64::INFINITY, f64::min);
    let hi = a.iter().chain(b).copied().fold(f64::NEG_INFINITY, f64::max);
    // The relative floor keeps a constant series at 1e14 from collapsing to one value.
    let pad = ((hi - lo) * 0.03).max(1e-9).max(lo.abs().max(hi.abs()) * 1e-9);
    (lo - pad, hi + pad)
}

/// The part of the line `y = intercept + slope · x`, for `x` in `[lo, hi]`, whose
/// `y` lies within the axis widened by one axis width on each side — so a steep
/// fit is not drawn to pixel coordinates beyond the backend's integers. A line
/// that stays inside that band is returned unchanged, `(lo, ..)`–`(hi, ..)`.
fn clipped_line(slope: f64, intercept: f64, lo: f64, hi: f64) -> Option<[(f64, f64); 2]> {
    if !(slope.is_finite() && intercept.is_finite()) {
        return None;
    }
    let w = hi - lo;
    let (ylo, yhi) = (lo - w, hi + w);
    let (x1, x2) = if slope == 0.0 {
        if !(ylo..=yhi).contains(&intercept) {
            return None;
        }
        (lo, hi)
    } else {
        let (xa, xb) = ((ylo - intercept) / slope, (yhi - intercept) / slope);
        (xa.min(xb).max(lo), xa.max(xb).min(hi))
    };
    (x1 <= x2).then_some([(x1, intercept + slope * x1), (x2, intercept + slope * x2)])
}

fn draw_scatter<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, s: &Scatter, font_px: u32) -> DrawResult<DB> {
    let (xs, ys, skipped) = drawable(s.actual, s.predicted);
    let (lo, hi) = bounds(&xs, &ys);
    let fit = (!xs.is_empty()).then(|| (regression_line(&xs, &ys), r2(&xs, &ys)));
    let mut chart = ChartBuilder::on(area)
        .caption(&s.title, ("sans-serif", font_px + 4))
        .margin(12)
        .x_label_area_size(font_px * 3)
        .y_label_area_size(font_px * 4)
        .build_cartesian_2d(lo..hi, lo..hi)?;
    chart
        .configure_mesh()
        .x_desc(format!("actual {}", s.quantity))
        .y_desc(format!("predicted {}", s.quantity))
        .label_style(("sans-serif", font_px))
        .axis_desc_style(("sans-serif", font_px + 2))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    let rows = match (skipped, xs.len()) {
        (0, n) => format!("test rows (n = {n})"),
        (k, 0) => format!("test rows (n = {k}): none drawable (not finite or beyond ±{AXIS_LIMIT:e})"),
        (k, n) => format!("test rows (n = {}; {k} not drawn: not finite or beyond ±{AXIS_LIMIT:e})", n + k),
    };
    chart
        .draw_series(xs.iter().zip(&ys).map(|(&a, &p)| Circle::new((a, p), 2, BLUE.mix(0.35).filled())))?
        .label(rows)
        .legend(|(x, y)| Circle::new((x + 10, y), 4, BLUE.filled()));
    chart
        .draw_series(LineSeries::new([(lo, lo), (hi, hi)], BLACK.mix(0.5).stroke_width(1)))?
        .label("y = x")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.mix(0.5)));
    if let Some(((slope, intercept), score)) = fit {
        let of = if skipped > 0 { " of the drawn rows" } else { "" };
        let line = clipped_line(slope, intercept, lo, hi);
        chart
            .draw_series(LineSeries::new(line.into_iter().flatten(), RED.stroke_width(2)))?
            .label(format!("fit{of}: slope {slope:.3}, R² {score:.3}"))
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RED.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(("sans-serif", font_px))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .draw()?;
    Ok(())
}

struct One<'a>(&'a Scatter<'a>);

impl Plot for One<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        draw_scatter(root, self.0, 16)
    }
}

/// One predicted-vs-actual figure.
pub fn scatter(s: &Scatter) -> Result<Figure, String> {
    render(800, 800, &One(s))
}

struct Grid<'a> {
    title: &'a str,
    panels: &'a [Scatter<'a>],
    shape: (usize, usize),
}

impl Plot for Grid<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let inner = root.titled(self.title, ("sans-serif", 24))?;
        for (a, p) in inner.split_evenly(self.shape).iter().zip(self.panels) {
            draw_scatter(a, p, 14)?;
        }
        Ok(())
    }
}

/// A grid of predicted-vs-actual panels (one per model).
pub fn scatter_grid(title: &str, panels: &[Scatter]) -> Result<Figure, String> {
    let cols = panels.len().clamp(1, 3);
    let rows = panels.len().div_ceil(cols).max(1);
    render(cols as u32 * 520, rows as u32 * 520 + 50, &Grid { title, panels, shape: (rows, cols) })
}

const PAPER_GREY: RGBColor = RGBColor(150, 150, 150);
const OURS_BLUE: RGBColor = RGBColor(31, 119, 180);

fn draw_bars<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, cmp: &Comparison) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let root = root.titled("R² on the test rows — grey: published (Ekici et al. 2023), blue: vfmbench", ("sans-serif", 20))?;
    let mut tables: Vec<u8> = cmp.cells.iter().map(|c| c.table).collect();
    tables.dedup();
    let panels = root.split_evenly((1, tables.len().max(1)));
    for (area, t) in panels.iter().zip(&tables) {
        let cells: Vec<_> = cmp.cells.iter().filter(|c| c.table == *t).collect();
        let lo = cells.iter().flat_map(|c| [Some(c.paper.r2), c.ours.as_ref().map(|o| o.holdout.r2)]).flatten().fold(1.0f64, f64::min);
        let y0 = ((lo - 0.05).max(0.0) * 20.0).floor() / 20.0;
        let n = cells.len();
        let mut chart = ChartBuilder::on(area)
            .caption(format!("Table {t}: {}", cells[0].target.name()), ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(-0.5f64..(n as f64 - 0.5), y0..1.0f64)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(n)
            .x_label_formatter(&|v| {
                let i = v.round();
                if (v - i).abs() > 0.01 || i < 0.0 {
                    return String::new();
                }
                cells.get(i as usize).map(|c| c.paper.model.clone()).unwrap_or_default()
            })
            .y_desc("R²")
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .draw()?;
        chart
            .draw_series(cells.iter().enumerate().map(|(i, c)| Rectangle::new([(i as f64 - 0.38, y0), (i as f64 - 0.02, c.paper.r2)], PAPER_GREY.filled())))?;
        chart.draw_series(cells.iter().enumerate().filter_map(|(i, c)| {
            // R² <= 1 for any real fit; the clamp keeps a doctored run.json's 1e308 on the canvas.
            c.ours.as_ref().map(|o| Rectangle::new([(i as f64 + 0.02, y0), (i as f64 + 0.38, o.holdout.r2.max(y0).min(1.0))], OURS_BLUE.filled()))
        }))?;
    }
    Ok(())
}

struct Bars<'a>(&'a Comparison);

impl Plot for Bars<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        draw_bars(root, self.0)
    }
}

/// R² ours vs published, one panel per table.
pub fn r2_bars(cmp: &Comparison) -> Result<Figure, String> {
    let n = cmp.cells.iter().map(|c| c.table).collect::<std::collections::BTreeSet<_>>().len().max(1) as u32;
    render(n * 420, 500, &Bars(cmp))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Run `f` on a thread; fail (instead of hanging the suite) if it takes over a minute.
    fn within_a_minute<T: Send + 'static>(what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let _ = tx.send(f());
        });
        rx.recv_timeout(std::time::Duration::from_secs(60)).unwrap_or_else(|_| panic!("{what}: plotting did not finish within 60 s"))
    }

    fn svg_of(actual: Vec<f64>, predicted: Vec<f64>) -> String {
        let what = format!("{actual:?} vs {predicted:?}");
        within_a_minute(&what.clone(), move || {
            let s = Scatter { title: "t".into(), quantity: "x (m)".into(), actual: &actual, predicted: &predicted };
            let fig = scatter(&s).unwrap_or_else(|e| panic!("{what}: {e}"));
            assert!(fig.png.starts_with(b"\x89PNG"), "{what}");
            fig.svg
        })
    }

    #[test]
    fn bounds_are_finite_and_ordered_for_any_input() {
        let big = [1e308, -1e308, f64::INFINITY, f64::NAN, 1e15, -1e15];
        let cases: Vec<(Vec<f64>, Vec<f64>)> = vec![
            (vec![], vec![]),
            (vec![1e14; 5], vec![1e14; 5]),
            (vec![0.0; 3], vec![0.0; 3]),
            (vec![-AXIS_LIMIT, AXIS_LIMIT], vec![AXIS_LIMIT, -AXIS_LIMIT]),
            (big.to_vec(), big.to_vec()),
        ];
        for (a, p) in &cases {
            let (xs, ys, _) = drawable(a, p);
            let (lo, hi) = bounds(&xs, &ys);
            assert!(lo.is_finite() && hi.is_finite() && (hi - lo).is_finite() && hi - lo > hi.abs().max(lo.abs()) * 1e-12 && hi > lo, "{a:?}: ({lo}, {hi})");
        }
        let (xs, ys, skipped) = drawable(&big, &[0.0; 6]);
        assert_eq!((xs, ys, skipped), (vec![1e15, -1e15], vec![0.0, 0.0], 4));
    }

    #[test]
    fn an_ordinary_panel_keeps_its_fit_line_and_labels() {
        let a: Vec<f64> = (0..50).map(|i| i as f64 * 0.1).collect();
        let p: Vec<f64> = a.iter().map(|v| v * 0.9 + 0.2).collect();
        let (lo, hi) = bounds(&a, &p);
        // The formula before non-finite input was handled: ordinary figures stay byte-identical.
        let (l0, h0) = (a.iter().chain(&p).copied().fold(f64::INFINITY, f64::min), a.iter().chain(&p).copied().fold(f64::NEG_INFINITY, f64::max));
        let pad0 = ((h0 - l0) * 0.03).max(1e-9);
        assert_eq!((lo, hi), (l0 - pad0, h0 + pad0));
        let (slope, intercept) = regression_line(&a, &p);
        assert_eq!(clipped_line(slope, intercept, lo, hi), Some([(lo, intercept + slope * lo), (hi, intercept + slope * hi)]), "unclipped");
        let svg = svg_of(a, p);
        assert!(svg.contains("test rows (n = 50)") && svg.contains("fit: slope 0.900, R² "), "{svg}");
        assert!(!svg.contains("not drawn"));
    }

    #[test]
    fn a_steep_fit_is_clipped_to_the_axis_band() {
        let [(x1, y1), (x2, y2)] = clipped_line(1e12, 0.0, -1.0, 1.0).unwrap();
        assert!((-3.0..=3.0).contains(&y1) && (-3.0..=3.0).contains(&y2) && x1 < x2, "({x1}, {y1}) – ({x2}, {y2})");
        assert_eq!(clipped_line(0.0, 1e9, -1.0, 1.0), None, "a flat line far above the axis is not drawn");
        assert_eq!(clipped_line(f64::NAN, 0.0, -1.0, 1.0), None);
        // Nearly constant truth, wildly spread predictions: the fit is very steep.
        svg_of(vec![1.0, 1.0 + 1e-12, 1.0], vec![-1e14, 1e14, 0.0]);
    }

    #[test]
    fn empty_huge_and_non_finite_series_give_a_figure_with_a_note() {
        let svg = svg_of(vec![], vec![]);
        assert!(svg.contains("test rows (n = 0)"), "an empty panel says so");
        let svg = svg_of(vec![f64::NAN, f64::INFINITY], vec![1.0, 2.0]);
        assert!(svg.contains("test rows (n = 2): none drawable (not finite or beyond ±1e15)"), "{svg}");
        let svg = svg_of(vec![1e308, -1e308, 0.5, 1.0, 2.0], vec![1.0, 2.0, 0.4, 1.1, 2.2]);
        assert!(svg.contains("test rows (n = 5; 2 not drawn: not finite or beyond ±1e15)") && svg.contains("fit of the drawn rows: slope "), "{svg}");
        let svg = svg_of(vec![1e14; 4], vec![1e14; 4]);
        assert!(svg.contains("test rows (n = 4)"));
    }

    #[test]
    fn grids_with_hostile_panels_finish() {
        within_a_minute("grid", || {
            let (a, b, c) = (vec![], vec![1e308, f64::NEG_INFINITY], vec![1.0, 2.0]);
            let panels = [
                Scatter { title: "empty".into(), quantity: "x (m)".into(), actual: &a, predicted: &a },
                Scatter { title: "huge".into(), quantity: "x (m)".into(), actual: &c, predicted: &b },
            ];
            scatter_grid("t", &panels).unwrap();
        });
    }
}
