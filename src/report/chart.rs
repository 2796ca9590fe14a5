//! Charts for railfault reports, drawn with `plotters` into standalone SVG text.
//!
//! Owns: turning numbers that are already computed (curves, bars, distributions, matrices) into
//! SVG: the frame, ticks, legends, the Okabe–Ito palette, clipping to the frame, and min/max
//! decimation of long time histories. A chart is data plus a few style choices.
//!
//! Must not: touch the file system (callers write the returned `String` where they like), depend
//! on the physics or detection modules, or compute statistics beyond what drawing needs (the
//! quantiles of a [`BoxChart`] are the one exception).
//!
//! Every chart keeps these promises (tested below):
//! - one well-formed `<svg>` root element, white background, [`WIDTH_PX`] × [`HEIGHT_PX`];
//! - non-finite data is skipped (a line breaks there), so `NaN`/`inf` never reach the output; a
//!   chart without finite data is still a valid SVG that says "no data";
//! - nothing is drawn outside the plotting frame: plotters does not clip, so lines are clipped
//!   here in data space and rectangles clamped to the axis ranges;
//! - identical input gives byte-identical output (the box-plot jitter is a fixed sequence).
//!
//! Text uses plotters' built-in size estimate (no `ttf` feature, so no font files or system
//! libraries); the SVG names `sans-serif` and the viewer picks the face.

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Chart width in px.
pub const WIDTH_PX: u32 = 800;
/// Chart height in px.
pub const HEIGHT_PX: u32 = 480;
/// Most points one [`LineChart`] series draws; longer series are min/max decimated.
pub const MAX_POINTS_PER_SERIES: usize = 4000;
/// Most dots one [`BoxChart`] box shows; larger samples show evenly spaced ranks (min and max
/// included), which keeps the shape of the distribution and the file small.
pub const MAX_DOTS_PER_BOX: usize = 200;

const FONT: &str = "sans-serif";
// Sizes as plotters takes them: its SVG backend writes font-size = size / 1.24 px.
const TITLE_SIZE: f64 = 21.0;
const AXIS_SIZE: f64 = 17.0;
const TICK_SIZE: f64 = 15.0;
const LEGEND_SIZE: f64 = 14.5;
/// Average advance of a sans-serif glyph in em, for laying out legends and category labels
/// (the real width is only known to the viewer).
const GLYPH_EM: f64 = 0.6;
const MARGIN_PX: u32 = 12;
const TITLE_PX: u32 = 30;
const Y_AREA_PX: u32 = 70;
const X_AREA_PX: u32 = 48;
const LEGEND_LINE_CHARS: usize = 28;
/// Above this many input points a line is drawn 1 px wide instead of 2.
const DENSE_SERIES_POINTS: usize = 1000;

/// Builder setters `fn field(self, value) -> Self`, one per listed field.
macro_rules! setters {
    ($($(#[$doc:meta])* $field:ident: $ty:ty),* $(,)?) => {$(
        $(#[$doc])*
        pub fn $field(mut self, value: impl Into<$ty>) -> Self {
            self.$field = value.into();
            self
        }
    )*};
}

/// An sRGB colour.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    /// Mid grey, for reference lines and "chance" diagonals.
    pub const GREY: Rgb = Rgb(0x77, 0x77, 0x77);
    const DARK: Rgb = Rgb(0x22, 0x22, 0x22);
    const FRAME: Rgb = Rgb(0x33, 0x33, 0x33);

    fn c(self) -> RGBColor {
        RGBColor(self.0, self.1, self.2)
    }
}

/// The Okabe–Ito colour-blind-safe palette in the order series take it; yellow is last because
/// it has little contrast on white.
pub const PALETTE: [Rgb; 8] = [
    Rgb(0x00, 0x72, 0xB2), // blue
    Rgb(0xD5, 0x5E, 0x00), // vermillion
    Rgb(0x00, 0x9E, 0x73), // bluish green
    Rgb(0xCC, 0x79, 0xA7), // reddish purple
    Rgb(0xE6, 0x9F, 0x00), // orange
    Rgb(0x56, 0xB4, 0xE9), // sky blue
    Rgb(0x00, 0x00, 0x00), // black
    Rgb(0xF0, 0xE4, 0x42), // yellow
];

/// The `index`-th palette colour, wrapping around after eight.
pub fn palette(index: usize) -> Rgb {
    PALETTE[index % PALETTE.len()]
}

/// Where a chart's legend goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum LegendPosition {
    /// Right of the plotting frame; never covers data (the default).
    #[default]
    Right,
    /// Inside the frame, top-left corner.
    TopLeft,
    /// Inside the frame, top-right corner.
    TopRight,
    /// Inside the frame, bottom-left corner.
    BottomLeft,
    /// Inside the frame, bottom-right corner (the usual place on a ROC plot).
    BottomRight,
    /// No legend.
    Hidden,
}

