//! Heatmaps (confusion matrices) with a stepped colour bar.

use super::*;

// ---------------------------------------------------------------------------------------------
// Heatmap

/// Colour-scale stops, white → mid blue → dark blue (ColorBrewer "Blues" ends and middle).
const BLUES: [(f64, Rgb); 3] = [
    (0.0, Rgb(0xff, 0xff, 0xff)),
    (0.5, Rgb(0x6b, 0xae, 0xd6)),
    (1.0, Rgb(0x08, 0x30, 0x6b)),
];
/// Scale position above which a cell is dark enough for white text.
const WHITE_TEXT_ABOVE: f64 = 0.55;

fn blues(t: f64) -> RGBColor {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let segment = usize::from(t > BLUES[1].0);
    let ((t0, a), (t1, b)) = (BLUES[segment], BLUES[segment + 1]);
    let f = (t - t0) / (t1 - t0);
    let mix = |x: u8, y: u8| (f64::from(x) + f * (f64::from(y) - f64::from(x))).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// A matrix of coloured cells with their values written in, e.g. a confusion matrix; the scale
/// runs from white (0, or the lowest value if negative) to dark blue (the highest value) and is
/// shown as a bar on the right.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Heatmap {
    title: String,
    row_label: String,
    column_label: String,
    rows: Vec<String>,
    columns: Vec<String>,
    values: Vec<Vec<f64>>,
    decimals: usize,
}

impl Heatmap {
    /// An empty heatmap with a title.
    pub fn new(title: impl Into<String>) -> Self {
        Heatmap {
            title: title.into(),
            ..Default::default()
        }
    }

    setters! {
        /// Title of the row axis (left).
        row_label: String,
        /// Title of the column axis (bottom).
        column_label: String,
        /// Cell values, row-major; a non-finite value shows as a grey "–" cell.
        values: Vec<Vec<f64>>,
    }

    /// Decimals of the written values.
    pub fn decimals(mut self, decimals: usize) -> Self {
        self.decimals = decimals;
        self
    }

    /// Row names, top to bottom.
    pub fn rows<S: Into<String>>(mut self, names: impl IntoIterator<Item = S>) -> Self {
        self.rows = names.into_iter().map(Into::into).collect();
        self
    }

    /// Column names, left to right.
    pub fn columns<S: Into<String>>(mut self, names: impl IntoIterator<Item = S>) -> Self {
        self.columns = names.into_iter().map(Into::into).collect();
        self
    }

    /// Renders the heatmap as a standalone SVG document.
    pub fn to_svg(&self) -> String {
        let n_rows = self.values.len().max(self.rows.len());
        let lens = self.values.iter().map(Vec::len);
        let n_cols = lens.chain([self.columns.len()]).max().unwrap_or(0);
        let cell = |r: usize, c: usize| {
            let v = self.values.get(r).and_then(|row| row.get(c)).copied();
            v.filter(|v| v.is_finite())
        };
        let all = || {
            self.values
                .iter()
                .flatten()
                .copied()
                .filter(|v| v.is_finite())
        };
        let lo = all().fold(0.0, f64::min);
        let hi = all().fold(f64::NEG_INFINITY, f64::max);
        let hi = if hi > lo { hi } else { lo + 1.0 };
        let b = Bounds {
            x: (0.0, n_cols.max(1) as f64),
            y: (0.0, n_rows.max(1) as f64),
        };
        let scale = |k: usize| lo + (hi - lo) * k as f64 / 4.0;
        let scale_labels: Vec<String> = (0..=4).map(|k| format!("{:.2}", scale(k))).collect();
        let (bar_gap, bar_w) = (16, 14);
        let scale_w = widest_px(&scale_labels, TICK_SIZE);
        let row_w = widest_px(&self.rows, TICK_SIZE);
        let mut page = Page::new(&self.title, &self.column_label, &self.row_label, b);
        page.categories = (0..n_cols)
            .map(|c| self.columns.get(c).cloned().unwrap_or_default())
            .collect();
        (page.y_ticks, page.has_data) = (false, all().next().is_some());
        page.left_px = row_w.max(0) as u32 + 36;
        page.right_px = (bar_gap + bar_w + 6 + scale_w) as u32;
        let (svg, _) = page.render(|root, chart| {
            let area = chart.plotting_area();
            for r in 0..n_rows {
                let y = (n_rows - r) as f64; // row 0 on top
                for c in 0..n_cols {
                    let (x, t) = (c as f64, cell(r, c).map(|v| (v - lo) / (hi - lo)));
                    let fill = t.map_or(RGBColor(0xee, 0xee, 0xee), blues);
                    area.draw(&Rectangle::new([(x, y - 1.0), (x + 1.0, y)], fill.filled()))?;
                    area.draw(&Rectangle::new([(x, y - 1.0), (x + 1.0, y)], WHITE))?;
                    let decimals = self.decimals;
                    let label = cell(r, c).map_or("–".to_string(), |v| format!("{v:.decimals$}"));
                    let ink = if t.is_some_and(|t| t > WHITE_TEXT_ABOVE) {
                        Rgb(255, 255, 255)
                    } else {
                        Rgb::DARK
                    };
                    let at = chart.backend_coord(&(x + 0.5, y - 0.5));
                    root.draw(&text(&label, at, AXIS_SIZE, ink, CENTRE))?;
                }
            }
            for (r, name) in self.rows.iter().enumerate().take(n_rows) {
                let (x, y) = chart.backend_coord(&(0.0, (n_rows - r) as f64 - 0.5));
                root.draw(&text(name, (x - 8, y), TICK_SIZE, Rgb::DARK, RIGHT))?;
            }
            // Colour bar right of the frame: low at the bottom, high at the top.
            let (_, top) = chart.backend_coord(&(0.0, b.y.1));
            let (right, bottom) = chart.backend_coord(&(b.x.1, 0.0));
            let (x0, steps) = (right + bar_gap, 64);
            let y_at = |k: i32| bottom - (bottom - top) * k / steps;
            for k in 0..steps {
                let colour = blues((f64::from(k) + 0.5) / f64::from(steps));
                let cell = [(x0, y_at(k + 1)), (x0 + bar_w, y_at(k))];
                root.draw(&Rectangle::new(cell, colour.filled()))?;
            }
            let bar = [(x0, top), (x0 + bar_w, bottom)];
            root.draw(&Rectangle::new(bar, Rgb::FRAME.c()))?;
            for (k, label) in (0..).step_by(steps as usize / 4).zip(&scale_labels) {
                let at = (x0 + bar_w + 6, y_at(k));
                root.draw(&text(label, at, TICK_SIZE, Rgb::DARK, LEFT))?;
            }
            Ok(())
        });
        svg
    }
}
