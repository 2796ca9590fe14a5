//! Hand-written SVG charts for railfault reports.
//!
//! Owns: turning numbers that are already computed (curves, bars, distributions, matrices) into
//! standalone SVG 1.1 text that opens in browsers and Inkscape — layout, 1-2-5 ticks, legends,
//! the Okabe–Ito palette, XML escaping, and min/max decimation of long time histories.
//!
//! Must not: touch the file system (callers write the returned `String` where they like), depend
//! on the physics or detection modules, or compute statistics beyond what drawing needs (the
//! quantiles of a [`BoxChart`] are the one exception).
//!
//! Every chart keeps these promises:
//! - white background, `font-family="sans-serif"`, sizes in px (default
//!   [`DEFAULT_WIDTH_PX`] × [`DEFAULT_HEIGHT_PX`]), one root `<svg>` with `width`, `height`,
//!   `viewBox`;
//! - all user text goes through [`escape_xml`];
//! - a non-finite data point is skipped (a line breaks there), so `NaN`/`inf` never reach the
//!   output; a chart without any finite data is still a valid SVG that says "no data";
//! - output is deterministic (the box-plot jitter is a fixed low-discrepancy sequence).

use std::fmt::{self, Write as _};

/// `write!` into an [`Svg`]; writing into a `String` cannot fail.
macro_rules! put {
    ($svg:expr, $($arg:tt)*) => {{
        let _ = write!($svg.out, $($arg)*);
    }};
}

/// Default chart width in px.
pub const DEFAULT_WIDTH_PX: u32 = 720;
/// Default chart height in px.
pub const DEFAULT_HEIGHT_PX: u32 = 440;
/// Most points one [`LineChart`] series writes; longer series are min/max decimated.
pub const MAX_POINTS_PER_SERIES: usize = 4000;

/// Above this many drawn points a line is thinner (1.1 px instead of 1.8 px).
const DENSE_SERIES_POINTS: usize = 1000;
/// Smallest chart size accepted by the `size` builders, in px; below it the layout cannot fit.
const MIN_WIDTH_PX: u32 = 160;
const MIN_HEIGHT_PX: u32 = 120;

const TITLE_FONT_PX: f64 = 16.0;
const AXIS_TITLE_FONT_PX: f64 = 13.0;
const TICK_FONT_PX: f64 = 11.0;
const LEGEND_FONT_PX: f64 = 12.0;
const TICK_LEN_PX: f64 = 5.0;
/// Average advance of a sans-serif glyph as a fraction of the font size; used to reserve room
/// for labels, since the real width is only known to the renderer.
const GLYPH_WIDTH_EM: f64 = 0.6;
const FRAME_COLOUR: &str = "#333333";
const GRID_COLOUR: &str = "#e3e3e3";
const MINOR_GRID_COLOUR: &str = "#f1f1f1";
const TEXT_COLOUR: &str = "#222222";
const MUTED_TEXT_COLOUR: &str = "#666666";

// ---------------------------------------------------------------------------------------------
// Colours

/// An sRGB colour, written as `#rrggbb`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Rgb {
    /// Red, 0–255.
    pub r: u8,
    /// Green, 0–255.
    pub g: u8,
    /// Blue, 0–255.
    pub b: u8,
}

impl Rgb {
    /// Black.
    pub const BLACK: Rgb = Rgb::new(0, 0, 0);
    /// Mid grey, for reference lines and "chance" diagonals.
    pub const GREY: Rgb = Rgb::new(0x77, 0x77, 0x77);

    /// A colour from its three 8-bit channels.
    pub const fn new(r: u8, g: u8, b: u8) -> Self {
        Rgb { r, g, b }
    }
}

impl fmt::Display for Rgb {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "#{:02x}{:02x}{:02x}", self.r, self.g, self.b)
    }
}

/// The Okabe–Ito colour-blind-safe palette, in the order series take it: yellow is last because
/// it has little contrast on white.
pub const PALETTE: [Rgb; 8] = [
    Rgb::new(0x00, 0x72, 0xB2), // blue
    Rgb::new(0xD5, 0x5E, 0x00), // vermillion
    Rgb::new(0x00, 0x9E, 0x73), // bluish green
    Rgb::new(0xCC, 0x79, 0xA7), // reddish purple
    Rgb::new(0xE6, 0x9F, 0x00), // orange
    Rgb::new(0x56, 0xB4, 0xE9), // sky blue
    Rgb::new(0x00, 0x00, 0x00), // black
    Rgb::new(0xF0, 0xE4, 0x42), // yellow
];

/// The `index`-th palette colour, wrapping around after eight.
pub fn palette(index: usize) -> Rgb {
    PALETTE[index % PALETTE.len()]
}

// ---------------------------------------------------------------------------------------------
// Text and numbers

/// Escapes `text` for use as XML character data or a double-quoted attribute value.
///
/// `& < > " '` become entities; tabs and line breaks become spaces (labels are single-line);
/// other control characters, which XML 1.0 forbids outright, are dropped.
pub fn escape_xml(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\t' | '\n' | '\r' => out.push(' '),
            c if (c as u32) < 0x20 || c == '\u{FFFE}' || c == '\u{FFFF}' => {}
            c => out.push(c),
        }
    }
    out
}

/// A coordinate or length as written into the SVG: rounded to 0.01 px, which no display
/// resolves. Callers only pass finite values; clamping and the non-finite fallback are a last
/// guard so the output can never contain `NaN` or `inf`.
#[derive(Clone, Copy)]
struct N(f64);

impl fmt::Display for N {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = if self.0.is_finite() {
            self.0.clamp(-1e6, 1e6)
        } else {
            0.0
        };
        let r = (v * 100.0).round() / 100.0;
        if r == 0.0 {
            f.write_str("0")
        } else {
            write!(f, "{r}")
        }
    }
}

fn text_width_px(text: &str, font_px: f64) -> f64 {
    text.chars().count() as f64 * font_px * GLYPH_WIDTH_EM
}

/// Shortens `text` to at most `max_chars` characters, marking the cut with an ellipsis.
fn truncate_chars(text: &str, max_chars: usize) -> String {
    if text.chars().count() <= max_chars {
        text.to_string()
    } else {
        let mut s: String = text.chars().take(max_chars.saturating_sub(1)).collect();
        s.push('…');
        s
    }
}

/// 10^e, exact for |e| ≤ 22 (powers of ten and one division are correctly rounded there).
fn pow10(e: i32) -> f64 {
    if e >= 0 {
        10f64.powi(e)
    } else {
        1.0 / 10f64.powi(-e)
    }
}

/// `v` with at most `sig` significant digits, trailing zeros removed.
fn format_sig(v: f64, sig: usize) -> String {
    if v == 0.0 || !v.is_finite() {
        return "0".to_string();
    }
    let mag = v.abs().log10().floor() as i32;
    if (-4..6).contains(&mag) {
        let decimals = (sig as i32 - 1 - mag).max(0) as usize;
        trim_zeros(&format!("{v:.decimals$}"))
    } else {
        let s = format!("{:.*e}", sig.saturating_sub(1), v);
        trim_mantissa_zeros(&s)
    }
}

fn trim_zeros(s: &str) -> String {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s.to_string()
    }
}

fn trim_mantissa_zeros(s: &str) -> String {
    match s.split_once('e') {
        Some((m, e)) => format!("{}e{}", trim_zeros(m), e),
        None => trim_zeros(s),
    }
}

/// FNV-1a hash, used to give `clipPath`/gradient ids that differ between charts inlined into one
/// HTML page yet stay deterministic.
fn fnv1a(parts: &[&str]) -> u32 {
    let mut h: u32 = 0x811c_9dc5;
    for part in parts {
        for b in part.bytes().chain(std::iter::once(0xff)) {
            h ^= u32::from(b);
            h = h.wrapping_mul(0x0100_0193);
        }
    }
    h
}

// ---------------------------------------------------------------------------------------------
// Ticks

/// Evenly spaced "nice" tick values: the step is 1, 2 or 5 × 10^k and the ticks cover the
/// requested range (first ≤ min, last ≥ max) with 3 to 10 values.
#[derive(Clone, Debug, PartialEq)]
pub struct Ticks {
    /// Tick values, ascending; each is an integer multiple of `step`.
    pub values: Vec<f64>,
    /// Distance between neighbouring ticks.
    pub step: f64,
    /// k in `step` = m × 10^k; decides how many digits labels need.
    step_exponent: i32,
}

impl Ticks {
    /// Labels for [`Ticks::values`], with just enough digits to tell neighbours apart.
    ///
    /// Plain decimals for magnitudes below 10^6 and steps of at least 10^-4, otherwise
    /// scientific notation such as `2.5e-6`.
    pub fn labels(&self) -> Vec<String> {
        let max_abs = self.values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        self.values
            .iter()
            .map(|&v| format_tick(v, self.step_exponent, max_abs))
            .collect()
    }
}

fn format_tick(v: f64, step_exponent: i32, max_abs: f64) -> String {
    if v == 0.0 {
        return "0".to_string();
    }
    if step_exponent >= -4 && max_abs < 1e6 {
        let decimals = (-step_exponent).max(0) as usize;
        format!("{v:.decimals$}")
    } else {
        let mag = v.abs().log10().floor() as i32;
        let precision = (mag - step_exponent).clamp(0, 15) as usize;
        trim_mantissa_zeros(&format!("{v:.precision$e}"))
    }
}

/// Magnitudes are clamped to this so that `max - min` stays finite.
const TICK_MAX_ABS: f64 = 1e300;
/// Below this magnitude a range is treated as zero (10^k steps would underflow).
const TICK_MIN_ABS: f64 = 1e-200;
/// A range narrower than this fraction of its magnitude is treated as a single value: ticks any
/// finer could not be labelled distinctly within f64's ~16 digits.
const TICK_MIN_RELATIVE_SPAN: f64 = 1e-9;

/// Nice 1-2-5 ticks covering `[min, max]` (the arguments may come in either order).
///
/// A zero-width range is widened by ±10 % of its value (±1 around zero) so it still gets an
/// axis. Non-finite bounds give the ticks of `[0, 1]`; magnitudes are clamped to 10^300 and
/// values below 10^-200 are treated as zero.
pub fn nice_ticks(min: f64, max: f64) -> Ticks {
    let (mut lo, mut hi) = if min <= max { (min, max) } else { (max, min) };
    if !lo.is_finite() || !hi.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    lo = lo.clamp(-TICK_MAX_ABS, TICK_MAX_ABS);
    hi = hi.clamp(-TICK_MAX_ABS, TICK_MAX_ABS);
    let mag = lo.abs().max(hi.abs());
    if mag < TICK_MIN_ABS {
        (lo, hi) = (-1.0, 1.0);
    } else if hi - lo <= mag * TICK_MIN_RELATIVE_SPAN {
        let centre = 0.5 * (lo + hi);
        let half = 0.1 * centre.abs();
        (lo, hi) = (centre - half, centre + half);
    }
    let span = hi - lo;
    let e0 = span.log10().floor() as i32;
    // Steps grow by at most ×2.5 between candidates and the first gives more than 10 ticks, so
    // the first candidate with at most 10 ticks has at least 5 (see the ticks test).
    for e in (e0 - 2)..=(e0 + 2) {
        for m in [1.0, 2.0, 5.0] {
            let step = m * pow10(e);
            let mut k0 = (lo / step).floor();
            let mut k1 = (hi / step).ceil();
            // The divisions round; make sure the end ticks really enclose the range.
            if k0 * step > lo {
                k0 -= 1.0;
            }
            if k1 * step < hi {
                k1 += 1.0;
            }
            let n = (k1 - k0) as i64 + 1;
            if n <= 10 {
                let values = (0..n)
                    .map(|i| {
                        let v = (k0 + i as f64) * step;
                        if v == 0.0 {
                            0.0 // no "-0"
                        } else {
                            v
                        }
                    })
                    .collect();
                return Ticks {
                    values,
                    step,
                    step_exponent: e,
                };
            }
        }
    }
    // Not reached for finite, non-degenerate input (the loop always finds a step).
    Ticks {
        values: vec![lo, hi],
        step: span,
        step_exponent: e0,
    }
}

/// Largest value of the form {1, 2, 5} × 10^k that is ≤ `v` (`v` > 0).
fn floor_125(v: f64) -> f64 {
    let e = v.log10().floor() as i32;
    let mut best = 5.0 * pow10(e - 2);
    for k in [e - 1, e, e + 1] {
        for m in [1.0, 2.0, 5.0] {
            let c = m * pow10(k);
            if c <= v * (1.0 + 1e-12) {
                best = c;
            }
        }
    }
    best
}

/// Smallest value of the form {1, 2, 5} × 10^k that is ≥ `v` (`v` > 0).
fn ceil_125(v: f64) -> f64 {
    let e = v.log10().floor() as i32;
    for k in [e - 1, e, e + 1] {
        for m in [1.0, 2.0, 5.0] {
            let c = m * pow10(k);
            if c >= v * (1.0 - 1e-12) {
                return c;
            }
        }
    }
    pow10(e + 2)
}

// ---------------------------------------------------------------------------------------------
// Axes and layout

/// Running min/max of finite values.
#[derive(Clone, Copy, Debug)]
struct Extent {
    min: f64,
    max: f64,
}

impl Default for Extent {
    fn default() -> Self {
        Extent {
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
        }
    }
}

impl Extent {
    fn add(&mut self, v: f64) {
        if v.is_finite() {
            self.min = self.min.min(v);
            self.max = self.max.max(v);
        }
    }

    fn get(&self) -> Option<(f64, f64)> {
        (self.min <= self.max).then_some((self.min, self.max))
    }
}

fn valid_range(range: Option<(f64, f64)>, log: bool) -> Option<(f64, f64)> {
    range.filter(|&(a, b)| a.is_finite() && b.is_finite() && a < b && (!log || a > 0.0))
}

#[derive(Clone, Debug)]
struct Tick {
    value: f64,
    /// `None` for a minor tick: a light grid line, no label.
    label: Option<String>,
}

/// One axis: its data range, ticks, and where the range lands in px.
#[derive(Clone, Debug)]
struct Axis {
    min: f64,
    max: f64,
    log: bool,
    ticks: Vec<Tick>,
    /// Pixel coordinate of `min` and of `max`.
    px0: f64,
    px1: f64,
}

impl Axis {
    /// A linear axis: `fixed` if it is a valid range, else the data extent widened to nice ticks.
    fn linear(data: Extent, fixed: Option<(f64, f64)>) -> Axis {
        let (min, max, ticks) = match valid_range(fixed, false) {
            Some((a, b)) => {
                let t = nice_ticks(a, b);
                let tol = t.step * 1e-9;
                let ticks = t
                    .values
                    .iter()
                    .zip(t.labels())
                    .filter(|(&v, _)| v >= a - tol && v <= b + tol)
                    .map(|(&value, label)| Tick {
                        value,
                        label: Some(label),
                    })
                    .collect();
                (a, b, ticks)
            }
            None => {
                let (a, b) = data.get().unwrap_or((0.0, 1.0));
                let t = nice_ticks(a, b);
                let ticks = t
                    .values
                    .iter()
                    .zip(t.labels())
                    .map(|(&value, label)| Tick {
                        value,
                        label: Some(label),
                    })
                    .collect();
                (t.values[0], t.values[t.values.len() - 1], ticks)
            }
        };
        Axis {
            min,
            max,
            log: false,
            ticks,
            px0: 0.0,
            px1: 1.0,
        }
    }