/// How a [`Series`] is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SeriesStyle {
    /// Straight segments between points (the default).
    #[default]
    Line,
    /// A dot at each point, no line.
    Markers,
    /// Line and dots.
    LineMarkers,
    /// Stair steps: each y holds until the next point's x (ROC curves, empirical CDFs).
    StepPost,
}

impl SeriesStyle {
    fn line(self) -> bool {
        self != SeriesStyle::Markers
    }

    fn markers(self) -> bool {
        matches!(self, SeriesStyle::Markers | SeriesStyle::LineMarkers)
    }
}

/// One named curve of a [`LineChart`]; an empty name leaves it out of the legend.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    name: String,
    points: Vec<P>,
    style: SeriesStyle,
    dashed: bool,
    colour: Option<Rgb>,
}

impl Series {
    /// A solid line through `points` (drawing order; non-finite ones break the line) in the next
    /// palette colour.
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        let (style, dashed, colour) = (SeriesStyle::Line, false, None);
        Series {
            name: name.into(),
            points,
            style,
            dashed,
            colour,
        }
    }

    setters! {
        /// Sets the drawing style.
        style: SeriesStyle,
        /// Draws the line dashed.
        dashed: bool,
        /// Fixes the colour instead of taking the next one from the palette.
        colour: Option<Rgb>,
    }
}

/// A horizontal band across the plot, e.g. the normal operating area; shown in the legend.
#[derive(Clone, Debug, PartialEq)]
pub struct Band {
    y_min: f64,
    y_max: f64,
    label: String,
    colour: Rgb,
    opacity: f64,
}

impl Band {
    /// A band from `y_min` to `y_max` (±∞ runs to the frame, NaN drops it) in translucent
    /// bluish green.
    pub fn new(y_min: f64, y_max: f64, label: impl Into<String>) -> Self {
        let (colour, opacity) = (PALETTE[2], 0.15);
        Band {
            y_min,
            y_max,
            label: label.into(),
            colour,
            opacity,
        }
    }

    setters! {
        /// Sets the fill colour.
        colour: Rgb,
    }

    /// Sets the fill opacity, 0–1.
    pub fn opacity(mut self, opacity: f64) -> Self {
        self.opacity = if opacity.is_finite() {
            opacity.clamp(0.0, 1.0)
        } else {
            0.15
        };
        self
    }

    fn key(&self) -> (&str, Key) {
        (&self.label, Key::Fill(self.colour, self.opacity))
    }

    fn draw(&self, area: &PlotArea, b: Bounds) -> Drawn {
        let (y0, y1) = (b.clamp_y(self.y_min), b.clamp_y(self.y_max));
        if self.y_min.is_nan() || self.y_max.is_nan() || y0 == y1 {
            return Ok(());
        }
        let fill = self.colour.c().mix(self.opacity).filled();
        area.draw(&Rectangle::new([(b.x.0, y0), (b.x.1, y1)], fill))
    }
}

/// A labelled horizontal or vertical reference line (a threshold, a default value).
#[derive(Clone, Debug, PartialEq)]
pub struct RefLine {
    value: f64,
    label: String,
    dashed: bool,
}

impl RefLine {
    /// A solid grey line at `value` (axis units) with a label at its end.
    pub fn new(value: f64, label: impl Into<String>) -> Self {
        RefLine {
            value,
            label: label.into(),
            dashed: false,
        }
    }

    setters! {
        /// Draws the line dashed.
        dashed: bool,
    }
}

// ---------------------------------------------------------------------------------------------
// Geometry

type P = (f64, f64);
type Corners = ((i32, i32), (i32, i32));

fn finite(p: P) -> bool {
    p.0.is_finite() && p.1.is_finite()
}

/// The drawable ranges of a chart, data units.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Bounds {
    x: P,
    y: P,
}

impl Bounds {
    fn contains(&self, p: P) -> bool {
        (self.x.0..=self.x.1).contains(&p.0) && (self.y.0..=self.y.1).contains(&p.1)
    }

    fn clamp_y(&self, y: f64) -> f64 {
        y.clamp(self.y.0, self.y.1)
    }

    /// The part of segment `a`–`b` inside the bounds (Liang–Barsky).
    fn clip(&self, a: P, b: P) -> Option<(P, P)> {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
        let x = [(-dx, a.0 - self.x.0), (dx, self.x.1 - a.0)];
        let y = [(-dy, a.1 - self.y.0), (dy, self.y.1 - a.1)];
        for (p, q) in x.into_iter().chain(y) {
            if p == 0.0 && q < 0.0 {
                return None;
            } else if p < 0.0 {
                t0 = t0.max(q / p);
            } else if p > 0.0 {
                t1 = t1.min(q / p);
            }
        }
        // Clamped so that rounding cannot put an end a hair outside the frame.
        let at = |t: f64| {
            let p = (a.0 + t * dx, a.1 + t * dy);
            (p.0.clamp(self.x.0, self.x.1), self.clamp_y(p.1))
        };
        (t0 <= t1).then(|| (at(t0), at(t1)))
    }

