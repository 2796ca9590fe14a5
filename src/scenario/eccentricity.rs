//! The wheel-eccentricity keys: `vehicle.wheel_diameter_m`, `run.wheel_eccentricity_mm`,
//! `run.wheel_eccentricity_offset`, `fleet.wheel_eccentricity_mm` and
//! `fleet.wheel_eccentricity_offset`. The serialised defaults leave them out (a scenario
//! without eccentricity writes its scenario.toml, and so hashes, as before), so they are known
//! and typed here by name; their ranges are checked here.

use super::{range, Dist, Scenario, ScenarioError};

/// The keys of this module (known to `--set` and to a file though absent from the serialised
/// defaults).
pub(super) const EXTRA_KEYS: [&str; 5] = [
    "vehicle.wheel_diameter_m",
    "run.wheel_eccentricity_mm",
    "run.wheel_eccentricity_offset",
    "fleet.wheel_eccentricity_mm",
    "fleet.wheel_eccentricity_offset",
];

/// Those of [`EXTRA_KEYS`] that take a plain number (the `[fleet]` ones take a distribution).
pub(super) const NUMBER_KEYS: [&str; 3] = [
    "vehicle.wheel_diameter_m",
    "run.wheel_eccentricity_mm",
    "run.wheel_eccentricity_offset",
];

/// Largest eccentricity amplitude (mm): far beyond a wheel in service (a few tenths of a mm
/// is the wheel lathe's trigger), so a typo in the units is caught.
pub const MAX_ECCENTRICITY_MM: f64 = 2.0;

/// The range of the wheel diameter (m): (min, max], a tram's worn wheel to a locomotive's.
pub const WHEEL_DIAMETER_M: (f64, f64) = (0.6, 1.3);

pub(super) fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

pub(super) fn is_none(d: &Dist) -> bool {
    *d == Dist::Fixed(0.0)
}

impl Scenario {
    /// Whether the fleet's vehicles may have eccentric wheels.
    pub fn fleet_eccentric(&self) -> bool {
        self.fleet.wheel_eccentricity_mm != Dist::Fixed(0.0)
    }

    /// Whether a wheel's eccentricity may differ from the other's on its axle (a left–right
    /// offset of eccentric wheels, in the fleet or the `[run]`): the models then take the
    /// cross-level inputs, which carry half the difference.
    pub(super) fn eccentricity_differs(&self) -> bool {
        (self.fleet_eccentric() && self.fleet.wheel_eccentricity_offset != Dist::Fixed(0.0))
            || (self.run.wheel_eccentricity_mm > 0.0 && self.run.wheel_eccentricity_offset != 0.0)
    }

    pub(super) fn validate_eccentricity(&self) -> Result<(), ScenarioError> {
        let (lo, hi) = WHEEL_DIAMETER_M;
        range(
            "vehicle.wheel_diameter_m",
            self.vehicle.wheel_diameter_m,
            lo,
            false,
            hi,
        )?;
        let r = &self.run;
        range(
            "run.wheel_eccentricity_mm",
            r.wheel_eccentricity_mm,
            0.0,
            true,
            MAX_ECCENTRICITY_MM,
        )?;
        range(
            "run.wheel_eccentricity_offset",
            r.wheel_eccentricity_offset,
            -1.0,
            true,
            1.0,
        )?;
        let f = &self.fleet;
        f.wheel_eccentricity_mm
            .validate_from_zero("fleet.wheel_eccentricity_mm", MAX_ECCENTRICITY_MM)?;
        f.wheel_eccentricity_offset
            .validate_closed("fleet.wheel_eccentricity_offset", -1.0, 1.0)
    }
}
