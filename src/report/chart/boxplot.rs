//! Box charts: median, quartile box, 5–95 % whiskers and a bounded sample of dots.

use super::*;

// ---------------------------------------------------------------------------------------------
// Box chart

/// Quantile `p` of ascending `sorted` (non-empty), linear between order statistics
/// (Hyndman–Fan type 7, the default of R and NumPy).
pub(super) fn quantile(sorted: &[f64], p: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * p.clamp(0.0, 1.0);
    let i = h.floor() as usize;
    match sorted.get(i + 1) {
        Some(&next) => sorted[i] + (h - i as f64) * (next - sorted[i]),
        None => sorted[i],
    }
}

/// Deterministic jitter in [-0.5, 0.5): the golden-ratio sequence spreads any number of points
/// evenly without a random generator, so the output is reproducible.
fn jitter(i: usize) -> f64 {
    const GOLDEN_CONJUGATE: f64 = 0.618_033_988_749_894_9;
    ((i as f64 + 1.0) * GOLDEN_CONJUGATE).fract() - 0.5
}

/// Box plots: per category a box at the quartiles, a median line, whiskers at the 5th and 95th
/// percentiles, optionally the values as jittered dots, optionally a horizontal band behind.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BoxChart {
    title: String,
    x_label: String,
    y_label: String,
    categories: Vec<(String, Vec<f64>)>,
    points: bool,
    band: Option<Band>,
}

impl BoxChart {
    /// An empty chart with a title.
    pub fn new(title: impl Into<String>) -> Self {
        BoxChart {
            title: title.into(),
            ..Default::default()
        }
    }

    setters! {
        /// X axis title.
        x_label: String,
        /// Y axis title (include the unit).
        y_label: String,
        /// Also draws the values as jittered dots (at most [`MAX_DOTS_PER_BOX`] per box).
        points: bool,
        /// A horizontal band behind the boxes, e.g. the normal operating area.
        band: Option<Band>,
    }

    /// Adds a category and its sample; non-finite values are ignored.
    pub fn category(mut self, name: impl Into<String>, values: Vec<f64>) -> Self {
        self.categories.push((name.into(), values));
        self
    }

    /// Renders the chart as a standalone SVG document.
    pub fn to_svg(&self) -> String {
        let sorted: Vec<Vec<f64>> = self
            .categories
            .iter()
            .map(|(_, v)| {
                let mut s: Vec<f64> = v.iter().copied().filter(|v| v.is_finite()).collect();
                s.sort_by(f64::total_cmp);
                s
            })
            .collect();
        let drawn = sorted.iter().filter(|s| !s.is_empty());
        let (lo, hi) = if self.points {
            (0.0, 1.0)
        } else {
            (0.05, 0.95)
        };
        let ys = drawn.flat_map(|s| [quantile(s, lo), quantile(s, hi)]);
        let ys = ys.chain(self.band.iter().flat_map(|b| [b.y_min, b.y_max]));
        let b = Bounds {
            x: (0.0, self.categories.len().max(1) as f64),
            y: axis_range(ys, None),
        };
        let thinned = self.points && sorted.iter().any(|s| s.len() > MAX_DOTS_PER_BOX);
        let dots = if thinned {
            format!("dots: {MAX_DOTS_PER_BOX} values per box, evenly spaced in rank")
        } else {
            "dots: every value".to_string()
        };
        let mut keys: Vec<(&str, Key)> = self.band.iter().map(Band::key).collect();
        keys.extend([("box: quartiles", Key::Box), ("line: median", Key::Median)]);
        keys.push(("whiskers: 5–95 %", Key::Range));
        if self.points {
            keys.push((&dots, Key::Line(Rgb::GREY, SeriesStyle::Markers, false)));
        }
        let mut page = Page::new(&self.title, &self.x_label, &self.y_label, b);
        page.categories = self.categories.iter().map(|(n, _)| n.clone()).collect();
        page.has_data = sorted.iter().any(|s| !s.is_empty());
        page.legend = Legend::new(LegendPosition::Right, keys);
        let (svg, _) = page.render(|_, chart| {
            let area = chart.plotting_area();
            if let Some(band) = &self.band {
                band.draw(area, b)?;
            }
            for (c, s) in sorted.iter().enumerate().filter(|(_, s)| !s.is_empty()) {
                let (colour, cx, q) = (palette(c).c(), c as f64 + 0.5, |p| quantile(s, p));
                // Dots first, so the box and the whiskers stay readable on top of them.
                let k = if self.points {
                    s.len().min(MAX_DOTS_PER_BOX)
                } else {
                    0
                };
                for i in 0..k {
                    let rank = if k < 2 {
                        0
                    } else {
                        (i * (s.len() - 1) + (k - 1) / 2) / (k - 1)
                    };
                    let p = (cx + 0.35 * jitter(i), s[rank]);
                    if b.contains(p) {
                        area.draw(&Circle::new(p, 2, colour.mix(0.5).filled()))?;
                    }
                }
                let (y0, y1) = (b.clamp_y(q(0.25)), b.clamp_y(q(0.75)));
                let corners = [(cx - 0.25, y0), (cx + 0.25, y1)];
                area.draw(&Rectangle::new(corners, colour.mix(0.3).filled()))?;
                area.draw(&Rectangle::new(corners, colour.stroke_width(2)))?;
                let whisker = Rgb::DARK.c().stroke_width(2);
                capped_bar(area, b, cx, (q(0.05), q(0.25)), 0.2, whisker)?;
                capped_bar(area, b, cx, (q(0.75), q(0.95)), 0.2, whisker)?;
                if b.contains((cx, q(0.5))) {
                    let median = vec![(cx - 0.25, q(0.5)), (cx + 0.25, q(0.5))];
                    area.draw(&PathElement::new(median, Rgb::DARK.c().stroke_width(3)))?;
                }
            }
            Ok(())
        });
        svg
    }
}
