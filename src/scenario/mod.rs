//! The TOML scenario: defaults are the paper (Table 1, QN2 track, 137 km/h), a file overrides
//! them, `--set section.key=value` overrides the file, and [`Scenario::validate`] checks every
//! value against its physical range. Unknown keys are rejected naming the closest known key.
//!
//! Owns parsing and validation only; it builds no model and runs nothing.

mod direction;
pub mod dist;
mod eccentricity;
pub mod features;
mod set;
use set::{apply_set, blame_type_error};
mod nuisance;
mod validate;
pub use validate::OMEGA_C_FACTOR;

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

pub use direction::SweepDirection;
use dist::check_dist_table;
pub use dist::Dist;
pub use eccentricity::{MAX_ECCENTRICITY_MM, WHEEL_DIAMETER_M};

use crate::model::{DampingFactors, Direction, ModelKind, VehicleParams};
use crate::track::{Amplitudes, Quality, TrackSpec};

/// The embedded default study scenario (the README's main job).
pub const STUDY_TOML: &str = include_str!("study.toml");

/// A scenario problem, naming the key, the value and what is allowed.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ScenarioError {
    #[error("{origin}: malformed TOML: {message}")]
    Syntax { origin: String, message: String },
    #[error("{origin}: unknown key `{key}`{hint}")]
    UnknownKey {
        origin: String,
        key: String,
        hint: String,
    },
    #[error("{origin}: {message}")]
    Type { origin: String, message: String },
    #[error("{key} = {value}: {allowed}")]
    Range {
        key: String,
        value: String,
        allowed: String,
    },
    #[error("--set {arg}: {message}")]
    Set { arg: String, message: String },
    /// An error about one key, with where its value came from (`--set …` or `FILE line N`).
    #[error("{at}: {error}")]
    Located {
        at: String,
        error: Box<ScenarioError>,
    },
}

impl ScenarioError {
    /// The key an error is about, if any.
    fn key(&self) -> Option<&str> {
        match self {
            ScenarioError::Range { key, .. } => Some(key),
            ScenarioError::Type { message, .. } => message.split(' ').next(),
            _ => None,
        }
    }
}

/// Where the value of `full` (section.key, or a sub-key such as sweep.speed_kmh.min) came from:
/// the last `--set` that gave it, else the line of the scenario text that holds it.
fn locate(full: &str, text: &str, origin: &str, sets: &[String]) -> String {
    let matches = |set_key: &str| full == set_key || full.starts_with(&format!("{set_key}."));
    if let Some(arg) = sets
        .iter()
        .rev()
        .find(|a| a.split_once('=').is_some_and(|(k, _)| matches(k.trim())))
    {
        return format!("--set {arg}");
    }
    let mut parts = full.splitn(3, '.');
    let (sec, key) = (parts.next().unwrap_or(""), parts.next().unwrap_or(""));
    let mut current = "";
    for (i, line) in text.lines().enumerate() {
        let t = line.trim();
        if let Some(h) = t.strip_prefix('[').and_then(|h| h.strip_suffix(']')) {
            current = h.trim();
        } else if current == sec {
            if let Some((k, _)) = t.split_once('=') {
                if k.trim() == key {
                    return format!("{origin} line {}", i + 1);
                }
            }
        }
    }
    origin.to_string()
}

/// `[track]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackSection {
    /// UIC 518 quality, "QN1" (σ = 1.4 mm) or "QN2" (1.7 mm); ignored when sigma_mm is given.
    pub quality: String,
    /// σ of the irregularities over sigma_band_m (mm); overrides quality.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sigma_mm: Option<f64>,
    /// Wavelength band over which σ is defined (m).
    pub sigma_band_m: [f64; 2],
    /// Wavelength band of the synthesis (m).
    pub wavelength_m: [f64; 2],
    /// Number of spectral lines.
    pub components: usize,
    /// Track length run by the leading wheelset (m).
    pub length_m: f64,
    /// Smoothing ramp at the start (m).
    pub ramp_m: f64,
    /// Jitter each line within its bin (removes the ~920 m envelope period).
    pub jitter: bool,
    /// σ of the cross-level h (half the height difference of the rails) over σ of the centreline
    /// level, both over sigma_band_m; 0 = identical rails (the paper). σ is then per rail.
    pub cross_level_ratio: f64,
    /// Line amplitudes: "fixed" (the paper's synthesis, every realization has the spectrum
    /// exactly) or "rayleigh" (a Gaussian track).
    pub amplitudes: Amplitudes,
}

