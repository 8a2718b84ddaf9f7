//! The product counter's grid figures (PNG and SVG through `plots`' renderer and
//! bundled font): a percentage (label read rate, blob-count accuracy) against the
//! counting camera's megapixels, one line per stand-off.
//!
//! Must finish on any numbers: the y axis is fixed at 0–100 %, the x axis is
//! finite with `lo < hi`, and a non-finite or out-of-range point is not drawn
//! (it breaks its line). Must not compute the figures (`count::grid` does).

use plotters::coord::Shift;
use plotters::prelude::*;

use super::plots::{render, DrawResult, Figure, Plot};

/// One line: its legend and its (megapixels, percent) points.
pub struct RateSeries {
    pub name: String,
    pub points: Vec<(f64, f64)>,
}

struct RatePlot<'a> {
    title: &'a str,
    y_desc: &'a str,
    series: &'a [RateSeries],
}

const COLOURS: [RGBColor; 4] = [RGBColor(31, 119, 180), RGBColor(214, 39, 40), RGBColor(44, 160, 44), RGBColor(148, 103, 189)];

fn ok(p: &(f64, f64)) -> bool {
    p.0.is_finite() && p.1.is_finite() && (0.0..=1e6).contains(&p.0) && (0.0..=100.0).contains(&p.1)
}

impl Plot for RatePlot<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let xs: Vec<f64> = self.series.iter().flat_map(|s| s.points.iter().filter(|p| ok(p)).map(|p| p.0)).collect();
        let (lo, hi) = match (xs.iter().copied().reduce(f64::min), xs.iter().copied().reduce(f64::max)) {
            (Some(a), Some(b)) if b > a => (0.0f64.min(a), b * 1.05),
            (Some(a), _) => (0.0, a.max(1.0) * 1.05),
            _ => (0.0, 1.0),
        };
        let mut chart = ChartBuilder::on(root)
            .caption(self.title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(lo..hi, 0.0f64..105.0)?;
        chart
            .configure_mesh()
            .x_desc("counting camera (megapixels)")
            .y_desc(self.y_desc)
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 14))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        for (k, s) in self.series.iter().enumerate() {
            let c = COLOURS[k % COLOURS.len()];
            let mut first = true;
            for piece in s.points.split(|p| !ok(p)).filter(|p| !p.is_empty()) {
                chart.draw_series(piece.iter().map(|&q| Circle::new(q, 4, c.filled())))?;
                let line = chart.draw_series(LineSeries::new(piece.iter().copied(), c.stroke_width(2)))?;
                if first {
                    line.label(s.name.as_str()).legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c.stroke_width(2)));
                    first = false;
                }
            }
        }
        chart.configure_series_labels().background_style(WHITE.mix(0.85)).border_style(BLACK).label_font(("sans-serif", 13)).draw()?;
        Ok(())
    }
}

/// A percentage against megapixels, one line per series.
pub fn rate_plot(title: &str, y_desc: &str, series: &[RateSeries]) -> Result<Figure, String> {
    render(720, 460, &RatePlot { title, y_desc, series })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rate_plot_draws_its_lines_and_survives_nan_and_empty_series() {
        let s = [
            RateSeries { name: "1.5 m".into(), points: vec![(1.92, 0.0), (4.32, 15.6), (7.68, 100.0)] },
            RateSeries { name: "1.75 m".into(), points: vec![(1.92, f64::NAN), (4.32, f64::INFINITY)] },
            RateSeries { name: "none".into(), points: vec![] },
        ];
        let f = rate_plot("read rate", "labels read (%)", &s).unwrap();
        assert!(f.svg.contains("1.5 m") && f.svg.contains("<polyline"), "legend and line drawn");
        assert!(!f.svg.contains("1.75 m"), "a series with no drawable point has no legend entry");
        assert!(f.png.starts_with(b"\x89PNG"));
        assert!(rate_plot("empty", "%", &[]).is_ok());
    }
}
