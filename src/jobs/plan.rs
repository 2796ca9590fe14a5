//! The Monte Carlo plan: fault configurations × realizations, each realization's σ, speed and
//! parameter draws, all keyed by (seed, realization) so any run can be rebuilt alone.

use std::sync::Arc;

use crate::engine::{discretize, DiscreteSystem, RunJob};
use crate::model::{assemble, DampingFactors, ModelKind, VehicleParams};
use crate::scenario::Scenario;
use crate::track::{self, Stream};

/// One damping configuration of the sweep; index 0 is always the healthy one.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    pub damping: DampingFactors,
}

/// The configurations of `[sweep]`: healthy, then each damper × reduction, then explicit
/// configs, then random degradations.
pub fn configurations(sc: &Scenario) -> Vec<Config> {
    let s = &sc.sweep;
    let mut out = vec![Config {
        damping: DampingFactors::HEALTHY,
    }];
    for d in &s.dampers {
        let Some(i) = DampingFactors::index_of(d) else {
            continue;
        };
        for &r in &s.reductions {
            let mut a = [1.0; 4];
            a[i] = 1.0 - r;
            out.push(Config {
                damping: DampingFactors::from_array(a),
            });
        }
    }
    for c in &s.configs {
        out.push(Config {
            damping: DampingFactors::from_array([c.c11, c.c12, c.c21, c.c22]),
        });
    }
    if let Some(r) = &s.random {
        for i in 0..r.count {
            let mut a = [1.0; 4];
            for (k, v) in a.iter_mut().enumerate() {
                let u = track::uniform(s.seed, i as u64, Stream::Parameter, 1000 + k as u64);
                *v = r.min_factor + (1.0 - r.min_factor) * u;
            }
            out.push(Config {
                damping: DampingFactors::from_array(a),
            });
        }
    }
    out
}

/// What varies per realization.
#[derive(Debug, Clone, PartialEq)]
pub struct Draw {
    pub sigma_mm: f64,
    pub speed_kmh: f64,
    pub vehicle: VehicleParams,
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
    let mut vehicle = sc.vehicle.clone();
    if !s.spread.is_empty() {
        let mut t = toml::Table::try_from(&vehicle).expect("vehicle serialises");
        for (i, (k, frac)) in s.spread.iter().enumerate() {
            if let Some(toml::Value::Float(x)) = t.get_mut(k) {
                *x *= 1.0 + frac * (2.0 * u(Stream::Parameter, i as u64) - 1.0);
            }
        }
        vehicle = toml::Value::Table(t)
            .try_into()
            .expect("a scaled vehicle deserialises");
    }
    Draw {
        sigma_mm,
        speed_kmh,
        vehicle,
    }
}

/// Builds the sweep's runs: caches the discrete system per configuration when the vehicle does
/// not vary.
pub struct SweepJobs<'a> {
    sc: &'a Scenario,
    model: ModelKind,
    configs: Vec<Config>,
    cache: Vec<Option<Arc<DiscreteSystem>>>,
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
        let cache = vec![None; configs.len()];
        Self {
            sc,
            model: sc.sweep.model,
            configs,
            cache,
        }
    }

    /// The configurations.
    pub fn configs(&self) -> &[Config] {
        &self.configs
    }

    /// Total runs (configurations × realizations).
    pub fn total_runs(&self) -> u64 {
        self.configs.len() as u64 * self.sc.sweep.realizations as u64
    }

    /// The run at canonical index `i` = config × realizations + realization.
    pub fn run(&mut self, i: u64) -> Result<PlannedRun, crate::engine::EngineError> {
        let nr = self.sc.sweep.realizations as u64;
        let (config, realization) = ((i / nr) as usize, i % nr);
        let draw = draw(self.sc, realization);
        let damping = self.configs[config].damping;
        let system = if self.sc.sweep.spread.is_empty() {
            if self.cache[config].is_none() {
                let ss = assemble(self.model, &draw.vehicle, &damping).state_space();
                self.cache[config] = Some(Arc::new(discretize(&ss, self.sc.run.dt_s)));
            }
            self.cache[config].clone().expect("cached")
        } else {
            let ss = assemble(self.model, &draw.vehicle, &damping).state_space();
            Arc::new(discretize(&ss, self.sc.run.dt_s))
        };
        let spec = self.sc.track_spec(draw.sigma_mm);
        let realization_track = track::realization(&spec, self.sc.sweep.seed, realization);
        let speed_mps = draw.speed_kmh / 3.6;
        let delays = draw.vehicle.wheelset_delays_m();
        let grid = super::grid(self.sc, speed_mps, &delays, self.sc.sweep.window_s)?;
        Ok(PlannedRun {
            config,
            realization,
            draw,
            job: RunJob {
                system,
                track: Arc::new(realization_track),
                speed_mps,
                delays_m: delays,
                grid,
            },
        })
    }
}
