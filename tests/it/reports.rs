//! End to end: `reproduce` and the study report, their printed numbers checked against the
//! CSVs written beside them (so a report cannot drift from its data), and Table 2 against the
//! paper's printed values.

use super::cli::{run, scratch, sweep, text};

/// A numeric CSV column by header name.
fn column(csv_text: &str, name: &str) -> Vec<String> {
    let mut r = csv::Reader::from_reader(csv_text.as_bytes());
    let i = r
        .headers()
        .unwrap()
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    r.records().map(|rec| rec.unwrap()[i].to_string()).collect()
}

fn num(s: &str) -> f64 {
    s.parse().unwrap()
}

#[test]
fn reproduce_report_prints_the_numbers_of_its_csvs() {
    let d = scratch("reproduce_e2e");
    let out = d.join("paper");
    let o = run(&["reproduce", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let csv = std::fs::read_to_string(out.join("table2.csv")).unwrap();
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    let points = column(&csv, "point");
    let quality = column(&csv, "quality");
    let spec = column(&csv, "ours_spectral_m_s2");
    let spec_pct = column(&csv, "ours_spectral_pct");
    let paper = column(&csv, "paper_pct");
    for i in 0..points.len() {
        // The report's row for the point shows the CSV's spectral value (3 decimals) and its
        // percentage (2 decimals, signed).
        let row = md
            .lines()
            .find(|l| l.starts_with(&format!("| {} |", points[i])))
            .unwrap_or_else(|| panic!("no report row for {}", points[i]));
        let value = format!("({:.3})", num(&spec[i]));
        let pct = format!("{:+.2} %", num(&spec_pct[i]));
        assert!(
            row.contains(&value),
            "{} {}: {value} not in {row}",
            points[i],
            quality[i]
        );
        assert!(
            row.contains(&pct),
            "{} {}: {pct} not in {row}",
            points[i],
            quality[i]
        );
        // Against the paper's printed Table 2 (unsigned): within 1 percentage point (the worst
        // measured gap is 0.31 pp, B1 QN1; the paper used one realization).
        let gap = num(&spec_pct[i]).abs() - num(&paper[i]).abs();
        assert!(
            gap.abs() < 1.0,
            "{} {}: {gap} pp from the paper",
            points[i],
            quality[i]
        );
    }
    // Figs 16–19: every failure.csv record has the header's eight points (the csv reader
    // refuses ragged rows), and with no loss the 20-DOF vehicle is the 15-DOF one of Table 2
    // (equal dampers, identical rails: docs/model.md), so each case's healthy row gives Table
    // 2's QN2 spectral RMS and the left points equal the right ones.
    let failure = std::fs::read_to_string(out.join("failure.csv")).unwrap();
    let mut rd = csv::Reader::from_reader(failure.as_bytes());
    let header: Vec<String> = rd.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(header.len(), 11, "{header:?}");
    let qn2 = |p: &str| {
        let i = (0..points.len())
            .find(|&i| points[i] == p && quality[i] == "QN2")
            .unwrap();
        num(&spec[i])
    };
    let mut healthy_rows = 0;
    for rec in rd.records() {
        let rec = rec.expect("a failure.csv record with the header's columns");
        if num(&rec[2]) != 0.0 {
            continue;
        }
        healthy_rows += 1;
        for (ours, table2) in [(3, "B1"), (4, "B2"), (5, "Bw1"), (6, "Bw2")] {
            let (a, b) = (num(&rec[ours]), qn2(table2));
            assert!(
                (a - b).abs() < 1e-9 * b,
                "{}: {a} vs Table 2 {b}",
                header[ours]
            );
            let mirror = num(&rec[ours + 4]);
            assert!(
                (a - mirror).abs() < 1e-9 * a,
                "{}: {a} vs {mirror}",
                header[ours + 4]
            );
        }
    }
    assert_eq!(healthy_rows, 4, "one healthy row per case");
    // Running it again replaces the set with identical bytes (the reproduction is deterministic).
    let first = std::fs::read(out.join("table2.csv")).unwrap();
    let o = run(&["reproduce", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(std::fs::read(out.join("table2.csv")).unwrap(), first);
}

#[test]
fn study_report_prints_the_aucs_and_intervals_of_auc_csv() {
    let d = scratch("report_e2e");
    let s = d.join("sweep");
    assert!(sweep(
        &s,
        &[
            "--set",
            "sweep.realizations=12",
            "--set",
            "sweep.reductions=[0.5, 1.0]",
        ],
    )
    .status
    .success());
    let out = d.join("analysis");
    let csv_path = s.join("runs.csv");
    let o = run(&[
        "roc",
        "--runs",
        csv_path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let auc = std::fs::read_to_string(out.join("auc.csv")).unwrap();
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    let feature = column(&auc, "feature");
    let damper = column(&auc, "damper");
    let reduction = column(&auc, "reduction");
    let value = column(&auc, "auc");
    let lo = column(&auc, "auc_lo");
    let hi = column(&auc, "auc_hi");
    // The headline table's row of each damper names a best feature and its AUC with its interval
    // at each tested loss: every AUC printed there is that feature's auc.csv value (and
    // interval) at 3 decimals.
    let runs = Runs::read(&csv_path);
    let (mut checked, mut recomputed) = (0, 0);
    let table = md.split("## Every feature").nth(1).unwrap();
    let table = table.split("\n## ").next().unwrap();
    for line in table.lines().filter(|l| l.starts_with("| c")) {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        // A discriminant's cell carries its pair after the name ("best2 (…)").
        let (d, f) = (cells[1], cells[2].split(" (").next().unwrap());
        if !["c11", "c12", "c21", "c22"].contains(&d) || cells.len() < 4 {
            continue;
        }
        // "50 %: 0.704 [0.662, 0.778]; 100 %: …"
        let printed: Vec<&str> = cells[3].split(';').map(str::trim).collect();
        let mut want: Vec<(f64, String)> = (0..feature.len())
            .filter(|&i| feature[i] == f && damper[i] == d)
            .map(|i| {
                let v = |x: &str| format!("{:.3}", num(x));
                (
                    num(&reduction[i]),
                    format!("{} [{}, {}]", v(&value[i]), v(&lo[i]), v(&hi[i])),
                )
            })
            .collect();
        want.sort_by(|a, b| a.0.total_cmp(&b.0));
        assert_eq!(printed.len(), want.len(), "{line}");
        for (p, (_, a)) in printed.iter().zip(&want) {
            assert_eq!(p.split(": ").nth(1).unwrap(), a, "{d} {f}: {line}");
        }
        // The feature is shown the way up that rises with the fault (a ratio that falls with it
        // as its reciprocal), or marked as falling: unmarked, its AUC at the largest loss is
        // above ½.
        if !cells[2].contains("falls with the fault") {
            let last = want.last().map(|w| num(w.1.split(' ').next().unwrap()));
            assert!(
                last.is_some_and(|a| a > 0.5),
                "{d} {f} falls with the fault: {line}"
            );
        }
        // And the AUC itself, recomputed from runs.csv by counting pairs: healthy rows against
        // the rows of this damper at each loss, on the feature's column (or the log ratio of two
        // columns).
        if let Some(score) = runs.score(f) {
            for (i, _) in (0..feature.len())
                .filter(|&i| feature[i] == f && damper[i] == d)
                .map(|i| (i, ()))
            {
                let r = num(&reduction[i]);
                let neg: Vec<f64> = runs.rows_of(None).map(&score).collect();
                let pos: Vec<f64> = runs.rows_of(Some((d, r))).map(&score).collect();
                let pairs = |a: f64, b: f64| match b.total_cmp(&a) {
                    std::cmp::Ordering::Greater => 1.0,
                    std::cmp::Ordering::Equal => 0.5,
                    std::cmp::Ordering::Less => 0.0,
                };
                let u: f64 = neg
                    .iter()
                    .map(|&a| pos.iter().map(|&b| pairs(a, b)).sum::<f64>())
                    .sum();
                let brute = u / (neg.len() * pos.len()) as f64;
                assert!(
                    (brute - num(&value[i])).abs() < 1e-12,
                    "{d} {f} at {r}: auc.csv {} vs {brute} by counting pairs",
                    value[i]
                );
                recomputed += 1;
            }
        }
        checked += 1;
    }
    assert_eq!(checked, 4, "one headline row per damper:\n{md}");
    // A loss lies in [0, not reached], and so does its interval, even from the few-unit t
    // interval this small study gets.
    let held = std::fs::read_to_string(out.join("heldout.csv")).unwrap();
    for col in ["min_loss", "monitor_min_loss", "min_loss_isotonic"] {
        for (k, v) in column(&held, &format!("{col}_lo")).iter().enumerate() {
            let v: f64 = v.parse().unwrap_or(f64::NAN);
            assert!(
                v.is_nan() || v >= 0.0,
                "heldout.csv row {}: {col}_lo {v}",
                k + 2
            );
        }
    }
    assert!(
        recomputed > 0,
        "no headline feature is a column of runs.csv:\n{md}"
    );
}

/// runs.csv as text rows, for recomputing statistics independently of the crate.
struct Runs {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Runs {
    fn read(path: &std::path::Path) -> Runs {
        let text = std::fs::read_to_string(path).unwrap();
        let mut lines = text.lines();
        let header = lines.next().unwrap().split(',').map(String::from).collect();
        let rows = lines
            .map(|l| l.split(',').map(String::from).collect())
            .collect();
        Runs { header, rows }
    }

    fn col(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// The rows that are healthy (`None`) or have damper `d` alone at loss `r`.
    fn rows_of<'a>(
        &'a self,
        fault: Option<(&'a str, f64)>,
    ) -> impl Iterator<Item = &'a Vec<String>> {
        let dampers: Vec<usize> = ["c11", "c12", "c21", "c22"]
            .iter()
            .map(|c| self.col(c).unwrap())
            .collect();
        self.rows.iter().filter(move |row| {
            dampers.iter().all(|&i| {
                let v = num(&row[i]);
                match fault {
                    Some((d, r)) if self.header[i] == d => (v - (1.0 - r)).abs() < 1e-9,
                    _ => v == 1.0,
                }
            })
        })
    }

    /// The score of a headline feature on a row: a column's RMS, or ln a − ln b for `a/b`
    /// (the AUC is the same for any increasing transform); none for a fitted discriminant.
    fn score(&self, feature: &str) -> Option<impl Fn(&Vec<String>) -> f64> {
        let (a, b) = match feature.split_once('/') {
            Some((a, b)) => (self.col(a)?, Some(self.col(b)?)),
            None => (self.col(feature)?, None),
        };
        Some(move |row: &Vec<String>| match b {
            Some(b) => num(&row[a]).ln() - num(&row[b]).ln(),
            None => num(&row[a]),
        })
    }
}

#[test]
fn study_compares_the_realistic_fleet_with_the_idealized_one() {
    // A small study of the default (realistic) scenario: its report's side-by-side table must
    // carry, for the idealized population, the AUCs that an independent `roc` of the study's own
    // ideal-sweep/runs.csv computes, and the healthy RMS table must be that of sweep/runs.csv.
    let d = scratch("study_realism");
    let out = d.join("study");
    let o = run(&[
        "study",
        "--quiet",
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "sweep.realizations=16",
        "--set",
        "fleet.vehicles=4",
        "--set",
        "sweep.reductions=[0.5, 1.0]",
        "--set",
        "track.length_m=800",
        "--set",
        "sweep.window_s=8",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("## What realism costs"), "{md}");
    assert!(md.contains("(best fit"), "calibration table:\n{md}");
    let vehicles = std::fs::read_to_string(out.join("sweep/vehicles.csv")).unwrap();
    assert_eq!(vehicles.lines().count(), 5, "a header and 4 vehicles");
    let ideal = d.join("ideal-roc");
    let runs = out.join("ideal-sweep/runs.csv");
    let o = run(&[
        "roc",
        "--runs",
        runs.to_str().unwrap(),
        "--out",
        ideal.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    // The idealized held-out Pd at the smallest tested loss (50 %), with its interval, as the
    // independent analysis wrote it to heldout.csv.
    let held = std::fs::read_to_string(ideal.join("heldout.csv")).unwrap();
    let (mode, damper, reduction) = (
        column(&held, "mode"),
        column(&held, "damper"),
        column(&held, "reduction"),
    );
    let (pd, lo, hi) = (
        column(&held, "pd"),
        column(&held, "pd_lo"),
        column(&held, "pd_hi"),
    );
    let section = md.split("## What realism costs").nth(1).unwrap();
    let section = section.split("\n## ").next().unwrap();
    let p = |s: &str| format!("{:.0}", 100.0 * num(s));
    let mut checked = 0;
    for line in section.lines().filter(|l| l.starts_with("| c")) {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        let dm = cells[1];
        let i = (0..mode.len())
            .find(|&i| mode[i] == "fleet" && damper[i] == dm && num(&reduction[i]) == 0.5)
            .unwrap_or_else(|| panic!("{dm} not in heldout.csv"));
        let want = format!("50 %: {} % [{}, {}]", p(&pd[i]), p(&lo[i]), p(&hi[i]));
        assert_eq!(cells[2], want, "{line}");
        checked += 1;
    }
    assert_eq!(checked, 4, "{section}");
    // The healthy means printed are those of the realistic sweep's healthy rows at the
    // measurement's speed (137 km/h ± 7: the study's speeds spread over 80–140 km/h).
    let rows = std::fs::read_to_string(out.join("sweep/runs.csv")).unwrap();
    let speed = column(&rows, "speed_kmh");
    let b11 = column(&rows, "B11");
    let c11 = column(&rows, "c11");
    let c12 = column(&rows, "c12");
    let c21 = column(&rows, "c21");
    let c22 = column(&rows, "c22");
    let healthy: Vec<f64> = (0..b11.len())
        .filter(|&i| {
            [&c11[i], &c12[i], &c21[i], &c22[i]]
                .iter()
                .all(|c| num(c) == 1.0)
                && (num(&speed[i]) - 137.0).abs() <= 7.0
        })
        .map(|i| num(&b11[i]))
        .collect();
    let mean = healthy.iter().sum::<f64>() / healthy.len() as f64;
    let line = md.lines().find(|l| l.starts_with("| B11 |")).unwrap();
    assert!(
        line.contains(&format!("| {mean:.3} |")),
        "{line} vs mean {mean}"
    );
}

#[test]
fn study_regenerates_its_own_output_of_an_earlier_scenario_but_resumes_only_the_same() {
    // A fresh clone holds the committed example of the scenario it was made with; after the
    // default scenario changes, `study` must replace it, not refuse it.
    let d = scratch("study_regen");
    let out = d.join("study");
    let small = |seed: &str| -> Vec<String> {
        [
            "study",
            "--quiet",
            "--backend",
            "cpu",
            "--out",
            out.to_str().unwrap(),
            "--scenario",
            concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/ideal.toml"),
            "--set",
            "sweep.realizations=6",
            "--set",
            "sweep.reductions=[1.0]",
            "--set",
            "track.length_m=500",
            "--set",
            "sweep.window_s=5",
            "--set",
        ]
        .iter()
        .map(|s| s.to_string())
        .chain([format!("sweep.seed={seed}")])
        .collect()
    };
    fn args(v: &[String]) -> Vec<&str> {
        v.iter().map(String::as_str).collect()
    }
    let o = run(&args(&small("1")));
    assert!(o.status.success(), "{}", text(&o));
    let first = std::fs::read_to_string(out.join("sweep/runs.csv")).unwrap();
    let o = run(&args(&small("2")));
    assert!(o.status.success(), "{}", text(&o));
    assert_ne!(
        std::fs::read_to_string(out.join("sweep/runs.csv")).unwrap(),
        first
    );
    let mut resume = small("3");
    resume.push("--resume".into());
    let o = run(&args(&resume));
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("another scenario"), "{}", text(&o));
}