impl Default for TrackSection {
    fn default() -> Self {
        Self {
            quality: "QN2".into(),
            sigma_mm: None,
            sigma_band_m: [3.0, 25.0],
            wavelength_m: [3.0, 120.0],
            components: 300,
            length_m: 2000.0,
            ramp_m: 50.0,
            jitter: false,
            cross_level_ratio: 0.0,
            amplitudes: Amplitudes::Fixed,
        }
    }
}

/// `[run]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunSection {
    /// Model: 15, 20 or 25 degrees of freedom.
    pub model: ModelKind,
    /// Which end leads: "forward" (wheelset 1, the paper's) or "reverse" (wheelset 4).
    #[serde(skip_serializing_if = "Direction::is_forward")]
    pub direction: Direction,
    /// Vehicle speed (km/h).
    pub speed_kmh: f64,
    /// Time step (s; 2048 samples/s as the measurement).
    pub dt_s: f64,
    /// Settling time after the last wheelset leaves the ramp, before RMS is taken (s).
    pub settle_s: f64,
    /// RMS window (s); 0 = the whole run after the ramp.
    pub window_s: f64,
    /// Seed of the track phases.
    pub seed: u64,
    /// Realization index used by single-run commands (rms --method time, simulate).
    pub realization: u64,
    /// Eccentricity e of every wheel of the run's coach (mm; 0 = round wheels, left out of a
    /// written scenario), its phases drawn from (seed, realization) per wheelset.
    #[serde(skip_serializing_if = "eccentricity::is_zero")]
    pub wheel_eccentricity_mm: f64,
    /// Left–right offset δ of the eccentricity: e(1 − δ) on the left wheels, e(1 + δ) on the
    /// right (0: equal; left out of a written scenario).
    #[serde(skip_serializing_if = "eccentricity::is_zero")]
    pub wheel_eccentricity_offset: f64,
}

impl Default for RunSection {
    fn default() -> Self {
        Self {
            model: ModelKind::Dof15,
            direction: Direction::Forward,
            speed_kmh: 137.0,
            dt_s: 1.0 / 2048.0,
            settle_s: 2.0,
            window_s: 0.0,
            seed: 1,
            realization: 0,
            wheel_eccentricity_mm: 0.0,
            wheel_eccentricity_offset: 0.0,
        }
    }
}

/// One explicit fault configuration of `[sweep] configs`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConfigSpec {
    #[serde(default = "one")]
    pub c11: f64,
    #[serde(default = "one")]
    pub c12: f64,
    #[serde(default = "one")]
    pub c21: f64,
    #[serde(default = "one")]
    pub c22: f64,
}

fn one() -> f64 {
    1.0
}

/// Random multi-damper degradation configurations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomDegradation {
    /// Number of random configurations.
    pub count: usize,
    /// Each damper's factor is drawn uniform in [min_factor, 1].
    pub min_factor: f64,
}

/// `[sweep] reduction_range`: one more configuration per damper whose runs each draw their own
/// reduction, uniform in [min, max], from (seed, realization, damper).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReductionRange {
    pub min: f64,
    pub max: f64,
}

