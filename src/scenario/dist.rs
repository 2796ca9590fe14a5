//! Per-realization distributions of the sweep: a fixed number, uniform, or lognormal.
//!
//! Validation checks what is drawn, not only the parameters: a uniform's bounds lie in the
//! allowed range, and so does a lognormal's +4σ point ([`Dist::upper_bound`]); a draw beyond it
//! (probability 3·10⁻⁵) is clamped to the range by the plan, the one truncation rule.
//!
//! Read by hand ([`Dist`]'s `Deserialize`): a number or a table keyed by `dist`, each refusal
//! naming the sub-key and what is allowed.

use std::fmt;

use serde::de::{self, MapAccess, Visitor};
use serde::{Deserialize, Serialize};

use super::bounds::{Bounds, Lower};
use super::de::{Checked, Raw};
use super::{range, ScenarioError};

/// A standard normal number from two independent uniforms in [0, 1) (Box–Muller).
pub fn standard_normal(u: f64, u2: f64) -> f64 {
    (-2.0 * (1.0 - u).ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// `x = 1.7`, `x = {dist = "uniform", min = 1.2, max = 2.2}` or
/// `x = {dist = "lognormal", median = 1.6, cv = 0.15}`.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Dist {
    Fixed(f64),
    Tagged(Tagged),
}

/// The table forms of [`Dist`].
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "dist", rename_all = "lowercase")]
pub enum Tagged {
    Uniform { min: f64, max: f64 },
    Lognormal { median: f64, cv: f64 },
}

impl Dist {
    /// The value at a uniform number `u` ∈ [0, 1) (and a second independent `u2` for the normal).
    pub fn sample(&self, u: f64, u2: f64) -> f64 {
        match self {
            Dist::Fixed(x) => *x,
            Dist::Tagged(Tagged::Uniform { min, max }) => min + (max - min) * u,
            Dist::Tagged(Tagged::Lognormal { median, cv }) => {
                // s² = ln(1 + cv²) makes cv the coefficient of variation.
                let z = standard_normal(u, u2);
                let s = (1.0 + cv * cv).ln().sqrt();
                median * (s * z).exp()
            }
        }
    }

    /// Checks the parameters: every draw inside `b` (a lognormal's median above its lower end
    /// even where the end is included).
    pub(super) fn validate_in(&self, key: &str, b: Bounds) -> Result<(), ScenarioError> {
        let hi = b.hi;
        match self {
            Dist::Fixed(x) => range(key, *x, b),
            Dist::Tagged(Tagged::Uniform { min, max }) => {
                range(&format!("{key}.min"), *min, b)?;
                range(&format!("{key}.max"), *max, b)?;
                if min > max {
                    return Err(ScenarioError::Range {
                        key: key.into(),
                        value: format!("min = {min}, max = {max}"),
                        allowed: "min must not exceed max".into(),
                    });
                }
                Ok(())
            }
            Dist::Tagged(Tagged::Lognormal { median, cv }) => {
                let median_b = Bounds {
                    lo: Lower::Above(b.lo.value()),
                    hi,
                };
                range(&format!("{key}.median"), *median, median_b)?;
                let cv_b = Bounds {
                    lo: Lower::From(0.0),
                    hi: 2.0,
                };
                range(&format!("{key}.cv"), *cv, cv_b)?;
                // The draws, not only the median, must stay in range: the +4σ point (exceeded
                // by 3 draws in 100,000) is the bound; the rarer draws beyond are clamped.
                let top = self.upper_bound();
                if top > hi {
                    return Err(ScenarioError::Range {
                        key: key.into(),
                        value: format!(
                            "median = {}, cv = {} (draws reach {}, the +4σ point)",
                            super::short_number(*median),
                            super::short_number(*cv),
                            super::short_number(top)
                        ),
                        allowed: format!(
                            "draws at most {} (lower the median or the cv)",
                            super::short_number(hi)
                        ),
                    });
                }
                Ok(())
            }
        }
    }

    /// The mean of the draws.
    pub fn mean(&self) -> f64 {
        match self {
            Dist::Fixed(x) => *x,
            Dist::Tagged(Tagged::Uniform { min, max }) => 0.5 * (min + max),
            // E[e^{sZ}] = e^{s²/2} = √(1 + cv²).
            Dist::Tagged(Tagged::Lognormal { median, cv }) => median * (1.0 + cv * cv).sqrt(),
        }
    }

    /// A value the draws practically never exceed (the lognormal's +4σ point).
    pub fn upper_bound(&self) -> f64 {
        match self {
            Dist::Fixed(x) => *x,
            Dist::Tagged(Tagged::Uniform { max, .. }) => *max,
            Dist::Tagged(Tagged::Lognormal { median, cv }) => {
                median * (4.0 * (1.0 + cv * cv).ln().sqrt()).exp()
            }
        }
    }