    /// A log10 axis over positive values: `fixed` if valid, else the data extent widened to
    /// 1-2-5 values. Decades are labelled; with less than two decades in view 2× and 5× are too.
    fn log(data: Extent, fixed: Option<(f64, f64)>) -> Axis {
        let (lo, hi) = match valid_range(fixed, true) {
            Some(r) => r,
            None => {
                let (a, b) = data.get().filter(|&(a, _)| a > 0.0).unwrap_or((1.0, 10.0));
                let (mut lo, mut hi) = (floor_125(a), ceil_125(b));
                if lo >= hi {
                    lo = floor_125(lo * 0.999);
                    hi = ceil_125(hi * 1.001);
                }
                (lo, hi)
            }
        };
        let inside = |v: f64| v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9);
        let d_first = lo.log10().floor() as i32;
        let d_last = hi.log10().ceil() as i32;
        let decades: Vec<i32> = (d_first..=d_last).filter(|&d| inside(pow10(d))).collect();
        let stride = decades.len().div_ceil(8).max(1) as i32;
        let label_125 = decades.len() < 2;
        let show_minor = decades.len() <= 6;
        // One notation per axis: decimals only while every label stays short.
        let scientific = lo < 1e-3 * (1.0 - 1e-9) || hi > 1e5 * (1.0 + 1e-9);
        let mut ticks = Vec::new();
        for d in d_first..=d_last {
            for m in 1..=9u8 {
                let value = f64::from(m) * pow10(d);
                if !inside(value) {
                    continue;
                }
                let major =
                    (m == 1 && (d - d_first) % stride == 0) || (label_125 && (m == 2 || m == 5));
                if major {
                    ticks.push(Tick {
                        value,
                        label: Some(format_log_label(m, d, scientific)),
                    });
                } else if m == 1 || show_minor {
                    ticks.push(Tick { value, label: None });
                }
            }
        }
        if ticks.iter().filter(|t| t.label.is_some()).count() < 2 {
            // A fixed range narrower than 2× may hold no 1-2-5 value: label its ends instead.
            ticks.retain(|t| t.label.is_none());
            for v in [lo, hi] {
                ticks.push(Tick {
                    value: v,
                    label: Some(format_sig(v, 3)),
                });
            }
        }
        Axis {
            min: lo,
            max: hi,
            log: true,
            ticks,
            px0: 0.0,
            px1: 1.0,
        }
    }

    fn placed(mut self, px0: f64, px1: f64) -> Axis {
        self.px0 = px0;
        self.px1 = px1;
        self
    }

    /// Data value → px. `min` maps to `px0` and `max` to `px1` exactly.
    fn to_px(&self, v: f64) -> f64 {
        let (a, b, t) = if self.log {
            (self.min.log10(), self.max.log10(), v.log10())
        } else {
            (self.min, self.max, v)
        };
        if t == b {
            return self.px1;
        }
        self.px0 + (t - a) / (b - a) * (self.px1 - self.px0)
    }

    /// Like [`Axis::to_px`] for a value first clamped into the axis range, so a band edge at
    /// ±∞ or at ≤ 0 on a log axis lands on the frame edge.
    fn clamped_px(&self, v: f64) -> f64 {
        let v = if self.log && v <= 0.0 {
            self.min
        } else {
            v.clamp(self.min, self.max)
        };
        self.to_px(v)
    }

    /// Whether a value can be placed on this axis at all.
    fn accepts(&self, v: f64) -> bool {
        v.is_finite() && (!self.log || v > 0.0)
    }

    fn max_label_width(&self, font_px: f64) -> f64 {
        self.ticks
            .iter()
            .filter_map(|t| t.label.as_deref())
            .map(|l| text_width_px(l, font_px))
            .fold(0.0, f64::max)
    }
}

fn format_log_label(m: u8, d: i32, scientific: bool) -> String {
    if !scientific {
        let decimals = (-d).max(0) as usize;
        format!("{:.*}", decimals, f64::from(m) * pow10(d))
    } else {
        format!("{m}e{d}")
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Rect {
    x: f64,
    y: f64,
    w: f64,
    h: f64,
}

impl Rect {
    fn right(&self) -> f64 {
        self.x + self.w
    }
    fn bottom(&self) -> f64 {
        self.y + self.h
    }
}

/// What surrounds the plotting frame; [`plot_rect`] turns it into the frame and the axis-title
/// positions are derived from the same numbers.
struct FrameSpec<'a> {
    width: f64,
    height: f64,
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    /// Widest y tick label, px.
    y_tick_w: f64,
    /// Height taken below the frame by x ticks and their labels, px.
    x_tick_h: f64,
    /// Extra room right of the frame (outside legend, colour bar), px.
    right_extra: f64,
    /// Extra room at the bottom (a caption), px.
    bottom_extra: f64,
    /// Extra room left of the frame (rotated category labels hanging left), px.
    left_extra: f64,
}

const OUTER_PAD_PX: f64 = 12.0;
const AXIS_TITLE_BAND_PX: f64 = 22.0;
const X_TICK_H_PX: f64 = TICK_LEN_PX + 4.0 + TICK_FONT_PX;

fn plot_rect(s: &FrameSpec) -> Rect {
    let top = if s.title.is_empty() { 16.0 } else { 46.0 };
    let y_title = if s.y_label.is_empty() {
        0.0
    } else {
        AXIS_TITLE_BAND_PX
    };
    let x_title = if s.x_label.is_empty() {
        0.0
    } else {
        AXIS_TITLE_BAND_PX
    };
    let left = OUTER_PAD_PX + y_title + s.y_tick_w + TICK_LEN_PX + 5.0 + s.left_extra;
    let bottom = OUTER_PAD_PX + s.x_tick_h + x_title + s.bottom_extra;
    let right = 20.0 + s.right_extra;
    Rect {
        x: left,
        y: top,
        w: (s.width - left - right).max(40.0),
        h: (s.height - top - bottom).max(40.0),
    }
}

// ---------------------------------------------------------------------------------------------
// Legend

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

#[derive(Clone, Debug)]
enum Symbol {
    Line {
        colour: Rgb,
        dashed: bool,
        line: bool,
        marker: bool,
    },
    Swatch {
        colour: Rgb,
        opacity: f64,
    },
    RangeBar {
        colour: Rgb,
    },
}

#[derive(Clone, Debug)]
struct LegendEntry {
    label: String,
    symbol: Symbol,
}

const LEGEND_ROW_PX: f64 = 18.0;
const LEGEND_PAD_PX: f64 = 8.0;
const LEGEND_SYMBOL_PX: f64 = 26.0;
/// Legend labels wrap at word boundaries to lines of about this many characters, at most
/// [`LEGEND_MAX_LINES`] lines (the last one cut with an ellipsis).
const LEGEND_LINE_CHARS: usize = 26;
const LEGEND_MAX_LINES: usize = 2;
/// Distance between wrapped lines of one legend label, px.
const LEGEND_LINE_PX: f64 = 14.0;
const LEGEND_GAP_PX: f64 = 14.0;

/// Greedy word wrap of `text` into lines of about `width` characters, at most `max_lines`; a
/// single overlong word is cut, and text beyond the last line is marked with an ellipsis.
fn wrap_words(text: &str, width: usize, max_lines: usize) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    let mut current = String::new();
    for word in text.split_whitespace() {
        let needed =
            current.chars().count() + usize::from(!current.is_empty()) + word.chars().count();
        if !current.is_empty() && needed > width {
            lines.push(std::mem::take(&mut current));
        }
        if !current.is_empty() {
            current.push(' ');
        }
        current.push_str(word);
    }
    if !current.is_empty() || lines.is_empty() {
        lines.push(current);
    }
    if lines.len() > max_lines {
        let rest = lines.split_off(max_lines - 1).join(" ");
        lines.push(format!(
            "{}…",
            truncate_chars(&rest, width).trim_end_matches('…')
        ));
    }
    lines
        .into_iter()
        .map(|l| truncate_chars(&l, width + width / 2))
        .collect()
}

fn legend_lines(entry: &LegendEntry) -> Vec<String> {
    wrap_words(&entry.label, LEGEND_LINE_CHARS, LEGEND_MAX_LINES)
}

/// Height of one legend entry, px.
fn legend_entry_h(lines: usize) -> f64 {
    LEGEND_ROW_PX + LEGEND_LINE_PX * lines.saturating_sub(1) as f64
}

fn legend_size(entries: &[LegendEntry]) -> (f64, f64) {
    if entries.is_empty() {
        return (0.0, 0.0);
    }
    let (mut text_w, mut h) = (0.0f64, 0.0);
    for e in entries {
        let lines = legend_lines(e);
        for l in &lines {
            text_w = text_w.max(text_width_px(l, LEGEND_FONT_PX));
        }
        h += legend_entry_h(lines.len());
    }
    (
        2.0 * LEGEND_PAD_PX + LEGEND_SYMBOL_PX + 6.0 + text_w,
        2.0 * LEGEND_PAD_PX + h - 4.0,
    )
}

/// Room the legend takes right of the frame, px.
fn legend_right_extra(pos: LegendPosition, entries: &[LegendEntry]) -> f64 {
    if pos == LegendPosition::Right && !entries.is_empty() {
        legend_size(entries).0 + LEGEND_GAP_PX
    } else {
        0.0
    }
}

fn draw_legend(svg: &mut Svg, pos: LegendPosition, rect: Rect, entries: &[LegendEntry]) {
    if entries.is_empty() || pos == LegendPosition::Hidden {
        return;
    }
    let (w, h) = legend_size(entries);
    let inset = 8.0;
    let (x, y) = match pos {
        LegendPosition::Right | LegendPosition::Hidden => (rect.right() + LEGEND_GAP_PX, rect.y),
        LegendPosition::TopLeft => (rect.x + inset, rect.y + inset),
        LegendPosition::TopRight => (rect.right() - inset - w, rect.y + inset),
        LegendPosition::BottomLeft => (rect.x + inset, rect.bottom() - inset - h),
        LegendPosition::BottomRight => (rect.right() - inset - w, rect.bottom() - inset - h),
    };
    put!(svg, "<g class=\"legend\">\n");
    put!(
        svg,
        "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"#ffffff\" fill-opacity=\"0.9\" stroke=\"#cccccc\"/>\n",
        N(x),
        N(y),
        N(w),
        N(h)
    );
    let mut row_top = y + LEGEND_PAD_PX;
    for e in entries {
        let lines = legend_lines(e);
        let cy = row_top + 5.0;
        row_top += legend_entry_h(lines.len());
        let sx = x + LEGEND_PAD_PX;
        match e.symbol {
            Symbol::Line {
                colour,
                dashed,
                line,
                marker,
            } => {
                if line {
                    put!(
                        svg,
                        "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{}\" stroke-width=\"2\"{}/>\n",
                        N(sx),
                        N(cy),
                        N(sx + LEGEND_SYMBOL_PX),
                        N(cy),
                        colour,
                        dash_attr(dashed)
                    );
                }
                if marker {
                    put!(
                        svg,
                        "<circle cx=\"{}\" cy=\"{}\" r=\"3\" fill=\"{}\"/>\n",
                        N(sx + LEGEND_SYMBOL_PX / 2.0),
                        N(cy),
                        colour
                    );
                }
            }
            Symbol::Swatch { colour, opacity } => {
                put!(
                    svg,
                    "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"10\" fill=\"{}\" fill-opacity=\"{}\" stroke=\"{}\" stroke-opacity=\"{}\"/>\n",
                    N(sx),
                    N(cy - 5.0),
                    N(LEGEND_SYMBOL_PX),
                    colour,
                    N(opacity),
                    colour,
                    N((opacity * 2.0).min(1.0))
                );
            }
            Symbol::RangeBar { colour } => {
                let mx = sx + LEGEND_SYMBOL_PX / 2.0;
                put!(
                    svg,
                    "<path d=\"M{},{}V{}M{},{}H{}M{},{}H{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"1.5\"/>\n",
                    N(mx),
                    N(cy - 6.0),
                    N(cy + 6.0),
                    N(mx - 4.0),
                    N(cy - 6.0),
                    N(mx + 4.0),
                    N(mx - 4.0),
                    N(cy + 6.0),
                    N(mx + 4.0),
                    colour
                );
            }
        }
        for (k, line) in lines.iter().enumerate() {
            svg.text(
                sx + LEGEND_SYMBOL_PX + 6.0,
                cy + 0.35 * LEGEND_FONT_PX + LEGEND_LINE_PX * k as f64,
                LEGEND_FONT_PX,
                Anchor::Start,
                "",
                line,
            );
        }
    }
    put!(svg, "</g>\n");
}

fn dash_attr(dashed: bool) -> &'static str {
    if dashed {
        " stroke-dasharray=\"6 4\""
    } else {
        ""
    }
}

// ---------------------------------------------------------------------------------------------
// SVG writer

#[derive(Clone, Copy)]
enum Anchor {
    Start,
    Middle,
    End,
}

impl Anchor {
    fn as_str(self) -> &'static str {
        match self {
            Anchor::Start => "start",
            Anchor::Middle => "middle",
            Anchor::End => "end",
        }
    }
}

struct Svg {
    out: String,
}

