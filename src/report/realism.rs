//! The study report's population and realism sections: the population the study ran on, its
//! healthy RMS against the paper's measurements, and what realism costs (the idealized against
//! the realistic population).
//!
//! Must not: compute statistics or physics (they come from [`crate::detect::DetectResults`] and
//! the study's context).

use std::fmt::Write as _;

use super::context::{IdealRun, StudyContext};
use super::text::{auc_ci, pairs_of, pct};
use crate::detect::findings::{HealthyStats, StudyFindings, SPEED_NEAR_KMH};
use crate::detect::{Damper, DetectResults};
use crate::findings::Calibration;
use crate::scenario::Scenario;

/// The fleet's description, its healthy RMS against the measurement with the calibration, and
/// the comparison with the idealized population.
pub(super) fn population(
    md: &mut String,
    res: &DetectResults,
    found: &StudyFindings,
    c: &StudyContext,
) {
    let s = &c.scenario;
    let _ = writeln!(md, "## The healthy population\n");
    if s.is_idealized() {
        let _ = writeln!(
            md,
            "Idealized, as in the paper: every vehicle nominal, both rails of a wheelset alike, \
             perfect sensors. Only track quality and speed vary between healthy runs, so the \
             numbers below are upper bounds on what a real fleet allows.\n"
        );
    } else {
        let f = &s.fleet;
        let tol: Vec<String> = f
            .tolerances()
            .iter()
            .map(|(k, d)| format!("{k} {}", d.describe()))
            .collect();
        let _ = writeln!(
            md,
            "A fleet of {} vehicles; realization r runs on vehicle r mod {} ({} track sections \
             each). Per vehicle, factors on the nominal values: {} (each front-bogie damper its \
             own). Payload per run: {} kg (carbody mass, pitch inertia and bending modal mass \
             scaled with it). Sensors per vehicle and point: gain {}, noise floor {} m/s². Rails: \
             cross-level ratio {} (σ {} mm is per rail); the front bogie's secondary springs at \
             ±{} m, its dampers at ±{} m. Every drawn value is in sweep/vehicles.csv.\n",
            f.vehicles,
            f.vehicles,
            s.sweep.realizations.div_ceil(f.vehicles),
            tol.join(", "),
            f.payload_kg.describe(),
            s.sensors.gain.describe(),
            s.sensors.noise_m_s2.describe(),
            s.sweep
                .cross_level_ratio
                .as_ref()
                .map_or_else(|| s.track.cross_level_ratio.to_string(), |d| d.describe()),
            s.sweep.sigma_mm.describe(),
            s.vehicle.secondary_lateral_base / 2.0,
            s.vehicle.secondary_damper_lateral_base / 2.0
        );
        let amplitudes = match s.track.amplitudes {
            crate::track::Amplitudes::Fixed => "fixed line amplitudes (the paper's synthesis)",
            crate::track::Amplitudes::Rayleigh => "a Gaussian track (Rayleigh line amplitudes)",
        };
        let _ = writeln!(
            md,
            "Per track section: {amplitudes}; the spectrum's Ω_c factor {}; one rail rougher by \
             an extra process of {} of the rail's σ; every damper of the vehicle scaled together \
             by {}; the speed {} km/h. Sensor gains drift by a random walk of {} a section over a \
             vehicle's sections. {} {}Every section's draws are in sweep/sections.csv. How the \
             headline moves under the model's uncertain choices (cross-level ratio, J_bφ, the \
             secondary dampers' roll damping, fixed against Gaussian amplitudes, drift, wheel \
             eccentricity, the speed band): `benches/robustness.sh`, \
             results/bench/robustness.md.\n",
            s.sweep.omega_c_factor.describe(),
            s.sweep.rough_rail.describe(),
            s.sweep.common_damping.describe(),
            s.sweep.speed_kmh.describe(),
            s.sensors.gain_drift,
            if s.drifts() {
                "With drift, a section's per-vehicle baseline is its vehicle's earlier sections \
                 only, as a real history."
            } else {
                "Nothing drifts: a section's per-vehicle baseline is its vehicle's other sections."
            },
            if !s.fleet_eccentric() {
                String::new()
            } else {
                format!(
                    "Wheels: every wheel of a vehicle eccentric by {} mm, the left and right \
                     wheels by a factor 1 ∓ δ with δ {} per vehicle, a phase per wheelset and \
                     run (a harmonic at the {} m wheels' rotation, docs/model.md §10); each \
                     vehicle's draw is in sweep/vehicles.csv. ",
                    s.fleet.wheel_eccentricity_mm.describe(),
                    s.fleet.wheel_eccentricity_offset.describe(),
                    s.vehicle.wheel_diameter_m
                )
            }
        );
    }
    healthy_vs_measured(md, found.healthy.as_ref(), s, c.calibration.as_ref());
    if let Some(ideal) = &c.ideal {
        realism_cost(md, ideal, res, found);
    }
}

