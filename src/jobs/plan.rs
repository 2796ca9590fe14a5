//! The Monte Carlo plan: fault configurations × realizations, each realization's σ, speed,
//! vehicle, payload and parameter draws, all keyed by (seed, realization) or (seed, vehicle) so
//! any run can be rebuilt alone.

use std::collections::HashMap;
use std::sync::Arc;

use rayon::prelude::*;

use super::fleet::{self, Vehicle};
use crate::engine::{discretize, DiscreteSystem, RunJob};
use crate::model::{assemble_vehicle, DampingFactors, Direction, Inputs, ModelKind, VehicleParams};
use crate::scenario::{Dist, Scenario, SweepDirection};
use crate::track::{self, Stream};

/// A reduction drawn per run: damper `damper` loses a fraction uniform in [min, max] of its
/// damping, drawn from (seed, realization, damper).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrawnReduction {
    pub damper: usize,
    pub min: f64,
    pub max: f64,
    pub seed: u64,
}

impl DrawnReduction {
    /// The reduction of realization `r`.
    pub fn reduction(&self, r: u64) -> f64 {
        let u = track::uniform(self.seed, r, Stream::Reduction, self.damper as u64);
        self.min + (self.max - self.min) * u
    }
}

/// One damping configuration of the sweep; index 0 is always the healthy one.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    /// The factors (for a drawn configuration, those of the largest reduction).
    pub damping: DampingFactors,
    /// A reduction drawn per run instead of the fixed `damping`.
    pub drawn: Option<DrawnReduction>,
}

impl Config {
    fn fixed(damping: DampingFactors) -> Self {
        Config {
            damping,
            drawn: None,
        }
    }

    /// The factors of realization `r` of this configuration.
    pub fn damping_of(&self, r: u64) -> DampingFactors {
        match &self.drawn {
            None => self.damping,
            Some(d) => {
                let mut a = [1.0; 8];
                a[d.damper] = 1.0 - d.reduction(r);
                DampingFactors::from_all(a)
            }
        }
    }
}

/// How a sweep orders its runs (manifest.json's `run_order`): realization-major, every
/// configuration of realization 0, then of realization 1, …, so that a batch of consecutive
/// runs holds the configurations of a few realizations, which see the same track (common random
/// numbers) and whose input an engine synthesises once. Sweeps of railfault before this order
/// were configuration-major and have no `run_order`.
pub const RUN_ORDER: &str = "realization-major";

/// The canonical index of run (`config`, `realization`) of a plan of `n_configs`
/// configurations ([`RUN_ORDER`]).
pub fn run_index(config: usize, realization: u64, n_configs: usize) -> u64 {
    realization * n_configs as u64 + config as u64
}

/// The (configuration, realization) of canonical index `i` of a plan of `n_configs`
/// configurations ([`RUN_ORDER`]).
pub fn run_parts(i: u64, n_configs: usize) -> (usize, u64) {
    let nc = n_configs.max(1) as u64;
    ((i % nc) as usize, i / nc)
}

/// The configurations of `[sweep]`: healthy, then each damper × reduction, then each damper
/// with a drawn reduction, then explicit configs, then random degradations.
pub fn configurations(sc: &Scenario) -> Vec<Config> {
    let s = &sc.sweep;
    let mut out = vec![Config::fixed(DampingFactors::HEALTHY)];
    let dampers: Vec<usize> = s.dampers.iter().map(|d| d.index()).collect();
    for &i in &dampers {
        for &r in &s.reductions {
            let mut a = [1.0; 8];
            a[i] = 1.0 - r;
            out.push(Config::fixed(DampingFactors::from_all(a)));
        }
    }
    if let Some(range) = &s.reduction_range {
        for &i in &dampers {
            let mut a = [1.0; 8];
            a[i] = 1.0 - range.max;
            out.push(Config {
                damping: DampingFactors::from_all(a),
                drawn: Some(DrawnReduction {
                    damper: i,
                    min: range.min,
                    max: range.max,
                    seed: s.seed,
                }),
            });
        }
    }
    for c in &s.configs {
        out.push(Config::fixed(DampingFactors::from_array([
            c.c11, c.c12, c.c21, c.c22,
        ])));
    }
    if let Some(r) = &s.random {
        for i in 0..r.count {
            let mut a = [1.0; 4];
            for (k, v) in a.iter_mut().enumerate() {
                let u = track::uniform(s.seed, i as u64, Stream::Parameter, 1000 + k as u64);
                *v = r.min_factor + (1.0 - r.min_factor) * u;
            }
            out.push(Config::fixed(DampingFactors::from_array(a)));
        }
    }
    out
}

