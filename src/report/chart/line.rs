//! Line charts: series, bands and reference lines on linear axes.

use super::*;

// ---------------------------------------------------------------------------------------------
// Line chart

/// Several series against a numeric x axis, with optional bands and reference lines.
///
/// ```
/// use railfault::report::chart::{LineChart, RefLine, Series, SeriesStyle};
/// let svg = LineChart::new("Pd against damping loss")
///     .x_label("reduction [%]")
///     .y_label("detection probability")
///     .y_range(0.0, 1.0)
///     .hline(RefLine::new(0.9, "target").dashed(true))
///     .series(Series::new("B11", vec![(0.0, 0.05), (50.0, 0.6)]).style(SeriesStyle::LineMarkers))
///     .to_svg();
/// assert!(svg.contains("B11"));
/// ```
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LineChart {
    title: String,
    x_label: String,
    y_label: String,
    x_range: Option<P>,
    y_range: Option<P>,
    legend: LegendPosition,
    series: Vec<Series>,
    bands: Vec<Band>,
    hlines: Vec<RefLine>,
    vlines: Vec<RefLine>,
}

impl LineChart {
    /// An empty chart with a title.
    pub fn new(title: impl Into<String>) -> Self {
        LineChart {
            title: title.into(),
            ..Default::default()
        }
    }

    setters! {
        /// X axis title (include the unit).
        x_label: String,
        /// Y axis title (include the unit).
        y_label: String,
        /// Legend placement.
        legend: LegendPosition,
    }

    /// Fixes the x range; data outside it is clipped at the frame.
    pub fn x_range(mut self, min: f64, max: f64) -> Self {
        self.x_range = Some((min, max));
        self
    }

    /// Fixes the y range; data outside it is clipped at the frame.
    pub fn y_range(mut self, min: f64, max: f64) -> Self {
        self.y_range = Some((min, max));
        self
    }

    /// Adds a series.
    pub fn series(mut self, series: Series) -> Self {
        self.series.push(series);
        self
    }

    /// Adds a horizontal band behind the series.
    pub fn band(mut self, band: Band) -> Self {
        self.bands.push(band);
        self
    }

    /// Adds a horizontal reference line.
    pub fn hline(mut self, line: RefLine) -> Self {
        self.hlines.push(line);
        self
    }

    /// Adds a vertical reference line.
    pub fn vline(mut self, line: RefLine) -> Self {
        self.vlines.push(line);
        self
    }

    /// Renders the chart as a standalone SVG document.
    pub fn to_svg(&self) -> String {
        self.render().0
    }

    pub(super) fn render(&self) -> (String, Corners) {
        let data = || {
            self.series
                .iter()
                .flat_map(|s| s.points.iter().copied())
                .filter(|p| finite(*p))
        };
        let xs = data()
            .map(|p| p.0)
            .chain(self.vlines.iter().map(|l| l.value));
        let ys = data()
            .map(|p| p.1)
            .chain(self.hlines.iter().map(|l| l.value));
        let ys = ys.chain(self.bands.iter().flat_map(|b| [b.y_min, b.y_max]));
        let b = Bounds {
            x: axis_range(xs, self.x_range),
            y: axis_range(ys, self.y_range),
        };
        // Fixed colours stay; the other series take the palette in order.
        let mut next = 0..;
        let colours: Vec<Rgb> = self
            .series
            .iter()
            .map(|s| {
                s.colour
                    .unwrap_or_else(|| palette(next.next().unwrap_or(0)))
            })
            .collect();
        let keys = self.series.iter().zip(&colours);
        let keys = keys.map(|(s, c)| (s.name.as_str(), Key::Line(*c, s.style, s.dashed)));
        let mut page = Page::new(&self.title, &self.x_label, &self.y_label, b);
        page.has_data = data().next().is_some();
        page.legend = Legend::new(
            self.legend,
            keys.chain(self.bands.iter().map(Band::key)).collect(),
        );
        page.render(|root, chart| {
            let area = chart.plotting_area();
            for band in &self.bands {
                band.draw(area, b)?;
            }
            // Reference lines in range, each labelled at its far end.
            let (xs, ys) = (b.x.0..=b.x.1, b.y.0..=b.y.1);
            let h = self.hlines.iter().filter(|l| ys.contains(&l.value));
            let v = self.vlines.iter().filter(|l| xs.contains(&l.value));
            let h = h.map(|l| (l, (b.x.0, l.value), (b.x.1, l.value), ABOVE_LEFT, (-4, -3)));
            let v = v.map(|l| (l, (l.value, b.y.0), (l.value, b.y.1), BELOW_RIGHT, (4, 4)));
            let grey = Rgb::GREY.c().stroke_width(1);
            for (l, from, to, anchor, (dx, dy)) in h.chain(v) {
                path(area, vec![from, to], l.dashed, grey)?;
                let (x, y) = chart.backend_coord(&to);
                let at = (x + dx, y + dy);
                root.draw(&text(&l.label, at, TICK_SIZE, Rgb::GREY, anchor))?;
            }
            for (s, colour) in self.series.iter().zip(&colours) {
                let mut points = if s.points.len() > MAX_POINTS_PER_SERIES {
                    decimate_min_max(&s.points, MAX_POINTS_PER_SERIES / 2)
                } else {
                    s.points.clone()
                };
                if s.style == SeriesStyle::StepPost {
                    points = step_post(&points);
                }
                // Dense histories read better with a thinner line.
                let dense = s.points.len() > DENSE_SERIES_POINTS;
                let line = colour.c().stroke_width(if dense { 1 } else { 2 });
                let pieces = if s.style.line() {
                    b.clip_polyline(&points)
                } else {
                    Vec::new()
                };
                for piece in pieces {
                    path(area, piece, s.dashed, line)?;
                }
                let markers = points
                    .iter()
                    .filter(|p| s.style.markers() && b.contains(**p));
                for &p in markers {
                    area.draw(&Circle::new(p, 3, colour.c().filled()))?;
                }
            }
            Ok(())
        })
    }
}