    /// The pieces of polyline `points` inside the bounds; non-finite points break the line.
    fn clip_polyline(&self, points: &[P]) -> Vec<Vec<P>> {
        let mut pieces: Vec<Vec<P>> = Vec::new();
        let mut joined = false; // the last piece ends at the previous point
        for w in points.windows(2) {
            let (a, b) = (w[0], w[1]);
            match (finite(a) && finite(b)).then(|| self.clip(a, b)).flatten() {
                Some((c0, c1)) => {
                    if !(joined && c0 == a) {
                        pieces.push(vec![c0]);
                    }
                    pieces.last_mut().into_iter().for_each(|p| p.push(c1));
                    joined = c1 == b;
                }
                None => joined = false,
            }
        }
        pieces
    }
}

/// The axis range: `fixed` when it is a valid interval, else the finite `values` padded by 5 %,
/// else 0–1.
fn axis_range(values: impl Iterator<Item = f64>, fixed: Option<P>) -> P {
    if let Some(r) = fixed.filter(|&(lo, hi)| finite((lo, hi)) && hi > lo) {
        return r;
    }
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1.0)
    };
    if lo > hi {
        (0.0, 1.0)
    } else {
        (lo - pad, hi + pad)
    }
}

/// Reduces `points` for drawing to at most two per bucket: the points are cut, in their order
/// (time order for a history), into `buckets` runs of equal length, and of each run only the
/// lowest and the highest finite point are kept, in their original order, so peaks survive. A
/// run with a non-finite point ends with a NaN point, so the line still breaks near the gap. A
/// series with at most `2 × buckets` points comes back unchanged.
pub fn decimate_min_max(points: &[(f64, f64)], buckets: usize) -> Vec<(f64, f64)> {
    let buckets = buckets.max(1);
    if points.len() <= 2 * buckets {
        return points.to_vec();
    }
    let mut out = Vec::with_capacity(2 * buckets + 1);
    for run in points.chunks(points.len().div_ceil(buckets)) {
        let ok = || run.iter().enumerate().filter(|(_, p)| finite(**p));
        let lo = ok()
            .min_by(|a, b| a.1 .1.total_cmp(&b.1 .1))
            .map(|(i, _)| i);
        let hi = ok()
            .max_by(|a, b| a.1 .1.total_cmp(&b.1 .1))
            .map(|(i, _)| i);
        if let (Some(lo), Some(hi)) = (lo, hi) {
            out.push(run[lo.min(hi)]);
            if lo != hi {
                out.push(run[lo.max(hi)]);
            }
        }
        if run.iter().any(|p| !finite(*p)) {
            out.push((f64::NAN, f64::NAN));
        }
    }
    out
}

/// Stair steps through `points`: each y holds until the next point's x.
fn step_post(points: &[P]) -> Vec<P> {
    let mut out = Vec::with_capacity(2 * points.len());
    for w in points.windows(2) {
        out.push(w[0]);
        if finite(w[0]) && finite(w[1]) {
            out.push((w[1].0, w[0].1));
        }
    }
    out.extend(points.last());
    out
}

// ---------------------------------------------------------------------------------------------
// Page: title, frame, ticks, category labels and legend, shared by every chart

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;
type Xy = Cartesian2d<RangedCoordf64, RangedCoordf64>;
type Plot<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Xy>;
type PlotArea<'b> = DrawingArea<SVGBackend<'b>, Xy>;
type Drawn = Result<(), DrawingAreaErrorKind<std::io::Error>>;

/// XML 1.0 forbids control characters and plotters escapes only markup; labels are one line.
fn clean(text: &str) -> String {
    text.chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .collect()
}

/// Estimated width of `text` at plotters font `size`, px.
fn text_px(text: &str, size: f64) -> i32 {
    (text.chars().count() as f64 * GLYPH_EM * size / 1.24).ceil() as i32
}

/// Tick labels without float noise or a trailing ".0" (plotters' default prints "20.0").
fn tick_label(v: &f64) -> String {
    format!("{}", (v * 1e9).round() / 1e9 + 0.0)
}

fn style(size: f64, colour: Rgb, (h, v): Anchor) -> TextStyle<'static> {
    (FONT, size)
        .into_font()
        .color(&colour.c())
        .pos(Pos::new(h, v))
}

type Label = Text<'static, (i32, i32), String>;
type Anchor = (HPos, VPos);