    /// A value the draws practically never fall below (the lognormal's −4σ point).
    pub fn lower_bound(&self) -> f64 {
        match self {
            Dist::Fixed(x) => *x,
            Dist::Tagged(Tagged::Uniform { min, .. }) => *min,
            Dist::Tagged(Tagged::Lognormal { median, cv }) => {
                median * (-4.0 * (1.0 + cv * cv).ln().sqrt()).exp()
            }
        }
    }

    /// A short description, e.g. "uniform 1.2–2.2".
    pub fn describe(&self) -> String {
        match self {
            Dist::Fixed(x) => format!("{x}"),
            Dist::Tagged(Tagged::Uniform { min, max }) => format!("uniform {min}–{max}"),
            Dist::Tagged(Tagged::Lognormal { median, cv }) => {
                format!("lognormal median {median}, cv {cv}")
            }
        }
    }
}

/// Each table form's `dist` and its two parameters, in the order they are written.
const FORMS: [(&str, [&str; 2]); 2] =
    [("uniform", ["min", "max"]), ("lognormal", ["median", "cv"])];

/// What a distribution may be, for messages.
pub(super) const SYNTAX: &str = "a number, {dist = \"uniform\", min = …, max = …} or \
                                 {dist = \"lognormal\", median = …, cv = …}";

impl<'de> Deserialize<'de> for Dist {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(DistVisitor)
    }
}

struct DistVisitor;

impl<'de> Visitor<'de> for DistVisitor {
    type Value = Dist;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "{SYNTAX}")
    }
    fn visit_i64<E>(self, x: i64) -> Result<Dist, E> {
        Ok(Dist::Fixed(x as f64))
    }
    fn visit_u64<E>(self, x: u64) -> Result<Dist, E> {
        Ok(Dist::Fixed(x as f64))
    }
    fn visit_f64<E>(self, x: f64) -> Result<Dist, E> {
        Ok(Dist::Fixed(x))
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Dist, A::Error> {
        let mut form = None;
        let mut params: Vec<(String, f64)> = Vec::new();
        // `dist` may come after the parameters, so a parameter is checked here against every
        // form and against its own form once the table is read.
        while let Some(key) = map.next_key::<String>()? {
            if key == "dist" {
                form = Some(map.next_value_seed(Checked(|raw: Raw| {
                    raw.as_str()
                        .and_then(|s| FORMS.iter().find(|f| f.0 == s))
                        .copied()
                        .ok_or_else(|| {
                            "allowed: \"uniform\" (min, max) or \"lognormal\" (median, cv)"
                                .to_string()
                        })
                }))?);
                continue;
            }
            let known = FORMS.iter().any(|(_, p)| p.contains(&key.as_str()));
            let x = map.next_value_seed(Checked(|raw: Raw| {
                if !known {
                    return Err(
                        "allowed keys of a distribution: dist, min, max (uniform) or \
                                dist, median, cv (lognormal)"
                            .to_string(),
                    );
                }
                raw.as_number()
                    .ok_or_else(|| "allowed: a number".to_string())
            }))?;
            params.push((key, x));
        }
        let Some((name, fields)) = form else {
            return Err(de::Error::custom(format!(
                "a distribution table names its dist; allowed: {SYNTAX}"
            )));
        };
        // A missing parameter first: the refusal then names it (`sweep.speed_kmh.max`, through
        // [`missing_parameter`]).
        let get = |f: &str| params.iter().find(|(k, _)| k == f).map(|p| p.1);
        let (Some(a), Some(b)) = (get(fields[0]), get(fields[1])) else {
            return Err(de::Error::custom(format!(
                "this distribution needs {} and {}",
                fields[0], fields[1]
            )));
        };
        if let Some((k, _)) = params.iter().find(|(k, _)| !fields.contains(&k.as_str())) {
            return Err(de::Error::custom(format!(
                "{k} is not a parameter of a {name} distribution; allowed keys: dist, {}",
                fields.join(", ")
            )));
        }
        Ok(Dist::Tagged(if name == "uniform" {
            Tagged::Uniform { min: a, max: b }
        } else {
            Tagged::Lognormal { median: a, cv: b }
        }))
    }
}

/// The first parameter a distribution table lacks (`max` of `{dist = "uniform", min = 1}`), so
/// that the refusal of it names the missing key's path.
pub(super) fn missing_parameter(t: &dyn toml_edit::TableLike) -> Option<&'static str> {
    let name = t.get("dist")?.as_str()?;
    let (_, fields) = FORMS.iter().find(|f| f.0 == name)?;
    fields.iter().copied().find(|f| t.get(f).is_none())
}
