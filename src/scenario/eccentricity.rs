//! The wheel eccentricity of a scenario: the limits of `vehicle.wheel_diameter_m` and of the
//! eccentricity keys (checked by the key table), their omission from a written scenario at
//! zero (a scenario without eccentricity writes its scenario.toml, and so hashes, as before),
//! and whether a scenario's wheels are eccentric.

use super::{Dist, Scenario};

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
}
