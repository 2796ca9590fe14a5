//! Named features: linear combinations of measurement points (`[features]`, e.g.
//! `roll1 = "B11 - B12"`, `pitch = "0.5*B11 + 0.5*B12 - 0.5*B21 - 0.5*B22"`), whose RMS per
//! window the sweep writes beside the point columns from the window covariance; and, as
//! tables, band-limited RMS (`{ expr = "B11 - B12", band_hz = [4.0, 9.0] }`), correlations
//! (`{ corr = ["B21", "B22"] }`, optionally with `band_hz`) and ratios of two RMS values
//! (`{ ratio = ["B11", "Bw11"], band_hz = [4.0, 9.0] }`).
//!
//! Owns the expression syntax, the table forms, their parser, the checks of a band against the
//! step and the window, and the built-in defaults of each model. Must not compute anything from
//! data (a combination's mean square is `engine::combination_mean_square`; the band filter is
//! `engine::band`).
//!
//! Syntax: `[sign] term { (+|-) term }`, a term being `POINT`, `NUMBER*POINT` or `NUMBER POINT`,
//! with NUMBER a decimal such as `0.5`, `2` or `1e-3` and POINT a point name of the sweep's model;
//! spaces are free between tokens. A point named twice adds its coefficients; a combination whose coefficients
//! are all zero is refused. A table holds exactly one of `expr` (an expression), `corr` or
//! `ratio` (two expressions each) and optionally `band_hz = [f1, f2]` (Hz, 0 < f1 < f2 below the
//! Nyquist frequency, lower edge and width at least 1/window).

use std::collections::BTreeMap;
use std::fmt;

use serde::de::{MapAccess, Visitor};
use serde::{Deserialize, Serialize};

use super::de::{Checked, Raw};
use crate::model::ModelKind;

/// Smallest and largest non-zero coefficient of a term.
pub const MIN_COEFFICIENT: f64 = 1e-6;
pub const MAX_COEFFICIENT: f64 = 1e6;

/// The syntax, for messages.
pub const SYNTAX: &str = "a linear combination of points such as \"B11 - B12\", \
                          \"0.5*B11 + 0.5*B12 - B3\" or \"-2 Bw11 + Bw21\"";

/// What a feature column holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// The window RMS of a combination (m/s²).
    Rms,
    /// Σxy / √(Σx² Σy²) of two combinations over the window, in [−1, 1].
    Correlation,
    /// The RMS of one combination over that of another (dimensionless, ≥ 0).
    Ratio,
}

/// One named feature, resolved against a model's points.
#[derive(Debug, Clone, PartialEq)]
pub struct Feature {
    pub name: String,
    /// The expression as written (a table's TOML text).
    pub expr: String,
    pub kind: Kind,
    /// (point index, coefficient), each point once, in point order: the combination (the first
    /// of the two of a correlation or ratio).
    pub terms: Vec<(usize, f64)>,
    /// The second combination of a correlation or ratio (empty for an RMS).
    pub other: Vec<(usize, f64)>,
    /// The band-pass (Hz) the combinations go through, if any.
    pub band_hz: Option<[f64; 2]>,
}

impl Feature {
    /// Every point the feature reads, ascending, each once.
    pub fn points(&self) -> Vec<usize> {
        let mut p: Vec<usize> = self.terms.iter().chain(&self.other).map(|t| t.0).collect();
        p.sort_unstable();
        p.dedup();
        p
    }
}

/// A feature as the scenario writes it: an expression string or a table.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Spec {
    Expr(String),
    Table(SpecTable),
}

/// The table form of a feature (its shape checked as it is read).
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct SpecTable {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub expr: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub corr: Option<Vec<String>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ratio: Option<Vec<String>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub band_hz: Option<Vec<f64>>,
}