/// `[sweep]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SweepSection {
    pub model: ModelKind,
    /// Direction of travel of the runs ([`SweepDirection`]).
    #[serde(skip_serializing_if = "SweepDirection::is_forward")]
    pub direction: SweepDirection,
    /// Realizations per configuration (the same tracks for every configuration).
    pub realizations: usize,
    pub seed: u64,
    /// Dampers that fail one at a time.
    pub dampers: Vec<String>,
    /// Reductions of c_b (1 = damper removed) applied to each damper in `dampers`.
    pub reductions: Vec<f64>,
    /// Per damper in `dampers`, a configuration whose runs draw their reduction from this range
    /// (the smallest detectable loss is then read from a continuous curve).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reduction_range: Option<ReductionRange>,
    /// Extra explicit configurations (factors of c_b).
    pub configs: Vec<ConfigSpec>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub random: Option<RandomDegradation>,
    /// σ of the track per realization (mm): a number or a distribution.
    pub sigma_mm: Dist,
    /// Speed per realization (km/h): a number or a distribution.
    pub speed_kmh: Dist,
    /// Cross-level ratio per track section (a number or a distribution); absent: every section
    /// has `track.cross_level_ratio`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cross_level_ratio: Option<Dist>,
    /// Ω_c of each section's spectrum over ORE B176's (σ over sigma_band_m held); 1 = the
    /// spectrum's shape fixed.
    pub omega_c_factor: Dist,
    /// σ of an extra irregularity process on one rail of each section (the rail drawn per
    /// section, either equally likely) over the rail's σ; 0 = rails equally rough.
    pub rough_rail: Dist,
    /// Factor on every damper of the vehicle per section (temperature, ageing: all together);
    /// 1 = none.
    pub common_damping: Dist,
    /// Parameter spread: `[vehicle]` key → ±fraction (uniform), drawn per realization.
    pub spread: BTreeMap<String, f64>,
    /// RMS window (s); 0 = the whole run.
    pub window_s: f64,
    /// Runs per batch handed to the backend (memory and progress granularity).
    pub batch: usize,
}

impl Default for SweepSection {
    fn default() -> Self {
        Self {
            model: ModelKind::Dof20,
            direction: SweepDirection::Forward,
            realizations: 32,
            seed: 1,
            dampers: DampingFactors::NAMES
                .iter()
                .map(|s| s.to_string())
                .collect(),
            reductions: vec![0.25, 0.5, 0.75, 1.0],
            reduction_range: None,
            configs: Vec::new(),
            random: None,
            sigma_mm: Dist::Fixed(1.7),
            speed_kmh: Dist::Fixed(137.0),
            cross_level_ratio: None,
            omega_c_factor: Dist::Fixed(1.0),
            rough_rail: Dist::Fixed(0.0),
            common_damping: Dist::Fixed(1.0),
            spread: BTreeMap::new(),
            window_s: 20.0,
            batch: 64,
        }
    }
}

/// `[fleet]`: the vehicles of a sweep and their tolerances. Each tolerance is a factor on the
/// `[vehicle]` value (1 = nominal), drawn once per vehicle from (sweep.seed, vehicle index);
/// the payload is drawn per realization. The defaults are one nominal vehicle (the paper).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FleetSection {
    /// Vehicles; realization r of every configuration runs on vehicle r mod vehicles.
    pub vehicles: usize,
    /// Factor on c_b of each front-bogie primary damper, drawn per damper.
    pub primary_damping: Dist,
    /// Factor on c_b of the rear bogie's primary dampers (one per vehicle).
    pub rear_primary_damping: Dist,
    /// Factor on the secondary damping 2c_c (both bogies).
    pub secondary_damping: Dist,
    /// Factor on the primary stiffness k_b (all wheels).
    pub primary_stiffness: Dist,
    /// Factor on the secondary stiffness 2k_c (both bogies).
    pub secondary_stiffness: Dist,
    /// Factor on the bogie roll inertia J_bφ.
    pub bogie_roll_inertia: Dist,
    /// Payload per realization (kg), spread along the carbody like its own mass: carbody mass,
    /// pitch inertia and bending modal mass scale by (m_c + payload) / m_c.
    pub payload_kg: Dist,
    /// Wheel eccentricity e per vehicle (mm), on all its wheels; 0 = round wheels (left out of
    /// a written scenario).
    #[serde(skip_serializing_if = "eccentricity::is_none")]
    pub wheel_eccentricity_mm: Dist,
    /// Left–right offset δ of a vehicle's eccentricity: e(1 − δ) left, e(1 + δ) right.
    #[serde(skip_serializing_if = "eccentricity::is_none")]
    pub wheel_eccentricity_offset: Dist,
}

impl Default for FleetSection {
    fn default() -> Self {
        Self {
            vehicles: 1,
            primary_damping: Dist::Fixed(1.0),
            rear_primary_damping: Dist::Fixed(1.0),
            secondary_damping: Dist::Fixed(1.0),
            primary_stiffness: Dist::Fixed(1.0),
            secondary_stiffness: Dist::Fixed(1.0),
            bogie_roll_inertia: Dist::Fixed(1.0),
            payload_kg: Dist::Fixed(0.0),
            wheel_eccentricity_mm: Dist::Fixed(0.0),
            wheel_eccentricity_offset: Dist::Fixed(0.0),
        }
    }
}

