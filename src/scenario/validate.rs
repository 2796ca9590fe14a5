//! The checks of `[sweep]`, `[fleet]` and `[sensors]`: every count, factor and distribution in
//! its range, no configuration given twice.

use super::{hint, known_keys, range, Scenario, ScenarioError};
use crate::model::DampingFactors;

/// The range of `sweep.omega_c_factor` (exclusive, inclusive); the plan clamps the rare
/// lognormal draw below it to the lower end.
pub const OMEGA_C_FACTOR: (f64, f64) = (0.56, 2.5);

impl Scenario {
    pub(super) fn validate_sweep(&self) -> Result<(), ScenarioError> {
        let s = &self.sweep;
        if s.realizations < 1 || s.realizations > 10_000_000 {
            return Err(ScenarioError::Range {
                key: "sweep.realizations".into(),
                value: s.realizations.to_string(),
                allowed: "allowed: 1 ..= 10000000".into(),
            });
        }
        if s.batch < 1 || s.batch > 1_000_000 {
            return Err(ScenarioError::Range {
                key: "sweep.batch".into(),
                value: s.batch.to_string(),
                allowed: "allowed: 1 ..= 1000000".into(),
            });
        }
        let all = s.model == crate::model::ModelKind::Dof25;
        for d in &s.dampers {
            let ok = match DampingFactors::index_of_any(d) {
                Some(i) => i < 4 || all,
                None => false,
            };
            if !ok {
                return Err(ScenarioError::Range {
                    key: "sweep.dampers".into(),
                    value: format!("{d:?}"),
                    allowed: if all {
                        "allowed damper names: c11, c12, c21, c22, c31, c32, c41, c42".into()
                    } else {
                        format!(
                            "allowed damper names with sweep.model = \"{}\": c11, c12, c21, \
                             c22 (the rear bogie's c31, c32, c41, c42 need sweep.model = \"25\")",
                            s.model.label()
                        )
                    },
                });
            }
        }
        for &x in &s.reductions {
            range("sweep.reductions", x, 0.0, false, 1.0)?;
        }
        // A damper or reduction given twice would give two identical configurations.
        if let Some(d) = first_repeat(&s.dampers) {
            return Err(ScenarioError::Range {
                key: "sweep.dampers".into(),
                value: format!("{d:?}"),
                allowed: "each damper at most once".into(),
            });
        }
        if let Some(x) = first_repeat(&s.reductions) {
            return Err(ScenarioError::Range {
                key: "sweep.reductions".into(),
                value: x.to_string(),
                allowed: "each reduction at most once".into(),
            });
        }
        if let Some(r) = &s.reduction_range {
            range("sweep.reduction_range.min", r.min, 0.0, false, 1.0)?;
            range("sweep.reduction_range.max", r.max, 0.0, false, 1.0)?;
            if r.max <= r.min {
                return Err(ScenarioError::Range {
                    key: "sweep.reduction_range".into(),
                    value: format!("min = {}, max = {}", r.min, r.max),
                    allowed: "allowed: 0 < min < max <= 1".into(),
                });
            }
        }
        for c in &s.configs {
            for (name, x) in DampingFactors::NAMES
                .iter()
                .zip([c.c11, c.c12, c.c21, c.c22])
            {
                range(&format!("sweep.configs.{name}"), x, 0.0, true, 1.0)?;
            }
        }
        if let Some(r) = &s.random {
            range("sweep.random.min_factor", r.min_factor, 0.0, true, 1.0)?;
            if r.count > 100_000 {
                return Err(ScenarioError::Range {
                    key: "sweep.random.count".into(),
                    value: r.count.to_string(),
                    allowed: "allowed: 0 ..= 100000".into(),
                });
            }
        }
        s.sigma_mm.validate("sweep.sigma_mm", 0.0, 50.0)?;
        s.speed_kmh.validate("sweep.speed_kmh", 0.0, 600.0)?;
        if let Some(d) = &s.cross_level_ratio {
            d.validate_from_zero("sweep.cross_level_ratio", 2.0)?;
        }
        // Ω_c stays clear of Ω_s = 0.438 rad/m (the cross-level spectrum's partial fractions).
        s.omega_c_factor
            .validate("sweep.omega_c_factor", OMEGA_C_FACTOR.0, OMEGA_C_FACTOR.1)?;
        s.rough_rail.validate_from_zero("sweep.rough_rail", 1.0)?;
        s.common_damping
            .validate("sweep.common_damping", 0.0, 3.0)?;
        let vehicle_keys: Vec<String> = known_keys()
            .into_iter()
            .filter_map(|k| k.strip_prefix("vehicle.").map(str::to_string))
            .collect();
        for (k, &x) in &s.spread {
            if !vehicle_keys.contains(k) {
                let full = format!("vehicle.{k}");
                return Err(ScenarioError::UnknownKey {
                    origin: "sweep.spread".into(),
                    key: k.clone(),
                    hint: hint(&full),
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
            range(&format!("sweep.spread.{k}"), x, 0.0, true, 0.5)?;
        }
        range("sweep.window_s", s.window_s, 0.0, true, 1e5)?;
        self.validate_fleet()
    }

    fn validate_fleet(&self) -> Result<(), ScenarioError> {
        let f = &self.fleet;
        if f.vehicles < 1 || f.vehicles > 1_000_000 {
            return Err(ScenarioError::Range {
                key: "fleet.vehicles".into(),
                value: f.vehicles.to_string(),
                allowed: "allowed: 1 ..= 1000000".into(),
            });
        }
        for (k, d) in f.tolerances() {
            // A factor: positive, at most 3 (a lognormal's median and cv are checked).
            d.validate(&format!("fleet.{k}"), 0.0, 3.0)?;
        }
        f.payload_kg
            .validate_from_zero("fleet.payload_kg", self.vehicle.carbody_mass)?;
        self.sensors.gain.validate("sensors.gain", 0.0, 3.0)?;
        self.sensors
            .noise_m_s2
            .validate_from_zero("sensors.noise_m_s2", 100.0)?;
        range(
            "sensors.gain_drift",
            self.sensors.gain_drift,
            0.0,
            true,
            0.2,
        )?;
        Ok(())
    }
}

/// The first value that `v` holds twice.
fn first_repeat<T: PartialEq>(v: &[T]) -> Option<&T> {
    v.iter()
        .enumerate()
        .find(|(i, x)| v[..*i].contains(x))
        .map(|(_, x)| x)
}

/// The edit distance between `a` and `b` (the hints of [`super::closest_key`]).
pub(super) fn levenshtein(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            cur[j + 1] = (prev[j] + usize::from(ca != *cb))
                .min(prev[j + 1] + 1)
                .min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}