/// The table keys, for messages.
pub const TABLE_SYNTAX: &str = "{ expr = \"B11 - B12\", band_hz = [4.0, 9.0] }, \
                                { corr = [\"B21\", \"B22\"] } or { ratio = [\"B11\", \"Bw11\"], \
                                band_hz = [4.0, 9.0] } (band_hz optional)";

impl<'de> Deserialize<'de> for Spec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(SpecVisitor)
    }
}

/// Reads a `[features]` value: a string, or a table of [`SpecTable`]'s keys with exactly one of
/// expr, corr, ratio (each sub-key's refusal raised while it is read, so its path names it).
struct SpecVisitor;

impl<'de> Visitor<'de> for SpecVisitor {
    type Value = Spec;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "a string ({SYNTAX}) or a table ({TABLE_SYNTAX})")
    }
    fn visit_str<E>(self, s: &str) -> Result<Spec, E> {
        Ok(Spec::Expr(s.to_string()))
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Spec, A::Error> {
        let mut t = SpecTable::default();
        let two = |k: &str, raw: Raw| {
            raw.list_of(2, |e| e.as_str().map(str::to_string))
                .ok_or_else(|| format!("{k} takes two expressions, e.g. [\"B21\", \"B22\"]"))
        };
        while let Some(key) = map.next_key::<String>()? {
            match key.as_str() {
                "expr" => {
                    t.expr = Some(map.next_value_seed(Checked(|raw: Raw| {
                        raw.as_str()
                            .map(str::to_string)
                            .ok_or_else(|| format!("expr takes a string: {SYNTAX}"))
                    }))?)
                }
                "corr" => t.corr = Some(map.next_value_seed(Checked(|raw| two("corr", raw)))?),
                "ratio" => t.ratio = Some(map.next_value_seed(Checked(|raw| two("ratio", raw)))?),
                "band_hz" => {
                    t.band_hz = Some(map.next_value_seed(Checked(|raw: Raw| {
                        raw.list_of(2, Raw::as_number)
                            .ok_or_else(|| "band_hz takes two numbers [f1, f2] in Hz".to_string())
                    }))?)
                }
                other => {
                    let why = format!(
                        "unknown key {other:?} of a feature table; allowed: expr, corr, ratio, \
                         band_hz"
                    );
                    map.next_value_seed(Checked(|_| Err::<(), _>(why)))?;
                }
            }
        }
        let forms = [t.expr.is_some(), t.corr.is_some(), t.ratio.is_some()];
        if forms.iter().filter(|f| **f).count() != 1 {
            return Err(serde::de::Error::custom(format!(
                "a feature table holds exactly one of expr, corr, ratio; e.g. {TABLE_SYNTAX}"
            )));
        }
        Ok(Spec::Table(t))
    }
}

/// What a band is checked against: the step and the shortest window of the sweep (s).
#[derive(Debug, Clone, Copy)]
pub struct BandLimits {
    pub dt_s: f64,
    pub window_s: f64,
}

