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

// The chart kinds come after the shared helpers and the `setters!` macro they use.
mod bar;
mod boxplot;
mod heatmap;
mod line;
#[cfg(test)]
mod tests;

pub use bar::{BarChart, BarGroup};
pub use boxplot::BoxChart;
pub use heatmap::Heatmap;
pub use line::LineChart;
