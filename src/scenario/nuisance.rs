//! The nuisances of a sweep's track sections and of time: the track spec a section draws, and
//! whether rails may differ or sensors and dampers drift between a vehicle's sections.

use super::{Dist, Scenario};
use crate::track::{RoughRail, TrackSpec};

impl Scenario {
    /// The track synthesis spec of a sweep's section: σ, cross-level ratio, Ω_c factor and
    /// rough rail as drawn for it.
    pub fn section_track_spec(
        &self,
        sigma_mm: f64,
        cross_level_ratio: f64,
        omega_c_factor: f64,
        rough_rail: Option<RoughRail>,
    ) -> TrackSpec {
        TrackSpec {
            cross_level_ratio,
            omega_c_factor,
            rough_rail,
            ..self.track_spec(sigma_mm)
        }
    }

    /// Whether some section of the sweep may carry a cross-level or a rough rail.
    pub(super) fn sweep_rails_differ(&self) -> bool {
        let s = &self.sweep;
        s.cross_level_ratio
            .as_ref()
            .is_some_and(|d| *d != Dist::Fixed(0.0))
            || s.rough_rail != Dist::Fixed(0.0)
    }

    /// Whether a vehicle's sensors or dampers change between its sections (the per-vehicle
    /// baseline then references a section to earlier ones only, as a real history would).
    pub fn drifts(&self) -> bool {
        self.sensors.gain_drift > 0.0 || self.sweep.common_damping != Dist::Fixed(1.0)
    }
}