/// The built-in features of each model (used where the scenario has no `[features]` section).
/// 20-DOF: the front bogie frame's roll above each wheelset (left minus right) and its pitch,
/// the twist at the axle boxes (the frame is rigid: its own B11 − B12 − B21 + B22 is zero), the
/// axle boxes' left-minus-right differences, front minus rear bogie bounce, and the carbody's
/// front minus rear. 25-DOF: the same for each bogie. 15-DOF (no roll): pitch, front/rear and
/// carbody.
pub fn defaults(model: ModelKind) -> &'static [(&'static str, &'static str)] {
    match model {
        ModelKind::Dof20 => &[
            ("roll1", "B11 - B12"),
            ("roll2", "B21 - B22"),
            ("pitch", "0.5*B11 + 0.5*B12 - 0.5*B21 - 0.5*B22"),
            // The frame is rigid, so B11 − B12 − B21 + B22 is identically zero; the twist is the
            // wheelsets' (the track's), seen at the axle boxes.
            ("twist", "Bw11 - Bw12 - Bw21 + Bw22"),
            ("box_roll1", "Bw11 - Bw12"),
            ("box_roll2", "Bw21 - Bw22"),
            (
                "front_rear",
                "0.25*B11 + 0.25*B12 + 0.25*B21 + 0.25*B22 - 0.5*B3 - 0.5*B4",
            ),
            ("carbody_pitch", "C1 - C2"),
        ],
        ModelKind::Dof25 => &[
            ("roll1", "B11 - B12"),
            ("roll2", "B21 - B22"),
            ("pitch", "0.5*B11 + 0.5*B12 - 0.5*B21 - 0.5*B22"),
            ("twist", "Bw11 - Bw12 - Bw21 + Bw22"),
            ("box_roll1", "Bw11 - Bw12"),
            ("box_roll2", "Bw21 - Bw22"),
            ("roll3", "B31 - B32"),
            ("roll4", "B41 - B42"),
            ("rear_pitch", "0.5*B31 + 0.5*B32 - 0.5*B41 - 0.5*B42"),
            ("rear_twist", "Bw31 - Bw32 - Bw41 + Bw42"),
            ("box_roll3", "Bw31 - Bw32"),
            ("box_roll4", "Bw41 - Bw42"),
            (
                "front_rear",
                "0.25*B11 + 0.25*B12 + 0.25*B21 + 0.25*B22 - 0.25*B31 - 0.25*B32 - 0.25*B41 \
                 - 0.25*B42",
            ),
            ("carbody_pitch", "C1 - C2"),
        ],
        ModelKind::Dof15 => &[
            ("pitch", "B1 - B2"),
            ("front_rear", "0.5*B1 + 0.5*B2 - 0.5*B3 - 0.5*B4"),
            ("carbody_pitch", "C1 - C2"),
        ],
    }
}

/// The bogie-mode band of the built-in band-limited features (Hz): the front bogie's bounce
/// (≈ 5.8 Hz), roll (≈ 7.3 Hz) and pitch (≈ 7.5 Hz) in this model, with room either side.
pub const BOGIE_BAND_HZ: [f64; 2] = [4.0, 9.0];

/// The built-in band-limited family of each model (20-DOF only), in [`BOGIE_BAND_HZ`]: the
/// front frame points (`band_B11` …) and the left/right differences (`band_roll1`,
/// `band_roll2`), the frame-to-frame correlation along each side (`corr_left` = B11 with B21,
/// `corr_right` = B12 with B22), and the frame-over-axle-box transmissibility above each wheel
/// (`trans11` = B11/Bw11 … `trans22`).
pub fn band_defaults(model: ModelKind) -> Vec<(&'static str, Spec)> {
    let band = Some(BOGIE_BAND_HZ.to_vec());
    let rms = |e: &str| {
        Spec::Table(SpecTable {
            expr: Some(e.into()),
            band_hz: band.clone(),
            ..SpecTable::default()
        })
    };
    let two = |a: &str, b: &str| Some(vec![a.to_string(), b.to_string()]);
    let corr = |a: &str, b: &str| {
        Spec::Table(SpecTable {
            corr: two(a, b),
            band_hz: band.clone(),
            ..SpecTable::default()
        })
    };
    let ratio = |a: &str, b: &str| {
        Spec::Table(SpecTable {
            ratio: two(a, b),
            band_hz: band.clone(),
            ..SpecTable::default()
        })
    };
    match model {
        ModelKind::Dof20 => vec![
            ("band_B11", rms("B11")),
            ("band_B12", rms("B12")),
            ("band_B21", rms("B21")),
            ("band_B22", rms("B22")),
            ("band_roll1", rms("B11 - B12")),
            ("band_roll2", rms("B21 - B22")),
            ("corr_left", corr("B11", "B21")),
            ("corr_right", corr("B12", "B22")),
            ("trans11", ratio("B11", "Bw11")),
            ("trans12", ratio("B12", "Bw12")),
            ("trans21", ratio("B21", "Bw21")),
            ("trans22", ratio("B22", "Bw22")),
        ],
        // The 25-DOF model has no built-in band features yet (its own features are in `[features]`).
        ModelKind::Dof15 | ModelKind::Dof25 => Vec::new(),
    }
}