impl Svg {
    fn new(width_px: u32, height_px: u32, title: &str) -> Svg {
        let mut svg = Svg {
            out: String::with_capacity(16 * 1024),
        };
        put!(svg, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
        put!(
            svg,
            "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"sans-serif\" font-size=\"12\" fill=\"{TEXT_COLOUR}\">\n",
            w = width_px,
            h = height_px
        );
        if !title.is_empty() {
            put!(svg, "<title>{}</title>\n", escape_xml(title));
        }
        put!(
            svg,
            "<rect x=\"0\" y=\"0\" width=\"{width_px}\" height=\"{height_px}\" fill=\"#ffffff\"/>\n"
        );
        svg
    }

    /// One line of text. `attrs` is markup built in this module (starting with a space), never
    /// user text; `content` is escaped here.
    fn text(&mut self, x: f64, y: f64, font_px: f64, anchor: Anchor, attrs: &str, content: &str) {
        put!(
            self,
            "<text x=\"{}\" y=\"{}\" font-size=\"{}\" text-anchor=\"{}\"{}>{}</text>\n",
            N(x),
            N(y),
            N(font_px),
            anchor.as_str(),
            attrs,
            escape_xml(content)
        );
    }

    fn finish(mut self) -> String {
        put!(self, "</svg>\n");
        self.out
    }
}

fn draw_title(svg: &mut Svg, width: f64, title: &str) {
    if !title.is_empty() {
        svg.text(
            width / 2.0,
            28.0,
            TITLE_FONT_PX,
            Anchor::Middle,
            " font-weight=\"bold\"",
            title,
        );
    }
}

fn draw_axis_titles(svg: &mut Svg, spec: &FrameSpec, rect: Rect) {
    if !spec.x_label.is_empty() {
        svg.text(
            rect.x + rect.w / 2.0,
            rect.bottom() + spec.x_tick_h + 17.0,
            AXIS_TITLE_FONT_PX,
            Anchor::Middle,
            "",
            spec.x_label,
        );
    }
    if !spec.y_label.is_empty() {
        let x = OUTER_PAD_PX + AXIS_TITLE_FONT_PX;
        let y = rect.y + rect.h / 2.0;
        svg.text(
            x,
            y,
            AXIS_TITLE_FONT_PX,
            Anchor::Middle,
            &format!(" transform=\"rotate(-90 {} {})\"", N(x), N(y)),
            spec.y_label,
        );
    }
}

fn draw_frame(svg: &mut Svg, rect: Rect) {
    put!(
        svg,
        "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"{FRAME_COLOUR}\" stroke-width=\"1\"/>\n",
        N(rect.x),
        N(rect.y),
        N(rect.w),
        N(rect.h)
    );
}

/// Grid lines at the ticks of `x` (vertical) and `y` (horizontal), minor ticks lighter.
fn draw_grid(svg: &mut Svg, rect: Rect, x: Option<&Axis>, y: Option<&Axis>) {
    put!(svg, "<g class=\"grid\" stroke-width=\"1\" fill=\"none\">\n");
    if let Some(x) = x {
        for t in &x.ticks {
            let px = x.to_px(t.value);
            let colour = if t.label.is_some() {
                GRID_COLOUR
            } else {
                MINOR_GRID_COLOUR
            };
            put!(
                svg,
                "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{colour}\"/>\n",
                N(px),
                N(rect.y),
                N(px),
                N(rect.bottom())
            );
        }
    }
    if let Some(y) = y {
        for t in &y.ticks {
            let py = y.to_px(t.value);
            let colour = if t.label.is_some() {
                GRID_COLOUR
            } else {
                MINOR_GRID_COLOUR
            };
            put!(
                svg,
                "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{colour}\"/>\n",
                N(rect.x),
                N(py),
                N(rect.right()),
                N(py)
            );
        }
    }
    put!(svg, "</g>\n");
}

fn draw_y_ticks(svg: &mut Svg, rect: Rect, y: &Axis) {
    for t in &y.ticks {
        let Some(label) = &t.label else { continue };
        let py = y.to_px(t.value);
        put!(
            svg,
            "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{FRAME_COLOUR}\"/>\n",
            N(rect.x - TICK_LEN_PX),
            N(py),
            N(rect.x),
            N(py)
        );
        svg.text(
            rect.x - TICK_LEN_PX - 3.0,
            py + 0.35 * TICK_FONT_PX,
            TICK_FONT_PX,
            Anchor::End,
            "",
            label,
        );
    }
}

fn draw_x_ticks(svg: &mut Svg, rect: Rect, x: &Axis) {
    let labelled: Vec<(f64, &str)> = x
        .ticks
        .iter()
        .filter_map(|t| t.label.as_deref().map(|l| (x.to_px(t.value), l)))
        .collect();
    // Thin the labels when the widest would collide with its neighbour.
    let min_gap = labelled
        .windows(2)
        .map(|w| (w[1].0 - w[0].0).abs())
        .fold(f64::INFINITY, f64::min);
    let widest = x.max_label_width(TICK_FONT_PX) + 6.0;
    let stride = if min_gap.is_finite() && min_gap > 0.0 {
        (widest / min_gap).ceil().max(1.0) as usize
    } else {
        1
    };
    for (i, &(px, label)) in labelled.iter().enumerate() {
        put!(
            svg,
            "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{FRAME_COLOUR}\"/>\n",
            N(px),
            N(rect.bottom()),
            N(px),
            N(rect.bottom() + TICK_LEN_PX)
        );
        if i % stride == 0 {
            svg.text(
                px,
                rect.bottom() + TICK_LEN_PX + 3.0 + TICK_FONT_PX,
                TICK_FONT_PX,
                Anchor::Middle,
                "",
                label,
            );
        }
    }
}

/// Category labels centred under each slot; rotated when the widest does not fit its slot.
struct CategoryLabels {
    rotate: bool,
    /// Height the labels take below the frame, px.
    height: f64,
    /// How far a label reaches left of its slot centre, px.
    overhang_left: f64,
}

const CATEGORY_ROTATION_DEG: f64 = 35.0;
const CATEGORY_MAX_CHARS: usize = 28;

fn category_labels_layout(labels: &[String], slot_w_px: f64) -> CategoryLabels {
    let widest = labels
        .iter()
        .map(|l| text_width_px(&truncate_chars(l, CATEGORY_MAX_CHARS), TICK_FONT_PX))
        .fold(0.0, f64::max);
    if widest + 4.0 <= slot_w_px {
        CategoryLabels {
            rotate: false,
            height: X_TICK_H_PX,
            overhang_left: widest / 2.0,
        }
    } else {
        let a = CATEGORY_ROTATION_DEG.to_radians();
        CategoryLabels {
            rotate: true,
            height: TICK_LEN_PX + 6.0 + widest * a.sin() + TICK_FONT_PX * a.cos(),
            overhang_left: widest * a.cos(),
        }
    }
}

/// Lays out the frame around `n` category slots: the label height (and, for rotated labels,
/// the room they need on the left) depends on the slot width, which depends on the frame, so
/// this lays out twice.
fn fit_category_labels(
    spec: &mut FrameSpec,
    labels: &[String],
    n: usize,
) -> (Rect, CategoryLabels) {
    let first = plot_rect(spec);
    let slot_w = first.w / n.max(1) as f64;
    let layout = category_labels_layout(labels, slot_w);
    spec.x_tick_h = layout.height;
    let room = first.x + slot_w / 2.0 - OUTER_PAD_PX;
    spec.left_extra = (layout.overhang_left - room).max(0.0);
    (plot_rect(spec), layout)
}

fn draw_category_labels(
    svg: &mut Svg,
    rect: Rect,
    labels: &[String],
    centres_px: &[f64],
    layout: &CategoryLabels,
) {
    for (label, &cx) in labels.iter().zip(centres_px) {
        put!(
            svg,
            "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{FRAME_COLOUR}\"/>\n",
            N(cx),
            N(rect.bottom()),
            N(cx),
            N(rect.bottom() + TICK_LEN_PX)
        );
        let label = truncate_chars(label, CATEGORY_MAX_CHARS);
        if layout.rotate {
            let (x, y) = (cx + 3.0, rect.bottom() + TICK_LEN_PX + 10.0);
            svg.text(
                x,
                y,
                TICK_FONT_PX,
                Anchor::End,
                &format!(
                    " transform=\"rotate(-{} {} {})\"",
                    N(CATEGORY_ROTATION_DEG),
                    N(x),
                    N(y)
                ),
                &label,
            );
        } else {
            svg.text(
                cx,
                rect.bottom() + TICK_LEN_PX + 3.0 + TICK_FONT_PX,
                TICK_FONT_PX,
                Anchor::Middle,
                "",
                &label,
            );
        }
    }
}

fn open_clip(svg: &mut Svg, id: &str, rect: Rect) {
    put!(
        svg,
        "<defs><clipPath id=\"{id}\"><rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"/></clipPath></defs>\n<g clip-path=\"url(#{id})\">\n",
        N(rect.x),
        N(rect.y),
        N(rect.w),
        N(rect.h)
    );
}

/// A chart with nothing to plot: title, frame, axis titles and a centred "no data".
fn no_data_svg(width_px: u32, height_px: u32, title: &str, x_label: &str, y_label: &str) -> String {
    let spec = FrameSpec {
        width: f64::from(width_px),
        height: f64::from(height_px),
        title,
        x_label,
        y_label,
        y_tick_w: 0.0,
        x_tick_h: X_TICK_H_PX,
        right_extra: 0.0,
        bottom_extra: 0.0,
        left_extra: 0.0,
    };
    let rect = plot_rect(&spec);
    let mut svg = Svg::new(width_px, height_px, title);
    draw_frame(&mut svg, rect);
    svg.text(
        rect.x + rect.w / 2.0,
        rect.y + rect.h / 2.0 + 0.35 * AXIS_TITLE_FONT_PX,
        AXIS_TITLE_FONT_PX,
        Anchor::Middle,
        &format!(" fill=\"{MUTED_TEXT_COLOUR}\""),
        "no data",
    );
    draw_axis_titles(&mut svg, &spec, rect);
    draw_title(&mut svg, spec.width, title);
    svg.finish()
}

fn clamp_size(width_px: u32, height_px: u32) -> (u32, u32) {
    (width_px.max(MIN_WIDTH_PX), height_px.max(MIN_HEIGHT_PX))
}

// ---------------------------------------------------------------------------------------------
// Decimation

/// Appends the first, lowest, highest and last point of `run`, in their original order.
fn push_min_max(out: &mut Vec<(f64, f64)>, run: &[(f64, f64)]) {
    if run.len() <= 4 {
        out.extend_from_slice(run);
        return;
    }
    let (mut lo, mut hi) = (0, 0);
    for (i, p) in run.iter().enumerate() {
        if p.1 < run[lo].1 {
            lo = i;
        }
        if p.1 > run[hi].1 {
            hi = i;
        }
    }
    let mut idx = [0, lo, hi, run.len() - 1];
    idx.sort_unstable();
    let mut prev = usize::MAX;
    for i in idx {
        if i != prev {
            out.push(run[i]);
            prev = i;
        }
    }
}

/// Min/max per run of consecutive points that share a column key.
fn decimate_runs(points: &[(f64, f64)], column: impl Fn(f64) -> i64) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut start = 0;
    while start < points.len() {
        let key = column(points[start].0);
        let mut end = start + 1;
        while end < points.len() && column(points[end].0) == key {
            end += 1;
        }
        push_min_max(&mut out, &points[start..end]);
        start = end;
    }
    out
}

/// Min/max per equal index chunk, at most `max_points` (≥ 4) points: the fallback when x is
/// not sorted and column runs stay short.
fn decimate_chunks(points: &[(f64, f64)], max_points: usize) -> Vec<(f64, f64)> {
    let chunks = (max_points / 4).max(1);
    let size = points.len().div_ceil(chunks).max(1);
    let mut out = Vec::with_capacity(max_points);
    for chunk in points.chunks(size) {
        push_min_max(&mut out, chunk);
    }
    out
}

/// Reduces a long series to at most `max_points` points (at least 4) for drawing, keeping the
/// lowest and highest y of every one of `columns` equal-width x columns (pixel columns, when
/// `columns` is the plot width in px), so peaks survive. Non-finite points are dropped; a series
/// that already fits is returned unchanged apart from that. Order is preserved.
pub fn decimate_min_max(
    points: &[(f64, f64)],
    columns: usize,
    max_points: usize,
) -> Vec<(f64, f64)> {
    let finite: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    let max_points = max_points.max(4);
    if finite.len() <= max_points {
        return finite;
    }
    let mut x = Extent::default();
    for p in &finite {
        x.add(p.0);
    }
    let (x0, x1) = x.get().unwrap_or((0.0, 0.0));
    let span = x1 - x0;
    let cols = columns.max(1);
    let column = |v: f64| {
        if span > 0.0 && span.is_finite() {
            (((v - x0) / span * cols as f64).floor() as i64).min(cols as i64 - 1)
        } else {
            0
        }
    };
    let out = decimate_runs(&finite, column);
    if out.len() <= max_points {
        out
    } else {
        decimate_chunks(&out, max_points)
    }
}

/// Decimates pixel-space segments of one series to at most `max_points` points in total.
fn decimate_segments(
    mut segments: Vec<Vec<(f64, f64)>>,
    max_points: usize,
) -> Vec<Vec<(f64, f64)>> {
    let total: usize = segments.iter().map(Vec::len).sum();
    if total <= max_points {
        return segments;
    }
    // So many gaps that per-segment budgets would not fit: draw it as one line.
    if segments.len() > max_points / 8 {
        segments = vec![segments.concat()];
    }
    // Pixel columns: x is already in px.
    let segments: Vec<Vec<(f64, f64)>> = segments
        .iter()
        .map(|s| decimate_runs(s, |x| x.floor() as i64))
        .collect();
    let total: usize = segments.iter().map(Vec::len).sum();
    if total <= max_points {
        return segments;
    }
    let spare = max_points - 4 * segments.len();
    segments
        .iter()
        .map(|s| decimate_chunks(s, spare * s.len() / total + 4))
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Line chart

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
    /// Stair steps: each y holds until the next point's x (e.g. empirical CDFs).
    StepPost,
}

/// One named curve of a [`LineChart`].
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend text; an empty name leaves the series out of the legend.
    pub name: String,
    /// Data points (x, y) in drawing order; non-finite ones break the line.
    pub points: Vec<(f64, f64)>,
    /// How the points are drawn.
    pub style: SeriesStyle,
    /// Dashed line.
    pub dashed: bool,
    /// Colour; `None` takes the next [`PALETTE`] colour.
    pub colour: Option<Rgb>,
}

impl Series {
    /// A solid line series in the next palette colour.
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series {
            name: name.into(),
            points,
            style: SeriesStyle::Line,
            dashed: false,
            colour: None,
        }
    }

    /// Sets the drawing style.
    pub fn style(mut self, style: SeriesStyle) -> Self {
        self.style = style;
        self
    }

    /// Draws the line dashed.
    pub fn dashed(mut self, dashed: bool) -> Self {
        self.dashed = dashed;
        self
    }

    /// Fixes the colour instead of taking one from the palette.
    pub fn colour(mut self, colour: Rgb) -> Self {
        self.colour = Some(colour);
        self
    }
}

/// A horizontal band across the plot, e.g. the normal operating area; shown in the legend.
#[derive(Clone, Debug, PartialEq)]
pub struct Band {
    /// Lower edge, y units; ±∞ runs to the frame edge, NaN drops the band.
    pub y_min: f64,
    /// Upper edge, y units; as `y_min`.
    pub y_max: f64,
    /// Legend text; empty leaves it out of the legend.
    pub label: String,
    /// Fill colour.
    pub colour: Rgb,
    /// Fill opacity, 0–1.
    pub opacity: f64,
}

impl Band {
    /// A band from `y_min` to `y_max` in translucent bluish green.
    pub fn new(y_min: f64, y_max: f64, label: impl Into<String>) -> Self {
        Band {
            y_min,
            y_max,
            label: label.into(),
            colour: PALETTE[2],
            opacity: 0.15,
        }
    }

    /// Sets the fill colour.
    pub fn colour(mut self, colour: Rgb) -> Self {
        self.colour = colour;
        self
    }

    /// Sets the fill opacity (clamped to 0–1).
    pub fn opacity(mut self, opacity: f64) -> Self {
        self.opacity = if opacity.is_finite() {
            opacity.clamp(0.0, 1.0)
        } else {
            0.15
        };
        self
    }
}