/// What varies per realization.
#[derive(Debug, Clone, PartialEq)]
pub struct Draw {
    pub sigma_mm: f64,
    pub speed_kmh: f64,
    /// The fleet vehicle the realization runs on.
    pub vehicle_index: u32,
    /// Its payload (kg).
    pub payload_kg: f64,
    /// The vehicle's parameters (tolerances, payload, `sweep.spread` and the section's common
    /// damping factor applied).
    pub vehicle: VehicleParams,
    /// The track section's own draws.
    pub section: SectionDraw,
    /// Which end leads on this section ([`direction_of`]).
    pub direction: Direction,
}

/// The direction of realization `r` under `sweep.direction`: "both" runs even sections
/// (section r div V of vehicle r mod V) forward and odd ones reverse, so every vehicle's
/// baseline sees both directions.
pub fn direction_of(sc: &Scenario, r: u64) -> Direction {
    match sc.sweep.direction {
        SweepDirection::Forward => Direction::Forward,
        SweepDirection::Reverse => Direction::Reverse,
        SweepDirection::Both if (r / sc.fleet.vehicles as u64).is_multiple_of(2) => {
            Direction::Forward
        }
        SweepDirection::Both => Direction::Reverse,
    }
}

/// The draws of one track section (realization r: section r div V of vehicle r mod V).
#[derive(Debug, Clone, PartialEq)]
pub struct SectionDraw {
    /// Which of its vehicle's sections this is, in time order.
    pub index: u64,
    pub cross_level_ratio: f64,
    pub omega_c_factor: f64,
    pub rough_rail: Option<track::RoughRail>,
    /// Factor on every damper of the vehicle.
    pub common_damping: f64,
    /// Factor on each point's sensor gain from its drift since the vehicle's first section
    /// (empty without drift).
    pub gain_drift: Vec<f64>,
}

impl SectionDraw {
    /// The columns of sections.csv after realization, vehicle, section.
    pub const COLUMNS: [&'static str; 5] = [
        "cross_level_ratio",
        "omega_c_factor",
        "rough_rail",
        "rough_rail_fraction",
        "common_damping",
    ];
}

/// The section draws of realization `r`, from (seed, r, [`Stream::Section`]).
pub fn section_draw(sc: &Scenario, r: u64) -> SectionDraw {
    let s = &sc.sweep;
    let u = |i| track::uniform(s.seed, r, Stream::Section, i);
    let cross_level_ratio = s
        .cross_level_ratio
        .as_ref()
        .map_or(sc.track.cross_level_ratio, |d| {
            d.sample(u(0), u(1)).clamp(0.0, 2.0)
        });
    let (lo, hi) = crate::scenario::OMEGA_C_FACTOR;
    let omega_c_factor = s.omega_c_factor.sample(u(2), u(3)).clamp(lo, hi);
    let fraction = s.rough_rail.sample(u(4), u(5)).clamp(0.0, 1.0);
    let rough_rail = (fraction > 0.0).then(|| track::RoughRail {
        rail: usize::from(u(6) >= 0.5),
        fraction,
    });
    let index = r / sc.fleet.vehicles as u64;
    let gain_drift = if sc.sensors.gain_drift > 0.0 {
        let points = sc.sweep.model.point_names().len();
        fleet::gain_drift(sc, fleet::vehicle_of(sc, r), index, points)
    } else {
        Vec::new()
    };
    SectionDraw {
        index,
        cross_level_ratio,
        omega_c_factor,
        rough_rail,
        common_damping: s.common_damping.sample(u(7), u(8)).clamp(1e-3, 3.0),
        gain_drift,
    }
}

