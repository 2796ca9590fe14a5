//! The TOML scenario: defaults are the paper (Table 1, QN2 track, 137 km/h), a file overrides
//! them, `--set section.key=value` overrides the file, and [`Scenario::validate`] checks every
//! value against its physical range. The sections are serde structs that deny unknown keys;
//! [`keys::KEYS`] lists every key with its rule and meaning (docs/scenario.md shows it), and
//! every refusal names the key, its value, what is allowed and where the value came from.
//!
//! Owns parsing and validation only; it builds no model and runs nothing.

mod bounds;
mod de;
mod direction;
pub mod dist;
mod eccentricity;
pub mod features;
pub mod keys;
mod load;
mod nuisance;
pub mod schema;
mod set;
mod table;
mod validate;
pub use table::OMEGA_C_FACTOR;
use validate::{range, short_number};

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

pub use direction::SweepDirection;
pub use dist::Dist;
pub use eccentricity::{MAX_ECCENTRICITY_MM, WHEEL_DIAMETER_M};
pub use keys::known_keys;

use crate::model::{Damper, DampingFactors, Direction, ModelKind, VehicleParams};
use crate::track::{Amplitudes, Quality, TrackSpec};

/// The embedded default study scenario (the README's main job).
pub const STUDY_TOML: &str = include_str!("study.toml");

/// A scenario problem, naming the key, the value and what is allowed.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ScenarioError {
    /// The text is not TOML (the message gives the line).
    #[error("{origin}: malformed TOML: {message}")]
    Syntax { origin: String, message: String },
    /// A key no table of the scenario has; `origin` is where it was given (`FILE line N`, `--set
    /// ARG`), `hint` the nearest key of its table or the section that holds one of that name.
    #[error("{origin}: unknown key `{key}`{hint}")]
    UnknownKey {
        origin: String,
        key: String,
        hint: String,
    },
    /// A value serde refused; `message` names its key path, the value and what is allowed.
    #[error("{origin}: {message}")]
    Type { origin: String, message: String },
    /// A value outside what its key allows.
    #[error("{key} = {value}: {allowed}")]
    Range {
        key: String,
        value: String,
        allowed: String,
    },
    /// A `--set` argument that is not `section.key=value` or cannot be written.
    #[error("--set {arg}: {message}")]
    Set { arg: String, message: String },
    /// An error about one key, with where its value came from (`--set …` or `FILE line N`).
    #[error("{at}: {error}")]
    Located {
        at: String,
        error: Box<ScenarioError>,
    },
}

/// `[track]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackSection {
    /// UIC 518 quality, QN1 (σ = 1.4 mm) or QN2 (1.7 mm); ignored when sigma_mm is given.
    pub quality: Quality,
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
            quality: Quality::QN2,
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
    /// Dampers that fail one at a time (written by name).
    #[serde(serialize_with = "damper_names")]
    pub dampers: Vec<Damper>,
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
            dampers: Damper::ALL.to_vec(),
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

fn damper_names<S: serde::Serializer>(dampers: &[Damper], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(dampers.iter().map(|d| d.name()))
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

impl Scenario {
    /// Parses TOML text (`origin` names it in messages), applies `--set` overrides, validates.
    pub fn from_toml(text: &str, origin: &str, sets: &[String]) -> Result<Self, ScenarioError> {
        load::load(text, origin, sets)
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
        self.track
            .sigma_mm
            .unwrap_or_else(|| self.track.quality.sigma_mm())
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
}

#[cfg(test)]
mod tests;