/// A labelled horizontal or vertical reference line (a threshold, an event time).
#[derive(Clone, Debug, PartialEq)]
pub struct RefLine {
    /// Position in data units (y for horizontal lines, x for vertical ones).
    pub value: f64,
    /// Text written next to the line; may be empty.
    pub label: String,
    /// Line colour.
    pub colour: Rgb,
    /// Dashed line.
    pub dashed: bool,
}

impl RefLine {
    /// A dashed grey reference line.
    pub fn new(value: f64, label: impl Into<String>) -> Self {
        RefLine {
            value,
            label: label.into(),
            colour: Rgb::new(0x55, 0x55, 0x55),
            dashed: true,
        }
    }

    /// Sets the colour.
    pub fn colour(mut self, colour: Rgb) -> Self {
        self.colour = colour;
        self
    }

    /// Solid or dashed.
    pub fn dashed(mut self, dashed: bool) -> Self {
        self.dashed = dashed;
        self
    }
}

/// An x–y chart of any number of series, with bands and reference lines.
///
/// ```
/// use railfault::report::svg::{LineChart, RefLine, Rgb, Series, SeriesStyle};
/// let svg = LineChart::new("ROC, B1")
///     .x_label("false-alarm rate")
///     .y_label("detection rate")
///     .x_range(0.0, 1.0)
///     .y_range(0.0, 1.0)
///     .series(Series::new("chance", vec![(0.0, 0.0), (1.0, 1.0)]).dashed(true).colour(Rgb::GREY))
///     .series(Series::new("RMS", vec![(0.0, 0.0), (0.1, 0.7), (1.0, 1.0)]).style(SeriesStyle::StepPost))
///     .to_svg();
/// assert!(svg.starts_with("<?xml"));
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct LineChart {
    title: String,
    x_label: String,
    y_label: String,
    x_range: Option<(f64, f64)>,
    y_range: Option<(f64, f64)>,
    log_x: bool,
    log_y: bool,
    series: Vec<Series>,
    bands: Vec<Band>,
    hlines: Vec<RefLine>,
    vlines: Vec<RefLine>,
    width_px: u32,
    height_px: u32,
    legend: LegendPosition,
}

/// A laid-out line chart: frame and axes in px, before anything is written.
struct LinePlan {
    rect: Rect,
    x: Axis,
    y: Axis,
    y_tick_w: f64,
    legend: Vec<LegendEntry>,
}

impl LineChart {
    /// An empty chart with a title, default size and the legend on the right.
    pub fn new(title: impl Into<String>) -> Self {
        LineChart {
            title: title.into(),
            x_label: String::new(),
            y_label: String::new(),
            x_range: None,
            y_range: None,
            log_x: false,
            log_y: false,
            series: Vec::new(),
            bands: Vec::new(),
            hlines: Vec::new(),
            vlines: Vec::new(),
            width_px: DEFAULT_WIDTH_PX,
            height_px: DEFAULT_HEIGHT_PX,
            legend: LegendPosition::Right,
        }
    }

    /// X axis title (include the unit, e.g. `time [s]`).
    pub fn x_label(mut self, label: impl Into<String>) -> Self {
        self.x_label = label.into();
        self
    }

    /// Y axis title (include the unit).
    pub fn y_label(mut self, label: impl Into<String>) -> Self {
        self.y_label = label.into();
        self
    }

    /// Fixes the x range; otherwise it is the data extent widened to nice ticks. An invalid
    /// range (non-finite, empty, or ≤ 0 on a log axis) is ignored.
    pub fn x_range(mut self, min: f64, max: f64) -> Self {
        self.x_range = Some((min, max));
        self
    }

    /// Fixes the y range; see [`LineChart::x_range`].
    pub fn y_range(mut self, min: f64, max: f64) -> Self {
        self.y_range = Some((min, max));
        self
    }

    /// Logarithmic x axis (spectra); points with x ≤ 0 are skipped.
    pub fn log_x(mut self, log_x: bool) -> Self {
        self.log_x = log_x;
        self
    }

    /// Logarithmic y axis (power spectral densities); points with y ≤ 0 are skipped.
    pub fn log_y(mut self, log_y: bool) -> Self {
        self.log_y = log_y;
        self
    }

    /// Chart size in px (at least 160 × 120).
    pub fn size(mut self, width_px: u32, height_px: u32) -> Self {
        (self.width_px, self.height_px) = clamp_size(width_px, height_px);
        self
    }

    /// Legend placement.
    pub fn legend(mut self, position: LegendPosition) -> Self {
        self.legend = position;
        self
    }

    /// Adds a series; series take palette colours in the order they are added.
    pub fn series(mut self, series: Series) -> Self {
        self.series.push(series);
        self
    }

    /// Adds a horizontal band, drawn behind the data.
    pub fn band(mut self, band: Band) -> Self {
        self.bands.push(band);
        self
    }

    /// Adds a horizontal reference line at y = `line.value`.
    pub fn hline(mut self, line: RefLine) -> Self {
        self.hlines.push(line);
        self
    }

    /// Adds a vertical reference line at x = `line.value`.
    pub fn vline(mut self, line: RefLine) -> Self {
        self.vlines.push(line);
        self
    }

    fn usable(&self, (x, y): (f64, f64)) -> bool {
        x.is_finite() && y.is_finite() && (!self.log_x || x > 0.0) && (!self.log_y || y > 0.0)
    }

    /// Colour of each series: fixed ones keep theirs, the rest take the palette in order.
    fn series_colours(&self) -> Vec<Rgb> {
        let mut next = 0;
        self.series
            .iter()
            .map(|s| {
                s.colour.unwrap_or_else(|| {
                    next += 1;
                    palette(next - 1)
                })
            })
            .collect()
    }

    fn legend_entries(&self) -> Vec<LegendEntry> {
        if self.legend == LegendPosition::Hidden {
            return Vec::new();
        }
        let mut entries: Vec<LegendEntry> = self
            .series
            .iter()
            .zip(self.series_colours())
            .filter(|(s, _)| !s.name.is_empty())
            .map(|(s, colour)| LegendEntry {
                label: s.name.clone(),
                symbol: Symbol::Line {
                    colour,
                    dashed: s.dashed,
                    line: s.style != SeriesStyle::Markers,
                    marker: matches!(s.style, SeriesStyle::Markers | SeriesStyle::LineMarkers),
                },
            })
            .collect();
        entries.extend(
            self.bands
                .iter()
                .filter(|b| !b.label.is_empty())
                .map(|b| LegendEntry {
                    label: b.label.clone(),
                    symbol: Symbol::Swatch {
                        colour: b.colour,
                        opacity: b.opacity,
                    },
                }),
        );
        entries
    }

    fn plan(&self) -> Option<LinePlan> {
        let mut xe = Extent::default();
        let mut ye = Extent::default();
        for p in self.series.iter().flat_map(|s| s.points.iter().copied()) {
            if self.usable(p) {
                xe.add(p.0);
                ye.add(p.1);
            }
        }
        xe.get()?;
        for b in &self.bands {
            for v in [b.y_min, b.y_max] {
                if !self.log_y || v > 0.0 {
                    ye.add(v);
                }
            }
        }
        for l in &self.hlines {
            if !self.log_y || l.value > 0.0 {
                ye.add(l.value);
            }
        }
        for l in &self.vlines {
            if !self.log_x || l.value > 0.0 {
                xe.add(l.value);
            }
        }
        let x = if self.log_x {
            Axis::log(xe, self.x_range)
        } else {
            Axis::linear(xe, self.x_range)
        };
        let y = if self.log_y {
            Axis::log(ye, self.y_range)
        } else {
            Axis::linear(ye, self.y_range)
        };
        let legend = self.legend_entries();
        let y_tick_w = y.max_label_width(TICK_FONT_PX);
        let rect = plot_rect(&self.frame_spec(y_tick_w, &legend));
        Some(LinePlan {
            x: x.placed(rect.x, rect.right()),
            y: y.placed(rect.bottom(), rect.y),
            rect,
            y_tick_w,
            legend,
        })
    }

    fn frame_spec(&self, y_tick_w: f64, legend: &[LegendEntry]) -> FrameSpec<'_> {
        FrameSpec {
            width: f64::from(self.width_px),
            height: f64::from(self.height_px),
            title: &self.title,
            x_label: &self.x_label,
            y_label: &self.y_label,
            y_tick_w,
            x_tick_h: X_TICK_H_PX,
            right_extra: legend_right_extra(self.legend, legend),
            bottom_extra: 0.0,
            left_extra: 0.0,
        }
    }

    /// Pixel-space pieces of one series, split where a point cannot be drawn.
    fn segments(&self, s: &Series, x: &Axis, y: &Axis) -> Vec<Vec<(f64, f64)>> {
        let mut segments = Vec::new();
        let mut current = Vec::new();
        for &p in &s.points {
            if self.usable(p) {
                current.push((x.to_px(p.0), y.to_px(p.1)));
            } else if !current.is_empty() {
                segments.push(std::mem::take(&mut current));
            }
        }
        if !current.is_empty() {
            segments.push(current);
        }
        decimate_segments(segments, MAX_POINTS_PER_SERIES)
    }

    /// Renders the chart as a standalone SVG document.
    pub fn to_svg(&self) -> String {
        let Some(plan) = self.plan() else {
            return no_data_svg(
                self.width_px,
                self.height_px,
                &self.title,
                &self.x_label,
                &self.y_label,
            );
        };
        let LinePlan {
            rect,
            ref x,
            ref y,
            y_tick_w,
            ref legend,
        } = plan;
        let spec = self.frame_spec(y_tick_w, legend);
        let id = format!(
            "rf{:08x}",
            fnv1a(&["line", &self.title, &self.x_label, &self.y_label])
        );
        let mut svg = Svg::new(self.width_px, self.height_px, &self.title);
        draw_grid(&mut svg, rect, Some(x), Some(y));
        open_clip(&mut svg, &format!("{id}-clip"), rect);

        for b in &self.bands {
            if b.y_min.is_nan() || b.y_max.is_nan() {
                continue;
            }
            let (y0, y1) = (y.clamped_px(b.y_min), y.clamped_px(b.y_max));
            put!(
                svg,
                "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"{}\" fill-opacity=\"{}\"/>\n",
                N(rect.x),
                N(y0.min(y1)),
                N(rect.w),
                N((y0 - y1).abs()),
                b.colour,
                N(b.opacity)
            );
        }
        for (s, colour) in self.series.iter().zip(self.series_colours()) {
            let segments = self.segments(s, x, y);
            if segments.is_empty() {
                continue;
            }
            if s.style != SeriesStyle::Markers {
                let mut d = String::new();
                for seg in &segments {
                    let _ = write!(d, "M{},{}", N(seg[0].0), N(seg[0].1));
                    if seg.len() == 1 {
                        // A lone point between gaps: a zero-length stroke shows as a round dot.
                        d.push_str("h0");
                    }
                    for w in seg.windows(2) {
                        if s.style == SeriesStyle::StepPost {
                            let _ = write!(d, "H{}V{}", N(w[1].0), N(w[1].1));
                        } else {
                            let _ = write!(d, "L{},{}", N(w[1].0), N(w[1].1));
                        }
                    }
                }
                // Dense histories read better with a thinner pen.
                let points: usize = segments.iter().map(Vec::len).sum();
                let width = if points > DENSE_SERIES_POINTS {
                    1.1
                } else {
                    1.8
                };
                put!(
                    svg,
                    "<path d=\"{d}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"{}\" stroke-linejoin=\"round\" stroke-linecap=\"round\"{}/>\n",
                    N(width),
                    dash_attr(s.dashed)
                );
            }
            if matches!(s.style, SeriesStyle::Markers | SeriesStyle::LineMarkers) {
                put!(svg, "<g fill=\"{colour}\">\n");
                for &(px, py) in segments.iter().flatten() {
                    put!(svg, "<circle cx=\"{}\" cy=\"{}\" r=\"3\"/>\n", N(px), N(py));
                }
                put!(svg, "</g>\n");
            }
        }
        for l in &self.hlines {
            if !y.accepts(l.value) {
                continue;
            }
            let py = y.to_px(l.value);
            put!(
                svg,
                "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{}\" stroke-width=\"1.2\"{}/>\n",
                N(rect.x),
                N(py),
                N(rect.right()),
                N(py),
                l.colour,
                dash_attr(l.dashed)
            );
            if !l.label.is_empty() {
                svg.text(
                    rect.right() - 4.0,
                    py - 4.0,
                    TICK_FONT_PX,
                    Anchor::End,
                    &format!(" fill=\"{}\"", l.colour),
                    &l.label,
                );
            }
        }
        for l in &self.vlines {
            if !x.accepts(l.value) {
                continue;
            }
            let px = x.to_px(l.value);
            put!(
                svg,
                "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{}\" stroke-width=\"1.2\"{}/>\n",
                N(px),
                N(rect.y),
                N(px),
                N(rect.bottom()),
                l.colour,
                dash_attr(l.dashed)
            );
            if !l.label.is_empty() {
                // Keep the label inside the frame: right of the line unless that runs off.
                let right_room = rect.right() - px;
                let (tx, anchor) = if right_room > text_width_px(&l.label, TICK_FONT_PX) + 8.0 {
                    (px + 4.0, Anchor::Start)
                } else {
                    (px - 4.0, Anchor::End)
                };
                svg.text(
                    tx,
                    rect.y + 4.0 + TICK_FONT_PX,
                    TICK_FONT_PX,
                    anchor,
                    &format!(" fill=\"{}\"", l.colour),
                    &l.label,
                );
            }
        }
        put!(svg, "</g>\n");

        draw_frame(&mut svg, rect);
        draw_x_ticks(&mut svg, rect, x);
        draw_y_ticks(&mut svg, rect, y);
        draw_axis_titles(&mut svg, &spec, rect);
        draw_legend(&mut svg, self.legend, rect, legend);
        draw_title(&mut svg, spec.width, &self.title);
        svg.finish()
    }
}

// ---------------------------------------------------------------------------------------------
// Bar chart

/// One legend group of a [`BarChart`]: a value (and optional error bar) per category.
#[derive(Clone, Debug, PartialEq)]
pub struct BarGroup {
    /// Legend text.
    pub name: String,
    /// One value per category, in category order; a non-finite value draws no bar.
    pub values: Vec<f64>,
    /// Optional error bar per category as absolute (low, high) ends, not ± offsets.
    pub errors: Option<Vec<(f64, f64)>>,
    /// Colour; `None` takes the palette colour of the group's position.
    pub colour: Option<Rgb>,
}

impl BarGroup {
    /// A group without error bars.
    pub fn new(name: impl Into<String>, values: Vec<f64>) -> Self {
        BarGroup {
            name: name.into(),
            values,
            errors: None,
            colour: None,
        }
    }

    /// Error bars, absolute (low, high) per category.
    pub fn errors(mut self, errors: Vec<(f64, f64)>) -> Self {
        self.errors = Some(errors);
        self
    }

