//! Grouped bar charts with optional range markers.

use super::*;

// ---------------------------------------------------------------------------------------------
// Bar chart

/// One bar per category for a named group of a [`BarChart`].
#[derive(Clone, Debug, PartialEq)]
pub struct BarGroup {
    name: String,
    values: Vec<f64>,
}

impl BarGroup {
    /// A group's values, one per category; a non-finite value leaves its bar out.
    pub fn new(name: impl Into<String>, values: Vec<f64>) -> Self {
        BarGroup {
            name: name.into(),
            values,
        }
    }
}

/// Grouped bars per category (groups take the palette in order), with an optional min–max
/// range drawn as a capped bar after each category's group.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BarChart {
    title: String,
    x_label: String,
    y_label: String,
    categories: Vec<String>,
    groups: Vec<BarGroup>,
    range_label: String,
    ranges: Vec<Option<P>>,
    y_range: Option<P>,
    legend: LegendPosition,
}

impl BarChart {
    /// An empty chart with a title.
    pub fn new(title: impl Into<String>) -> Self {
        BarChart {
            title: title.into(),
            ..Default::default()
        }
    }

    setters! {
        /// X axis title.
        x_label: String,
        /// Y axis title (include the unit).
        y_label: String,
        /// Legend placement.
        legend: LegendPosition,
    }

    /// Category names, left to right.
    pub fn categories<S: Into<String>>(mut self, names: impl IntoIterator<Item = S>) -> Self {
        self.categories = names.into_iter().map(Into::into).collect();
        self
    }

    /// Adds a group (one bar per category).
    pub fn group(mut self, group: BarGroup) -> Self {
        self.groups.push(group);
        self
    }

    /// A (min, max) range per category, labelled `label` in the legend.
    pub fn ranges(mut self, label: impl Into<String>, ranges: Vec<Option<(f64, f64)>>) -> Self {
        self.range_label = label.into();
        self.ranges = ranges;
        self
    }

    /// Fixes the y range; bars are cut at the frame.
    pub fn y_range(mut self, min: f64, max: f64) -> Self {
        self.y_range = Some((min, max));
        self
    }

    /// Renders the chart as a standalone SVG document.
    pub fn to_svg(&self) -> String {
        self.render().0
    }

    pub(super) fn render(&self) -> (String, Corners) {
        let lens = self.groups.iter().map(|g| g.values.len());
        let n = lens
            .chain([self.categories.len(), self.ranges.len()])
            .max()
            .unwrap_or(0);
        let range = |c: usize| self.ranges.get(c).copied().flatten().filter(|r| finite(*r));
        let ranges = (0..n).filter_map(range).flat_map(|r| [r.0, r.1]);
        let values = self.groups.iter().flat_map(|g| g.values.iter().copied());
        let all: Vec<f64> = values.chain(ranges).filter(|v| v.is_finite()).collect();
        // Bars grow from zero: zero is in view, and not padded below when nothing is negative.
        let (lo, hi) = axis_range(all.iter().copied().chain([0.0]), None);
        let lo = if all.iter().all(|v| *v >= 0.0) {
            0.0
        } else {
            lo
        };
        let b = Bounds {
            x: (0.0, n.max(1) as f64),
            y: axis_range([lo, hi].into_iter(), self.y_range),
        };
        let keys = self.groups.iter().enumerate();
        let mut keys: Vec<_> = keys
            .map(|(i, g)| (g.name.as_str(), Key::Fill(palette(i), 1.0)))
            .collect();
        let has_ranges = (0..n).any(|c| range(c).is_some());
        if has_ranges {
            keys.push((self.range_label.as_str(), Key::Range));
        }
        let mut page = Page::new(&self.title, &self.x_label, &self.y_label, b);
        page.categories = (0..n)
            .map(|c| self.categories.get(c).cloned().unwrap_or_default())
            .collect();
        page.has_data = !all.is_empty() && n > 0;
        page.legend = Legend::new(self.legend, keys);
        let slots = self.groups.len() as f64 + if has_ranges { 0.6 } else { 0.0 };
        let slot = 0.8 / slots.max(1.0);
        page.render(|_, chart| {
            let area = chart.plotting_area();
            for c in 0..n {
                let x0 = c as f64 + 0.1;
                for (g, group) in self.groups.iter().enumerate() {
                    let Some(&v) = group.values.get(c).filter(|v| v.is_finite()) else {
                        continue;
                    };
                    let (y0, y1, bx) = (b.clamp_y(0.0), b.clamp_y(v), x0 + slot * g as f64);
                    let corners = [(bx + 0.1 * slot, y0), (bx + 0.9 * slot, y1)];
                    if y0 != y1 {
                        area.draw(&Rectangle::new(corners, palette(g).c().filled()))?;
                    }
                }
                if let Some(r) = range(c) {
                    let x = x0 + slot * (self.groups.len() as f64 + 0.3);
                    capped_bar(area, b, x, r, 0.5 * slot, Rgb::DARK.c().stroke_width(2))?;
                }
            }
            Ok(())
        })
    }
}