/// Mean, SD and range of the healthy RMS at the paper's points against Table 2, and the
/// calibration of the cross-level ratio and mean σ.
pub(super) fn healthy_vs_measured(
    md: &mut String,
    healthy: Option<&HealthyStats>,
    s: &Scenario,
    calibration: Option<&Calibration>,
) {
    use crate::paper::{MEASURED_MEAN, MEASURED_RANGE, MEASURED_SPEED_KMH};
    let Some(h) = healthy else {
        return;
    };
    let _ = writeln!(
        md,
        "Healthy RMS (m/s²) of this population{} against the paper's 17 measured sequences \
         (Table 2, at a constant {MEASURED_SPEED_KMH} km/h; one coach, so they calibrate track \
         and speed, not fleet spread):\n\n\
         | point | mean | SD | min – max | measured mean | measured min – max |\n|---|---|---|---|---|---|",
        if h.speed_filtered {
            format!(
                " (its {} healthy windows within ±{SPEED_NEAR_KMH} km/h of the measurement's \
                 speed)",
                h.rows
            )
        } else {
            String::new()
        }
    );
    for (i, p) in h.points.iter().enumerate() {
        let _ = writeln!(
            md,
            "| {} | {:.3} | {:.3} | {:.2} – {:.2} | {:.2} | {:.2} – {:.2} |",
            p.point,
            p.mean,
            p.sd,
            p.min,
            p.max,
            MEASURED_MEAN[i],
            MEASURED_RANGE[i].0,
            MEASURED_RANGE[i].1
        );
    }
    let Some(cal) = calibration else {
        let _ = writeln!(md);
        return;
    };
    let _ = writeln!(
        md,
        "\nCalibration (exact stationary RMS of the nominal vehicle at the measurement's \
         {MEASURED_SPEED_KMH} km/h and the mean payload): for each cross-level ratio, the mean σ per rail that fits the four measured \
         means best, the RMS it predicts and the misfit (RMS of the relative differences). This \
         scenario: ratio {}, mean σ {:.3} mm.\n\n\
         | cross-level ratio | fitted mean σ (mm) | B11 | B21 | Bw11 | Bw21 | misfit |\n|---|---|---|---|---|---|---|",
        s.track.cross_level_ratio,
        s.sweep.sigma_mm.mean()
    );
    for r in &cal.rows {
        let mark = match cal.marks(r) {
            (true, true) => " (best fit; this scenario)",
            (true, false) => " (best fit)",
            (false, true) => " (this scenario)",
            _ => "",
        };
        let _ = writeln!(
            md,
            "| {}{mark} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.1} % |",
            r.ratio,
            r.sigma_mm,
            r.rms[0],
            r.rms[1],
            r.rms[2],
            r.rms[3],
            100.0 * r.misfit
        );
    }
    let _ = writeln!(
        md,
        "\nRatio 0 is the paper's model (identical rails); 0.69 is the ORE B176 cross-level \
         amplitude of the literature (A_h = A), which makes the axle boxes react far more than \
         measured.\n"
    );
}