    /// Fixes the colour.
    pub fn colour(mut self, colour: Rgb) -> Self {
        self.colour = Some(colour);
        self
    }
}

/// Grouped bars: categories along x, one bar per [`BarGroup`] in each, optional error bars, and
/// optional per-category range markers (a thin capped bar beside the group, e.g. the measured
/// min–max).
///
/// ```
/// use railfault::report::svg::{BarChart, BarGroup};
/// let svg = BarChart::new("RMS per measurement point")
///     .y_label("RMS acceleration [m/s²]")
///     .categories(["B1", "B2"])
///     .group(BarGroup::new("paper", vec![1.68, 1.52]))
///     .group(BarGroup::new("ours", vec![1.71, 1.49]))
///     .ranges("measured range", vec![Some((1.4, 1.9)), None])
///     .to_svg();
/// assert!(svg.contains("measured range"));
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct BarChart {
    title: String,
    x_label: String,
    y_label: String,
    categories: Vec<String>,
    groups: Vec<BarGroup>,
    range_label: String,
    ranges: Vec<Option<(f64, f64)>>,
    y_range: Option<(f64, f64)>,
    width_px: u32,
    height_px: u32,
    legend: LegendPosition,
}

impl BarChart {
    /// An empty chart with a title, default size and the legend on the right.
    pub fn new(title: impl Into<String>) -> Self {
        BarChart {
            title: title.into(),
            x_label: String::new(),
            y_label: String::new(),
            categories: Vec::new(),
            groups: Vec::new(),
            range_label: String::new(),
            ranges: Vec::new(),
            y_range: None,
            width_px: DEFAULT_WIDTH_PX,
            height_px: DEFAULT_HEIGHT_PX,
            legend: LegendPosition::Right,
        }
    }

    /// X axis title.
    pub fn x_label(mut self, label: impl Into<String>) -> Self {
        self.x_label = label.into();
        self
    }

    /// Y axis title (include the unit).
    pub fn y_label(mut self, label: impl Into<String>) -> Self {
        self.y_label = label.into();
        self
    }

    /// Category names along x, in order.
    pub fn categories<S: Into<String>>(mut self, names: impl IntoIterator<Item = S>) -> Self {
        self.categories = names.into_iter().map(Into::into).collect();
        self
    }

    /// Adds a group (one bar per category, one legend entry).
    pub fn group(mut self, group: BarGroup) -> Self {
        self.groups.push(group);
        self
    }

    /// Per-category range markers (`None` where there is none), named `label` in the legend.
    pub fn ranges(mut self, label: impl Into<String>, ranges: Vec<Option<(f64, f64)>>) -> Self {
        self.range_label = label.into();
        self.ranges = ranges;
        self
    }

    /// Fixes the y range; otherwise it covers zero, bars, error bars and ranges with nice ticks.
    pub fn y_range(mut self, min: f64, max: f64) -> Self {
        self.y_range = Some((min, max));
        self
    }

    /// Chart size in px (at least 160 × 120).
    pub fn size(mut self, width_px: u32, height_px: u32) -> Self {
        (self.width_px, self.height_px) = clamp_size(width_px, height_px);
        self
    }

    /// Legend placement.
    pub fn legend(mut self, position: LegendPosition) -> Self {
        self.legend = position;
        self
    }

    fn n_categories(&self) -> usize {
        self.groups
            .iter()
            .map(|g| g.values.len())
            .chain([self.categories.len(), self.ranges.len()])
            .max()
            .unwrap_or(0)
    }

    fn colours(&self) -> Vec<Rgb> {
        self.groups
            .iter()
            .enumerate()
            .map(|(i, g)| g.colour.unwrap_or(palette(i)))
            .collect()
    }

    fn range_at(&self, c: usize) -> Option<(f64, f64)> {
        self.ranges
            .get(c)
            .copied()
            .flatten()
            .filter(|r| r.0.is_finite() && r.1.is_finite())
    }

    fn error_at(g: &BarGroup, c: usize) -> Option<(f64, f64)> {
        g.errors
            .as_ref()
            .and_then(|e| e.get(c).copied())
            .filter(|r| r.0.is_finite() && r.1.is_finite())
    }

    /// Renders the chart as a standalone SVG document.
    pub fn to_svg(&self) -> String {
        let n = self.n_categories();
        let mut data = Extent::default();
        for g in &self.groups {
            for (c, &v) in g.values.iter().enumerate() {
                data.add(v);
                if let Some((lo, hi)) = Self::error_at(g, c) {
                    data.add(lo);
                    data.add(hi);
                }
            }
        }
        for c in 0..n {
            if let Some((lo, hi)) = self.range_at(c) {
                data.add(lo);
                data.add(hi);
            }
        }
        if n == 0 || data.get().is_none() {
            return no_data_svg(
                self.width_px,
                self.height_px,
                &self.title,
                &self.x_label,
                &self.y_label,
            );
        }
        data.add(0.0); // bars grow from zero
        let colours = self.colours();
        let has_ranges = (0..n).any(|c| self.range_at(c).is_some());
        let mut legend: Vec<LegendEntry> = if self.legend == LegendPosition::Hidden {
            Vec::new()
        } else {
            self.groups
                .iter()
                .zip(&colours)
                .filter(|(g, _)| !g.name.is_empty())
                .map(|(g, &colour)| LegendEntry {
                    label: g.name.clone(),
                    symbol: Symbol::Swatch {
                        colour,
                        opacity: 1.0,
                    },
                })
                .collect()
        };
        if has_ranges && !self.range_label.is_empty() && self.legend != LegendPosition::Hidden {
            legend.push(LegendEntry {
                label: self.range_label.clone(),
                symbol: Symbol::RangeBar {
                    colour: Rgb::new(0x22, 0x22, 0x22),
                },
            });
        }
        let y = Axis::linear(data, self.y_range);
        let labels: Vec<String> = (0..n)
            .map(|c| self.categories.get(c).cloned().unwrap_or_default())
            .collect();
        let mut spec = FrameSpec {
            width: f64::from(self.width_px),
            height: f64::from(self.height_px),
            title: &self.title,
            x_label: &self.x_label,
            y_label: &self.y_label,
            y_tick_w: y.max_label_width(TICK_FONT_PX),
            x_tick_h: X_TICK_H_PX,
            right_extra: legend_right_extra(self.legend, &legend),
            bottom_extra: 0.0,
            left_extra: 0.0,
        };
        let (rect, cat_layout) = fit_category_labels(&mut spec, &labels, n);
        let y = y.placed(rect.bottom(), rect.y);

        let cat_w = rect.w / n as f64;
        let slots = self.groups.len() as f64 + if has_ranges { 0.6 } else { 0.0 };
        let slot_w = cat_w * 0.8 / slots.max(1.0);
        let base = y.to_px(0.0f64.clamp(y.min, y.max));
        let centres: Vec<f64> = (0..n).map(|c| rect.x + cat_w * (c as f64 + 0.5)).collect();

        let id = format!(
            "rf{:08x}",
            fnv1a(&["bar", &self.title, &self.x_label, &self.y_label])
        );
        let mut svg = Svg::new(self.width_px, self.height_px, &self.title);
        draw_grid(&mut svg, rect, None, Some(&y));
        open_clip(&mut svg, &format!("{id}-clip"), rect);
        let cap_w = (slot_w * 0.4).min(10.0);
        for c in 0..n {
            let x0 = rect.x + cat_w * c as f64 + cat_w * 0.1;
            for (gi, (g, colour)) in self.groups.iter().zip(&colours).enumerate() {
                let bx = x0 + slot_w * gi as f64;
                if let Some(&v) = g.values.get(c).filter(|v| v.is_finite()) {
                    let py = y.to_px(v);
                    put!(
                        svg,
                        "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"{colour}\"/>\n",
                        N(bx + 0.5),
                        N(py.min(base)),
                        N((slot_w - 1.0).max(0.5)),
                        N((py - base).abs())
                    );
                }
                if let Some((lo, hi)) = Self::error_at(g, c) {
                    let cx = bx + slot_w / 2.0;
                    draw_capped_bar(
                        &mut svg,
                        cx,
                        y.to_px(lo),
                        y.to_px(hi),
                        cap_w,
                        "#222222",
                        1.2,
                    );
                }
            }
            if let Some((lo, hi)) = self.range_at(c) {
                let cx = x0 + slot_w * self.groups.len() as f64 + 0.3 * slot_w;
                draw_capped_bar(
                    &mut svg,
                    cx,
                    y.to_px(lo),
                    y.to_px(hi),
                    (0.5 * slot_w).min(10.0),
                    "#222222",
                    1.8,
                );
            }
        }
        put!(svg, "</g>\n");
        // The zero line, when in view, anchors the bars.
        if y.min < 0.0 && y.max > 0.0 {
            put!(
                svg,
                "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{FRAME_COLOUR}\"/>\n",
                N(rect.x),
                N(base),
                N(rect.right()),
                N(base)
            );
        }
        draw_frame(&mut svg, rect);
        draw_category_labels(&mut svg, rect, &labels, &centres, &cat_layout);
        draw_y_ticks(&mut svg, rect, &y);
        draw_axis_titles(&mut svg, &spec, rect);
        draw_legend(&mut svg, self.legend, rect, &legend);
        draw_title(&mut svg, spec.width, &self.title);
        svg.finish()
    }
}

/// A vertical bar from `y0` to `y1` (px) with horizontal caps of width `cap_w`.
fn draw_capped_bar(svg: &mut Svg, cx: f64, y0: f64, y1: f64, cap_w: f64, colour: &str, width: f64) {
    let h = cap_w / 2.0;
    put!(
        svg,
        "<path d=\"M{},{}V{}M{},{}H{}M{},{}H{}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"{}\"/>\n",
        N(cx),
        N(y0),
        N(y1),
        N(cx - h),
        N(y0),
        N(cx + h),
        N(cx - h),
        N(y1),
        N(cx + h),
        N(width)
    );
}

// ---------------------------------------------------------------------------------------------
// Box chart

/// Summary drawn for one box: whiskers at the 5th and 95th percentiles.
#[derive(Clone, Copy, Debug, PartialEq)]
struct BoxStats {
    p05: f64,
    q1: f64,
    median: f64,
    q3: f64,
    p95: f64,
}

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

fn box_stats(sorted: &[f64]) -> Option<BoxStats> {
    if sorted.is_empty() {
        return None;
    }
    Some(BoxStats {
        p05: quantile(sorted, 0.05),
        q1: quantile(sorted, 0.25),
        median: quantile(sorted, 0.5),
        q3: quantile(sorted, 0.75),
        p95: quantile(sorted, 0.95),
    })
}

/// Deterministic jitter in [-0.5, 0.5): the golden-ratio sequence spreads any number of points
/// evenly without a random generator, so the output is reproducible.
fn jitter(i: usize) -> f64 {
    const GOLDEN_CONJUGATE: f64 = 0.618_033_988_749_894_9;
    ((i as f64 + 1.0) * GOLDEN_CONJUGATE).fract() - 0.5
}

/// Box plots: per category a box at the quartiles, a median line, whiskers at the 5th–95th
/// percentiles, optionally every point jittered beside it, optionally a horizontal band.
///
/// ```
/// use railfault::report::svg::{Band, BoxChart};
/// let svg = BoxChart::new("RMS by damping")
///     .y_label("RMS [m/s²]")
///     .category("nominal", vec![1.0, 1.1, 0.9, 1.05])
///     .category("-50 %", vec![1.4, 1.6, 1.5])
///     .band(Band::new(0.9, 1.2, "normal operating area"))
///     .points(true)
///     .to_svg();
/// assert!(svg.contains("normal operating area"));
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct BoxChart {
    title: String,
    x_label: String,
    y_label: String,
    categories: Vec<(String, Vec<f64>)>,
    show_points: bool,
    band: Option<Band>,
    y_range: Option<(f64, f64)>,
    width_px: u32,
    height_px: u32,
    legend: LegendPosition,
}

const BOX_CAPTION: &str = "box: quartiles, line: median, whiskers: 5–95 %";

impl BoxChart {
    /// An empty chart with a title and default size.
    pub fn new(title: impl Into<String>) -> Self {
        BoxChart {
            title: title.into(),
            x_label: String::new(),
            y_label: String::new(),
            categories: Vec::new(),
            show_points: false,
            band: None,
            y_range: None,
            width_px: DEFAULT_WIDTH_PX,
            height_px: DEFAULT_HEIGHT_PX,
            legend: LegendPosition::Right,
        }
    }

    /// X axis title.
    pub fn x_label(mut self, label: impl Into<String>) -> Self {
        self.x_label = label.into();
        self
    }

    /// Y axis title (include the unit).
    pub fn y_label(mut self, label: impl Into<String>) -> Self {
        self.y_label = label.into();
        self
    }

    /// Adds a category and its sample; non-finite values are ignored.
    pub fn category(mut self, name: impl Into<String>, values: Vec<f64>) -> Self {
        self.categories.push((name.into(), values));
        self
    }

    /// Also draws every value as a jittered dot (deterministic).
    pub fn points(mut self, show: bool) -> Self {
        self.show_points = show;
        self
    }

    /// A horizontal band behind the boxes, e.g. the normal operating area.
    pub fn band(mut self, band: Band) -> Self {
        self.band = Some(band);
        self
    }

    /// Fixes the y range; otherwise it covers whiskers (all points, when shown) and the band.
    pub fn y_range(mut self, min: f64, max: f64) -> Self {
        self.y_range = Some((min, max));
        self
    }

    /// Chart size in px (at least 160 × 120).
    pub fn size(mut self, width_px: u32, height_px: u32) -> Self {
        (self.width_px, self.height_px) = clamp_size(width_px, height_px);
        self
    }