/// Every built-in feature of `model`: [`defaults`] then [`band_defaults`], the bands checked
/// against `limits` where given.
pub fn builtin(
    model: ModelKind,
    limits: Option<BandLimits>,
) -> Result<Vec<Feature>, (String, String, String)> {
    let mut out = resolve(defaults(model).iter().copied(), model)?;
    let band = band_defaults(model);
    out.extend(resolve_specs(
        band.iter().map(|(n, s)| (*n, s)),
        model,
        limits,
    )?);
    Ok(out)
}

/// Whether `name` can name a feature: a letter or `_` first, then letters, digits and `_`.
pub fn valid_name(name: &str) -> bool {
    let mut c = name.chars();
    matches!(c.next(), Some(ch) if ch.is_ascii_alphabetic() || ch == '_')
        && c.all(|ch| ch.is_ascii_alphanumeric() || ch == '_')
}

/// Parses `expr` against `points`; the error says what is wrong (the caller names the key).
pub fn parse(expr: &str, points: &[&str]) -> Result<Vec<(usize, f64)>, String> {
    let s: Vec<char> = expr.chars().collect();
    let skip = |i: &mut usize| {
        while *i < s.len() && s[*i].is_whitespace() {
            *i += 1;
        }
    };
    if s.iter().all(|c| c.is_whitespace()) {
        return Err("empty".into());
    }
    let mut coef = vec![0.0; points.len()];
    let mut used = vec![false; points.len()];
    let mut i = 0;
    let mut first = true;
    skip(&mut i);
    while i < s.len() {
        // Sign: required between terms, optional before the first.
        let mut sign = 1.0;
        match s[i] {
            '+' => i += 1,
            '-' => {
                sign = -1.0;
                i += 1
            }
            _ if first => {}
            c => return Err(format!("expected + or - before {c:?}")),
        }
        first = false;
        skip(&mut i);
        // Optional number.
        let start = i;
        while i < s.len()
            && (s[i].is_ascii_digit()
                || s[i] == '.'
                || ((s[i] == 'e' || s[i] == 'E') && i > start && i + 1 < s.len() && {
                    let n = s[i + 1];
                    n.is_ascii_digit() || n == '-' || n == '+'
                })
                || ((s[i] == '-' || s[i] == '+') && i > start && matches!(s[i - 1], 'e' | 'E')))
        {
            i += 1;
        }
        let mut value = 1.0;
        if i > start {
            let text: String = s[start..i].iter().collect();
            value = text
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("{text:?} is not a number"))?;
            // A mean square grows with the coefficient's square: beyond this the RMS column
            // would overflow (or lose every digit) for any realistic acceleration.
            if value != 0.0 && !(MIN_COEFFICIENT..=MAX_COEFFICIENT).contains(&value) {
                return Err(format!(
                    "coefficient {text} is outside the allowed {MIN_COEFFICIENT:e} ..= \
                     {MAX_COEFFICIENT:e} (or 0)"
                ));
            }
            skip(&mut i);
            if i < s.len() && s[i] == '*' {
                i += 1;
                skip(&mut i);
            }
        }
        // Point name.
        let start = i;
        while i < s.len() && (s[i].is_ascii_alphanumeric() || s[i] == '_') {
            i += 1;
        }
        if i == start {
            return Err(match s.get(i) {
                Some(c) => format!("expected a point name at {c:?}"),
                None => "expected a point name at the end".into(),
            });
        }
        let name: String = s[start..i].iter().collect();
        let p = points.iter().position(|q| *q == name).ok_or_else(|| {
            format!(
                "no point {name:?} in this model (its points: {})",
                points.join(", ")
            )
        })?;
        coef[p] += sign * value;
        used[p] = true;
        skip(&mut i);
    }
    let terms: Vec<(usize, f64)> = (0..points.len())
        .filter(|&p| used[p] && coef[p] != 0.0)
        .map(|p| (p, coef[p]))
        .collect();
    if terms.is_empty() {
        return Err("every coefficient is zero".into());
    }
    Ok(terms)
}

