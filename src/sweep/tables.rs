//! The sweep folder's tables of drawn values: vehicles.csv (one row per fleet vehicle) and
//! sections.csv (one row per track section), from the scenario alone.

use crate::scenario::Scenario;

/// The fleet table of a sweep folder.
pub const VEHICLES_FILE: &str = "vehicles.csv";

/// vehicles.csv of `sc`: one row per vehicle with every drawn value (parameter factors on the
/// `[vehicle]` values, sensor gains and noise floors, and in a fleet with eccentric wheels their
/// eccentricity and its left–right offset), so any row of runs.csv can be rebuilt (with its
/// realization's payload_kg; the eccentricity's phases follow from (seed, realization)) and
/// every nuisance audited.
pub fn vehicles_csv(sc: &Scenario) -> String {
    use std::fmt::Write as _;
    let points = sc.sweep.model.point_names();
    let eccentric = sc.fleet_eccentric();
    let mut out = String::from("vehicle");
    for c in crate::jobs::fleet::Vehicle::columns(points, eccentric) {
        out.push(',');
        out.push_str(&c);
    }
    out.push('\n');
    for v in 0..sc.fleet.vehicles as u32 {
        let veh = crate::jobs::fleet::vehicle(sc, v, points.len());
        let _ = write!(out, "{v}");
        for x in veh.values(eccentric) {
            let _ = write!(out, ",{x}");
        }
        out.push('\n');
    }
    out
}

/// The track-section table of a sweep folder.
pub const SECTIONS_FILE: &str = "sections.csv";

/// sections.csv of `sc`: one row per realization (a track section of one vehicle) with every
/// value drawn for it — σ, speed, payload, cross-level ratio, Ω_c factor, rough rail (0 none,
/// 1 or 2 the rail under that wheel) and its σ fraction, the common damping factor and each
/// point's gain drift factor — so what the engines used can be audited row by row.
pub fn sections_csv(sc: &Scenario) -> String {
    use crate::jobs::SectionDraw;
    use std::fmt::Write as _;
    let points = sc.sweep.model.point_names();
    let mut out = String::from("realization,vehicle,section,sigma_mm,speed_kmh,payload_kg");
    for c in SectionDraw::COLUMNS {
        let _ = write!(out, ",{c}");
    }
    if sc.sensors.gain_drift > 0.0 {
        for p in points {
            let _ = write!(out, ",gain_drift_{p}");
        }
    }
    out.push('\n');
    for r in 0..sc.sweep.realizations as u64 {
        let d = crate::jobs::draw(sc, r);
        let s = &d.section;
        let (rail, fraction) = s
            .rough_rail
            .map_or((0, 0.0), |rr| (rr.rail + 1, rr.fraction));
        let _ = write!(
            out,
            "{r},{},{},{},{},{},{},{},{rail},{fraction},{}",
            d.vehicle_index,
            s.index,
            d.sigma_mm,
            d.speed_kmh,
            d.payload_kg,
            s.cross_level_ratio,
            s.omega_c_factor,
            s.common_damping
        );
        for g in &s.gain_drift {
            let _ = write!(out, ",{g}");
        }
        out.push('\n');
    }
    out
}
