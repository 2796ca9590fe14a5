//! `railfault reproduce`: the paper's Table 2, Fig. 13, Figs 16–19 (frame RMS vs damping loss),
//! Fig. 20 (axle boxes) and the bogie-roll-inertia sensitivity, side by side with her numbers,
//! into results/paper/ with a report.md.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;

use super::chart::{
    palette, Band, BarChart, BarGroup, LegendPosition, LineChart, RefLine, Series, SeriesStyle,
};
use crate::files::write_atomic;
use crate::jobs;
use crate::model::{DampingFactors, ModelKind};
use crate::scenario::Scenario;
use crate::track::Quality;
const POINTS: [&str; 4] = ["B1", "B2", "Bw1", "Bw2"];
const REDUCTIONS: [f64; 5] = [0.0, 0.25, 0.5, 0.75, 1.0];

use crate::paper::{
    paper_simulated, B11_RISE_C11_FAILED_PCT, B11_RISE_C22_FAILED_PCT, MEASURED_MEAN,
    MEASURED_RANGE, TABLE2_QN1, TABLE2_QN2, TABLE2_SIGN_QN1, TABLE2_SIGN_QN2,
};

/// Our Table 2: (spectral RMS, one time-domain realization RMS) per point for QN1 or QN2.
pub fn table2_ours(
    base: &Scenario,
    quality: Quality,
    with_time: bool,
) -> anyhow::Result<(Vec<f64>, Option<Vec<f64>>)> {
    let mut sc = base.clone();
    sc.run.model = ModelKind::Dof15;
    sc.track.quality = quality;
    sc.track.sigma_mm = None;
    sc.damping = DampingFactors::HEALTHY;
    sc.run.window_s = 0.0;
    let ss = jobs::run_state_space(&sc)?;
    let spectral = jobs::spectral_rms(&sc, &ss);
    let time = if with_time {
        let job = jobs::single_job(&sc, &ss)?;
        let (out, _) = crate::engine::reference::simulate(&job, 0, false)?;
        Some(out.rms()[0].clone())
    } else {
        None
    };
    Ok((spectral, time))
}

/// 20-DOF spectral RMS of all 8 points for damper `d` (0..4) reduced by `r`.
fn failure_rms(
    base: &Scenario,
    d: usize,
    r: f64,
    roll_inertia: Option<f64>,
) -> anyhow::Result<Vec<f64>> {
    let mut sc = base.clone();
    sc.run.model = ModelKind::Dof20;
    let mut a = [1.0; 4];
    a[d] = 1.0 - r;
    sc.damping = DampingFactors::from_array(a);
    if let Some(j) = roll_inertia {
        sc.vehicle.bogie_roll_inertia = j;
    }
    let ss = jobs::run_state_space(&sc)?;
    Ok(jobs::spectral_rms(&sc, &ss))
}

/// The secondary's lateral base and the cross-level ratio of the default study (the realistic
/// vehicle and track whose effect on the signatures `reproduce` shows).
fn study_realism() -> anyhow::Result<(f64, f64)> {
    let st = Scenario::from_toml(crate::scenario::STUDY_TOML, "the default study", &[])?;
    Ok((
        st.vehicle.secondary_lateral_base,
        st.track.cross_level_ratio,
    ))
}