    /// Legend placement (the legend shows the band, if it has a label).
    pub fn legend(mut self, position: LegendPosition) -> Self {
        self.legend = position;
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
        let stats: Vec<Option<BoxStats>> = sorted.iter().map(|s| box_stats(s)).collect();
        let mut data = Extent::default();
        for (s, st) in sorted.iter().zip(&stats) {
            if let Some(st) = st {
                if self.show_points {
                    data.add(s[0]);
                    data.add(s[s.len() - 1]);
                } else {
                    data.add(st.p05);
                    data.add(st.p95);
                }
            }
        }
        if data.get().is_none() {
            return no_data_svg(
                self.width_px,
                self.height_px,
                &self.title,
                &self.x_label,
                &self.y_label,
            );
        }
        if let Some(b) = &self.band {
            data.add(b.y_min);
            data.add(b.y_max);
        }
        let legend: Vec<LegendEntry> = match &self.band {
            Some(b) if !b.label.is_empty() && self.legend != LegendPosition::Hidden => {
                vec![LegendEntry {
                    label: b.label.clone(),
                    symbol: Symbol::Swatch {
                        colour: b.colour,
                        opacity: b.opacity,
                    },
                }]
            }
            _ => Vec::new(),
        };
        let n = self.categories.len();
        let labels: Vec<String> = self.categories.iter().map(|(n, _)| n.clone()).collect();
        let y = Axis::linear(data, self.y_range);
        let caption_h = TICK_FONT_PX + 6.0;
        let mut spec = FrameSpec {
            width: f64::from(self.width_px),
            height: f64::from(self.height_px),
            title: &self.title,
            x_label: &self.x_label,
            y_label: &self.y_label,
            y_tick_w: y.max_label_width(TICK_FONT_PX),
            x_tick_h: X_TICK_H_PX,
            right_extra: legend_right_extra(self.legend, &legend),
            bottom_extra: caption_h,
            left_extra: 0.0,
        };
        let (rect, cat_layout) = fit_category_labels(&mut spec, &labels, n);
        let y = y.placed(rect.bottom(), rect.y);
        let cat_w = rect.w / n as f64;
        let box_w = (cat_w * 0.5).min(90.0);
        let centres: Vec<f64> = (0..n).map(|c| rect.x + cat_w * (c as f64 + 0.5)).collect();

        let id = format!(
            "rf{:08x}",
            fnv1a(&["box", &self.title, &self.x_label, &self.y_label])
        );
        let mut svg = Svg::new(self.width_px, self.height_px, &self.title);
        draw_grid(&mut svg, rect, None, Some(&y));
        open_clip(&mut svg, &format!("{id}-clip"), rect);
        if let Some(b) = self
            .band
            .as_ref()
            .filter(|b| !(b.y_min.is_nan() || b.y_max.is_nan()))
        {
            let (y0, y1) = (y.clamped_px(b.y_min), y.clamped_px(b.y_max));
            put!(
                svg,
                "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"{}\" fill-opacity=\"{}\"/>\n",
                N(rect.x),
                N(y0.min(y1)),
                N(rect.w),
                N((y0 - y1).abs()),
                b.colour,
                N(b.opacity)
            );
        }
        for (c, st) in stats.iter().enumerate() {
            let Some(st) = st else { continue };
            let colour = palette(c);
            let cx = centres[c];
            let (q1, q3) = (y.to_px(st.q1), y.to_px(st.q3));
            draw_capped_bar(
                &mut svg,
                cx,
                y.to_px(st.q3),
                y.to_px(st.p95),
                box_w * 0.4,
                "#333333",
                1.2,
            );
            draw_capped_bar(
                &mut svg,
                cx,
                y.to_px(st.q1),
                y.to_px(st.p05),
                box_w * 0.4,
                "#333333",
                1.2,
            );
            put!(
                svg,
                "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"{colour}\" fill-opacity=\"0.3\" stroke=\"{colour}\" stroke-width=\"1.5\"/>\n",
                N(cx - box_w / 2.0),
                N(q1.min(q3)),
                N(box_w),
                N((q1 - q3).abs())
            );
            if self.show_points {
                // Jitter in input order, not sorted order, so neighbours in x are unrelated.
                let raw = self.categories[c].1.iter().filter(|v| v.is_finite());
                put!(svg, "<g fill=\"{colour}\" fill-opacity=\"0.55\">\n");
                for (i, &v) in raw.enumerate() {
                    put!(
                        svg,
                        "<circle cx=\"{}\" cy=\"{}\" r=\"2.2\"/>\n",
                        N(cx + jitter(i) * box_w * 0.8),
                        N(y.to_px(v))
                    );
                }
                put!(svg, "</g>\n");
            }
            let my = y.to_px(st.median);
            put!(
                svg,
                "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"#111111\" stroke-width=\"2.2\"/>\n",
                N(cx - box_w / 2.0),
                N(my),
                N(cx + box_w / 2.0),
                N(my)
            );
        }
        put!(svg, "</g>\n");
        draw_frame(&mut svg, rect);
        draw_category_labels(&mut svg, rect, &labels, &centres, &cat_layout);
        draw_y_ticks(&mut svg, rect, &y);
        draw_axis_titles(&mut svg, &spec, rect);
        svg.text(
            spec.width - OUTER_PAD_PX,
            spec.height - 8.0,
            TICK_FONT_PX - 1.0,
            Anchor::End,
            &format!(" fill=\"{MUTED_TEXT_COLOUR}\""),
            BOX_CAPTION,
        );
        draw_legend(&mut svg, self.legend, rect, &legend);
        draw_title(&mut svg, spec.width, &self.title);
        svg.finish()
    }
}

// ---------------------------------------------------------------------------------------------
// Heatmap

/// A matrix of coloured cells with their values written in, e.g. a confusion matrix. The colour
/// scale runs from white (low) to dark blue (high) and is shown as a bar on the right.
///
/// ```
/// use railfault::report::svg::Heatmap;
/// let svg = Heatmap::new("Isolation")
///     .rows(["B1", "B2"])
///     .columns(["B1", "B2"])
///     .row_label("true damper")
///     .column_label("isolated damper")
///     .values(vec![vec![48.0, 2.0], vec![5.0, 45.0]])
///     .to_svg();
/// assert!(svg.contains(">48<"));
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Heatmap {
    title: String,
    row_label: String,
    column_label: String,
    rows: Vec<String>,
    columns: Vec<String>,
    values: Vec<Vec<f64>>,
    decimals: Option<usize>,
    scale: Option<(f64, f64)>,
    width_px: u32,
    height_px: u32,
}

/// Colour-scale stops, white → mid blue → dark blue (ColorBrewer "Blues" ends and middle).
/// The cells and the colour bar's gradient both interpolate linearly in sRGB between them.
const BLUES: [(f64, Rgb); 3] = [
    (0.0, Rgb::new(0xff, 0xff, 0xff)),
    (0.5, Rgb::new(0x6b, 0xae, 0xd6)),
    (1.0, Rgb::new(0x08, 0x30, 0x6b)),
];
/// Scale position above which a cell is dark enough for white text.
const WHITE_TEXT_ABOVE: f64 = 0.55;
const MISSING_CELL: Rgb = Rgb::new(0xee, 0xee, 0xee);

fn blues(t: f64) -> Rgb {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (a, b) = if t <= BLUES[1].0 {
        (BLUES[0], BLUES[1])
    } else {
        (BLUES[1], BLUES[2])
    };
    let f = (t - a.0) / (b.0 - a.0);
    let mix = |x: u8, y: u8| (f64::from(x) + f * (f64::from(y) - f64::from(x))).round() as u8;
    Rgb::new(mix(a.1.r, b.1.r), mix(a.1.g, b.1.g), mix(a.1.b, b.1.b))
}

impl Heatmap {
    /// An empty heatmap with a title and default size.
    pub fn new(title: impl Into<String>) -> Self {
        Heatmap {
            title: title.into(),
            row_label: String::new(),
            column_label: String::new(),
            rows: Vec::new(),
            columns: Vec::new(),
            values: Vec::new(),
            decimals: None,
            scale: None,
            width_px: DEFAULT_WIDTH_PX,
            height_px: DEFAULT_HEIGHT_PX,
        }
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

    /// Title of the row axis (left, vertical), e.g. "true damper".
    pub fn row_label(mut self, label: impl Into<String>) -> Self {
        self.row_label = label.into();
        self
    }

    /// Title of the column axis (bottom), e.g. "isolated damper".
    pub fn column_label(mut self, label: impl Into<String>) -> Self {
        self.column_label = label.into();
        self
    }

    /// Cell values, `values[row][column]`; ragged rows are padded with empty cells, and a
    /// non-finite value draws a grey cell marked "–".
    pub fn values(mut self, values: Vec<Vec<f64>>) -> Self {
        self.values = values;
        self
    }

    /// Decimals written in the cells; by default 0 when every value is whole, else 2 (1 or 0
    /// for magnitudes from 10 and 100).
    pub fn decimals(mut self, decimals: usize) -> Self {
        self.decimals = Some(decimals.min(12));
        self
    }

    /// Fixes the colour scale ends; by default min(0, data min) to the data max.
    pub fn scale(mut self, min: f64, max: f64) -> Self {
        self.scale = Some((min, max));
        self
    }

    /// Chart size in px (at least 160 × 120).
    pub fn size(mut self, width_px: u32, height_px: u32) -> Self {
        (self.width_px, self.height_px) = clamp_size(width_px, height_px);
        self
    }

    fn cell(&self, r: usize, c: usize) -> Option<f64> {
        self.values
            .get(r)
            .and_then(|row| row.get(c))
            .copied()
            .filter(|v| v.is_finite())
    }

    fn auto_decimals(&self, data: (f64, f64)) -> usize {
        let all_whole = self
            .values
            .iter()
            .flatten()
            .filter(|v| v.is_finite())
            .all(|v| v.fract() == 0.0 && v.abs() < 1e15);
        let max_abs = data.0.abs().max(data.1.abs());
        if all_whole || max_abs >= 100.0 {
            0
        } else if max_abs >= 10.0 {
            1
        } else {
            2
        }
    }

    /// Renders the heatmap as a standalone SVG document.
    pub fn to_svg(&self) -> String {
        let n_rows = self.values.len().max(self.rows.len());
        let n_cols = self
            .values
            .iter()
            .map(Vec::len)
            .chain([self.columns.len()])
            .max()
            .unwrap_or(0);
        let mut data = Extent::default();
        for v in self.values.iter().flatten() {
            data.add(*v);
        }
        let Some(data_range) = data.get().filter(|_| n_rows > 0 && n_cols > 0) else {
            return no_data_svg(
                self.width_px,
                self.height_px,
                &self.title,
                &self.column_label,
                &self.row_label,
            );
        };
        let (lo, hi) =
            valid_range(self.scale, false).unwrap_or((data_range.0.min(0.0), data_range.1));
        let hi = if hi > lo { hi } else { lo + 1.0 };
        let decimals = self
            .decimals
            .unwrap_or_else(|| self.auto_decimals(data_range));

        let row_names: Vec<String> = (0..n_rows)
            .map(|r| self.rows.get(r).cloned().unwrap_or_default())
            .collect();
        let col_names: Vec<String> = (0..n_cols)
            .map(|c| self.columns.get(c).cloned().unwrap_or_default())
            .collect();
        let row_w = row_names
            .iter()
            .map(|l| text_width_px(&truncate_chars(l, CATEGORY_MAX_CHARS), TICK_FONT_PX))
            .fold(0.0, f64::max);
        let scale_axis = Axis::linear(Extent::default(), Some((lo, hi)));
        let bar_w = 14.0;
        let mut spec = FrameSpec {
            width: f64::from(self.width_px),
            height: f64::from(self.height_px),
            title: &self.title,
            x_label: &self.column_label,
            y_label: &self.row_label,
            y_tick_w: row_w,
            x_tick_h: X_TICK_H_PX,
            right_extra: 16.0
                + bar_w
                + TICK_LEN_PX
                + 4.0
                + scale_axis.max_label_width(TICK_FONT_PX),
            bottom_extra: 0.0,
            left_extra: 0.0,
        };
        let (rect, cat_layout) = fit_category_labels(&mut spec, &col_names, n_cols);
        let cell_w = rect.w / n_cols as f64;
        let cell_h = rect.h / n_rows as f64;
        let id = format!(
            "rf{:08x}",
            fnv1a(&["heat", &self.title, &self.row_label, &self.column_label])
        );

        let mut svg = Svg::new(self.width_px, self.height_px, &self.title);
        let max_chars = (0..n_rows)
            .flat_map(|r| (0..n_cols).map(move |c| (r, c)))
            .filter_map(|(r, c)| self.cell(r, c))
            .map(|v| format!("{v:.decimals$}").chars().count())
            .max()
            .unwrap_or(1);
        let value_font = (cell_h * 0.35)
            .min(cell_w * 0.85 / (max_chars as f64 * GLYPH_WIDTH_EM))
            .clamp(6.0, 14.0);
        for r in 0..n_rows {
            for c in 0..n_cols {
                let x = rect.x + cell_w * c as f64;
                let y = rect.y + cell_h * r as f64;
                let (fill, text, text_colour) = match self.cell(r, c) {
                    Some(v) => {
                        let t = (v - lo) / (hi - lo);
                        let colour = if t > WHITE_TEXT_ABOVE {
                            "#ffffff"
                        } else {
                            TEXT_COLOUR
                        };
                        (blues(t), format!("{v:.decimals$}"), colour)
                    }
                    None => (MISSING_CELL, "–".to_string(), MUTED_TEXT_COLOUR),
                };
                put!(
                    svg,
                    "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"{fill}\" stroke=\"#ffffff\" stroke-width=\"1\"/>\n",
                    N(x),
                    N(y),
                    N(cell_w),
                    N(cell_h)
                );
                svg.text(
                    x + cell_w / 2.0,
                    y + cell_h / 2.0 + 0.35 * value_font,
                    value_font,
                    Anchor::Middle,
                    &format!(" fill=\"{text_colour}\""),
                    &text,
                );
            }
        }
        draw_frame(&mut svg, rect);
        // Row labels.
        for (r, name) in row_names.iter().enumerate() {
            let cy = rect.y + cell_h * (r as f64 + 0.5);
            put!(
                svg,
                "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{FRAME_COLOUR}\"/>\n",
                N(rect.x - TICK_LEN_PX),
                N(cy),
                N(rect.x),
                N(cy)
            );
            svg.text(
                rect.x - TICK_LEN_PX - 3.0,
                cy + 0.35 * TICK_FONT_PX,
                TICK_FONT_PX,
                Anchor::End,
                "",
                &truncate_chars(name, CATEGORY_MAX_CHARS),
            );
        }
        let centres: Vec<f64> = (0..n_cols)
            .map(|c| rect.x + cell_w * (c as f64 + 0.5))
            .collect();
        draw_category_labels(&mut svg, rect, &col_names, &centres, &cat_layout);
        draw_axis_titles(&mut svg, &spec, rect);

        // Colour bar: the same stops as the cells, bottom (low) to top (high).
        let bar = Rect {
            x: rect.right() + 16.0,
            y: rect.y,
            w: bar_w,
            h: rect.h,
        };
        put!(
            svg,
            "<defs><linearGradient id=\"{id}-scale\" x1=\"0\" y1=\"1\" x2=\"0\" y2=\"0\">"
        );
        for (offset, colour) in BLUES {
            put!(
                svg,
                "<stop offset=\"{}\" stop-color=\"{colour}\"/>",
                N(offset)
            );
        }
        put!(svg, "</linearGradient></defs>\n");
        put!(
            svg,
            "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"url(#{id}-scale)\" stroke=\"{FRAME_COLOUR}\" stroke-width=\"1\"/>\n",
            N(bar.x),
            N(bar.y),
            N(bar.w),
            N(bar.h)
        );
        let scale_axis = scale_axis.placed(bar.bottom(), bar.y);
        for t in &scale_axis.ticks {
            let Some(label) = &t.label else { continue };
            let py = scale_axis.to_px(t.value);
            put!(
                svg,
                "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{FRAME_COLOUR}\"/>\n",
                N(bar.right()),
                N(py),
                N(bar.right() + TICK_LEN_PX),
                N(py)
            );
            svg.text(
                bar.right() + TICK_LEN_PX + 3.0,
                py + 0.35 * TICK_FONT_PX,
                TICK_FONT_PX,
                Anchor::Start,
                "",
                label,
            );
        }
        draw_title(&mut svg, spec.width, &self.title);
        svg.finish()
    }
}

// ---------------------------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;

    /// What the checker learned about a document: the root's attributes and every attribute.
    struct Doc {
        root_attrs: Vec<(String, String)>,
        /// (element, attribute, raw value) for every attribute in the document.
        attrs: Vec<(String, String, String)>,
        /// Character data outside tags, entity-decoded.
        texts: Vec<String>,
    }

    fn decode_entities(s: &str) -> Result<String, String> {
        let mut out = String::new();
        let mut rest = s;
        while let Some(i) = rest.find('&') {
            out.push_str(&rest[..i]);
            let end = rest[i..]
                .find(';')
                .ok_or_else(|| format!("bare & in {s:?}"))?;
            let entity = &rest[i + 1..i + end];
            out.push_str(match entity {
                "amp" => "&",
                "lt" => "<",
                "gt" => ">",
                "quot" => "\"",
                "apos" => "'",
                _ => return Err(format!("unknown entity &{entity}; in {s:?}")),
            });
            rest = &rest[i + end + 1..];
        }
        out.push_str(rest);
        Ok(out)
    }

    fn is_name_char(c: char) -> bool {
        c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | ':' | '.')
    }