/// The draws of realization `r` (identical for every configuration: common random numbers).
pub fn draw(sc: &Scenario, r: u64) -> Draw {
    let s = &sc.sweep;
    let u = |stream, i| track::uniform(s.seed, r, stream, i);
    let sigma_mm = s
        .sigma_mm
        .sample(u(Stream::Sigma, 0), u(Stream::Sigma, 1))
        .clamp(1e-3, 50.0);
    let speed_kmh = s
        .speed_kmh
        .sample(u(Stream::Speed, 0), u(Stream::Speed, 1))
        .clamp(1.0, 600.0);
    let mut base = sc.vehicle.clone();
    if !s.spread.is_empty() {
        let mut t = toml::Table::try_from(&base).expect("vehicle serialises");
        for (i, (k, frac)) in s.spread.iter().enumerate() {
            if let Some(toml::Value::Float(x)) = t.get_mut(k) {
                *x *= 1.0 + frac * (2.0 * u(Stream::Parameter, i as u64) - 1.0);
            }
        }
        base = toml::Value::Table(t)
            .try_into()
            .expect("a scaled vehicle deserialises");
    }
    let vehicle_index = fleet::vehicle_of(sc, r);
    let payload_kg = fleet::payload_kg(sc, r);
    let mut vehicle = if sc.fleet.is_nominal() {
        base
    } else {
        fleet::vehicle(sc, vehicle_index, 0).params(&base, payload_kg)
    };
    let section = section_draw(sc, r);
    if section.common_damping != 1.0 {
        vehicle.secondary_damping *= section.common_damping;
    }
    Draw {
        sigma_mm,
        speed_kmh,
        vehicle_index,
        payload_kg,
        vehicle,
        section,
        direction: direction_of(sc, r),
    }
}

impl Draw {
    /// The wheelset delays of this run: its vehicle's, in its direction.
    pub fn delays_m(&self) -> [f64; 4] {
        self.vehicle.delays_m(self.direction)
    }

    /// The track of this section.
    pub fn track_spec(&self, sc: &Scenario) -> track::TrackSpec {
        sc.section_track_spec(
            self.sigma_mm,
            self.section.cross_level_ratio,
            self.section.omega_c_factor,
            self.section.rough_rail,
        )
    }
}

/// Which runs share a discrete system: a configuration on one vehicle, unless the vehicle's
/// parameters vary per realization (payload or `sweep.spread`), when every run has its own.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum SystemKey {
    Vehicle { config: usize, vehicle: u32 },
    Run { config: usize, realization: u64 },
}

/// Builds the sweep's runs: each distinct discrete system once (in parallel), cached while its
/// runs may still come (per-run systems are dropped after their batch).
pub struct SweepJobs<'a> {
    sc: &'a Scenario,
    model: ModelKind,
    inputs: Inputs,
    configs: Vec<Config>,
    vehicles: Vec<Vehicle>,
    cache: HashMap<SystemKey, Arc<DiscreteSystem>>,
}

/// One run's identity and inputs.
#[derive(Debug, Clone)]
pub struct PlannedRun {
    pub config: usize,
    pub realization: u64,
    pub draw: Draw,
    pub job: RunJob,
}

impl<'a> SweepJobs<'a> {
    pub fn new(sc: &'a Scenario) -> Self {
        let configs = configurations(sc);
        let n_points = sc.sweep.model.point_names().len();
        let vehicles = (0..sc.fleet.vehicles as u32)
            .map(|v| fleet::vehicle(sc, v, n_points))
            .collect();
        Self {
            sc,
            model: sc.sweep.model,
            inputs: sc.inputs(),
            configs,
            vehicles,
            cache: HashMap::new(),
        }
    }

    /// The configurations.
    pub fn configs(&self) -> &[Config] {
        &self.configs
    }

    /// The fleet's vehicles, by index.
    pub fn vehicles(&self) -> &[Vehicle] {
        &self.vehicles
    }

    /// Total runs (configurations × realizations).
    pub fn total_runs(&self) -> u64 {
        self.configs.len() as u64 * self.sc.sweep.realizations as u64
    }

    fn key(&self, config: usize, realization: u64) -> SystemKey {
        // A payload drawn per realization (or a spread) gives every run its own vehicle, and a
        // drawn reduction its own damping.
        let per_run = !self.sc.sweep.spread.is_empty()
            || !matches!(self.sc.fleet.payload_kg, Dist::Fixed(_))
            || !matches!(self.sc.sweep.common_damping, Dist::Fixed(_))
            || self.configs[config].drawn.is_some();
        if per_run {
            SystemKey::Run {
                config,
                realization,
            }
        } else {
            SystemKey::Vehicle {
                config,
                vehicle: fleet::vehicle_of(self.sc, realization),
            }
        }
    }