impl FleetSection {
    /// The tolerance keys with their distributions, in vehicles.csv order.
    pub fn tolerances(&self) -> [(&'static str, &Dist); 6] {
        [
            ("primary_damping", &self.primary_damping),
            ("rear_primary_damping", &self.rear_primary_damping),
            ("secondary_damping", &self.secondary_damping),
            ("primary_stiffness", &self.primary_stiffness),
            ("secondary_stiffness", &self.secondary_stiffness),
            ("bogie_roll_inertia", &self.bogie_roll_inertia),
        ]
    }
    /// Whether every vehicle's parameters are nominal and every payload zero (as in the
    /// idealized population; a wheel eccentricity changes no parameter and does not count).
    pub fn is_nominal(&self) -> bool {
        self.tolerances()
            .iter()
            .all(|(_, d)| **d == Dist::Fixed(1.0))
            && self.payload_kg == Dist::Fixed(0.0)
    }
}

/// `[sensors]`: per vehicle and point, a gain error g on the signal and an additive noise
/// floor n (independent of it), so a window's measured mean square is g²·ms + n². The defaults
/// are perfect sensors (the paper).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorSection {
    /// Gain g per vehicle and point (1 = exact).
    pub gain: Dist,
    /// RMS of the noise floor n per vehicle and point (m/s²).
    pub noise_m_s2: Dist,
    /// SD of a step of ln g from one section of a vehicle to the next (a random walk over its
    /// sections in time order, each point its own); 0 = gains fixed for life.
    pub gain_drift: f64,
}

impl Default for SensorSection {
    fn default() -> Self {
        Self {
            gain: Dist::Fixed(1.0),
            noise_m_s2: Dist::Fixed(0.0),
            gain_drift: 0.0,
        }
    }
}

impl SensorSection {
    /// Whether the sensors are perfect.
    pub fn is_perfect(&self) -> bool {
        self.gain == Dist::Fixed(1.0)
            && self.noise_m_s2 == Dist::Fixed(0.0)
            && self.gain_drift == 0.0
    }
}

/// A whole scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    pub vehicle: VehicleParams,
    pub track: TrackSection,
    pub run: RunSection,
    pub damping: DampingFactors,
    pub sweep: SweepSection,
    pub fleet: FleetSection,
    pub sensors: SensorSection,
    /// `[features]`: name → linear combination of points, or a table (band-limited RMS,
    /// correlation, ratio; see [`features`]); absent: the model's built-in features
    /// ([`features::defaults`]); an empty section: none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub features: Option<BTreeMap<String, features::Spec>>,
}

const SECTIONS: &[&str] = &[
    "vehicle", "track", "run", "damping", "sweep", "fleet", "sensors", "features",
];

/// Whether `full` (section.key) takes a distribution: a number or a `{dist = …}` table.
fn is_dist_key(full: &str) -> bool {
    matches!(
        full,
        "sweep.sigma_mm"
            | "sweep.speed_kmh"
            | "sweep.cross_level_ratio"
            | "sweep.omega_c_factor"
            | "sweep.rough_rail"
            | "sweep.common_damping"
    ) || (full.starts_with("fleet.") && full != "fleet.vehicles")
        || full.starts_with("sensors.")
}

/// Every known `section.key`.
pub fn known_keys() -> Vec<String> {
    let mut out = Vec::new();
    let defaults = toml::Value::try_from(Scenario::default()).expect("defaults serialise");
    if let toml::Value::Table(t) = defaults {
        for (sec, v) in t {
            if let toml::Value::Table(inner) = v {
                for k in inner.keys() {
                    out.push(format!("{sec}.{k}"));
                }
            }
        }
    }
    for extra in [
        "track.sigma_mm",
        "sweep.random",
        "sweep.reduction_range",
        "sweep.cross_level_ratio",
    ]
    .into_iter()
    .chain(direction::EXTRA_KEYS)
    .chain(eccentricity::EXTRA_KEYS)
    {
        if !out.iter().any(|k| k == extra) {
            out.push(extra.to_string());
        }
    }
    out.sort();
    out
}

