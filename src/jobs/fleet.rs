//! The fleet: each vehicle's tolerances and sensors, drawn once from (sweep.seed, vehicle
//! index), and each realization's payload, drawn from (sweep.seed, realization). Any shard, batch
//! or command rebuilds the same vehicle from its index alone.
//!
//! Must not: assemble or integrate anything (that is [`super::plan`]).

use crate::engine::Eccentricity;
use crate::model::{DampingFactors, VehicleParams};
use crate::scenario::{Dist, Scenario, MAX_ECCENTRICITY_MM};
use crate::track::{self, Stream};

/// One vehicle of the fleet: its own parameter factors (1 = nominal) and sensors.
#[derive(Debug, Clone, PartialEq)]
pub struct Vehicle {
    pub index: u32,
    /// Factors on c_b of its front-bogie dampers c11, c12, c21, c22 (a fault multiplies them).
    pub front_damping: [f64; 4],
    /// Factors of [`crate::scenario::FleetSection::tolerances`] after the front dampers:
    /// rear primary damping, secondary damping, primary stiffness, secondary stiffness, bogie roll
    /// inertia.
    pub rear_primary_damping: f64,
    pub secondary_damping: f64,
    pub primary_stiffness: f64,
    pub secondary_stiffness: f64,
    pub bogie_roll_inertia: f64,
    /// Wheel eccentricity e of all its wheels (mm; 0 = round) and its left–right offset δ
    /// (left e(1 − δ), right e(1 + δ)).
    pub wheel_eccentricity_mm: f64,
    pub wheel_eccentricity_offset: f64,
    /// Sensor gain g per measurement point, in the model's point order.
    pub gain: Vec<f64>,
    /// Sensor noise floor n per point (RMS, m/s²).
    pub noise_m_s2: Vec<f64>,
}

/// Draws `dist` with the pair of uniforms of `stream` at (key, 2i), (key, 2i + 1).
fn sample(dist: &Dist, seed: u64, key: u64, stream: Stream, i: u64) -> f64 {
    dist.sample(
        track::uniform(seed, key, stream, 2 * i),
        track::uniform(seed, key, stream, 2 * i + 1),
    )
}

/// The vehicle that realization `r` runs on.
pub fn vehicle_of(sc: &Scenario, r: u64) -> u32 {
    (r % sc.fleet.vehicles as u64) as u32
}

/// Vehicle `v` of the scenario's fleet (`n_points` measurement points).
pub fn vehicle(sc: &Scenario, v: u32, n_points: usize) -> Vehicle {
    let f = &sc.fleet;
    let seed = sc.sweep.seed;
    let key = u64::from(v);
    let tol = |i: u64, d: &Dist| sample(d, seed, key, Stream::Vehicle, i);
    let front_damping = std::array::from_fn(|k| tol(k as u64, &f.primary_damping));
    let s = &sc.sensors;
    Vehicle {
        index: v,
        front_damping,
        rear_primary_damping: tol(4, &f.rear_primary_damping),
        secondary_damping: tol(5, &f.secondary_damping),
        primary_stiffness: tol(6, &f.primary_stiffness),
        secondary_stiffness: tol(7, &f.secondary_stiffness),
        bogie_roll_inertia: tol(8, &f.bogie_roll_inertia),
        wheel_eccentricity_mm: tol(9, &f.wheel_eccentricity_mm).clamp(0.0, MAX_ECCENTRICITY_MM),
        wheel_eccentricity_offset: tol(10, &f.wheel_eccentricity_offset).clamp(-1.0, 1.0),
        gain: (0..n_points as u64)
            .map(|p| sample(&s.gain, seed, key, Stream::Sensor, p))
            .collect(),
        noise_m_s2: (0..n_points as u64)
            .map(|p| sample(&s.noise_m_s2, seed, key, Stream::Sensor, 1000 + p))
            .collect(),
    }
}

/// The factor on each of vehicle `v`'s sensor gains at its section `section` (0 = its first):
/// exp of a random walk of `sensors.gain_drift`-SD normal steps, one per section after the
/// first, each point its own, from (seed, vehicle, [`Stream::Drift`], point, step).
pub fn gain_drift(sc: &Scenario, v: u32, section: u64, n_points: usize) -> Vec<f64> {
    let sd = sc.sensors.gain_drift;
    let seed = sc.sweep.seed;
    (0..n_points as u64)
        .map(|p| {
            let walk: f64 = (1..=section)
                .map(|i| {
                    let k = (p << 40) | (2 * i);
                    crate::scenario::dist::standard_normal(
                        track::uniform(seed, u64::from(v), Stream::Drift, k),
                        track::uniform(seed, u64::from(v), Stream::Drift, k + 1),
                    )
                })
                .sum();
            (sd * walk).exp()
        })
        .collect()
}