    fn system(&self, config: usize, realization: u64, draw: &Draw) -> DiscreteSystem {
        let v = &self.vehicles[draw.vehicle_index as usize];
        let common = draw.section.common_damping;
        let mut damping = v.damping(&self.configs[config].damping_of(realization));
        if common != 1.0 {
            // The rear bogie's dampers take `common` through the rear factor below.
            damping = DampingFactors::from_array(damping.as_array().map(|c| c * common))
                .with_rear(damping.rear());
        }
        let ss = assemble_vehicle(
            self.model,
            &draw.vehicle,
            &damping,
            v.rear_primary_damping * common,
            self.inputs,
        )
        .state_space();
        discretize(&ss, self.sc.run.dt_s)
    }

    /// The run at canonical index `i` ([`run_index`]).
    pub fn run(&mut self, i: u64) -> Result<PlannedRun, crate::engine::EngineError> {
        Ok(self.runs(&[i])?.pop().expect("one run asked"))
    }

    /// The runs at canonical indices `indices`, their new systems built in parallel.
    pub fn runs(&mut self, indices: &[u64]) -> Result<Vec<PlannedRun>, crate::engine::EngineError> {
        let nc = self.configs.len();
        let ids: Vec<(usize, u64)> = indices.iter().map(|&i| run_parts(i, nc)).collect();
        let draws: Vec<Draw> = ids.iter().map(|&(_, r)| draw(self.sc, r)).collect();
        let mut missing: Vec<(SystemKey, usize)> = Vec::new();
        let mut seen = std::collections::HashSet::new();
        for (k, &(config, r)) in ids.iter().enumerate() {
            let key = self.key(config, r);
            if !self.cache.contains_key(&key) && seen.insert(key) {
                missing.push((key, k));
            }
        }
        let built: Vec<(SystemKey, Arc<DiscreteSystem>)> = missing
            .par_iter()
            .map(|&(key, k)| {
                let (config, r) = ids[k];
                (key, Arc::new(self.system(config, r, &draws[k])))
            })
            .collect();
        self.cache.extend(built);
        let mut out = Vec::with_capacity(ids.len());
        // One track per realization, shared by its runs (the engines see one input).
        let mut tracks: HashMap<u64, Arc<track::Realization>> = HashMap::new();
        for (&(config, realization), draw) in ids.iter().zip(draws) {
            let system = self.cache[&self.key(config, realization)].clone();
            let track = tracks
                .entry(realization)
                .or_insert_with(|| {
                    let spec = draw.track_spec(self.sc);
                    Arc::new(track::realization(&spec, self.sc.sweep.seed, realization))
                })
                .clone();
            let speed_mps = draw.speed_kmh / 3.6;
            let delays = draw.delays_m();
            let grid = super::grid(self.sc, speed_mps, &delays, self.sc.sweep.window_s)?;
            let v = &self.vehicles[draw.vehicle_index as usize];
            let eccentricity = fleet::eccentricity(
                v.wheel_eccentricity_mm,
                v.wheel_eccentricity_offset,
                draw.vehicle.wheel_diameter_m,
                self.sc.sweep.seed,
                realization,
            );
            out.push(PlannedRun {
                config,
                realization,
                draw,
                job: RunJob {
                    system,
                    track,
                    speed_mps,
                    delays_m: delays,
                    grid,
                    eccentricity,
                },
            });
        }
        // Per-run systems never come again; shared ones stay (one per configuration × vehicle).
        self.cache
            .retain(|k, _| matches!(k, SystemKey::Vehicle { .. }));
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::{run_index, run_parts};

    /// Guards: the canonical index is realization-major and `run_parts` inverts `run_index`.
    #[test]
    fn run_indices_are_realization_major_and_invert() {
        let nc = 21;
        let mut next = 0;
        for r in 0..5u64 {
            for c in 0..nc {
                assert_eq!(run_index(c, r, nc), next);
                assert_eq!(run_parts(next, nc), (c, r));
                next += 1;
            }
        }
    }
}
