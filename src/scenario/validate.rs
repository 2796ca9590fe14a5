//! [`Scenario::validate`]: every value against its range, driven by the key table
//! ([`super::keys::KEYS`]), then the rules between keys, which are code here (a wheelbase
//! shorter than the carbody, dampers the model has and none twice, a reduction range in order,
//! spread keys that are `[vehicle]` keys), then the features against the model.

use super::bounds::Bounds;
use super::keys;
use super::schema::{Key, Rule, Vals};
use super::{Scenario, ScenarioError};
use crate::model::ModelKind;

impl Scenario {
    /// Checks every value against its allowed range.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        for k in keys::KEYS {
            k.check(self)?;
        }
        self.validate_between()?;
        self.features().map(drop)
    }

    /// The rules between keys and those of lists.
    fn validate_between(&self) -> Result<(), ScenarioError> {
        let v = &self.vehicle;
        if v.carbody_wheelbase + v.bogie_wheelbase >= v.carbody_length {
            return Err(ScenarioError::Range {
                key: "vehicle.carbody_wheelbase".into(),
                value: v.carbody_wheelbase.to_string(),
                allowed: format!(
                    "carbody_wheelbase + bogie_wheelbase must be shorter than carbody_length = {} m",
                    v.carbody_length
                ),
            });
        }
        let s = &self.sweep;
        let all = s.model == ModelKind::Dof25;
        if let Some(d) = s.dampers.iter().find(|d| d.index() >= 4 && !all) {
            return Err(ScenarioError::Range {
                key: "sweep.dampers".into(),
                value: format!("\"{d}\""),
                allowed: format!(
                    "allowed damper names with sweep.model = \"{}\": c11, c12, c21, c22 (the \
                     rear bogie's c31, c32, c41, c42 need sweep.model = \"25\")",
                    s.model.label()
                ),
            });
        }
        // A damper given twice would give two identical configurations.
        if let Some(d) = first_repeat(&s.dampers) {
            return Err(ScenarioError::Range {
                key: "sweep.dampers".into(),
                value: format!("\"{d}\""),
                allowed: "each damper at most once".into(),
            });
        }
        if let Some(r) = &s.reduction_range {
            if r.max <= r.min {
                return Err(ScenarioError::Range {
                    key: "sweep.reduction_range".into(),
                    value: format!("min = {}, max = {}", r.min, r.max),
                    allowed: "allowed: 0 < min < max <= 1".into(),
                });
            }
        }
        let vehicle_keys = keys::children("vehicle");
        for (k, &x) in &s.spread {
            if !vehicle_keys.contains(&k.as_str()) {
                return Err(ScenarioError::UnknownKey {
                    origin: "sweep.spread".into(),
                    key: format!("sweep.spread.{k}"),
                    hint: format!(
                        ": sweep.spread takes [vehicle] keys{}",
                        keys::hint("vehicle", "sweep.spread", k)
                    ),
                });
            }
            if k == "wheel_diameter_m" {
                return Err(ScenarioError::Range {
                    key: "sweep.spread.wheel_diameter_m".into(),
                    value: x.to_string(),
                    allowed: "the wheel diameter is not spread per run (it sets the wheel \
                              eccentricity's frequency); set vehicle.wheel_diameter_m"
                        .into(),
                });
            }
        }
        Ok(())
    }
}

impl Key {
    /// Checks this key's values in `sc` against its rule (rules without a range check nothing).
    fn check(&self, sc: &Scenario) -> Result<(), ScenarioError> {
        match &self.rule {
            Rule::Number(span, get) => {
                let b = span.resolve(sc);
                match get(sc) {
                    Vals::One(x) => x.map_or(Ok(()), |x| range(self.path, x, b)),
                    Vals::Each(xs) => xs.iter().enumerate().try_for_each(|(i, &x)| {
                        let key = self.path.replace("[]", &format!("[{i}]"));
                        range(&key, x, b)
                    }),
                    Vals::Named(xs) => xs
                        .iter()
                        .try_for_each(|(name, x)| range(&self.path.replace('*', name), *x, b)),
                }
            }
            Rule::Whole(lo, hi, get) => match get(sc) {
                Some(n) if n < *lo || n > *hi => Err(ScenarioError::Range {
                    key: self.path.into(),
                    value: n.to_string(),
                    allowed: format!("allowed: {}", self.rule.allowed()),
                }),
                _ => Ok(()),
            },
            Rule::Band(span, get) => {
                let bounds = span.resolve(sc);
                let b = get(sc);
                range(self.path, b[0], bounds)?;
                range(self.path, b[1], bounds)?;
                if b[0] >= b[1] {
                    return Err(ScenarioError::Range {
                        key: self.path.into(),
                        value: format!("[{}, {}]", b[0], b[1]),
                        allowed: "the band must be [min, max] with min < max".into(),
                    });
                }
                Ok(())
            }
            Rule::Numbers(span, get) => {
                let b = span.resolve(sc);
                let xs = get(sc);
                for &x in xs {
                    range(self.path, x, b)?;
                }
                // A value given twice would give two identical configurations.
                match first_repeat(xs) {
                    Some(x) => Err(ScenarioError::Range {
                        key: self.path.into(),
                        value: x.to_string(),
                        allowed: "each value at most once".into(),
                    }),
                    None => Ok(()),
                }
            }
            Rule::Dist(span, get) => {
                let b = span.resolve(sc);
                get(sc).map_or(Ok(()), |d| d.validate_in(self.path, b))
            }
            _ => Ok(()),
        }
    }
}

/// Checks that `x` is finite and within `b`.
pub(crate) fn range(key: &str, x: f64, b: Bounds) -> Result<(), ScenarioError> {
    if b.admits(x) {
        Ok(())
    } else {
        Err(ScenarioError::Range {
            key: key.into(),
            value: short_number(x),
            allowed: format!("allowed: {} {} value <= {}", b.lo.value(), b.lo.op(), b.hi),
        })
    }
}

/// `x` as written in a message: in full where that is short, else in scientific notation (a
/// value such as 1e300 is not printed with 301 digits).
pub(crate) fn short_number(x: f64) -> String {
    let full = x.to_string();
    if full.len() <= 24 {
        full
    } else {
        format!("{x:e}")
    }
}

/// The first value that `v` holds twice.
fn first_repeat<T: PartialEq>(v: &[T]) -> Option<&T> {
    v.iter()
        .enumerate()
        .find(|(i, x)| v[..*i].contains(x))
        .map(|(_, x)| x)
}