/// The wheels' eccentricity of realization `r` of `seed` on a vehicle whose wheels have
/// eccentricity `amplitude_mm`, offset `offset` and diameter `diameter_m`: the phases of
/// [`track::wheel_phases`] (`None` for round wheels).
pub fn eccentricity(
    amplitude_mm: f64,
    offset: f64,
    diameter_m: f64,
    seed: u64,
    r: u64,
) -> Option<Eccentricity> {
    (amplitude_mm > 0.0)
        .then(|| {
            Eccentricity::from_wheels(
                amplitude_mm * 1e-3,
                offset,
                diameter_m,
                track::wheel_phases(seed, r),
            )
        })
        .flatten()
}

/// The payload (kg) of realization `r`.
pub fn payload_kg(sc: &Scenario, r: u64) -> f64 {
    sample(&sc.fleet.payload_kg, sc.sweep.seed, r, Stream::Payload, 0).max(0.0)
}

/// `p` carrying `payload_kg`, spread along the body like its own mass: the shape of the mass
/// distribution, hence the pitch inertia and the bending modal mass per kg, is kept.
pub fn with_payload(mut p: VehicleParams, payload_kg: f64) -> VehicleParams {
    if payload_kg > 0.0 {
        let scale = (p.carbody_mass + payload_kg) / p.carbody_mass;
        p.carbody_mass *= scale;
        p.carbody_pitch_inertia *= scale;
        p.bending_modal_mass *= scale;
    }
    p
}

impl Vehicle {
    /// The parameters of this vehicle carrying `payload_kg`, from the scenario's `base`.
    pub fn params(&self, base: &VehicleParams, payload_kg: f64) -> VehicleParams {
        let mut p = base.clone();
        p.secondary_damping *= self.secondary_damping;
        p.primary_stiffness *= self.primary_stiffness;
        p.secondary_stiffness *= self.secondary_stiffness;
        p.bogie_roll_inertia *= self.bogie_roll_inertia;
        with_payload(p, payload_kg)
    }

    /// The damping factors of this vehicle's front dampers under a fault configuration (a
    /// rear-bogie fault's factors, 25-DOF only, pass through: the vehicle's own rear factor is
    /// [`Self::rear_primary_damping`], on all four).
    pub fn damping(&self, fault: &DampingFactors) -> DampingFactors {
        let f = fault.as_array();
        DampingFactors::from_array(std::array::from_fn(|k| f[k] * self.front_damping[k]))
            .with_rear(fault.rear())
    }

    /// This vehicle with its gains scaled by a section's drift factors (none: unchanged).
    pub fn drifted(&self, drift: &[f64]) -> std::borrow::Cow<'_, Vehicle> {
        if drift.is_empty() {
            return std::borrow::Cow::Borrowed(self);
        }
        let mut v = self.clone();
        for (g, d) in v.gain.iter_mut().zip(drift) {
            *g *= d;
        }
        std::borrow::Cow::Owned(v)
    }

    /// A window's measured mean square at point `p` from the true one: g²·ms + n².
    pub fn measured(&self, p: usize, mean_square: f64) -> f64 {
        let (g, n) = (self.gain[p], self.noise_m_s2[p]);
        g * g * mean_square + n * n
    }

    /// A window's measured covariance from the true one (both packed, `engine::pairs` order):
    /// g_i g_j C_ij + δ_ij n_i², so its diagonal is [`Self::measured`] bit for bit.
    pub fn measured_covariance(&self, cov: &[f64]) -> Vec<f64> {
        crate::engine::pairs(self.gain.len())
            .zip(cov)
            .map(|((i, j), &c)| {
                if i == j {
                    self.measured(i, c)
                } else {
                    self.gain[i] * self.gain[j] * c
                }
            })
            .collect()
    }

    /// The columns of vehicles.csv for `points`, after `vehicle`; with `eccentric` (a fleet
    /// with eccentric wheels) also `wheel_eccentricity_mm` and `wheel_eccentricity_offset`.
    pub fn columns(points: &[&str], eccentric: bool) -> Vec<String> {
        let mut c: Vec<String> = DampingFactors::NAMES
            .iter()
            .map(|d| format!("{d}_factor"))
            .collect();
        for k in [
            "rear_primary_damping",
            "secondary_damping",
            "primary_stiffness",
            "secondary_stiffness",
            "bogie_roll_inertia",
        ] {
            c.push(format!("{k}_factor"));
        }
        c.extend(points.iter().map(|p| format!("gain_{p}")));
        c.extend(points.iter().map(|p| format!("noise_{p}_m_s2")));
        if eccentric {
            c.extend(["wheel_eccentricity_mm", "wheel_eccentricity_offset"].map(String::from));
        }
        c
    }

    /// This vehicle's values in [`Self::columns`] order.
    pub fn values(&self, eccentric: bool) -> Vec<f64> {
        let mut v = self.front_damping.to_vec();
        v.extend([
            self.rear_primary_damping,
            self.secondary_damping,
            self.primary_stiffness,
            self.secondary_stiffness,
            self.bogie_roll_inertia,
        ]);
        v.extend(&self.gain);
        v.extend(&self.noise_m_s2);
        if eccentric {
            v.extend([self.wheel_eccentricity_mm, self.wheel_eccentricity_offset]);
        }
        v
    }
}