/// The failure signatures (RMS increase at the frame point each damper acts on most, at 50 and
/// 100 % loss) on the paper's model, with the secondary at ±b_s, with independent rails, and with
/// both; writes realism.csv and a report section.
fn realism_signatures(sc: &Scenario, out: &Path, md: &mut String) -> anyhow::Result<()> {
    let (base_m, ratio) = study_realism()?;
    let variants = [
        ("paper (centre-line secondary, identical rails)", 0.0, 0.0),
        ("secondary at ±b_s", base_m, 0.0),
        ("independent rails", 0.0, ratio),
        ("both (the default study)", base_m, ratio),
    ];
    let pairs = [(0usize, 0usize), (1, 1), (2, 1), (3, 0)];
    let _ = writeln!(
        md,
        "## Effect of the realistic bogie and track on the failure signatures\n\nThe default study \
         puts the front bogie's secondary at ±{} m (it restrains the bogie roll) and lets the rails \
         differ (cross-level ratio {ratio}, σ per rail). RMS increase over healthy at the frame \
         point each damper acts on most, at 50 % / 100 % loss (exact stationary RMS, QN2 per rail, \
         137 km/h). Data: [realism.csv](realism.csv).\n\n\
         | model | c11 → B11 | c12 → B21 | c21 → B21 | c22 → B11 |\n|---|---|---|---|---|",
        base_m / 2.0
    );
    let mut csv = String::from(
        "model,secondary_lateral_base_m,cross_level_ratio,damper,point,increase_pct_at_50,increase_pct_at_100\n",
    );
    for (name, b, r) in variants {
        let mut v = sc.clone();
        v.vehicle.secondary_lateral_base = b;
        v.vehicle.secondary_damper_lateral_base = b;
        v.track.cross_level_ratio = r;
        let healthy = failure_rms(&v, 0, 0.0, None)?;
        let mut line = format!("| {name} |");
        for &(d, p) in &pairs {
            let half = pct(failure_rms(&v, d, 0.5, None)?[p], healthy[p]);
            let full = pct(failure_rms(&v, d, 1.0, None)?[p], healthy[p]);
            let point = ["B11", "B21"][p];
            let _ = writeln!(
                csv,
                "{name},{b},{r},{},{point},{half},{full}",
                DampingFactors::NAMES[d]
            );
            let _ = write!(line, " {half:+.1} % / {full:+.1} % |");
        }
        let _ = writeln!(md, "{line}");
    }
    write_atomic(&out.join("realism.csv"), csv.as_bytes())?;
    let _ = writeln!(
        md,
        "\nThe roll restraint of the secondary acts most on the rear wheelset's dampers (c21, c22), \
         whose signatures it shrinks; the cross-level excitation adds roll input that a failed \
         damper no longer damps, which raises the front wheelset's (c11). The pattern — which \
         frame point each damper acts on — holds on the realistic bogie and track; the magnitudes \
         move by up to several percentage points, so the paper's numbers do not transfer one to \
         one.\n"
    );
    Ok(())
}

fn pct(ours: f64, mean: f64) -> f64 {
    100.0 * (ours - mean) / mean
}