/// The known key closest to `key` (full `section.key` or bare key), if reasonably close.
pub fn closest_key(key: &str) -> Option<String> {
    let keys = known_keys();
    // With a section, compare whole keys (so the same section wins a tie); bare keys compare
    // with the key part only.
    let score = |k: &String| {
        if key.contains('.') {
            validate::levenshtein(key, k)
        } else {
            validate::levenshtein(key, k.split('.').nth(1).unwrap_or(k))
        }
    };
    // The same key in another section (`track.realizations` → `sweep.realizations`) is what
    // was meant, however close a key of the typed section is.
    if let Some((_, typed)) = key.split_once('.') {
        if let Some(k) = keys
            .iter()
            .find(|k| k.split_once('.').map(|(_, kk)| kk) == Some(typed))
        {
            return Some(k.clone());
        }
    }
    // A key the typed one begins, followed by a unit or qualifier (`run.speed` → `run.speed_kmh`),
    // is what was meant, even where another key is fewer edits away (`run.seed`).
    let typed_key = key.rsplit('.').next().unwrap_or(key);
    let extends = |k: &&String| {
        let (ks, kk) = k.split_once('.').unwrap_or(("", k));
        let same_section = !key.contains('.') || key.split('.').next() == Some(ks);
        same_section && kk.len() > typed_key.len() && kk.starts_with(&format!("{typed_key}_"))
    };
    if let Some(k) = keys.iter().filter(extends).min_by_key(|k| k.len()) {
        return Some(k.clone());
    }
    let best = keys.iter().min_by_key(|k| score(k))?;
    (score(best) <= 3.max(key.len() / 3)).then(|| best.clone())
}

fn hint(key: &str) -> String {
    match closest_key(key) {
        Some(k) => format!(" (did you mean `{k}`?)"),
        None => String::new(),
    }
}

/// Checks the key structure of a parsed document against the known keys.
fn check_keys(doc: &toml::Table, origin: &str) -> Result<(), ScenarioError> {
    let known = known_keys();
    for (sec, v) in doc {
        if !SECTIONS.contains(&sec.as_str()) {
            return Err(ScenarioError::UnknownKey {
                origin: origin.into(),
                key: sec.clone(),
                hint: hint(sec),
            });
        }
        let toml::Value::Table(inner) = v else {
            return Err(ScenarioError::Type {
                origin: origin.into(),
                message: format!("`{sec}` must be a table ([{sec}])"),
            });
        };
        for k in inner.keys() {
            let full = format!("{sec}.{k}");
            if (sec == "sweep" && k == "spread") || sec == "features" {
                continue;
            }
            if !known.contains(&full) {
                return Err(ScenarioError::UnknownKey {
                    origin: origin.into(),
                    key: full.clone(),
                    hint: hint(&full),
                });
            }
        }
    }
    Ok(())
}

/// A short name of a TOML value's type.
fn type_name(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) | toml::Value::Float(_) => "a number",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    }
}