    /// A minimal XML well-formedness checker, enough for what this module writes: optional
    /// prolog, comments, elements with double-quoted attributes, text. Checks balanced tags, a
    /// single root, no text outside it, no duplicate attributes, and valid entities.
    fn check_xml(doc: &str) -> Result<Doc, String> {
        let mut s = doc;
        if let Some(rest) = s.strip_prefix("<?xml") {
            let end = rest.find("?>").ok_or("unterminated prolog")?;
            s = &rest[end + 2..];
        }
        let mut stack: Vec<String> = Vec::new();
        let mut roots = 0;
        let mut out = Doc {
            root_attrs: Vec::new(),
            attrs: Vec::new(),
            texts: Vec::new(),
        };
        while !s.is_empty() {
            let lt = s.find('<').unwrap_or(s.len());
            let text = &s[..lt];
            if text.contains('>') {
                return Err(format!("raw > in text {text:?}"));
            }
            if stack.is_empty() && !text.trim().is_empty() {
                return Err(format!("text outside the root: {text:?}"));
            }
            if !text.trim().is_empty() {
                out.texts.push(decode_entities(text)?);
            }
            s = &s[lt..];
            if s.is_empty() {
                break;
            }
            if let Some(rest) = s.strip_prefix("<!--") {
                let end = rest.find("-->").ok_or("unterminated comment")?;
                s = &rest[end + 3..];
                continue;
            }
            if let Some(rest) = s.strip_prefix("</") {
                let end = rest.find('>').ok_or("unterminated end tag")?;
                let name = rest[..end].trim();
                match stack.pop() {
                    Some(open) if open == name => {}
                    other => return Err(format!("</{name}> closes {other:?}")),
                }
                s = &rest[end + 1..];
                continue;
            }
            // Start or empty-element tag.
            let body = &s[1..];
            let name_len = body.find(|c: char| !is_name_char(c)).unwrap_or(body.len());
            let name = body[..name_len].to_string();
            if name.is_empty() {
                return Err(format!("bad tag at {:?}", &s[..s.len().min(40)]));
            }
            let mut rest = &body[name_len..];
            let mut attrs: Vec<(String, String)> = Vec::new();
            let self_closing;
            loop {
                let trimmed = rest.trim_start();
                let had_space = trimmed.len() < rest.len();
                rest = trimmed;
                if let Some(r) = rest.strip_prefix("/>") {
                    self_closing = true;
                    rest = r;
                    break;
                }
                if let Some(r) = rest.strip_prefix('>') {
                    self_closing = false;
                    rest = r;
                    break;
                }
                if !had_space {
                    return Err(format!("attributes of <{name}> need spaces"));
                }
                let n = rest.find(|c: char| !is_name_char(c)).unwrap_or(0);
                if n == 0 {
                    return Err(format!(
                        "bad attribute in <{name}>: {:?}",
                        &rest[..rest.len().min(30)]
                    ));
                }
                let attr = rest[..n].to_string();
                rest = rest[n..]
                    .strip_prefix("=\"")
                    .ok_or_else(|| format!("attribute {attr} of <{name}> not =\"…\""))?;
                let end = rest.find('"').ok_or("unterminated attribute")?;
                let value = &rest[..end];
                if value.contains('<') {
                    return Err(format!("< in attribute {attr}"));
                }
                decode_entities(value)?;
                if attrs.iter().any(|(a, _)| *a == attr) {
                    return Err(format!("duplicate attribute {attr} in <{name}>"));
                }
                attrs.push((attr, value.to_string()));
                rest = &rest[end + 1..];
            }
            if stack.is_empty() {
                roots += 1;
                if roots > 1 {
                    return Err("more than one root element".into());
                }
                out.root_attrs = attrs.clone();
            }
            for (a, v) in attrs {
                out.attrs.push((name.clone(), a, v));
            }
            if !self_closing {
                stack.push(name);
            }
            s = rest;
        }
        if !stack.is_empty() {
            return Err(format!("unclosed elements {stack:?}"));
        }
        if roots != 1 {
            return Err("no root element".into());
        }
        Ok(out)
    }

    /// Numbers inside a geometric attribute value (`d`, `transform`, plain numbers).
    fn numbers_in(value: &str) -> Vec<&str> {
        value
            .split(|c: char| {
                !(c.is_ascii_digit() || matches!(c, '.' | '-' | 'e' | 'N' | 'a' | 'n' | 'i' | 'f'))
            })
            .filter(|t| !t.is_empty() && *t != "e")
            .collect()
    }

    const GEOMETRY_ATTRS: [&str; 14] = [
        "x",
        "y",
        "x1",
        "y1",
        "x2",
        "y2",
        "cx",
        "cy",
        "r",
        "width",
        "height",
        "d",
        "font-size",
        "transform",
    ];

    /// The document is well-formed, has the root promised by the module docs, and every
    /// geometric number is finite.
    fn assert_valid_svg(svg: &str, width_px: u32, height_px: u32) -> Doc {
        let doc = check_xml(svg).unwrap_or_else(|e| panic!("not well-formed: {e}\n{svg}"));
        let root = |k: &str| {
            doc.root_attrs
                .iter()
                .find(|(a, _)| a == k)
                .map(|(_, v)| v.as_str())
        };
        assert_eq!(root("xmlns"), Some("http://www.w3.org/2000/svg"));
        assert_eq!(root("width"), Some(width_px.to_string().as_str()));
        assert_eq!(root("height"), Some(height_px.to_string().as_str()));
        assert_eq!(
            root("viewBox"),
            Some(format!("0 0 {width_px} {height_px}").as_str())
        );
        assert_eq!(root("font-family"), Some("sans-serif"));
        assert!(svg.contains("fill=\"#ffffff\""), "white background");
        for (el, attr, value) in &doc.attrs {
            if !GEOMETRY_ATTRS.contains(&attr.as_str()) {
                continue;
            }
            let value = value.strip_prefix("rotate(").unwrap_or(value);
            for num in numbers_in(value) {
                let v: f64 = num.parse().unwrap_or_else(|_| {
                    panic!("<{el} {attr}=\"{value}\">: {num:?} is not a number")
                });
                assert!(v.is_finite(), "<{el} {attr}>: {num}");
            }
        }
        assert!(
            !svg.contains("NaN") && !svg.contains("inf"),
            "non-finite leaked:\n{svg}"
        );
        doc
    }

    /// A deterministic generator (SplitMix64) so the random-range tests are reproducible.
    struct Rng(u64);

    impl Rng {
        fn next_u64(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^ (z >> 31)
        }
        fn uniform(&mut self) -> f64 {
            (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
        }
        fn range(&mut self, a: f64, b: f64) -> f64 {
            a + (b - a) * self.uniform()
        }
    }

    fn sample_charts() -> Vec<(String, u32, u32)> {
        let t: Vec<(f64, f64)> = (0..2000)
            .map(|i| {
                let t = i as f64 * 0.005;
                (t, (t * 7.0).sin() * (-t * 0.2).exp())
            })
            .collect();
        let line = LineChart::new("RMS vs damping reduction")
            .x_label("damping reduction [%]")
            .y_label("RMS [m/s²]")
            .series(
                Series::new("B1", vec![(0.0, 1.0), (25.0, 1.2), (50.0, 1.6)])
                    .style(SeriesStyle::LineMarkers),
            )
            .series(Series::new("B2", vec![(0.0, 0.9), (25.0, 1.0), (50.0, 1.3)]).dashed(true))
            .series(
                Series::new("cdf", vec![(0.0, 0.2), (10.0, 0.5), (40.0, 0.9)])
                    .style(SeriesStyle::StepPost),
            )
            .series(Series::new("pts", vec![(5.0, 0.7), (45.0, 1.5)]).style(SeriesStyle::Markers))
            .band(Band::new(0.8, 1.1, "normal operating area"))
            .hline(RefLine::new(1.4, "threshold"))
            .vline(RefLine::new(30.0, "fault"));
        let history = LineChart::new("Time history")
            .x_label("t [s]")
            .y_label("a [m/s²]")
            .size(900, 300)
            .legend(LegendPosition::TopRight)
            .series(Series::new("B1", t));
        let spectrum = LineChart::new("PSD")
            .log_x(true)
            .log_y(true)
            .series(Series::new(
                "B1",
                (1..2000)
                    .map(|i| {
                        let f_hz = i as f64 * 0.05;
                        (f_hz, 1.0 / (1.0 + (f_hz - 5.0).powi(2)).powi(2))
                    })
                    .collect(),
            ));
        let bar = BarChart::new("paper vs ours")
            .y_label("RMS [m/s²]")
            .categories(["B1", "B2", "Bw1", "Bw2"])
            .group(BarGroup::new("paper", vec![1.68, 1.5, 0.9, 0.8]))
            .group(BarGroup::new("ours", vec![1.7, 1.4, 0.95, 0.7]).errors(vec![(1.6, 1.8); 4]))
            .ranges(
                "measured",
                vec![Some((1.5, 1.9)), None, Some((0.8, 1.0)), None],
            );
        let neg_bar = BarChart::new("signed")
            .categories(["a very long category name indeed", "b"])
            .group(BarGroup::new("g", vec![-1.0, 2.0]));
        let boxes = BoxChart::new("RMS per configuration")
            .category("nominal", (0..50).map(|i| 1.0 + 0.01 * i as f64).collect())
            .category("-50 %", (0..50).map(|i| 1.5 + 0.02 * i as f64).collect())
            .category("empty", vec![])
            .points(true)
            .band(Band::new(1.0, 1.4, "normal"));
        let heat = Heatmap::new("Isolation")
            .rows(["B1", "B2", "B3"])
            .columns(["B1", "B2", "B3"])
            .row_label("true")
            .column_label("isolated")
            .values(vec![
                vec![40.0, 5.0, 5.0],
                vec![0.0, 50.0, 0.0],
                vec![1.0, 2.0, 47.0],
            ]);
        vec![
            (line.to_svg(), 720, 440),
            (history.to_svg(), 900, 300),
            (spectrum.to_svg(), 720, 440),
            (bar.to_svg(), 720, 440),
            (neg_bar.to_svg(), 720, 440),
            (boxes.to_svg(), 720, 440),
            (heat.to_svg(), 720, 440),
        ]
    }

    #[test]
    fn every_chart_kind_is_well_formed_svg() {
        for (svg, w, h) in sample_charts() {
            let doc = assert_valid_svg(&svg, w, h);
            assert!(
                !doc.texts.iter().any(|t| t == "no data"),
                "has data:\n{svg}"
            );
        }
    }

    #[test]
    fn empty_charts_are_valid_and_say_no_data() {
        let nan = f64::NAN;
        let charts = [
            LineChart::new("empty").to_svg(),
            LineChart::new("all nan")
                .series(Series::new("s", vec![(nan, 1.0), (1.0, nan)]))
                .to_svg(),
            LineChart::new("log, x ≤ 0")
                .log_x(true)
                .series(Series::new("s", vec![(0.0, 1.0), (-1.0, 2.0)]))
                .to_svg(),
            BarChart::new("empty").to_svg(),
            BarChart::new("nan")
                .categories(["a"])
                .group(BarGroup::new("g", vec![nan]))
                .to_svg(),
            BoxChart::new("empty").to_svg(),
            BoxChart::new("nan").category("a", vec![nan]).to_svg(),
            Heatmap::new("empty").to_svg(),
            Heatmap::new("nan").values(vec![vec![nan]]).to_svg(),
        ];
        for svg in charts {
            let doc = assert_valid_svg(&svg, DEFAULT_WIDTH_PX, DEFAULT_HEIGHT_PX);
            assert!(doc.texts.iter().any(|t| t == "no data"), "{svg}");
        }
    }

    /// Mantissa of a positive step, tolerant of the last-bit error of `log10`.
    fn step_mantissa(step: f64) -> f64 {
        let m = step / pow10(step.log10().floor() as i32);
        if (m - 10.0).abs() < 1e-6 {
            1.0
        } else {
            m
        }
    }

    fn assert_nice_ticks(min: f64, max: f64) {
        let t = nice_ticks(min, max);
        let ctx = format!("[{min:e}, {max:e}] → {:?}", t.values);
        let n = t.values.len();
        assert!((3..=10).contains(&n), "{n} ticks for {ctx}");
        let m = step_mantissa(t.step);
        assert!(
            [1.0, 2.0, 5.0].iter().any(|&k| (m - k).abs() < 1e-9),
            "step {:e} (mantissa {m}) for {ctx}",
            t.step
        );
        let (lo, hi) = (min.min(max), min.max(max));
        assert!(
            t.values[0] <= lo && t.values[n - 1] >= hi,
            "does not cover {ctx}"
        );
        for w in t.values.windows(2) {
            // Values are k·step computed independently, so each gap is step to within rounding
            // of the larger operand (relative 1e-9 of the magnitude is far above f64 rounding).
            let tol = 1e-9 * t.step.max(w[0].abs().max(w[1].abs()) * 1e-6);
            assert!(
                ((w[1] - w[0]) - t.step).abs() <= tol.max(t.step * 1e-9),
                "uneven {ctx}"
            );
        }
        let labels = t.labels();
        for w in labels.windows(2) {
            assert_ne!(w[0], w[1], "indistinct labels {labels:?} for {ctx}");
        }
    }