/// Resolves (name, expression) pairs against `model`'s points; the error names the feature
/// (`features.NAME`), its expression and the allowed syntax.
pub fn resolve<'a>(
    pairs: impl IntoIterator<Item = (&'a str, &'a str)>,
    model: ModelKind,
) -> Result<Vec<Feature>, (String, String, String)> {
    let specs: Vec<(&str, Spec)> = pairs
        .into_iter()
        .map(|(n, e)| (n, Spec::Expr(e.to_string())))
        .collect();
    resolve_specs(specs.iter().map(|(n, s)| (*n, s)), model, None)
}

/// Resolves (name, spec) pairs against `model`'s points, each band checked against `limits`
/// (where given); the error is (`features.NAME`, the value as written, what is wrong and what
/// is allowed).
pub fn resolve_specs<'a>(
    pairs: impl IntoIterator<Item = (&'a str, &'a Spec)>,
    model: ModelKind,
    limits: Option<BandLimits>,
) -> Result<Vec<Feature>, (String, String, String)> {
    let points = model.point_names();
    let mut out: Vec<Feature> = Vec::new();
    for (name, spec) in pairs {
        let key = format!("features.{name}");
        let written = match spec {
            Spec::Expr(e) => format!("{e:?}"),
            Spec::Table(t) => toml::Value::try_from(t)
                .map(|v| v.to_string())
                .unwrap_or_default(),
        };
        let bad = |why: String| (key.clone(), written.clone(), why);
        if !valid_name(name) {
            return Err(bad(
                "a feature name is a letter or _ then letters, digits or _".into(),
            ));
        }
        if points.contains(&name) || crate::runs_csv::LEADING_COLUMNS.contains(&name) {
            return Err(bad(format!(
                "{name:?} is already a column of runs.csv; choose another name"
            )));
        }
        // A point of the other model too: an analysis reads B1 or B11 as that point.
        let other = [ModelKind::Dof15, ModelKind::Dof20]
            .into_iter()
            .find(|m| m.point_names().contains(&name));
        if let Some(m) = other {
            return Err(bad(format!(
                "{name:?} is a measurement point of the {}-DOF model; a feature may not take a \
                 point's name: choose another name",
                m.label()
            )));
        }
        let combination = |expr: &str| {
            parse(expr, points).map_err(|why| {
                bad(format!(
                    "{expr:?}: {why}; allowed: {SYNTAX} ({}-DOF model)",
                    model.label()
                ))
            })
        };
        let (kind, exprs, band) = match spec {
            Spec::Expr(e) => (Kind::Rms, vec![e.as_str()], None),
            Spec::Table(t) => {
                let (kind, exprs) = match (&t.expr, &t.corr, &t.ratio) {
                    (Some(e), None, None) => (Kind::Rms, vec![e.as_str()]),
                    (None, Some(c), None) if c.len() == 2 => {
                        (Kind::Correlation, c.iter().map(String::as_str).collect())
                    }
                    (None, None, Some(r)) if r.len() == 2 => {
                        (Kind::Ratio, r.iter().map(String::as_str).collect())
                    }
                    _ => {
                        return Err(bad(format!(
                            "a feature table holds exactly one of expr, corr (two expressions), \
                             ratio (two expressions); e.g. {TABLE_SYNTAX}"
                        )))
                    }
                };
                let band = match &t.band_hz {
                    None => None,
                    Some(b) if b.len() == 2 => Some([b[0], b[1]]),
                    Some(_) => return Err(bad("band_hz takes two numbers [f1, f2] in Hz".into())),
                };
                (kind, exprs, band)
            }
        };
        let terms = combination(exprs[0])?;
        let other = match exprs.get(1) {
            Some(e) => combination(e)?,
            None => Vec::new(),
        };
        if let (Some(b), Some(l)) = (band, limits) {
            if let Some(why) = crate::engine::band::band_problem(b, l.dt_s, l.window_s) {
                return Err(bad(format!(
                    "band_hz: {why}; allowed: 0 < f1 < f2 < {} Hz (Nyquist at run.dt_s = {} s), \
                     f1 and f2 − f1 at least 1/window ({:.4} Hz for a {} s window)",
                    0.5 / l.dt_s,
                    l.dt_s,
                    1.0 / l.window_s,
                    l.window_s
                )));
            }
        }
        out.push(Feature {
            name: name.to_string(),
            expr: match spec {
                Spec::Expr(e) => e.clone(),
                Spec::Table(_) => written.clone(),
            },
            kind,
            terms,
            other,
            band_hz: band,
        });
    }
    Ok(out)
}