/// Per damper, on the idealized and on this population: held-out Pd at the smallest tested loss
/// and the smallest detectable loss, with intervals (in-sample when either lacks the held-out
/// analysis).
pub(super) fn realism_cost(
    md: &mut String,
    ideal: &IdealRun,
    real: &DetectResults,
    found: &StudyFindings,
) {
    use super::heldout::{loss, rate};
    let _ = writeln!(
        md,
        "## What realism costs: idealized against realistic population\n"
    );
    let (Some(hi), Some(hr)) = (&ideal.results.heldout, &real.heldout) else {
        return realism_cost_in_sample(md, ideal, real, found);
    };
    let _ = writeln!(
        md,
        "The same configurations, tracks, σ and speeds on the idealized population ({}) and on \
         this one, each analysed held out (see the next section for the method). \
         Pd at the smallest tested loss and the smallest loss detected with Pd ≥ {:.0} % at Pfa \
         {:.0} %, with 95 % intervals:\n",
        super::text::runs_and_time(ideal.runs, ideal.resumed_runs, ideal.seconds),
        100.0 * hr.options.pd_target,
        100.0 * hr.options.pfa
    );
    let mut head = String::from("| damper |");
    let mut sep = String::from("|---|");
    let columns: Vec<(&str, &crate::detect::ModeResult)> = hi
        .modes
        .iter()
        .map(|m| ("idealized", m))
        .chain(hr.modes.iter().map(|m| ("realistic", m)))
        .collect();
    for (pop, m) in &columns {
        let _ = write!(head, " {pop}, {}: Pd | smallest loss |", m.mode.label());
        sep += "---|---|";
    }
    let _ = writeln!(md, "{head}\n{sep}");
    for d in crate::model::Damper::ALL {
        let mut line = format!("| {d} |");
        let mut any = false;
        for (_, m) in &columns {
            match m.detectors.iter().find(|x| x.damper == d) {
                Some(x) => {
                    any = true;
                    let pd = x
                        .levels
                        .first()
                        .map(|l| format!("{}: {}", pct(l.reduction), rate(&l.pd)))
                        .unwrap_or_else(|| "–".into());
                    let _ = write!(line, " {pd} | {} |", loss(&x.min_loss));
                }
                None => line += " – | – |",
            }
        }
        if any {
            let _ = writeln!(md, "{line}");
        }
    }
    let mut line = String::from("| monitor Pfa (all four) |");
    for (_, m) in &columns {
        let _ = write!(line, " {} | |", rate(&m.monitor_pfa));
    }
    let _ = writeln!(md, "{line}");
    let _ = writeln!(
        md,
        "\nThe idealized population's numbers are what the paper's setting promises; the \
         realistic ones are what a fleet with tolerances, payload, sensor errors and differing \
         rails allows. Act on the realistic ones, and on the intervals, not the point values.\n"
    );
}

/// The comparison on descriptive numbers (tables without a held-out analysis).
fn realism_cost_in_sample(
    md: &mut String,
    ideal: &IdealRun,
    real: &DetectResults,
    found: &StudyFindings,
) {
    let _ = writeln!(
        md,
        "The same configurations, tracks, σ and speeds on the idealized population \
         ({}) and on this one. Without a held-out analysis (too few units) only the \
         AUC of each population's best feature per damper at the smallest tested loss is \
         compared, with its 95 % interval; no threshold is set:\n",
        super::text::runs_and_time(ideal.runs, ideal.resumed_runs, ideal.seconds),
    );
    let _ = writeln!(
        md,
        "| damper | idealized: feature | AUC | realistic: feature | AUC |\n|---|---|---|---|---|"
    );
    let cell = |res: &DetectResults, f: &StudyFindings, d: Damper| -> String {
        match f.descriptive_best.iter().find(|(x, _, _)| *x == d) {
            Some((_, f, _)) => {
                let lv = res.levels(d);
                let auc = lv
                    .first()
                    .and_then(|(_, cfg)| res.feature(f, *cfg))
                    .map(auc_ci)
                    .unwrap_or("–".into());
                format!("{f}{} | {auc}", pairs_of(res, d, f))
            }
            None => "– | –".into(),
        }
    };
    for d in real.dampers() {
        let _ = writeln!(
            md,
            "| {d} | {} | {} |",
            cell(&ideal.results, &ideal.findings, d),
            cell(real, found, d)
        );
    }
    let _ = writeln!(
        md,
        "\nThe idealized population's numbers are what the paper's setting promises; the \
         realistic ones are what a fleet with tolerances, payload, sensor errors and differing \
         rails allows. Act on the realistic ones.\n"
    );
}