// Where a text's anchor point lies on it: CENTRE is its middle, TOP the middle of its top edge,
// LEFT/RIGHT the middle of its left/right edge; ABOVE_LEFT puts the text above and to the left.
const CENTRE: Anchor = (HPos::Center, VPos::Center);
const TOP: Anchor = (HPos::Center, VPos::Top);
const LEFT: Anchor = (HPos::Left, VPos::Center);
const RIGHT: Anchor = (HPos::Right, VPos::Center);
const ABOVE_LEFT: Anchor = (HPos::Right, VPos::Bottom);
const BELOW_RIGHT: Anchor = (HPos::Left, VPos::Top);

/// Estimated width of the widest of `labels` at plotters font `size`, px.
fn widest_px<'a>(labels: impl IntoIterator<Item = &'a String>, size: f64) -> i32 {
    labels
        .into_iter()
        .map(|l| text_px(l, size))
        .max()
        .unwrap_or(0)
}

fn text(text: &str, at: (i32, i32), size: f64, colour: Rgb, anchor: Anchor) -> Label {
    Text::new(clean(text), at, style(size, colour, anchor))
}

fn path(area: &PlotArea, points: Vec<P>, dashed: bool, style: ShapeStyle) -> Drawn {
    if dashed {
        area.draw(&DashedPathElement::new(points, 7, 5, style))
    } else {
        area.draw(&PathElement::new(points, style))
    }
}

/// A vertical line from `lo` to `hi` at `x` (data units), clamped to the frame, with caps of
/// `cap` width at the ends that lie inside it (a clamped end has no cap: it goes on).
fn capped_bar(
    area: &PlotArea,
    b: Bounds,
    x: f64,
    (lo, hi): P,
    cap: f64,
    style: ShapeStyle,
) -> Drawn {
    let (lo, hi) = (lo.min(hi), lo.max(hi));
    let (y0, y1) = (b.clamp_y(lo), b.clamp_y(hi));
    if !(b.x.0..=b.x.1).contains(&x) || y0 == y1 {
        return Ok(());
    }
    area.draw(&PathElement::new(vec![(x, y0), (x, y1)], style))?;
    let half = cap / 2.0;
    for y in [y0, y1].into_iter().filter(|&y| y == lo || y == hi) {
        area.draw(&PathElement::new(vec![(x - half, y), (x + half, y)], style))?;
    }
    Ok(())
}

/// Renders a fresh white SVG page; `draw` puts the chart on it.
fn document(draw: impl FnOnce(&Area) -> Drawn) -> String {
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (WIDTH_PX, HEIGHT_PX)).into_drawing_area();
        let drawn = root
            .fill(&WHITE)
            .and_then(|()| draw(&root))
            .and_then(|()| root.present());
        // Writing into a String and plotters' built-in text estimate cannot fail; were they to,
        // the backend still closes the document, so the output stays valid SVG.
        debug_assert!(drawn.is_ok(), "{drawn:?}");
    }
    out
}

/// Everything around the data of one chart.
struct Page<'t> {
    title: &'t str,
    x_label: &'t str,
    y_label: &'t str,
    bounds: Bounds,
    /// Names under x = 0..n, one per unit; none: numeric x ticks.
    categories: Vec<String>,
    /// Numeric y ticks and grid (the heatmap labels its rows itself).
    y_ticks: bool,
    has_data: bool,
    legend: Legend,
    /// Room left of the frame (tick labels and the y title), px.
    left_px: u32,
    /// Room right of the frame besides the legend's (the heatmap's colour bar), px.
    right_px: u32,
}

impl<'t> Page<'t> {
    fn new(title: &'t str, x_label: &'t str, y_label: &'t str, bounds: Bounds) -> Self {
        Page {
            title,
            x_label,
            y_label,
            bounds,
            categories: Vec::new(),
            y_ticks: true,
            has_data: true,
            legend: Legend::new(LegendPosition::Hidden, Vec::new()),
            left_px: Y_AREA_PX,
            right_px: 0,
        }
    }

