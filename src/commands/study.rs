//! `railfault study`: the main job — the scenario's sweep into OUT/sweep, then the detection
//! statistics, figures and report into OUT (replaced as a set, the sweep kept).

use std::path::Path;

use super::RunMode;
use crate::backend::BackendChoice;
use crate::files::DirLock;
use crate::report::study::{IdealRun, StudyContext};
use crate::scenario::Scenario;
use crate::sweep::Shard;

/// The study's sensor sets: up to this many sensors (the command goes further).
pub const STUDY_MAX_SENSORS: usize = 2;
/// Bootstrap replicates of each sensor set in the study.
pub const STUDY_EXPLORE_REPLICATES: usize = 50;

/// The folder of the idealized population's sweep inside a study's output.
pub const IDEAL_SWEEP: &str = "ideal-sweep";

/// The sweep of `sc` into `dir`, regenerated from the start unless `mode` resumes it; `own`
/// says that `dir` lies in an earlier output of `railfault study`.
fn study_sweep(
    sc: &Scenario,
    dir: &Path,
    b: BackendChoice,
    mode: RunMode,
    inputs: &[&Path],
    own: bool,
) -> anyhow::Result<crate::sweep::SweepSummary> {
    let earlier = dir.join("manifest.json").exists();
    if !mode.resume && earlier && (own || crate::sweep::is_sweep_of(dir, sc)?) {
        // The study regenerates its own earlier output (e.g. the committed example, even of an
        // earlier version of the scenario) instead of refusing it; `--resume` still insists on
        // the same scenario.
        crate::sweep::retire(dir)?;
    }
    super::sweep::run(sc, dir, b, Shard::ALL, mode, inputs)
}

/// Runs the study of `sc` into `out`. Unless `mode` resumes, an earlier study of the same
/// scenario in `out` is run again from the start and replaced; resumed, its sweep is completed.
/// Returns where its time went.
pub fn run(
    sc: &Scenario,
    out: &Path,
    b: BackendChoice,
    mode: RunMode,
    inputs: &[&Path],
    targets: &crate::detect::Targets,
) -> anyhow::Result<crate::bench::StudyTimes> {
    let t0 = std::time::Instant::now();
    let keep = ["sweep", IDEAL_SWEEP, crate::files::LOCK_FILE];
    // Put back what a study killed mid-swap left, before looking for its sweep.
    crate::files::recover(out, &keep)?;
    // Refuse an unusable OUT now, not after the sweep.
    crate::files::OutputSet::check(out, "study", inputs, &keep)?;
    std::fs::create_dir_all(out)
        .map_err(|e| anyhow::anyhow!("--out {}: cannot create it: {e}", out.display()))?;
    // One study at a time in a folder: the sweep and the analysis both write here.
    let _lock = DirLock::acquire(out)?;
    let own = crate::files::is_output_of(out, "study");
    let summary = study_sweep(sc, &out.join("sweep"), b, mode, inputs, own)?;
    let sweep_seconds = t0.elapsed().as_secs_f64();
    // The idealized population of the same scenario, for the side-by-side comparison.
    let ideal = if sc.is_idealized() {
        None
    } else {
        let t1 = std::time::Instant::now();
        let isc = sc.idealized();
        if !mode.quiet {
            eprintln!("study: the idealized population (nominal vehicles, identical rails, perfect sensors)");
        }
        let s = study_sweep(&isc, &out.join(IDEAL_SWEEP), b, mode, inputs, own)?;
        let table = crate::detect::read_runs(&s.runs_csv)?;
        let (analysed, res) =
            crate::detect::analyze_paper_points(&table, targets, isc.drifts().into())?;
        Some(IdealRun {
            findings: crate::detect::findings::StudyFindings::of(&analysed, &res, Some(&isc)),
            results: res,
            runs: s.runs,
            resumed_runs: s.resumed_from,
            seconds: t1.elapsed().as_secs_f64(),
        })
    };
    // Which sensors to buy, on this population's every sensor (sets of up to two; larger sets
    // are for `railfault explore`).
    let t_explore = std::time::Instant::now();
    let table = crate::detect::read_runs(&summary.runs_csv)?;
    use crate::detect::explore::{ExploreOptions, FeatureFamily};
    let opts = ExploreOptions {
        max_sensors: STUDY_MAX_SENSORS,
        replicates: STUDY_EXPLORE_REPLICATES,
        pfa: targets.pfa,
        history: sc.drifts().into(),
        ..Default::default()
    };
    let exploration = match super::explore::exploration(&table, &summary.runs_csv, &opts, None) {
        Ok(e) => Some(e),
        Err(e) => {
            eprintln!("study: no sensor-set exploration: {e:#}");
            None
        }
    };
    // What the band-limited, correlation and transmissibility features buy: the same sets
    // chosen and scored alike with broadband features only, on the same runs.
    let broadband = FeatureFamily::Broadband;
    let narrower = super::explore::columns(&table, &summary.runs_csv, broadband)?
        .1
        .len()
        < super::explore::columns(&table, &summary.runs_csv, FeatureFamily::All)?
            .1
            .len();
    let broadband = match (&exploration, narrower) {
        (Some(_), true) => {
            if !mode.quiet {
                eprintln!("study: the sensor sets again with broadband features only");
            }
            let opts = ExploreOptions {
                family: broadband,
                ..opts.clone()
            };
            // The sets no other feature reaches are the same analysis: taken, not redone.
            let e =
                super::explore::exploration(&table, &summary.runs_csv, &opts, exploration.as_ref())
                    .ok();
            if let (Some(e), false) = (&e, mode.quiet) {
                eprintln!(
                    "study: {} of the {} sets have the same columns with every feature (taken \
                     from the first exploration)",
                    e.reused_sets,
                    e.sets.len()
                );
            }
            e
        }
        _ => None,
    };
    let explore_seconds = t_explore.elapsed().as_secs_f64();
    let ideal_seconds = ideal.as_ref().map(|i| i.seconds);
    let ctx = StudyContext {
        scenario: sc.clone(),
        sweep_seconds,
        runs: summary.runs,
        resumed_runs: summary.resumed_from,
        backend: summary.backend.clone(),
        ideal,
        exploration,
        broadband,
        explore_seconds,
        calibration: crate::jobs::calibration::study_calibration(sc)?,
    };
    let analysis = super::roc::Analysis {
        kind: "study",
        ctx: Some(&ctx),
        keep: &keep,
        other_inputs: inputs,
        targets: *targets,
    };
    let headline = super::roc::analyse(&summary.runs_csv, out, false, &analysis)?;
    if !mode.quiet {
        eprintln!("{headline}");
        eprintln!(
            "study: report in {} ({:.1} s in all)",
            out.join("report.md").display(),
            t0.elapsed().as_secs_f64()
        );
    }
    Ok(crate::bench::StudyTimes {
        runs: summary.runs,
        backend: summary.backend.clone(),
        sweep_s: sweep_seconds,
        ideal_s: ideal_seconds,
        explore_s: explore_seconds,
        total_s: t0.elapsed().as_secs_f64(),
    })
}
