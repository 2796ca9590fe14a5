//! The scenario's keys, section by section in the order a written scenario holds them: the
//! list [`super::schema`] reads (types and texts are there). A key added to a section's struct
//! is added here too; a test checks that every key the structs read is listed, and that
//! docs/scenario.md shows this list.

use super::eccentricity::{MAX_ECCENTRICITY_MM, WHEEL_DIAMETER_M};
use super::schema::Rule::*;
use super::schema::{above, from, up_to_key, Key, Vals};

fn one(x: f64) -> Vals {
    Vals::One(Some(x))
}

fn each<T>(v: &[T], f: impl Fn(&T) -> f64) -> Vals {
    Vals::Each(v.iter().map(f).collect())
}

/// A seed or realization index: any whole number TOML holds.
const MAX_INDEX: u64 = i64::MAX as u64;

/// The range of `sweep.omega_c_factor` (exclusive, inclusive); the plan clamps the rare
/// lognormal draw below it to the lower end.
pub const OMEGA_C_FACTOR: (f64, f64) = (0.56, 2.5);

/// Every key, sections first in their order.
pub static KEYS: &[Key] = &[
    Key {
        path: "vehicle",
        rule: Section,
        doc: "The coach and the track's parameters (Table 1 of the paper; SI units).",
    },
    Key {
        path: "track",
        rule: Section,
        doc: "The irregularities of a single run's track, and the synthesis of every track.",
    },
    Key {
        path: "run",
        rule: Section,
        doc: "A single run (rms, simulate, modes).",
    },
    Key {
        path: "damping",
        rule: Section,
        doc: "The damping factors of a single run.",
    },
    Key {
        path: "sweep",
        rule: Section,
        doc: "The Monte Carlo sweep: configurations × realizations.",
    },
    Key {
        path: "fleet",
        rule: Section,
        doc: "The vehicles of a sweep and their tolerances (factors on `[vehicle]`).",
    },
    Key {
        path: "sensors",
        rule: Section,
        doc: "The accelerometers: gain and noise per vehicle and point.",
    },
    Key {
        path: "features",
        rule: Section,
        doc: "Named features; absent: the model's built-in ones; empty: none.",
    },
    Key {
        path: "vehicle.carbody_mass",
        rule: Number(above(0.0, 1e6), |s| one(s.vehicle.carbody_mass)),
        doc: "m_c, carbody mass (kg).",
    },
    Key {
        path: "vehicle.bogie_mass",
        rule: Number(above(0.0, 1e5), |s| one(s.vehicle.bogie_mass)),
        doc: "m_b, bogie frame mass (kg).",
    },
    Key {
        path: "vehicle.wheelset_mass",
        rule: Number(above(0.0, 1e5), |s| one(s.vehicle.wheelset_mass)),
        doc: "m_w, wheelset mass (kg).",
    },
    Key {
        path: "vehicle.track_mass",
        rule: Number(above(0.0, 1e5), |s| one(s.vehicle.track_mass)),
        doc: "m_r, equivalent track mass per wheelset (kg; m_r/2 per rail in the 20- and 25-DOF models).",
    },
    Key {
        path: "vehicle.carbody_length",
        rule: Number(above(0.0, 100.0), |s| one(s.vehicle.carbody_length)),
        doc: "L_c, carbody length (m).",
    },
    Key {
        path: "vehicle.carbody_wheelbase",
        rule: Number(above(0.0, 100.0), |s| one(s.vehicle.carbody_wheelbase)),
        doc: "2a_c, bogie pivot distance (m); with bogie_wheelbase shorter than carbody_length.",
    },
    Key {
        path: "vehicle.bogie_wheelbase",
        rule: Number(above(0.0, 10.0), |s| one(s.vehicle.bogie_wheelbase)),
        doc: "2a_b, bogie wheelbase (m).",
    },
    Key {
        path: "vehicle.carbody_pitch_inertia",
        rule: Number(above(0.0, 1e9), |s| one(s.vehicle.carbody_pitch_inertia)),
        doc: "J_cθ, carbody pitch inertia (kg m²; the paper's 1.840×10³ is a typo for 1.84×10⁶).",
    },
    Key {
        path: "vehicle.bogie_pitch_inertia",
        rule: Number(above(0.0, 1e7), |s| one(s.vehicle.bogie_pitch_inertia)),
        doc: "J_bθ, bogie pitch inertia (kg m²).",
    },
    Key {
        path: "vehicle.bogie_roll_inertia",
        rule: Number(above(0.0, 1e7), |s| one(s.vehicle.bogie_roll_inertia)),
        doc: "J_bφ, bogie roll inertia (kg m²; not in the paper).",
    },
    Key {
        path: "vehicle.wheelset_roll_inertia",
        rule: Number(above(0.0, 1e7), |s| one(s.vehicle.wheelset_roll_inertia)),
        doc: "J_wφ, wheelset roll inertia (kg m²; not in the paper).",
    },
    Key {
        path: "vehicle.bending_modal_mass",
        rule: Number(above(0.0, 1e7), |s| one(s.vehicle.bending_modal_mass)),
        doc: "m_mc, carbody modal mass of the first vertical bending mode (kg).",
    },
    Key {
        path: "vehicle.bending_modal_damping",
        rule: Number(above(0.0, 1e9), |s| one(s.vehicle.bending_modal_damping)),
        doc: "c_mc, carbody modal damping (N s/m).",
    },
    Key {
        path: "vehicle.bending_modal_stiffness",
        rule: Number(above(0.0, 1e12), |s| one(s.vehicle.bending_modal_stiffness)),
        doc: "k_mc, carbody modal stiffness (N/m).",
    },
    Key {
        path: "vehicle.secondary_stiffness",
        rule: Number(above(0.0, 1e10), |s| one(s.vehicle.secondary_stiffness)),
        doc: "2k_c, secondary suspension stiffness per bogie (N/m).",
    },
    Key {
        path: "vehicle.secondary_damping",
        rule: Number(above(0.0, 1e9), |s| one(s.vehicle.secondary_damping)),
        doc: "2c_c, secondary suspension damping per bogie (N s/m).",
    },
    Key {
        path: "vehicle.primary_stiffness",
        rule: Number(above(0.0, 1e10), |s| one(s.vehicle.primary_stiffness)),
        doc: "k_b, primary suspension stiffness per wheel (N/m).",
    },
    Key {
        path: "vehicle.primary_damping",
        rule: Number(above(0.0, 1e9), |s| one(s.vehicle.primary_damping)),
        doc: "c_b, primary damping per wheel (N s/m; the reference of the damping factors).",
    },
    Key {
        path: "vehicle.track_stiffness",
        rule: Number(above(0.0, 1e12), |s| one(s.vehicle.track_stiffness)),
        doc: "k_r, track stiffness per rail (N/m).",
    },
    Key {
        path: "vehicle.track_damping",
        rule: Number(above(0.0, 1e10), |s| one(s.vehicle.track_damping)),
        doc: "c_r, track damping per rail (N s/m).",
    },
    Key {
        path: "vehicle.contact_stiffness",
        rule: Number(above(0.0, 1e13), |s| one(s.vehicle.contact_stiffness)),
        doc: "k_H, linearised wheel–rail contact stiffness per wheel (N/m).",
    },
    Key {
        path: "vehicle.suspension_lateral_base",
        rule: Number(above(0.0, 5.0), |s| one(s.vehicle.suspension_lateral_base)),
        doc: "2b, lateral base of the primary suspension (m).",
    },
    Key {
        path: "vehicle.contact_lateral_base",
        rule: Number(above(0.0, 5.0), |s| one(s.vehicle.contact_lateral_base)),
        doc: "2e, lateral distance of the wheel–rail contact points (m).",
    },
    Key {
        path: "vehicle.secondary_lateral_base",
        rule: Number(from(0.0, 5.0), |s| one(s.vehicle.secondary_lateral_base)),
        doc: "2b_s, lateral base of the front bogie's secondary springs (m); 0 = one spring on the centre line.",
    },
    Key {
        path: "vehicle.secondary_damper_lateral_base",
        rule: Number(from(0.0, 5.0), |s| one(s.vehicle.secondary_damper_lateral_base)),
        doc: "2b_d, lateral base of the front bogie's secondary dampers (m); 0 = one damper on the centre line.",
    },
    Key {
        path: "vehicle.wheel_diameter_m",
        rule: Number(above(WHEEL_DIAMETER_M.0, WHEEL_DIAMETER_M.1), |s| one(s.vehicle.wheel_diameter_m)),
        doc: "D, wheel diameter on the tread (m): sets the frequency of a wheel eccentricity; left out of a written scenario at 0.92.",
    },
    Key {
        path: "track.quality",
        rule: Choice(&["QN1", "QN2"]),
        doc: "UIC 518 quality: QN1 (σ = 1.4 mm) or QN2 (1.7 mm), any case; unused where sigma_mm is given.",
    },
    Key {
        path: "track.sigma_mm",
        rule: Number(above(0.0, 50.0), |s| Vals::One(s.track.sigma_mm)),
        doc: "σ of the irregularities over sigma_band_m (mm); overrides quality.",
    },
    Key {
        path: "track.sigma_band_m",
        rule: Band(above(0.0, 1e4), |s| s.track.sigma_band_m),
        doc: "Wavelength band over which σ is defined (m).",
    },
    Key {
        path: "track.wavelength_m",
        rule: Band(above(0.0, 1e4), |s| s.track.wavelength_m),
        doc: "Wavelength band of the synthesis (m).",
    },
    Key {
        path: "track.components",
        rule: Whole(1, 100_000, |s| Some(s.track.components as u64)),
        doc: "Number of spectral lines.",
    },
    Key {
        path: "track.length_m",
        rule: Number(above(0.0, 1e6), |s| one(s.track.length_m)),
        doc: "Track length run by the leading wheelset (m).",
    },
    Key {
        path: "track.ramp_m",
        rule: Number(up_to_key("track.length_m"), |s| one(s.track.ramp_m)),
        doc: "Smoothing ramp at the start (m).",
    },
    Key {
        path: "track.jitter",
        rule: Bool,
        doc: "Jitter each line within its bin (removes the ~920 m envelope period).",
    },
    Key {
        path: "track.cross_level_ratio",
        rule: Number(from(0.0, 2.0), |s| one(s.track.cross_level_ratio)),
        doc: "σ of the cross-level over σ of the centreline level; 0 = identical rails (the paper), else σ is per rail.",
    },
    Key {
        path: "track.amplitudes",
        rule: Choice(&["fixed", "rayleigh"]),
        doc: "Line amplitudes: fixed (every realization has the spectrum exactly, the paper's) or rayleigh (a Gaussian track).",
    },
    Key {
        path: "run.model",
        rule: Model,
        doc: "Model: 15, 20 or 25 degrees of freedom.",
    },
    Key {
        path: "run.direction",
        rule: Choice(&["forward", "reverse"]),
        doc: "Which end leads: forward (wheelset 1, the paper's) or reverse (wheelset 4); left out of a written scenario when forward.",
    },
    Key {
        path: "run.speed_kmh",
        rule: Number(above(0.0, 600.0), |s| one(s.run.speed_kmh)),
        doc: "Vehicle speed (km/h).",
    },
    Key {
        path: "run.dt_s",
        rule: Number(above(0.0, 0.01), |s| one(s.run.dt_s)),
        doc: "Time step (s; 1/2048 s, the measurement's rate).",
    },
    Key {
        path: "run.settle_s",
        rule: Number(from(0.0, 1000.0), |s| one(s.run.settle_s)),
        doc: "Settling time after the last wheelset leaves the ramp, before RMS is taken (s).",
    },
    Key {
        path: "run.window_s",
        rule: Number(from(0.0, 1e5), |s| one(s.run.window_s)),
        doc: "RMS window (s); 0 = the whole run after the ramp.",
    },
    Key {
        path: "run.seed",
        rule: Whole(0, MAX_INDEX, |s| Some(s.run.seed)),
        doc: "Seed of the track phases.",
    },
    Key {
        path: "run.realization",
        rule: Whole(0, MAX_INDEX, |s| Some(s.run.realization)),
        doc: "Realization used by single-run commands (rms --method time, simulate).",
    },
    Key {
        path: "run.wheel_eccentricity_mm",
        rule: Number(from(0.0, MAX_ECCENTRICITY_MM), |s| one(s.run.wheel_eccentricity_mm)),
        doc: "Eccentricity e of every wheel (mm; 0 = round, left out of a written scenario), phases drawn per wheelset.",
    },
    Key {
        path: "run.wheel_eccentricity_offset",
        rule: Number(from(-1.0, 1.0), |s| one(s.run.wheel_eccentricity_offset)),
        doc: "Left–right offset δ: e(1 − δ) on the left wheels, e(1 + δ) on the right (left out of a written scenario at 0).",
    },
    Key {
        path: "damping.c11",
        rule: Number(from(0.0, 1.0), |s| one(s.damping.c11)),
        doc: "Factor on c_b of the damper of wheel 1 of wheelset 1 (1 = healthy, 0 = removed).",
    },
    Key {
        path: "damping.c12",
        rule: Number(from(0.0, 1.0), |s| one(s.damping.c12)),
        doc: "Factor on c_b of the damper of wheel 2 of wheelset 1 (1 = healthy, 0 = removed).",
    },
    Key {
        path: "damping.c21",
        rule: Number(from(0.0, 1.0), |s| one(s.damping.c21)),
        doc: "Factor on c_b of the damper of wheel 1 of wheelset 2 (1 = healthy, 0 = removed).",
    },
    Key {
        path: "damping.c22",
        rule: Number(from(0.0, 1.0), |s| one(s.damping.c22)),
        doc: "Factor on c_b of the damper of wheel 2 of wheelset 2 (1 = healthy, 0 = removed).",
    },
    Key {
        path: "damping.c31",
        rule: Number(from(0.0, 1.0), |s| one(s.damping.c31)),
        doc: "Factor on c_b of the damper of wheel 1 of wheelset 3 (1 = healthy, 0 = removed); rear bogie, 25-DOF model only (left out of a written scenario at 1).",
    },
    Key {
        path: "damping.c32",
        rule: Number(from(0.0, 1.0), |s| one(s.damping.c32)),
        doc: "Factor on c_b of the damper of wheel 2 of wheelset 3 (1 = healthy, 0 = removed); rear bogie, 25-DOF model only (left out of a written scenario at 1).",
    },
    Key {
        path: "damping.c41",
        rule: Number(from(0.0, 1.0), |s| one(s.damping.c41)),
        doc: "Factor on c_b of the damper of wheel 1 of wheelset 4 (1 = healthy, 0 = removed); rear bogie, 25-DOF model only (left out of a written scenario at 1).",
    },
    Key {
        path: "damping.c42",
        rule: Number(from(0.0, 1.0), |s| one(s.damping.c42)),
        doc: "Factor on c_b of the damper of wheel 2 of wheelset 4 (1 = healthy, 0 = removed); rear bogie, 25-DOF model only (left out of a written scenario at 1).",
    },
    Key {
        path: "sweep.model",
        rule: Model,
        doc: "Model of the sweep's runs.",
    },
    Key {
        path: "sweep.direction",
        rule: Choice(&["forward", "reverse", "both"]),
        doc: "Direction of the runs; both: forward on even track sections, reverse on odd ones (left out of a written scenario when forward).",
    },
    Key {
        path: "sweep.realizations",
        rule: Whole(1, 10_000_000, |s| Some(s.sweep.realizations as u64)),
        doc: "Realizations per configuration (the same tracks for every configuration).",
    },
    Key {
        path: "sweep.seed",
        rule: Whole(0, MAX_INDEX, |s| Some(s.sweep.seed)),
        doc: "Seed of every draw of the sweep.",
    },
    Key {
        path: "sweep.dampers",
        rule: Dampers,
        doc: "Dampers that fail one at a time.",
    },
    Key {
        path: "sweep.reductions",
        rule: Numbers(above(0.0, 1.0), |s| &s.sweep.reductions),
        doc: "Reductions of c_b (1 = damper removed) applied to each damper of dampers.",
    },
    Key {
        path: "sweep.reduction_range",
        rule: Table,
        doc: "Per damper, one more configuration whose runs each draw their reduction, uniform in [min, max].",
    },
    Key {
        path: "sweep.reduction_range.min",
        rule: Number(above(0.0, 1.0), |s| Vals::One(s.sweep.reduction_range.map(|r| r.min))),
        doc: "Smallest reduction drawn (below max).",
    },
    Key {
        path: "sweep.reduction_range.max",
        rule: Number(above(0.0, 1.0), |s| Vals::One(s.sweep.reduction_range.map(|r| r.max))),
        doc: "Largest reduction drawn.",
    },
    Key {
        path: "sweep.configs",
        rule: Tables,
        doc: "Extra explicit configurations (`[[sweep.configs]]`).",
    },
    Key {
        path: "sweep.configs[].c11",
        rule: Number(from(0.0, 1.0), |s| each(&s.sweep.configs, |c| c.c11)),
        doc: "Factor on c_b of c11 in this configuration (default 1).",
    },
    Key {
        path: "sweep.configs[].c12",
        rule: Number(from(0.0, 1.0), |s| each(&s.sweep.configs, |c| c.c12)),
        doc: "Factor on c_b of c12 in this configuration (default 1).",
    },
    Key {
        path: "sweep.configs[].c21",
        rule: Number(from(0.0, 1.0), |s| each(&s.sweep.configs, |c| c.c21)),
        doc: "Factor on c_b of c21 in this configuration (default 1).",
    },
    Key {
        path: "sweep.configs[].c22",
        rule: Number(from(0.0, 1.0), |s| each(&s.sweep.configs, |c| c.c22)),
        doc: "Factor on c_b of c22 in this configuration (default 1).",
    },
    Key {
        path: "sweep.random",
        rule: Table,
        doc: "Random multi-damper degradations.",
    },
    Key {
        path: "sweep.random.count",
        rule: Whole(0, 100_000, |s| s.sweep.random.as_ref().map(|r| r.count as u64)),
        doc: "Number of random configurations.",
    },
    Key {
        path: "sweep.random.min_factor",
        rule: Number(from(0.0, 1.0), |s| Vals::One(s.sweep.random.as_ref().map(|r| r.min_factor))),
        doc: "Each damper's factor is drawn uniform in [min_factor, 1].",
    },
    Key {
        path: "sweep.sigma_mm",
        rule: Dist(above(0.0, 50.0), |s| Some(&s.sweep.sigma_mm)),
        doc: "σ of the track per realization (mm).",
    },
    Key {
        path: "sweep.speed_kmh",
        rule: Dist(above(0.0, 600.0), |s| Some(&s.sweep.speed_kmh)),
        doc: "Speed per realization (km/h).",
    },
    Key {
        path: "sweep.cross_level_ratio",
        rule: Dist(from(0.0, 2.0), |s| s.sweep.cross_level_ratio.as_ref()),
        doc: "Cross-level ratio per track section; absent: track.cross_level_ratio.",
    },
    Key {
        path: "sweep.omega_c_factor",
        rule: Dist(above(OMEGA_C_FACTOR.0, OMEGA_C_FACTOR.1), |s| Some(&s.sweep.omega_c_factor)),
        doc: "Ω_c of each section's spectrum over ORE B176's (σ over sigma_band_m held); clear of Ω_s = 0.438 rad/m.",
    },
    Key {
        path: "sweep.rough_rail",
        rule: Dist(from(0.0, 1.0), |s| Some(&s.sweep.rough_rail)),
        doc: "σ of an extra process on one rail of each section (drawn per section) over the rail's σ; 0 = rails equally rough.",
    },
    Key {
        path: "sweep.common_damping",
        rule: Dist(above(0.0, 3.0), |s| Some(&s.sweep.common_damping)),
        doc: "Factor on every damper of the vehicle per section (temperature, ageing); 1 = none.",
    },
    Key {
        path: "sweep.spread",
        rule: Spread,
        doc: "Parameter spread per realization: `[vehicle]` key = ±fraction (uniform).",
    },
    Key {
        path: "sweep.spread.*",
        rule: Number(from(0.0, 0.5), |s| {
            Vals::Named(s.sweep.spread.iter().map(|(k, x)| (k.clone(), *x)).collect())
        }),
        doc: "±fraction of that `[vehicle]` key (not wheel_diameter_m).",
    },
    Key {
        path: "sweep.window_s",
        rule: Number(from(0.0, 1e5), |s| one(s.sweep.window_s)),
        doc: "RMS window (s); 0 = the whole run.",
    },
    Key {
        path: "sweep.batch",
        rule: Whole(1, 1_000_000, |s| Some(s.sweep.batch as u64)),
        doc: "Runs per batch handed to the backend (memory and progress; no row depends on it).",
    },
    Key {
        path: "fleet.vehicles",
        rule: Whole(1, 1_000_000, |s| Some(s.fleet.vehicles as u64)),
        doc: "Vehicles; realization r runs on vehicle r mod vehicles.",
    },
    Key {
        path: "fleet.primary_damping",
        rule: Dist(above(0.0, 3.0), |s| Some(&s.fleet.primary_damping)),
        doc: "Factor on c_b of each front-bogie primary damper, drawn per damper.",
    },
    Key {
        path: "fleet.rear_primary_damping",
        rule: Dist(above(0.0, 3.0), |s| Some(&s.fleet.rear_primary_damping)),
        doc: "Factor on c_b of the rear bogie's primary dampers, one per vehicle.",
    },
    Key {
        path: "fleet.secondary_damping",
        rule: Dist(above(0.0, 3.0), |s| Some(&s.fleet.secondary_damping)),
        doc: "Factor on the secondary damping 2c_c (both bogies).",
    },
    Key {
        path: "fleet.primary_stiffness",
        rule: Dist(above(0.0, 3.0), |s| Some(&s.fleet.primary_stiffness)),
        doc: "Factor on the primary stiffness k_b (all wheels).",
    },
    Key {
        path: "fleet.secondary_stiffness",
        rule: Dist(above(0.0, 3.0), |s| Some(&s.fleet.secondary_stiffness)),
        doc: "Factor on the secondary stiffness 2k_c (both bogies).",
    },
    Key {
        path: "fleet.bogie_roll_inertia",
        rule: Dist(above(0.0, 3.0), |s| Some(&s.fleet.bogie_roll_inertia)),
        doc: "Factor on the bogie roll inertia J_bφ.",
    },
    Key {
        path: "fleet.payload_kg",
        rule: Dist(up_to_key("vehicle.carbody_mass"), |s| Some(&s.fleet.payload_kg)),
        doc: "Payload per realization (kg), spread along the carbody like its own mass.",
    },
    Key {
        path: "fleet.wheel_eccentricity_mm",
        rule: Dist(from(0.0, MAX_ECCENTRICITY_MM), |s| Some(&s.fleet.wheel_eccentricity_mm)),
        doc: "Wheel eccentricity e per vehicle (mm), on all its wheels; 0 = round (left out of a written scenario).",
    },
    Key {
        path: "fleet.wheel_eccentricity_offset",
        rule: Dist(from(-1.0, 1.0), |s| Some(&s.fleet.wheel_eccentricity_offset)),
        doc: "Left–right offset δ of a vehicle's eccentricity: e(1 − δ) left, e(1 + δ) right.",
    },
    Key {
        path: "sensors.gain",
        rule: Dist(above(0.0, 3.0), |s| Some(&s.sensors.gain)),
        doc: "Gain g per vehicle and point (1 = exact).",
    },
    Key {
        path: "sensors.noise_m_s2",
        rule: Dist(from(0.0, 100.0), |s| Some(&s.sensors.noise_m_s2)),
        doc: "RMS of the noise floor per vehicle and point (m/s²).",
    },
    Key {
        path: "sensors.gain_drift",
        rule: Number(from(0.0, 0.2), |s| one(s.sensors.gain_drift)),
        doc: "SD of a step of ln g from one section of a vehicle to the next; 0 = gains fixed for life.",
    },
    Key {
        path: "features.*",
        rule: Feature,
        doc: "A named feature: an expression of points, or a table (band-limited RMS, correlation, ratio).",
    },
];
