//! Per-realization distributions of the sweep: a fixed number, uniform, or lognormal.
//!
//! Validation checks what is drawn, not only the parameters: a uniform's bounds lie in the
//! allowed range, and so does a lognormal's +4σ point ([`Dist::upper_bound`]); a draw beyond it
//! (probability 3·10⁻⁵) is clamped to the range by the plan, the one truncation rule.

use serde::{Deserialize, Serialize};

use super::{range, ScenarioError};

/// A standard normal number from two independent uniforms in [0, 1) (Box–Muller).
pub fn standard_normal(u: f64, u2: f64) -> f64 {
    (-2.0 * (1.0 - u).ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// `x = 1.7`, `x = {dist = "uniform", min = 1.2, max = 2.2}` or
/// `x = {dist = "lognormal", median = 1.6, cv = 0.15}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Dist {
    Fixed(f64),
    Tagged(Tagged),
}

/// The table forms of [`Dist`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "dist", rename_all = "lowercase", deny_unknown_fields)]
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

    /// Checks the parameters (values must stay inside (lo, hi]).
    pub fn validate(&self, key: &str, lo: f64, hi: f64) -> Result<(), ScenarioError> {
        self.validate_in(key, lo, false, hi)
    }

    /// Checks the parameters of a quantity that may be zero (values inside [0, hi]).
    pub fn validate_from_zero(&self, key: &str, hi: f64) -> Result<(), ScenarioError> {
        self.validate_in(key, 0.0, true, hi)
    }

    /// Checks the parameters of a quantity in the closed range [lo, hi] (a lognormal's median
    /// still above lo).
    pub fn validate_closed(&self, key: &str, lo: f64, hi: f64) -> Result<(), ScenarioError> {
        self.validate_in(key, lo, true, hi)
    }

    fn validate_in(
        &self,
        key: &str,
        lo: f64,
        inclusive: bool,
        hi: f64,
    ) -> Result<(), ScenarioError> {
        match self {
            Dist::Fixed(x) => range(key, *x, lo, inclusive, hi),
            Dist::Tagged(Tagged::Uniform { min, max }) => {
                range(&format!("{key}.min"), *min, lo, inclusive, hi)?;
                range(&format!("{key}.max"), *max, lo, inclusive, hi)?;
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
                range(&format!("{key}.median"), *median, lo, false, hi)?;
                range(&format!("{key}.cv"), *cv, 0.0, true, 2.0)?;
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

/// Checks a distribution table (`{dist = "uniform", min, max}` or `{dist = "lognormal",
/// median, cv}`) so that a wrong shape names its key instead of failing in serde; whole
/// numbers are taken as floats.
pub(super) fn check_dist_table(full: &str, t: &mut toml::Table) -> Result<(), ScenarioError> {
    let fields: &[&str] = match t.get("dist").and_then(|d| d.as_str()) {
        Some("uniform") => &["min", "max"],
        Some("lognormal") => &["median", "cv"],
        Some(other) => {
            return Err(ScenarioError::Range {
                key: format!("{full}.dist"),
                value: format!("{other:?}"),
                allowed: "allowed: \"uniform\" (min, max) or \"lognormal\" (median, cv)".into(),
            })
        }
        None => {
            return Err(ScenarioError::Range {
                key: full.into(),
                value: toml::Value::Table(t.clone()).to_string(),
                allowed: "allowed: a number, {dist = \"uniform\", min = …, max = …} or \
                          {dist = \"lognormal\", median = …, cv = …}"
                    .into(),
            })
        }
    };
    for (k, v) in t.iter_mut() {
        if k == "dist" {
            continue;
        }
        if !fields.contains(&k.as_str()) {
            return Err(ScenarioError::Range {
                key: format!("{full}.{k}"),
                value: v.to_string(),
                allowed: format!(
                    "allowed keys of this distribution: dist, {}",
                    fields.join(", ")
                ),
            });
        }
        match v {
            toml::Value::Integer(i) => *v = toml::Value::Float(*i as f64),
            toml::Value::Float(_) => {}
            other => {
                return Err(ScenarioError::Range {
                    key: format!("{full}.{k}"),
                    value: other.to_string(),
                    allowed: "allowed: a number".into(),
                })
            }
        }
    }
    for f in fields {
        if !t.contains_key(*f) {
            return Err(ScenarioError::Range {
                key: format!("{full}.{f}"),
                value: "missing".into(),
                allowed: format!("this distribution needs {}", fields.join(" and ")),
            });
        }
    }
    Ok(())
}