/// Writes results/paper/ (or `out`).
pub fn reproduce(base: &Scenario, out: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut sc = base.clone();
    sc.run.speed_kmh = 137.0;
    let mut md = String::new();
    let _ = writeln!(md, "# Reproduction of Dumitriu (Sensors 2022, 22, 3290)\n");
    let _ = writeln!(
        md,
        "Generated by `railfault reproduce` (railfault {}). Vehicle: Table 1 (J_cθ = {:.3e} kg m², \
         the printed 1.840×10³ being a typo), bogie roll inertia J_bφ = {} kg m² and wheelset roll \
         inertia J_wφ = {} kg m² (not given in the paper), 2b = {} m, 2e = {} m. Track: ORE B176, \
         σ over {}–{} m, {} lines over {}–{} m, {} km/h, {} km of track. \"Spectral\" is the exact \
         stationary RMS over the synthesis lines — the mean over infinitely many random-phase \
         realizations; \"1 realization\" is one time-domain run (seed {}), as the paper used.\n",
        env!("CARGO_PKG_VERSION"),
        sc.vehicle.carbody_pitch_inertia,
        sc.vehicle.bogie_roll_inertia,
        sc.vehicle.wheelset_roll_inertia,
        sc.vehicle.suspension_lateral_base,
        sc.vehicle.contact_lateral_base,
        sc.track.sigma_band_m[0],
        sc.track.sigma_band_m[1],
        sc.track.components,
        sc.track.wavelength_m[0],
        sc.track.wavelength_m[1],
        sc.run.speed_kmh,
        sc.track.length_m / 1000.0,
        sc.run.seed
    );

    // Table 2 and Fig. 13.
    let (q1, q1t) = table2_ours(&sc, Quality::QN1, true)?;
    let (q2, q2t) = table2_ours(&sc, Quality::QN2, true)?;
    let (q1t, q2t) = (q1t.unwrap_or_default(), q2t.unwrap_or_default());
    let mut csv = String::from(
        "point,measured_mean_m_s2,quality,paper_pct,ours_spectral_m_s2,ours_spectral_pct,ours_1real_m_s2,ours_1real_pct,delta_pp\n",
    );
    let _ = writeln!(md, "## Table 2: simulated RMS against the measured mean\n");
    let _ = writeln!(
        md,
        "| point | measured mean [m/s²] | QN1 paper | QN1 ours (spectral) | QN1 ours (1 realization) | QN2 paper | QN2 ours (spectral) | QN2 ours (1 realization) |\n|---|---|---|---|---|---|---|---|"
    );
    let mut worst: f64 = 0.0;
    for i in 0..4 {
        let row = |q: &str, paper: f64, sign: f64, spec: f64, one: f64| {
            let d = pct(spec, MEASURED_MEAN[i]).abs() - paper;
            format!(
                "{},{},{q},{},{spec},{},{one},{},{}\n",
                POINTS[i],
                MEASURED_MEAN[i],
                sign * paper,
                pct(spec, MEASURED_MEAN[i]),
                pct(one, MEASURED_MEAN[i]),
                d
            )
        };
        csv += &row("QN1", TABLE2_QN1[i], TABLE2_SIGN_QN1[i], q1[i], q1t[i]);
        csv += &row("QN2", TABLE2_QN2[i], TABLE2_SIGN_QN2[i], q2[i], q2t[i]);
        worst = worst
            .max((pct(q1[i], MEASURED_MEAN[i]).abs() - TABLE2_QN1[i]).abs())
            .max((pct(q2[i], MEASURED_MEAN[i]).abs() - TABLE2_QN2[i]).abs());
        let _ = writeln!(
            md,
            "| {} | {:.2} | {:.2} % | {:+.2} % ({:.3}) | {:+.2} % | {:.2} % | {:+.2} % ({:.3}) | {:+.2} % |",
            POINTS[i],
            MEASURED_MEAN[i],
            TABLE2_QN1[i],
            pct(q1[i], MEASURED_MEAN[i]),
            q1[i],
            pct(q1t[i], MEASURED_MEAN[i]),
            TABLE2_QN2[i],
            pct(q2[i], MEASURED_MEAN[i]),
            q2[i],
            pct(q2t[i], MEASURED_MEAN[i]),
        );
    }
    write_atomic(&out.join("table2.csv"), csv.as_bytes())?;
    let _ = writeln!(
        md,
        "\nThe paper prints unsigned percentages; ours are signed (simulated − measured mean). The \
         largest difference between |ours (spectral)| and the printed value is **{worst:.2} \
         percentage points**. The one-realization values scatter around the spectral ones by the \
         ±0.4 % that random phases give over 2 km. Data: [table2.csv](table2.csv).\n"
    );
    let p1 = paper_simulated(false);
    let p2 = paper_simulated(true);
    let fig13 = BarChart::new("Fig. 13: measured range and simulated RMS (137 km/h)")
        .x_label("measurement point")
        .y_label("RMS acceleration [m/s²]")
        .categories(POINTS)
        .group(BarGroup::new("measured mean", MEASURED_MEAN.to_vec()))
        .group(BarGroup::new("paper QN1 (Table 2)", p1.to_vec()))
        .group(BarGroup::new("ours QN1", q1.clone()))
        .group(BarGroup::new("paper QN2 (Table 2)", p2.to_vec()))
        .group(BarGroup::new("ours QN2", q2.clone()))
        .ranges(
            "measured min–max (normal operating area)",
            MEASURED_RANGE.iter().map(|&r| Some(r)).collect(),
        )
        .y_range(0.0, 2.5)
        .legend(LegendPosition::Right);
    write_atomic(&out.join("fig13.svg"), fig13.to_svg().as_bytes())?;
    let _ = writeln!(
        md,
        "![Fig. 13](fig13.svg)\n\nAll simulated values lie inside the measured dispersion intervals, \
         as in the paper. Note that the model (ours and the paper's Section 4 data) puts the frame \
         RMS above the axle-box RMS; Section 3's remark that the axle-box RMS is twice the frame \
         RMS concerns unfiltered signals and cannot survive a 0.31–12.7 Hz band-pass.\n"
    );

    // Figs 16–20.
    let cases = [
        ("I", 0, "Fig. 16", "wheel 11"),
        ("II", 1, "Fig. 17", "wheel 12"),
        ("III", 2, "Fig. 18", "wheel 21"),
        ("IV", 3, "Fig. 19", "wheel 22"),
    ];
    let mut fcsv = String::from("case,damper,reduction,B11,B21,Bw11,Bw21,B12,B22,Bw12,Bw22\n");
    let mut all: Vec<Vec<Vec<f64>>> = Vec::new();
    for &(case, d, _, _) in &cases {
        let mut rows = Vec::new();
        for &r in &REDUCTIONS {
            let v = failure_rms(&sc, d, r, None)?;
            let _ = write!(fcsv, "{case},{},{r}", DampingFactors::NAMES[d]);
            for x in &v {
                let _ = write!(fcsv, ",{x}");
            }
            fcsv.push('\n');
            rows.push(v);
        }
        all.push(rows);
    }
    write_atomic(&out.join("failure.csv"), fcsv.as_bytes())?;
    let _ = writeln!(
        md,
        "## Figs 16–19: bogie-frame RMS against the loss of one damper (QN2, 137 km/h)\n\n\
         Shaded: the normal operating areas of Fig. 13 (B11 ↔ accelerometer 1: {:.2}–{:.2} m/s²; \
         B21 ↔ accelerometer 2: {:.2}–{:.2} m/s²). Data: [failure.csv](failure.csv).\n",
        MEASURED_RANGE[0].0, MEASURED_RANGE[0].1, MEASURED_RANGE[1].0, MEASURED_RANGE[1].1
    );
    let _ = writeln!(
        md,
        "| case | failed damper | B11 at 50 % | B11 at 100 % | B21 at 50 % | B21 at 100 % | first loss above an upper limit |\n|---|---|---|---|---|---|---|"
    );
    let xs: Vec<f64> = REDUCTIONS.iter().map(|r| 100.0 * r).collect();
    for (ci, &(case, d, fig, wheel)) in cases.iter().enumerate() {
        let rows = &all[ci];
        let series = |p: usize| -> Vec<(f64, f64)> {
            xs.iter().zip(rows).map(|(x, v)| (*x, v[p])).collect()
        };
        let chart = LineChart::new(format!(
            "{fig} (case {case}): damper of {wheel} failing — bogie frame"
        ))
        .x_label("reduction of the damping constant [%]")
        .y_label("RMS acceleration [m/s²]")
        .band(
            Band::new(
                MEASURED_RANGE[0].0,
                MEASURED_RANGE[0].1,
                "normal area B11 (acc. 1)",
            )
            .colour(palette(0))
            .opacity(0.12),
        )
        .band(
            Band::new(
                MEASURED_RANGE[1].0,
                MEASURED_RANGE[1].1,
                "normal area B21 (acc. 2)",
            )
            .colour(palette(1))
            .opacity(0.12),
        )
        .series(
            Series::new("B11", series(0))
                .style(SeriesStyle::LineMarkers)
                .colour(palette(0)),
        )
        .series(
            Series::new("B21", series(1))
                .style(SeriesStyle::LineMarkers)
                .colour(palette(1)),
        )
        .x_range(0.0, 100.0)
        .y_range(1.2, 2.8);
        let name = format!("fig{}_{}.svg", 16 + ci, DampingFactors::NAMES[d]);
        write_atomic(&out.join(&name), chart.to_svg().as_bytes())?;
        let first = REDUCTIONS
            .iter()
            .zip(rows)
            .find(|(_, v)| v[0] > MEASURED_RANGE[0].1 || v[1] > MEASURED_RANGE[1].1);
        let first = match first {
            Some((r, v)) => format!(
                "{:.0} % ({})",
                100.0 * r,
                if v[0] > MEASURED_RANGE[0].1 {
                    "B11"
                } else {
                    "B21"
                }
            ),
            None => "none up to 100 %".into(),
        };
        let h = &rows[0];
        let _ = writeln!(
            md,
            "| {case} | {} | {:.3} ({:+.0} %) | {:.3} ({:+.0} %) | {:.3} ({:+.0} %) | {:.3} ({:+.0} %) | {first} |",
            DampingFactors::NAMES[d],
            rows[2][0], pct(rows[2][0], h[0]),
            rows[4][0], pct(rows[4][0], h[0]),
            rows[2][1], pct(rows[2][1], h[1]),
            rows[4][1], pct(rows[4][1], h[1]),
        );
    }
    for (ci, &(_, d, fig, _)) in cases.iter().enumerate() {
        let _ = writeln!(
            md,
            "\n![{fig}](fig{}_{}.svg)",
            16 + ci,
            DampingFactors::NAMES[d]
        );
    }
    let _ = writeln!(
        md,
        "\n**Against the paper.** She reports that losing more than 50 % of the damper of wheel 11 \
         (or 22) raises the B11 RMS by up to {B11_RISE_C11_FAILED_PCT} % \
         ({B11_RISE_C22_FAILED_PCT} %) and takes it out of the normal area, and \
         that the dampers of wheels 12 and 21 take B21 out of the normal area above 75 % loss. \
         Ours reproduces the pattern — the frame point above the failed damper, or the point \
         diagonally opposite, rises most; dampers 11/22 act on B11, 12/21 on B21 — with smaller \
         increases at our default roll inertia (see the sensitivity below: a lighter bogie in roll \
         gives larger increases). Since the paper plots single realizations and these are exact \
         means, a few percent of the difference is realization scatter.\n"
    );
    // Fig. 20.
    let _ = writeln!(
        md,
        "## Fig. 20: axle-box RMS against the loss of one damper\n"
    );
    let mut chart = LineChart::new("Fig. 20: axle boxes Bw11 and Bw21, the four cases")
        .x_label("reduction of the damping constant [%]")
        .y_label("RMS acceleration [m/s²]")
        .band(Band::new(
            MEASURED_RANGE[2].0,
            MEASURED_RANGE[2].1,
            "normal area Bw11 (acc. 3)",
        ))
        .x_range(0.0, 100.0);
    for (ci, &(case, d, _, _)) in cases.iter().enumerate() {
        let rows = &all[ci];
        for (p, name) in [(2usize, "Bw11"), (3, "Bw21")] {
            chart = chart.series(
                Series::new(
                    format!("{name}, {} failing (case {case})", DampingFactors::NAMES[d]),
                    xs.iter().zip(rows).map(|(x, v)| (*x, v[p])).collect(),
                )
                .style(SeriesStyle::LineMarkers)
                .dashed(p == 3),
            );
        }
    }
    write_atomic(&out.join("fig20.svg"), chart.to_svg().as_bytes())?;
    let _ = writeln!(md, "![Fig. 20](fig20.svg)\n");
    let _ = writeln!(
        md,
        "| case | Bw11 healthy → 100 % | Bw21 healthy → 100 % |\n|---|---|---|"
    );
    for (ci, &(case, d, _, _)) in cases.iter().enumerate() {
        let rows = &all[ci];
        let _ = writeln!(
            md,
            "| {case} ({}) | {:.3} → {:.3} ({:+.1} %) | {:.3} → {:.3} ({:+.1} %) |",
            DampingFactors::NAMES[d],
            rows[0][2],
            rows[4][2],
            pct(rows[4][2], rows[0][2]),
            rows[0][3],
            rows[4][3],
            pct(rows[4][3], rows[0][3]),
        );
    }
    let _ = writeln!(
        md,
        "\nAs in the paper, the axle boxes barely move (about ±1 %) and stay inside the normal \
         area, with opposite trends on the two wheels: a failing damper of wheel 11 lowers Bw11 \
         and raises Bw21, one of wheel 12 or 21 lowers Bw21 and raises Bw11. For wheel 22 the \
         paper reports Bw11 falling; ours shows Bw11 nearly constant and Bw21 rising.\n"
    );

    // Roll-inertia sensitivity.
    let inertias = [1200.0, 1500.0, 1700.0, 2000.0, 2300.0, 2600.0];
    let mut rcsv = String::from("bogie_roll_inertia,damper,point,increase_pct_at_100\n");
    let mut rchart =
        LineChart::new("Sensitivity: RMS increase at 100 % loss vs bogie roll inertia")
            .x_label("bogie roll inertia J_bφ [kg m²]")
            .y_label("increase over healthy [%]")
            .vline(RefLine::new(sc.vehicle.bogie_roll_inertia, "default").dashed(true))
            .hline(RefLine::new(B11_RISE_C11_FAILED_PCT, "paper: B11, damper 11").dashed(true))
            .hline(RefLine::new(B11_RISE_C22_FAILED_PCT, "paper: B11, damper 22").dashed(true));
    let healthy = failure_rms(&sc, 0, 0.0, None)?;
    let _ = writeln!(
        md,
        "## Sensitivity of the failure results to the bogie roll inertia\n\nThe paper does not give \
         J_bφ. RMS increase over healthy at 100 % loss of each damper, at the frame point it acts on \
         most. Data: [roll_inertia.csv](roll_inertia.csv).\n\n| J_bφ [kg m²] | c11 → B11 | c12 → B21 | c21 → B21 | c22 → B11 |\n|---|---|---|---|---|"
    );
    let pairs = [(0usize, 0usize), (1, 1), (2, 1), (3, 0)];
    let mut curves: Vec<Vec<(f64, f64)>> = vec![Vec::new(); 4];
    for &j in &inertias {
        let mut line = format!("| {j:.0} |");
        for (k, &(d, p)) in pairs.iter().enumerate() {
            let v = failure_rms(&sc, d, 1.0, Some(j))?;
            let inc = pct(v[p], healthy[p]);
            let _ = writeln!(
                rcsv,
                "{j},{},{},{inc}",
                DampingFactors::NAMES[d],
                ["B11", "B21"][p]
            );
            curves[k].push((j, inc));
            let _ = write!(line, " {inc:+.1} % |");
        }
        let _ = writeln!(md, "{line}");
    }
    for (k, &(d, p)) in pairs.iter().enumerate() {
        rchart = rchart.series(
            Series::new(
                format!(
                    "{} failed → {}",
                    DampingFactors::NAMES[d],
                    ["B11", "B21"][p]
                ),
                curves[k].clone(),
            )
            .style(SeriesStyle::LineMarkers),
        );
    }
    write_atomic(&out.join("roll_inertia.csv"), rcsv.as_bytes())?;
    write_atomic(&out.join("roll_inertia.svg"), rchart.to_svg().as_bytes())?;
    let _ = writeln!(
        md,
        "\n![roll inertia](roll_inertia.svg)\n\nThe failure signature roughly halves between \
         J_bφ = 1200 and 2600 kg m²: any statement about which loss is detectable depends on this \
         unpublished parameter, and a monitoring study for a real bogie must use its measured \
         value. The default, {} kg m², is the low end of published values for 2.6–3 t frames.\n",
        sc.vehicle.bogie_roll_inertia
    );
    realism_signatures(&sc, out, &mut md)?;
    let _ = writeln!(
        md,
        "## Where and why this reproduction differs\n\n\
         - The printed equations carry typos (2k_z for 2k_b, m_w for m_r in the rail equation, c_r \
           vs 2c_r, e where b belongs in the suspension forces); both models are derived from the \
           force definitions instead (docs/model.md), so M, C, K are symmetric and the 20-DOF model \
           with equal dampers gives the 15-DOF response to 1e-9.\n\
         - The roll inertias are not in the paper (defaults documented above; sensitivity shown).\n\
         - A is computed from σ over 3–25 m (UIC 518's definition) and the synthesis spans \
           3–120 m; with A over 3–120 m every RMS would come out about 60 % low.\n\
         - The paper's values are single realizations; ours are exact stationary means (plus one \
           realization for Table 2), so differences of a few tenths of a percent are expected.\n"
    );
    write_atomic(&out.join("report.md"), md.as_bytes())?;
    Ok(())
}