    /// The SVG and the frame's pixel corners; `body` draws the data.
    fn render(&self, body: impl FnOnce(&Area, &Plot) -> Drawn) -> (String, Corners) {
        let b = self.bounds;
        let right_px = self.legend.right_px() + self.right_px;
        let frame_w = WIDTH_PX.saturating_sub(2 * MARGIN_PX + self.left_px + right_px);
        // Category names read upwards when they would not fit side by side.
        let widest = self.categories.iter().map(|l| text_px(l, TICK_SIZE)).max();
        let slot_px = f64::from(frame_w) / self.categories.len().max(1) as f64;
        let rotated = widest.is_some_and(|w| f64::from(w) > 0.9 * slot_px);
        let bottom_px = match widest {
            Some(w) if rotated => w.max(0) as u32 + 12 + X_AREA_PX / 2,
            _ => X_AREA_PX,
        };
        let mut corners = ((0, 0), (0, 0));
        let svg = document(|root| {
            // Centred on the page, not over the frame as plotters' caption would be.
            let at = ((WIDTH_PX / 2) as i32, MARGIN_PX as i32);
            let mut title = style(TITLE_SIZE, Rgb::DARK, TOP);
            title.font = title.font.style(FontStyle::Bold);
            root.draw(&Text::new(clean(self.title), at, title))?;
            let mut chart = ChartBuilder::on(root)
                .margin(MARGIN_PX)
                .margin_top(MARGIN_PX + TITLE_PX)
                .margin_right(MARGIN_PX + right_px)
                .x_label_area_size(bottom_px)
                .y_label_area_size(self.left_px)
                .build_cartesian_2d(b.x.0..b.x.1, b.y.0..b.y.1)?;
            let mut mesh = chart.configure_mesh();
            mesh.x_labels(if self.categories.is_empty() { 9 } else { 0 })
                .y_labels(if self.y_ticks { 8 } else { 0 })
                .x_label_formatter(&tick_label)
                .y_label_formatter(&tick_label)
                .label_style((FONT, TICK_SIZE))
                .axis_desc_style((FONT, AXIS_SIZE))
                .axis_style(Rgb::FRAME.c())
                .bold_line_style(RGBColor(0xe3, 0xe3, 0xe3))
                .light_line_style(TRANSPARENT);
            if !self.x_label.is_empty() {
                mesh.x_desc(clean(self.x_label));
            }
            if !self.y_label.is_empty() {
                mesh.y_desc(clean(self.y_label));
            }
            mesh.draw()?;
            corners = (
                chart.backend_coord(&(b.x.0, b.y.1)),
                chart.backend_coord(&(b.x.1, b.y.0)),
            );
            body(root, &chart)?;
            for (i, label) in self.categories.iter().enumerate() {
                let (x, y) = chart.backend_coord(&(i as f64 + 0.5, b.y.0));
                let s = if rotated {
                    style(TICK_SIZE, Rgb::DARK, RIGHT).transform(FontTransform::Rotate270)
                } else {
                    style(TICK_SIZE, Rgb::DARK, TOP)
                };
                root.draw(&Text::new(clean(label), (x, y + 8), s))?;
            }
            if !self.has_data {
                let centre = chart.backend_coord(&((b.x.0 + b.x.1) / 2.0, (b.y.0 + b.y.1) / 2.0));
                root.draw(&text("no data", centre, AXIS_SIZE, Rgb::GREY, CENTRE))?;
            }
            // The outline goes last so that fills do not cover it.
            let outline = Rectangle::new([(b.x.0, b.y.0), (b.x.1, b.y.1)], Rgb::FRAME.c());
            chart.plotting_area().draw(&outline)?;
            self.legend.draw(root, corners)
        });
        (svg, corners)
    }
}

// ---------------------------------------------------------------------------------------------
// Legend

/// What a legend row shows before its label.
#[derive(Clone, Copy, Debug)]
enum Key {
    /// A series: colour, style, dashed.
    Line(Rgb, SeriesStyle, bool),
    /// A band or a bar: colour, opacity.
    Fill(Rgb, f64),
    /// A capped vertical range (min–max, whiskers).
    Range,
    /// A box-plot box.
    Box,
    /// A box-plot median.
    Median,
}

struct Legend {
    position: LegendPosition,
    rows: Vec<(Vec<String>, Key)>,
}

const LEGEND_PAD_PX: i32 = 8;
const LEGEND_KEY_PX: i32 = 26;
const LEGEND_LINE_PX: i32 = 15;
const LEGEND_GAP_PX: i32 = 5;

/// Greedy word wrap to lines of about `width` characters, at most two (the rest cut with "…").
fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    for word in text.split_whitespace() {
        match lines.last_mut() {
            Some(l) if l.chars().count() + 1 + word.chars().count() <= width => {
                l.push(' ');
                l.push_str(word);
            }
            _ => lines.push(word.to_string()),
        }
    }
    if lines.len() > 2 {
        lines.truncate(2);
        lines[1].push('…');
    }
    lines
}

impl Legend {
    /// Rows for the entries with a label.
    fn new(position: LegendPosition, entries: Vec<(&str, Key)>) -> Self {
        let rows = entries
            .into_iter()
            .filter(|(label, _)| !label.is_empty() && position != LegendPosition::Hidden)
            .map(|(label, key)| (wrap(&clean(label), LEGEND_LINE_CHARS), key))
            .collect();
        Legend { position, rows }
    }

    fn size_px(&self) -> (i32, i32) {
        let lines = || self.rows.iter().flat_map(|(l, _)| l);
        let text_w = widest_px(lines(), LEGEND_SIZE);
        let gaps = self.rows.len().saturating_sub(1) as i32 * LEGEND_GAP_PX;
        let h = 2 * LEGEND_PAD_PX + lines().count() as i32 * LEGEND_LINE_PX + gaps;
        (2 * LEGEND_PAD_PX + LEGEND_KEY_PX + 6 + text_w, h)
    }