    #[test]
    fn ticks_are_1_2_5_steps_covering_the_range() {
        let mut rng = Rng(0x5eed);
        for i in 0..20_000 {
            let (a, b) = match i % 5 {
                // Any scale from tiny to huge, either sign.
                0 => {
                    let scale = pow10(rng.range(-150.0, 150.0) as i32);
                    (rng.range(-1.0, 1.0) * scale, rng.range(-1.0, 1.0) * scale)
                }
                // Narrow range far from zero.
                1 => {
                    let c = rng.range(-1e6, 1e6);
                    let w = pow10(rng.range(-3.0, 3.0) as i32) * rng.uniform();
                    (c, c + w)
                }
                // Zero width.
                2 => {
                    let v = rng.range(-1.0, 1.0) * pow10(rng.range(-20.0, 20.0) as i32);
                    (v, v)
                }
                // Everyday engineering ranges.
                3 => (rng.range(-10.0, 10.0), rng.range(-10.0, 100.0)),
                // Extremes of the supported magnitude.
                _ => (-rng.uniform() * 1e300, rng.uniform() * 1e300),
            };
            assert_nice_ticks(a, b);
        }
        for (a, b) in [
            (0.0, 0.0),
            (5.0, 5.0),
            (-3.0, -3.0),
            (1e-12, 1e-12),
            (10.0, 0.0),
            (0.0, 1.0),
            (0.3, 0.7),
            (-1e-300, 1e-300),
            (1e300, 1e300),
            (0.1, 0.30000000000000004),
        ] {
            assert_nice_ticks(a, b);
        }
        // Non-finite input falls back to [0, 1] instead of producing non-finite ticks.
        for (a, b) in [(f64::NAN, 1.0), (0.0, f64::INFINITY)] {
            let t = nice_ticks(a, b);
            assert_eq!((t.values[0], *t.values.last().unwrap()), (0.0, 1.0));
        }
    }

    #[test]
    fn known_ranges_give_the_textbook_ticks() {
        assert_eq!(nice_ticks(0.0, 1.0).values.len(), 6); // 0, 0.2, … 1
        assert_eq!(
            nice_ticks(0.0, 1.0).labels(),
            ["0", "0.2", "0.4", "0.6", "0.8", "1.0"]
        );
        assert_eq!(
            nice_ticks(0.0, 100.0).labels(),
            ["0", "20", "40", "60", "80", "100"]
        );
        assert_eq!(nice_ticks(0.0, 2.5e-6).labels()[1], "5e-7");
    }

    /// A chart's corners land on the drawn frame's corners: checked on the plan and on the
    /// document, where a series through the fixed range's corners must start and end on the
    /// frame rectangle.
    #[test]
    fn range_corners_map_to_frame_corners() {
        for (log_x, log_y) in [(false, false), (true, false), (false, true), (true, true)] {
            let (y0, y1) = if log_y { (1e-3, 7.0) } else { (-3.0, 7.0) };
            let chart = LineChart::new("corners")
                .x_label("x")
                .y_label("y")
                .log_x(log_x)
                .log_y(log_y)
                .x_range(0.5, 20.0)
                .y_range(y0, y1)
                .series(Series::new("s", vec![(0.5, y0), (20.0, y1)]));
            let plan = chart.plan().expect("has data");
            let r = plan.rect;
            assert_eq!(plan.x.to_px(0.5), r.x);
            assert_eq!(plan.x.to_px(20.0), r.right());
            assert_eq!(plan.y.to_px(y0), r.bottom());
            assert_eq!(plan.y.to_px(y1), r.y);
            // Mid-point is in the middle (linear) or at the geometric mean (log).
            let mid = if log_x { (0.5f64 * 20.0).sqrt() } else { 10.25 };
            assert!((plan.x.to_px(mid) - (r.x + r.w / 2.0)).abs() < 1e-9);

            let svg = chart.to_svg();
            let frame = format!(
                "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\"",
                N(r.x),
                N(r.y),
                N(r.w),
                N(r.h)
            );
            assert!(svg.contains(&frame), "frame {frame} missing");
            let path = format!(
                "d=\"M{},{}L{},{}\"",
                N(r.x),
                N(r.bottom()),
                N(r.right()),
                N(r.y)
            );
            assert!(svg.contains(&path), "path {path} missing");
        }
        // Auto ranges: the data-driven axis ends (nice ticks) are the frame edges too.
        let chart = LineChart::new("auto").series(Series::new("s", vec![(0.13, 2.2), (9.7, 8.1)]));
        let plan = chart.plan().unwrap();
        assert_eq!(plan.x.to_px(plan.x.min), plan.rect.x);
        assert_eq!(plan.x.to_px(plan.x.max), plan.rect.right());
        assert_eq!(plan.y.to_px(plan.y.min), plan.rect.bottom());
        assert_eq!(plan.y.to_px(plan.y.max), plan.rect.y);
        assert!(plan.x.min <= 0.13 && plan.x.max >= 9.7);
    }

    #[test]
    fn non_finite_data_never_reaches_the_output() {
        let (nan, inf) = (f64::NAN, f64::INFINITY);
        let pts = vec![
            (0.0, 1.0),
            (1.0, nan),
            (2.0, 2.0),
            (inf, 3.0),
            (3.0, -inf),
            (4.0, 1.5),
            (5.0, 0.5),
        ];
        let line = LineChart::new("gaps")
            .series(Series::new("a", pts.clone()).style(SeriesStyle::LineMarkers))
            .series(Series::new("b", pts.clone()).style(SeriesStyle::StepPost))
            .band(Band::new(nan, 1.0, "bad band"))
            .band(Band::new(0.5, 1.0, "ok").opacity(nan))
            .band(Band::new(1.2, inf, "open-ended"))
            .hline(RefLine::new(inf, "bad"))
            .vline(RefLine::new(nan, "bad"))
            .x_range(nan, 3.0)
            .to_svg();
        let doc = assert_valid_svg(&line, DEFAULT_WIDTH_PX, DEFAULT_HEIGHT_PX);
        // The finite points are still drawn: 4 of the 7 are finite, one circle each.
        let circles = doc
            .attrs
            .iter()
            .filter(|(e, a, _)| e == "circle" && a == "cx")
            .count();
        assert_eq!(circles, 4 + 1, "4 markers + 1 legend marker");

        let log = LineChart::new("log")
            .log_x(true)
            .series(Series::new(
                "s",
                vec![
                    (-1.0, 1.0),
                    (0.0, 1.0),
                    (1.0, 2.0),
                    (10.0, nan),
                    (100.0, 3.0),
                ],
            ))
            .vline(RefLine::new(-5.0, "negative"))
            .to_svg();
        assert_valid_svg(&log, DEFAULT_WIDTH_PX, DEFAULT_HEIGHT_PX);

        let bar = BarChart::new("bars")
            .categories(["a", "b", "c"])
            .group(BarGroup::new("g", vec![1.0, nan, inf]).errors(vec![
                (nan, 1.0),
                (0.5, 1.5),
                (0.0, inf),
            ]))
            .ranges("r", vec![Some((nan, 1.0)), Some((0.2, 0.4)), None])
            .to_svg();
        assert_valid_svg(&bar, DEFAULT_WIDTH_PX, DEFAULT_HEIGHT_PX);

        let boxes = BoxChart::new("boxes")
            .category("a", vec![1.0, nan, 2.0, inf, 3.0, -inf])
            .points(true)
            .band(Band::new(nan, inf, "bad"))
            .to_svg();
        assert_valid_svg(&boxes, DEFAULT_WIDTH_PX, DEFAULT_HEIGHT_PX);

        let heat = Heatmap::new("heat")
            .values(vec![vec![1.0, nan], vec![inf, 4.0, 5.0]])
            .scale(nan, 3.0)
            .to_svg();
        let doc = assert_valid_svg(&heat, DEFAULT_WIDTH_PX, DEFAULT_HEIGHT_PX);
        assert_eq!(
            doc.texts.iter().filter(|t| *t == "–").count(),
            3,
            "nan, inf, missing cell"
        );
    }

    #[test]
    fn text_is_escaped_everywhere() {
        let nasty = "a<b & \"c\" 'd'>\u{1}";
        let escaped = "a&lt;b &amp; &quot;c&quot; &apos;d&apos;&gt;";
        assert_eq!(escape_xml(nasty), escaped);
        let charts = [
            LineChart::new(nasty)
                .x_label(nasty)
                .y_label(nasty)
                .series(Series::new(nasty, vec![(0.0, 1.0), (1.0, 2.0)]))
                .band(Band::new(1.0, 1.5, nasty))
                .hline(RefLine::new(1.2, nasty))
                .vline(RefLine::new(0.5, nasty))
                .to_svg(),
            BarChart::new(nasty)
                .categories([nasty])
                .group(BarGroup::new(nasty, vec![1.0]))
                .ranges(nasty, vec![Some((0.5, 1.5))])
                .to_svg(),
            BoxChart::new(nasty)
                .y_label(nasty)
                .category(nasty, vec![1.0, 2.0])
                .band(Band::new(1.0, 2.0, nasty))
                .to_svg(),
            Heatmap::new(nasty)
                .rows([nasty])
                .columns([nasty])
                .row_label(nasty)
                .column_label(nasty)
                .values(vec![vec![1.0]])
                .to_svg(),
            LineChart::new(nasty).x_label(nasty).to_svg(), // "no data" path
        ];
        for svg in charts {
            let doc = assert_valid_svg(&svg, DEFAULT_WIDTH_PX, DEFAULT_HEIGHT_PX);
            assert!(svg.contains(escaped), "{svg}");
            assert!(!svg.contains("a<b") && !svg.contains('\u{1}'));
            // The decoded text is what the user wrote (minus the forbidden control character);
            // the title element and the visible title both carry it.
            let decoded = nasty.trim_end_matches('\u{1}');
            assert!(doc.texts.iter().filter(|t| t.as_str() == decoded).count() >= 2);
        }
    }

    #[test]
    fn decimation_keeps_extremes_and_bounds_the_count() {
        let n = 100_000;
        let mut pts: Vec<(f64, f64)> = (0..n)
            .map(|i| {
                let t = i as f64 * 1e-4;
                (t, (t * 60.0).sin() + 0.3 * (t * 1700.0).sin())
            })
            .collect();
        // One-sample spikes, the kind a wheel flat produces, must survive.
        pts[31_337].1 = 9.0;
        pts[77_777].1 = -7.5;
        let out = decimate_min_max(&pts, 600, MAX_POINTS_PER_SERIES);
        assert!(out.len() <= MAX_POINTS_PER_SERIES, "{} points", out.len());
        assert!(out.len() < n / 10);
        assert!(out.contains(&pts[31_337]) && out.contains(&pts[77_777]));
        assert!(out.windows(2).all(|w| w[0].0 < w[1].0), "order kept");
        assert!(
            out.contains(&pts[0]) && out.contains(&pts[n - 1]),
            "ends kept"
        );

        // Unsorted x (a scatter) still obeys the budget and keeps the extremes.
        let mut rng = Rng(7);
        let mut scatter: Vec<(f64, f64)> = (0..n).map(|_| (rng.uniform(), rng.uniform())).collect();
        scatter[5].1 = 2.0;
        scatter[99_000].1 = -1.0;
        let out = decimate_min_max(&scatter, 600, MAX_POINTS_PER_SERIES);
        assert!(out.len() <= MAX_POINTS_PER_SERIES);
        assert!(out.contains(&scatter[5]) && out.contains(&scatter[99_000]));

        // Through the chart: the path holds at most the budget, and the spikes set the y range.
        let chart = LineChart::new("history").series(Series::new("a", pts.clone()));
        let plan = chart.plan().unwrap();
        assert!(plan.y.min <= -7.5 && plan.y.max >= 9.0);
        let svg = chart.to_svg();
        let doc = assert_valid_svg(&svg, DEFAULT_WIDTH_PX, DEFAULT_HEIGHT_PX);
        let d = &doc
            .attrs
            .iter()
            .find(|(e, a, _)| e == "path" && a == "d")
            .unwrap()
            .2;
        let drawn = d.matches(['M', 'L']).count();
        assert!(drawn <= MAX_POINTS_PER_SERIES, "{drawn} points drawn");
        let spike = format!(
            "{},{}",
            N(plan.x.to_px(pts[31_337].0)),
            N(plan.y.to_px(9.0))
        );
        assert!(d.contains(&spike), "spike {spike} lost");
    }

    #[test]
    fn quantiles_and_jitter() {
        let v: Vec<f64> = (0..=100).map(f64::from).collect();
        let s = box_stats(&v).unwrap();
        assert_eq!(
            (s.p05, s.q1, s.median, s.q3, s.p95),
            (5.0, 25.0, 50.0, 75.0, 95.0)
        );
        // Type 7 interpolates: quartiles of 1..=4 are 1.75 and 3.25.
        let s = box_stats(&[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert_eq!((s.q1, s.median, s.q3), (1.75, 2.5, 3.25));
        assert_eq!(box_stats(&[2.0]).unwrap().p95, 2.0);
        assert!((0..1000).all(|i| (-0.5..0.5).contains(&jitter(i))));
        let chart = BoxChart::new("j")
            .category("a", (0..40).map(f64::from).collect())
            .points(true);
        assert_eq!(chart.to_svg(), chart.to_svg(), "deterministic");
    }

    #[test]
    fn heatmap_scale_runs_white_to_dark_blue() {
        assert_eq!(blues(0.0), Rgb::new(255, 255, 255));
        assert_eq!(blues(1.0), BLUES[2].1);
        assert_eq!(blues(f64::NAN), Rgb::new(255, 255, 255));
        // Darker with every step: the sum of channels falls monotonically.
        let lum = |c: Rgb| u32::from(c.r) + u32::from(c.g) + u32::from(c.b);
        assert!(
            (0..100).all(|i| lum(blues(i as f64 / 100.0)) >= lum(blues((i + 1) as f64 / 100.0)))
        );
        let svg = Heatmap::new("h").values(vec![vec![0.0, 10.0]]).to_svg();
        assert!(
            svg.contains("fill=\"#ffffff\" stroke=\"#ffffff\""),
            "min cell is white"
        );
        assert!(
            svg.contains(&format!("fill=\"{}\" stroke", BLUES[2].1)),
            "max cell is dark blue"
        );
    }

    #[test]
    fn legend_labels_wrap_without_losing_short_ones() {
        assert_eq!(wrap_words("B11", 26, 2), ["B11"]);
        assert_eq!(wrap_words("", 26, 2), [""]);
        assert_eq!(
            wrap_words("measured min–max (normal operating area)", 26, 2),
            ["measured min–max (normal", "operating area)"]
        );
        let long = wrap_words(
            "one two three four five six seven eight nine ten eleven twelve",
            10,
            2,
        );
        assert_eq!(long.len(), 2);
        assert!(long[1].ends_with('…'));
        assert!(wrap_words(&"x".repeat(100), 10, 2)[0].chars().count() <= 15);
    }

    #[test]
    fn log_axis_labels_decades() {
        let axis = Axis::log(
            Extent {
                min: 0.3,
                max: 80.0,
            },
            None,
        );
        assert_eq!((axis.min, axis.max), (0.2, 100.0));
        let labels: Vec<&str> = axis
            .ticks
            .iter()
            .filter_map(|t| t.label.as_deref())
            .collect();
        assert_eq!(labels, ["1", "10", "100"]);
        let narrow = Axis::log(Extent { min: 3.0, max: 4.0 }, Some((3.0, 4.0)));
        assert!(narrow.ticks.iter().filter(|t| t.label.is_some()).count() >= 2);
    }
}