/// Checks each value's type against the defaults, so a wrong type names its key.
fn check_types(doc: &mut toml::Table, origin: &str) -> Result<(), ScenarioError> {
    use toml::Value as V;
    let defaults = V::try_from(Scenario::default()).expect("defaults serialise");
    for (sec, v) in doc.iter_mut() {
        let V::Table(inner) = v else { continue };
        for (k, val) in inner.iter_mut() {
            let full = format!("{sec}.{k}");
            if sec == "features" {
                let shown = val.to_string();
                if let Err(why) = features::check_value(val) {
                    return Err(ScenarioError::Type {
                        origin: origin.into(),
                        message: format!("{full} = {shown}: {why} (found {})", type_name(val)),
                    });
                }
                continue;
            }
            // Models may be written as 15 or "15".
            if k == "model" {
                if let V::Integer(i) = val {
                    *val = V::String(i.to_string());
                }
            }
            let expected: &[&str] = match full.as_str() {
                f if is_dist_key(f) => &["a number", "a table"],
                "track.sigma_mm" => &["a number"],
                f if direction::expected_type(f).is_some() => direction::expected_type(f).unwrap(),
                f if eccentricity::NUMBER_KEYS.contains(&f) => &["a number"],
                "sweep.random" | "sweep.spread" | "sweep.reduction_range" => &["a table"],
                _ => match defaults.get(sec).and_then(|t| t.get(k)) {
                    Some(V::Integer(_)) if matches!(val, V::Integer(i) if *i < 0) => {
                        return Err(ScenarioError::Range {
                            key: full,
                            value: val.to_string(),
                            allowed: "allowed: a whole number >= 0".into(),
                        })
                    }
                    Some(d) => match d {
                        V::Integer(_) if !matches!(val, V::Float(_)) => &["a number"],
                        V::Integer(_) => {
                            return Err(ScenarioError::Range {
                                key: full,
                                value: val.to_string(),
                                allowed: "allowed: a whole number".into(),
                            })
                        }
                        other => std::slice::from_ref(match type_name(other) {
                            "a string" => &"a string",
                            "a number" => &"a number",
                            "a boolean" => &"a boolean",
                            "an array" => &"an array",
                            _ => &"a table",
                        }),
                    },
                    None => continue,
                },
            };
            if is_dist_key(&full) {
                if let V::Table(t) = val {
                    check_dist_table(&full, t)?;
                }
            }
            if !expected.contains(&type_name(val)) {
                return Err(ScenarioError::Type {
                    origin: origin.into(),
                    message: format!(
                        "{full} = {val}: expected {}, found {}",
                        expected.join(" or "),
                        type_name(val)
                    ),
                });
            }
            direction::check_value(&full, val)?;
        }
    }
    Ok(())
}

impl Scenario {
    /// Parses TOML text (`origin` names it in messages), applies `--set` overrides, validates.
    pub fn from_toml(text: &str, origin: &str, sets: &[String]) -> Result<Self, ScenarioError> {
        let mut doc: toml::Table =
            text.parse()
                .map_err(|e: toml::de::Error| ScenarioError::Syntax {
                    origin: origin.into(),
                    message: e.message().to_string() + &span_line(text, e.span()),
                })?;
        check_keys(&doc, origin)?;
        for s in sets {
            apply_set(&mut doc, s)?;
        }
        let located = |e: ScenarioError| match (e.key().map(str::to_string), e) {
            (Some(key), ScenarioError::Type { message, .. }) => ScenarioError::Type {
                origin: locate(&key, text, origin, sets),
                message,
            },
            (Some(key), e) => ScenarioError::Located {
                at: locate(&key, text, origin, sets),
                error: Box::new(e),
            },
            (None, e) => e,
        };
        check_types(&mut doc, origin).map_err(located)?;
        let sc: Scenario = match toml::Value::Table(doc).try_into() {
            Ok(sc) => sc,
            Err(e) => return Err(blame_type_error(text, origin, sets, &e)),
        };
        sc.validate().map_err(located)?;
        Ok(sc)
    }

    /// The defaults (the paper) with `--set` overrides.
    pub fn defaults_with(sets: &[String]) -> Result<Self, ScenarioError> {
        Self::from_toml("", "defaults", sets)
    }