    /// Room the legend takes right of the frame, px.
    fn right_px(&self) -> u32 {
        match self.position {
            LegendPosition::Right if !self.rows.is_empty() => self.size_px().0 as u32 + 14,
            _ => 0,
        }
    }

    fn draw(&self, root: &Area, ((left, top), (right, bottom)): Corners) -> Drawn {
        if self.rows.is_empty() {
            return Ok(());
        }
        let ((w, h), inset) = (self.size_px(), 8);
        let (x, y) = match self.position {
            LegendPosition::Right => (right + 14, top),
            LegendPosition::TopLeft => (left + inset, top + inset),
            LegendPosition::TopRight => (right - inset - w, top + inset),
            LegendPosition::BottomLeft => (left + inset, bottom - inset - h),
            _ => (right - inset - w, bottom - inset - h),
        };
        let frame = [(x, y), (x + w, y + h)];
        root.draw(&Rectangle::new(frame, WHITE.mix(0.9).filled()))?;
        root.draw(&Rectangle::new(frame, RGBColor(0xcc, 0xcc, 0xcc)))?;
        let mut line_y = y + LEGEND_PAD_PX + LEGEND_LINE_PX / 2;
        for (lines, key) in &self.rows {
            let (kx, ky) = (x + LEGEND_PAD_PX, line_y);
            let mid = kx + LEGEND_KEY_PX / 2;
            let span = vec![(kx, ky), (kx + LEGEND_KEY_PX, ky)];
            let swatch = [(kx, ky - 6), (kx + LEGEND_KEY_PX, ky + 6)];
            let dark = Rgb::DARK.c().stroke_width(2);
            match *key {
                Key::Line(colour, style, dashed) => {
                    let stroke = colour.c().stroke_width(2);
                    match (style.line(), dashed) {
                        (true, true) => root.draw(&DashedPathElement::new(span, 6, 4, stroke))?,
                        (true, false) => root.draw(&PathElement::new(span, stroke))?,
                        _ => {}
                    }
                    if style.markers() {
                        root.draw(&Circle::new((mid, ky), 3, colour.c().filled()))?;
                    }
                }
                Key::Fill(colour, opacity) => {
                    root.draw(&Rectangle::new(swatch, colour.c().mix(opacity).filled()))?;
                    root.draw(&Rectangle::new(swatch, colour.c()))?;
                }
                Key::Range => {
                    root.draw(&PathElement::new(vec![(mid, ky - 7), (mid, ky + 7)], dark))?;
                    for cy in [ky - 7, ky + 7] {
                        root.draw(&PathElement::new(vec![(mid - 4, cy), (mid + 4, cy)], dark))?;
                    }
                }
                Key::Box => {
                    root.draw(&Rectangle::new(swatch, Rgb::GREY.c().mix(0.3).filled()))?;
                    root.draw(&Rectangle::new(swatch, Rgb::GREY.c()))?;
                }
                Key::Median => root.draw(&PathElement::new(span, dark))?,
            }
            for line in lines {
                let at = (kx + LEGEND_KEY_PX + 6, line_y);
                root.draw(&text(line, at, LEGEND_SIZE, Rgb::DARK, LEFT))?;
                line_y += LEGEND_LINE_PX;
            }
            line_y += LEGEND_GAP_PX;
        }
        Ok(())
    }
}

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

    fn render(&self) -> (String, Corners) {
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

    fn render(&self) -> (String, Corners) {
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

// ---------------------------------------------------------------------------------------------
// Box chart

/// Quantile `p` of ascending `sorted` (non-empty), linear between order statistics
/// (Hyndman–Fan type 7, the default of R and NumPy).
fn quantile(sorted: &[f64], p: f64) -> f64 {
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

#[cfg(test)]
mod tests {
    use super::*;
    use quick_xml::events::Event;

    /// Every element of `svg` with its attributes, after checking that the document is
    /// well-formed XML with exactly one root element, `<svg>`.
    fn elements(svg: &str) -> Vec<(String, Vec<(String, String)>)> {
        let mut reader = quick_xml::Reader::from_str(svg);
        let (mut depth, mut roots, mut out) = (0usize, Vec::new(), Vec::new());
        loop {
            let event = reader.read_event().expect("well-formed XML");
            let (e, opens) = match &event {
                Event::Start(e) => (e, true),
                Event::Empty(e) => (e, false),
                Event::End(_) => {
                    depth -= 1;
                    continue;
                }
                Event::Text(t) => {
                    assert!(depth > 0 || t.trim().is_empty(), "text outside the root");
                    continue;
                }
                Event::Eof => break,
                _ => continue,
            };
            let name = e.name().as_ref().to_string();
            if depth == 0 {
                roots.push(name.clone());
            }
            let attrs = e.attributes().map(|a| {
                let a = a.expect("well-formed attribute");
                let key = a.key.as_ref().to_string();
                (
                    key,
                    a.normalized_value(quick_xml::XmlVersion::Implicit1_0)
                        .unwrap()
                        .into_owned(),
                )
            });
            out.push((name, attrs.collect()));
            depth += usize::from(opens);
        }
        assert_eq!(depth, 0, "unclosed elements");
        assert_eq!(roots, ["svg"]);
        out
    }

    fn attr<'a>(attrs: &'a [(String, String)], key: &str) -> Option<&'a str> {
        attrs
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    fn num(attrs: &[(String, String)], key: &str) -> i32 {
        attr(attrs, key).unwrap().parse().unwrap()
    }

    /// Every pixel point drawn in `colour` (as plotters writes it, e.g. "#010203"): polyline
    /// vertices and rectangle and circle corners.
    fn drawn_in(svg: &str, colour: &str) -> Vec<(i32, i32)> {
        let mut points = Vec::new();
        for (name, a) in elements(svg) {
            let ink = [attr(&a, "stroke"), attr(&a, "fill")];
            if !ink.contains(&Some(colour)) {
                continue;
            }
            match name.as_str() {
                "polyline" => {
                    for xy in attr(&a, "points").unwrap().split_whitespace() {
                        let (x, y) = xy.split_once(',').unwrap();
                        points.push((x.parse().unwrap(), y.parse().unwrap()));
                    }
                }
                "rect" => {
                    let (x, y) = (num(&a, "x"), num(&a, "y"));
                    points.push((x, y));
                    points.push((x + num(&a, "width"), y + num(&a, "height")));
                }
                "circle" => points.push((num(&a, "cx"), num(&a, "cy"))),
                _ => {}
            }
        }
        points
    }

    fn assert_inside(points: &[(i32, i32)], ((left, top), (right, bottom)): Corners) {
        assert!(!points.is_empty(), "nothing drawn");
        for &(x, y) in points {
            assert!(
                (left..=right).contains(&x) && (top..=bottom).contains(&y),
                "({x}, {y}) outside"
            );
        }
    }

    fn assert_clean(svg: &str) {
        elements(svg);
        assert!(
            !svg.contains("NaN") && !svg.to_lowercase().contains("inf"),
            "{svg}"
        );
    }

    const INK: Rgb = Rgb(1, 2, 3);
    const INK_SVG: &str = "#010203";

    fn busy_line_chart() -> LineChart {
        let wild = vec![
            (-5.0, 0.5),
            (5.0, 3.0),
            (15.0, -2.0),
            (5.0, 0.5),
            (20.0, 20.0),
            (2.0, 0.2),
        ];
        LineChart::new("wild data")
            .x_label("x [m]")
            .y_label("y [m/s²]")
            .x_range(0.0, 10.0)
            .y_range(0.0, 1.0)
            .series(
                Series::new("a", wild.clone())
                    .style(SeriesStyle::LineMarkers)
                    .colour(INK),
            )
            .series(
                Series::new("b", wild.clone())
                    .style(SeriesStyle::StepPost)
                    .colour(INK),
            )
            .series(Series::new("c", wild).dashed(true).colour(INK))
            .band(Band::new(-10.0, 0.5, "band").colour(INK))
            .hline(RefLine::new(5.0, "out of range"))
            .vline(RefLine::new(3.0, "in range").dashed(true))
            .legend(LegendPosition::Hidden) // its keys share the data's colour
    }

    #[test]
    fn line_data_outside_the_ranges_stays_inside_the_frame() {
        let (svg, corners) = busy_line_chart().render();
        assert_inside(&drawn_in(&svg, INK_SVG), corners);
        assert!(
            !svg.contains("out of range"),
            "a reference line outside the range is dropped"
        );
        assert!(svg.contains("in range"));
    }

    #[test]
    fn bars_beyond_the_range_are_cut_at_the_frame() {
        let (svg, corners) = BarChart::new("bars")
            .categories(["a", "b", "c"])
            .group(BarGroup::new("g", vec![0.5, 3.0, -2.0]))
            .ranges("r", vec![Some((0.2, 0.8)), Some((-1.0, 5.0)), None])
            .y_range(0.0, 1.0)
            .legend(LegendPosition::Hidden)
            .render();
        assert_inside(&drawn_in(&svg, "#0072B2"), corners);
        assert_inside(&drawn_in(&svg, "#222222"), corners);
    }

    #[test]
    fn non_finite_input_never_reaches_the_output() {
        let bad = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
        let pts = vec![
            (0.0, 1.0),
            (1.0, f64::NAN),
            (2.0, 2.0),
            (f64::INFINITY, 3.0),
            (3.0, 1.5),
        ];
        let line = LineChart::new("line\u{1}with a control character")
            .series(Series::new("s", pts.clone()).style(SeriesStyle::LineMarkers))
            .series(Series::new("step", pts).style(SeriesStyle::StepPost))
            .band(Band::new(f64::NAN, 1.0, "dropped band"))
            .hline(RefLine::new(f64::INFINITY, "dropped line"));
        let long: Vec<P> = (0..3 * MAX_POINTS_PER_SERIES)
            .map(|i| {
                (
                    i as f64,
                    if i % 1000 == 7 {
                        f64::NAN
                    } else {
                        (i as f64).sin()
                    },
                )
            })
            .collect();
        let history = LineChart::new("history").series(Series::new("s", long));
        let bars = BarChart::new("bars")
            .categories(["a", "b"])
            .group(BarGroup::new("g", vec![1.0, f64::NAN]))
            .ranges("r", vec![Some((f64::NAN, 1.0)), Some((0.5, f64::INFINITY))]);
        let boxes = BoxChart::new("boxes")
            .category("a", vec![1.0, 2.0, f64::NAN, 3.0, f64::INFINITY])
            .category("b", bad.to_vec())
            .points(true)
            .band(Band::new(f64::NEG_INFINITY, 2.0, "band"));
        let heat = Heatmap::new("heat")
            .rows(["a", "b"])
            .columns(["a", "b"])
            .values(vec![vec![1.0, f64::NAN], vec![f64::INFINITY, 0.5]]);
        for svg in [
            line.to_svg(),
            history.to_svg(),
            bars.to_svg(),
            boxes.to_svg(),
            heat.to_svg(),
        ] {
            assert_clean(&svg);
        }
    }

    #[test]
    fn a_chart_without_finite_data_is_a_valid_svg_saying_so() {
        let nan = vec![(f64::NAN, f64::NAN); 3];
        let charts = [
            LineChart::new("empty").to_svg(),
            LineChart::new("nan").series(Series::new("s", nan)).to_svg(),
            BarChart::new("empty").to_svg(),
            BoxChart::new("nan").category("a", vec![f64::NAN]).to_svg(),
            Heatmap::new("empty").to_svg(),
        ];
        for svg in charts {
            assert_clean(&svg);
            assert!(svg.contains("no data"));
        }
    }

    #[test]
    fn same_input_same_bytes() {
        let boxes = || {
            let v: Vec<f64> = (0..1000).map(|i| (i as f64 * 0.37).sin()).collect();
            BoxChart::new("b")
                .category("a", v.clone())
                .category("b", v)
                .points(true)
                .to_svg()
        };
        assert_eq!(busy_line_chart().to_svg(), busy_line_chart().to_svg());
        assert_eq!(boxes(), boxes());
        assert_ne!(
            busy_line_chart().to_svg(),
            busy_line_chart().y_range(0.0, 2.0).to_svg()
        );
    }

    #[test]
    fn decimation_keeps_each_buckets_min_and_max_in_order() {
        let pts: Vec<P> = (0..10_000)
            .map(|i| (i as f64, (i as f64 * 0.37).sin() * (1.0 + (i % 97) as f64)))
            .collect();
        let out = decimate_min_max(&pts, 100);
        assert!(out.len() <= 200);
        assert!(out.windows(2).all(|w| w[0].0 < w[1].0), "order kept");
        for run in pts.chunks(100) {
            let lo = run.iter().min_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
            let hi = run.iter().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
            assert!(out.contains(lo) && out.contains(hi));
        }
        assert_eq!(decimate_min_max(&pts[..150], 100), pts[..150].to_vec());
    }

    #[test]
    fn whiskers_are_the_5th_and_95th_percentiles() {
        let sorted: Vec<f64> = (0..=100).map(f64::from).collect();
        assert_eq!(quantile(&sorted, 0.05), 5.0);
        assert_eq!(quantile(&sorted, 0.95), 95.0);
        assert_eq!(quantile(&[2.0, 4.0], 0.5), 3.0);
    }

    #[test]
    fn clipping_splits_a_line_where_it_leaves_the_frame() {
        let b = Bounds {
            x: (0.0, 10.0),
            y: (0.0, 1.0),
        };
        let pieces = b.clip_polyline(&[(1.0, 0.5), (3.0, 1.5), (5.0, 0.5), (6.0, 0.5)]);
        assert_eq!(
            pieces,
            [
                vec![(1.0, 0.5), (2.0, 1.0)],
                vec![(4.0, 1.0), (5.0, 0.5), (6.0, 0.5)]
            ]
        );
        assert!(b.clip_polyline(&[(-1.0, 2.0), (11.0, 2.0)]).is_empty());
    }

    #[test]
    fn long_legend_labels_wrap_to_two_lines() {
        assert_eq!(wrap("a bb ccc", 4), ["a bb", "ccc"]);
        assert_eq!(wrap("aaaa bbbb cccc", 4), ["aaaa", "bbbb…"]);
    }
}