/// The scenario's `[features]` map as (name, spec) pairs.
pub fn pairs(map: &BTreeMap<String, Spec>) -> impl Iterator<Item = (&str, &Spec)> {
    map.iter().map(|(k, v)| (k.as_str(), v))
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: &[&str] = &["B11", "B21", "B12", "B22", "Bw11"];

    #[test]
    fn combinations_parse_with_their_coefficients() {
        assert_eq!(parse("B11 - B12", P), Ok(vec![(0, 1.0), (2, -1.0)]));
        assert_eq!(parse("0.5*B11+0.5 * B12", P), Ok(vec![(0, 0.5), (2, 0.5)]));
        assert_eq!(parse("-2 Bw11 + B21", P), Ok(vec![(1, 1.0), (4, -2.0)]));
        assert_eq!(
            parse("1e-1*B11 + 2.5E+0*B22", P),
            Ok(vec![(0, 0.1), (3, 2.5)])
        );
        assert_eq!(parse("B11 + B11 - B21", P), Ok(vec![(0, 2.0), (1, -1.0)]));
    }

    #[test]
    fn bad_expressions_say_what_is_wrong() {
        for (e, why) in [
            ("", "empty"),
            ("B11 -", "end"),
            ("B11 B12", "expected + or -"),
            ("B11 - X9", "no point \"X9\""),
            ("B11 - B11", "zero"),
            ("0.5.5*B11", "not a number"),
            ("B11 * 2", "expected + or -"),
            ("B11 - *B12", "point name"),
        ] {
            let err = parse(e, P).expect_err(e);
            assert!(err.contains(why), "{e:?}: {err}");
        }
    }

    #[test]
    fn the_band_family_resolves_with_its_kinds() {
        let f = builtin(ModelKind::Dof20, None).expect("built-ins resolve");
        let kind = |n: &str| f.iter().find(|x| x.name == n).map(|x| x.kind);
        assert_eq!(kind("band_roll1"), Some(Kind::Rms));
        assert_eq!(kind("corr_left"), Some(Kind::Correlation));
        assert_eq!(kind("trans21"), Some(Kind::Ratio));
        assert!(f
            .iter()
            .filter(|x| x.band_hz.is_some())
            .all(|x| x.band_hz == Some(BOGIE_BAND_HZ)));
        assert_eq!(
            builtin(ModelKind::Dof15, None).unwrap().len(),
            defaults(ModelKind::Dof15).len()
        );
    }

    #[test]
    fn every_default_parses_in_its_model() {
        for m in [ModelKind::Dof15, ModelKind::Dof20] {
            let f = resolve(defaults(m).iter().copied(), m).expect("defaults parse");
            assert_eq!(f.len(), defaults(m).len());
        }
    }
}