    /// The fully resolved scenario as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("a scenario serialises")
    }

    /// σ of the track in use (mm).
    pub fn sigma_mm(&self) -> f64 {
        self.track.sigma_mm.unwrap_or_else(|| {
            Quality::parse(&self.track.quality)
                .map(Quality::sigma_mm)
                .unwrap_or(f64::NAN)
        })
    }

    /// The track synthesis spec of a single run at σ = `sigma_mm` (the `[track]` section: the
    /// spectrum's own shape, rails equally rough).
    pub fn track_spec(&self, sigma_mm: f64) -> TrackSpec {
        TrackSpec {
            sigma_mm,
            sigma_band_m: self.track.sigma_band_m,
            wavelength_m: self.track.wavelength_m,
            components: self.track.components,
            ramp_m: self.track.ramp_m,
            jitter: self.track.jitter,
            cross_level_ratio: self.track.cross_level_ratio,
            amplitudes: self.track.amplitudes,
            omega_c_factor: 1.0,
            rough_rail: None,
        }
    }

    /// The idealized population of this scenario: the paper's vehicle (nominal dampers, every
    /// vehicle alike, no payload, round wheels, the secondary on the centre line, no drift),
    /// identical rails of the paper's synthesis (fixed amplitudes, ORE B176's shape) and perfect
    /// sensors; track quality, speed, configurations and seed unchanged.
    pub fn idealized(&self) -> Scenario {
        let mut s = self.clone();
        s.fleet = FleetSection::default();
        s.sensors = SensorSection::default();
        s.track.cross_level_ratio = 0.0;
        s.track.amplitudes = Amplitudes::Fixed;
        s.sweep.cross_level_ratio = None;
        s.sweep.omega_c_factor = Dist::Fixed(1.0);
        s.sweep.rough_rail = Dist::Fixed(0.0);
        s.sweep.common_damping = Dist::Fixed(1.0);
        s.vehicle.secondary_lateral_base = 0.0;
        s.vehicle.secondary_damper_lateral_base = 0.0;
        s.run.wheel_eccentricity_mm = 0.0;
        s.run.wheel_eccentricity_offset = 0.0;
        s
    }

    /// Whether this scenario's population is already the idealized one.
    pub fn is_idealized(&self) -> bool {
        *self == self.idealized()
    }

    /// The inputs of the models of this scenario: per wheel where the rails differ (on the
    /// `[track]` or in some section of the sweep) or a wheel's eccentricity differs from the
    /// other's on its axle (a left–right offset, in the fleet or the `[run]`).
    pub fn inputs(&self) -> crate::model::Inputs {
        if self.track.cross_level_ratio > 0.0
            || self.sweep_rails_differ()
            || self.eccentricity_differs()
        {
            crate::model::Inputs::PerWheel
        } else {
            crate::model::Inputs::Centreline
        }
    }

    /// The named features of the sweep's model: the `[features]` section, else the model's
    /// built-in ones. Refused (naming the feature and the syntax) where an expression does not
    /// parse or names a point the model does not have.
    pub fn features(&self) -> Result<Vec<features::Feature>, ScenarioError> {
        let model = self.sweep.model;
        let limits = Some(self.band_limits());
        let resolved = match &self.features {
            Some(f) => features::resolve_specs(features::pairs(f), model, limits),
            None => features::builtin(model, limits),
        };
        resolved.map_err(|(key, value, allowed)| ScenarioError::Range {
            key,
            value,
            allowed,
        })
    }

    /// What a band is checked against: the step, and the sweep's window (`sweep.window_s`, or
    /// where that is 0, the shortest run: the track after its ramp at the highest speed drawn).
    pub fn band_limits(&self) -> features::BandLimits {
        let window_s = if self.sweep.window_s > 0.0 {
            self.sweep.window_s
        } else {
            (self.track.length_m - self.track.ramp_m).max(0.0)
                / (self.sweep.speed_kmh.upper_bound() / 3.6)
        };
        features::BandLimits {
            dt_s: self.run.dt_s,
            window_s,
        }
    }

    /// Whether the scenario asks for named features in a `[features]` section of its own (an
    /// engine without the window covariance refuses those; the built-in ones it omits).
    pub fn has_own_features(&self) -> bool {
        self.features.as_ref().is_some_and(|f| !f.is_empty())
    }

    /// Checks every value against its allowed range.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        self.features()?;
        let v = &self.vehicle;
        for (key, base) in [
            ("vehicle.secondary_lateral_base", v.secondary_lateral_base),
            (
                "vehicle.secondary_damper_lateral_base",
                v.secondary_damper_lateral_base,
            ),
        ] {
            range(key, base, 0.0, true, 5.0)?;
        }
        let positive: [(&str, f64, f64); 23] = [
            ("carbody_mass", v.carbody_mass, 1e6),
            ("bogie_mass", v.bogie_mass, 1e5),
            ("wheelset_mass", v.wheelset_mass, 1e5),
            ("track_mass", v.track_mass, 1e5),
            ("carbody_length", v.carbody_length, 100.0),
            ("carbody_wheelbase", v.carbody_wheelbase, 100.0),
            ("bogie_wheelbase", v.bogie_wheelbase, 10.0),
            ("carbody_pitch_inertia", v.carbody_pitch_inertia, 1e9),
            ("bogie_pitch_inertia", v.bogie_pitch_inertia, 1e7),
            ("bogie_roll_inertia", v.bogie_roll_inertia, 1e7),
            ("wheelset_roll_inertia", v.wheelset_roll_inertia, 1e7),
            ("bending_modal_mass", v.bending_modal_mass, 1e7),
            ("bending_modal_damping", v.bending_modal_damping, 1e9),
            ("bending_modal_stiffness", v.bending_modal_stiffness, 1e12),
            ("secondary_stiffness", v.secondary_stiffness, 1e10),
            ("secondary_damping", v.secondary_damping, 1e9),
            ("primary_stiffness", v.primary_stiffness, 1e10),
            ("primary_damping", v.primary_damping, 1e9),
            ("track_stiffness", v.track_stiffness, 1e12),
            ("track_damping", v.track_damping, 1e10),
            ("contact_stiffness", v.contact_stiffness, 1e13),
            ("suspension_lateral_base", v.suspension_lateral_base, 5.0),
            ("contact_lateral_base", v.contact_lateral_base, 5.0),
        ];
        for (k, x, max) in positive {
            range(&format!("vehicle.{k}"), x, 0.0, false, max)?;
        }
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
        let t = &self.track;
        if t.sigma_mm.is_none() && Quality::parse(&t.quality).is_none() {
            return Err(ScenarioError::Range {
                key: "track.quality".into(),
                value: format!("{:?}", t.quality),
                allowed: "allowed: \"QN1\" or \"QN2\" (or give track.sigma_mm)".into(),
            });
        }
        if let Some(s) = t.sigma_mm {
            range("track.sigma_mm", s, 0.0, false, 50.0)?;
        }
        band("track.sigma_band_m", t.sigma_band_m)?;
        band("track.wavelength_m", t.wavelength_m)?;
        if t.components < 1 || t.components > 100_000 {
            return Err(ScenarioError::Range {
                key: "track.components".into(),
                value: t.components.to_string(),
                allowed: "allowed: 1 ..= 100000".into(),
            });
        }
        range("track.length_m", t.length_m, 0.0, false, 1e6)?;
        range(
            "track.cross_level_ratio",
            t.cross_level_ratio,
            0.0,
            true,
            2.0,
        )?;
        range("track.ramp_m", t.ramp_m, 0.0, true, t.length_m.max(0.0))?;
        let r = &self.run;
        range("run.speed_kmh", r.speed_kmh, 0.0, false, 600.0)?;
        range("run.dt_s", r.dt_s, 0.0, false, 0.01)?;
        range("run.settle_s", r.settle_s, 0.0, true, 1000.0)?;
        range("run.window_s", r.window_s, 0.0, true, 1e5)?;
        for (name, c) in DampingFactors::ALL_NAMES.iter().zip(self.damping.all()) {
            range(&format!("damping.{name}"), c, 0.0, true, 1.0)?;
        }
        self.validate_eccentricity()?;
        self.validate_sweep()
    }
}

fn span_line(text: &str, span: Option<std::ops::Range<usize>>) -> String {
    match span {
        Some(r) => {
            let line = text[..r.start.min(text.len())].matches('\n').count() + 1;
            format!(" (line {line})")
        }
        None => String::new(),
    }
}

/// Checks `lo < x <= hi` (or `lo <= x` when `inclusive_lo`) and finiteness.
pub(crate) fn range(
    key: &str,
    x: f64,
    lo: f64,
    inclusive_lo: bool,
    hi: f64,
) -> Result<(), ScenarioError> {
    let ok = x.is_finite() && (if inclusive_lo { x >= lo } else { x > lo }) && x <= hi;
    if ok {
        Ok(())
    } else {
        Err(ScenarioError::Range {
            key: key.into(),
            value: short_number(x),
            allowed: format!(
                "allowed: {lo} {} value <= {hi}",
                if inclusive_lo { "<=" } else { "<" }
            ),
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

fn band(key: &str, b: [f64; 2]) -> Result<(), ScenarioError> {
    range(key, b[0], 0.0, false, 1e4)?;
    range(key, b[1], 0.0, false, 1e4)?;
    if b[0] >= b[1] {
        return Err(ScenarioError::Range {
            key: key.into(),
            value: format!("[{}, {}]", b[0], b[1]),
            allowed: "the band must be [min, max] with min < max".into(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests;
