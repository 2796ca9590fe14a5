//! The detector you can take away: `roc` writes detector.json, `detect` applies it to an
//! independent sweep; its scores and alarms recomputed here from the JSON alone, its achieved
//! false-alarm rate against the prediction interval, and bad input refused.

use crate::cli::{run, scratch, sweep, text};

/// A small fleet: 8 vehicles, tolerances and sensor gains, c11 and c21 faults.
const FLEET: &[&str] = &[
    "--set",
    "sweep.realizations=32",
    "--set",
    "sweep.dampers=[\"c11\", \"c21\"]",
    "--set",
    "sweep.reductions=[0.5, 1.0]",
    "--set",
    "fleet.vehicles=8",
    "--set",
    "fleet.primary_damping={dist=\"lognormal\", median=1.0, cv=0.1}",
    "--set",
    "sensors.gain={dist=\"lognormal\", median=1.0, cv=0.03}",
];

fn csv_rows(path: &std::path::Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let h = r.headers().unwrap().iter().map(String::from).collect();
    let rows = r
        .records()
        .map(|x| x.unwrap().iter().map(String::from).collect())
        .collect();
    (h, rows)
}

/// `railfault roc` on the sweep in `sweep` into `out`, which must succeed.
fn roc(sweep: &std::path::Path, out: &std::path::Path) {
    let o = run(&[
        "roc",
        "--runs",
        sweep.join("runs.csv").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
}

#[test]
fn a_detector_applied_to_an_independent_sweep_scores_what_its_json_says() {
    let d = scratch("monitor");
    let train = d.join("train");
    let o = sweep(&train, FLEET);
    assert!(o.status.success(), "{}", text(&o));
    let analysis = d.join("analysis");
    roc(&train, &analysis);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(analysis.join("detector.json")).unwrap())
            .unwrap();
    assert_eq!(json["format"], "railfault-detector");
    let modes = json["modes"].as_array().unwrap();
    assert_eq!(modes.len(), 2, "fleet threshold and per-vehicle baseline");

    // An independent sweep: another seed, the same scenario.
    let mut other = FLEET.to_vec();
    other.extend(["--set", "sweep.seed=99"]);
    let test = d.join("test");
    let o = sweep(&test, &other);
    assert!(o.status.success(), "{}", text(&o));
    let out = d.join("alarms");
    let o = run(&[
        "detect",
        "--detector",
        analysis.join("detector.json").to_str().unwrap(),
        "--runs",
        test.join("runs.csv").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--mode",
        "fleet",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("prediction interval"), "{}", text(&o));

    // Recompute every fleet-mode score and alarm from the JSON and the runs alone.
    let (rh, runs) = csv_rows(&test.join("runs.csv"));
    let (ah, alarms) = csv_rows(&out.join("alarms.csv"));
    assert_eq!(alarms.len(), runs.len(), "one alarm row per input row");
    let fleet = modes.iter().find(|m| m["mode"] == "fleet").unwrap();
    let points: Vec<usize> = json["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| rh.iter().position(|h| h == p.as_str().unwrap()).unwrap())
        .collect();
    let col = |name: &str| ah.iter().position(|h| h == name).unwrap();
    // The speed slope every row is referred to one speed with (the sweep's speeds vary).
    let speed = &json["speed"];
    let reference = speed["reference_kmh"].as_f64().expect("a speed slope");
    let slope: Vec<f64> = speed["per_kmh"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b.as_f64().unwrap())
        .collect();
    assert_eq!(slope.len(), points.len());
    let speed_col = rh.iter().position(|h| h == "speed_kmh").unwrap();
    // A row is healthy where every damping column of runs.csv is 1.
    let damping_cols: Vec<usize> = (0..rh.len())
        .filter(|&i| rh[i].len() == 3 && rh[i].starts_with('c') && rh[i][1..].parse::<u8>().is_ok())
        .collect();
    assert!(damping_cols.len() >= 4, "{rh:?}");
    let (mut healthy_rows, mut healthy_alarms) = (0usize, 0usize);
    let mut alarms_seen = 0;
    for (r, a) in runs.iter().zip(&alarms) {
        assert_eq!(r[..4], a[..4], "keys in input order");
        let v: f64 = r[speed_col].parse().unwrap();
        let x: Vec<f64> = points
            .iter()
            .zip(&slope)
            .map(|(&i, b)| r[i].parse::<f64>().unwrap().ln() - b * (v - reference))
            .collect();
        let mut any = false;
        for det in fleet["detectors"].as_array().unwrap() {
            let s = &det["score"];
            let raw = if let Some(p) = s.get("Point") {
                x[p["p"].as_u64().unwrap() as usize]
            } else if let Some(q) = s.get("Ratio") {
                x[q["a"].as_u64().unwrap() as usize] - x[q["b"].as_u64().unwrap() as usize]
            } else {
                let f = &s["Fisher"];
                let (ia, ib) = (
                    f["a"].as_u64().unwrap() as usize,
                    f["b"].as_u64().unwrap() as usize,
                );
                f["w"][0].as_f64().unwrap() * x[ia]
                    + f["w"][1].as_f64().unwrap() * x[ib]
                    + f["c"].as_f64().unwrap()
            };
            let score = det["direction"].as_f64().unwrap() * raw;
            let name = det["damper"].as_str().unwrap();
            let got: f64 = a[col(&format!("score_{name}"))].parse().unwrap();
            assert!(
                (got - score).abs() <= 1e-9 * score.abs().max(1.0),
                "{got} vs {score}"
            );
            let alone = score > det["threshold"].as_f64().unwrap();
            assert_eq!(
                a[col(&format!("alarm_{name}"))],
                u8::from(alone).to_string()
            );
            any |= score > det["monitor_threshold"].as_f64().unwrap();
        }
        assert_eq!(a[col("alarm")], u8::from(any).to_string());
        alarms_seen += usize::from(any);
        if damping_cols
            .iter()
            .all(|&i| r[i].parse::<f64>().unwrap() == 1.0)
        {
            healthy_rows += 1;
            healthy_alarms += usize::from(any);
        }
    }
    assert!(alarms_seen > 0);
    // The healthy rows' achieved rate with its interval, and Pd per fault configuration.
    let (sh, achieved) = csv_rows(&out.join("achieved.csv"));
    assert_eq!(sh[..3], ["label", "n", "monitor_alarm_rate"]);
    let healthy = achieved.iter().find(|r| r[0] == "healthy").unwrap();
    let (v, lo, hi): (f64, f64, f64) = (
        healthy[2].parse().unwrap(),
        healthy[3].parse().unwrap(),
        healthy[4].parse().unwrap(),
    );
    // The achieved rate is the share of healthy rows whose recomputed monitor alarm is set, on
    // as many rows; its interval holds it and has width (the rows span several vehicles).
    assert_eq!(healthy[1], healthy_rows.to_string(), "{healthy:?}");
    let recomputed = healthy_alarms as f64 / healthy_rows as f64;
    assert!(
        (v - recomputed).abs() < 1e-12,
        "{v} vs {recomputed} ({healthy:?})"
    );
    assert!(lo <= v && v <= hi && lo < hi, "{healthy:?}");
    assert_eq!(achieved.len(), 5, "healthy and four fault configurations");

    // The per-vehicle mode scores too; a truncated detector is refused with exit 2.
    let o = run(&[
        "detect",
        "--detector",
        analysis.join("detector.json").to_str().unwrap(),
        "--runs",
        test.join("runs.csv").to_str().unwrap(),
        "--out",
        d.join("alarms-baseline").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let bad = d.join("bad.json");
    let full = std::fs::read_to_string(analysis.join("detector.json")).unwrap();
    std::fs::write(&bad, &full[..full.len() / 2]).unwrap();
    let o = run(&[
        "detect",
        "--detector",
        bad.to_str().unwrap(),
        "--runs",
        test.join("runs.csv").to_str().unwrap(),
        "--out",
        d.join("never").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("not a detector.json"), "{}", text(&o));
    assert!(!d.join("never").exists());
}

#[test]
fn a_drawn_loss_is_one_per_run_in_its_range_and_shards_merge_to_the_one_shot_sweep() {
    let d = scratch("drawn");
    let drawn = ["--set", "sweep.reduction_range={min=0.3, max=0.6}"];
    let one = d.join("one");
    let o = sweep(&one, &drawn);
    assert!(o.status.success(), "{}", text(&o));
    let t = railfault::detect::read_runs(&one.join("runs.csv")).unwrap();
    // SMALL: healthy, 4 dampers × 100 %, then 4 dampers with a drawn loss; 6 realizations.
    let configs: std::collections::BTreeSet<u32> = t.rows.iter().map(|r| r.config).collect();
    assert_eq!(configs.len(), 9);
    for config in 5..9u32 {
        let damper = (config - 5) as usize;
        let mut per_run: std::collections::BTreeMap<u64, [f64; 4]> = Default::default();
        for r in t.rows.iter().filter(|r| r.config == config) {
            // Both windows of a run carry the run's own factors.
            assert_eq!(
                *per_run.entry(r.realization).or_insert(r.damping),
                r.damping
            );
            for (k, &f) in r.damping.iter().enumerate() {
                if k == damper {
                    assert!((0.4..=0.7).contains(&f), "config {config}: {f}");
                } else {
                    assert_eq!(f, 1.0);
                }
            }
        }
        let mut losses: Vec<f64> = per_run.values().map(|f| f[damper]).collect();
        losses.dedup();
        assert_eq!(losses.len(), 6, "every run draws its own loss");
    }
    // Shards and merge cover the drawn runs like the others.
    let mut files = Vec::new();
    for k in 1..=2 {
        let s = d.join(format!("s{k}"));
        let mut a = drawn.to_vec();
        let shard = format!("{k}/2");
        a.extend(["--shard", &shard]);
        assert!(sweep(&s, &a).status.success());
        files.push(s.join("runs.csv").to_str().unwrap().to_string());
    }
    let merged = d.join("merged");
    let o = run(&[
        "merge",
        &files[0],
        &files[1],
        "--out",
        merged.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(
        std::fs::read(merged.join("runs.csv")).unwrap(),
        std::fs::read(one.join("runs.csv")).unwrap()
    );
    // The held-out analysis reads the drawn runs row by row (not as levels).
    let out = d.join("analysis");
    roc(&one, &out);
    let (h, rows) = csv_rows(&out.join("heldout.csv"));
    let n_drawn = h.iter().position(|c| c == "n_drawn_test").unwrap();
    let reduction = h.iter().position(|c| c == "reduction").unwrap();
    assert!(
        rows.iter().all(|r| r[reduction] == "1"),
        "levels: 100 % only"
    );
    assert!(rows
        .iter()
        .all(|r| r[n_drawn].parse::<usize>().unwrap() > 0));
    // A range the other way round is refused with the key and the rule.
    let o = sweep(
        &d.join("bad"),
        &["--set", "sweep.reduction_range={min=0.6, max=0.3}"],
    );
    assert_eq!(o.status.code(), Some(2));
    let msg = text(&o);
    assert!(
        msg.contains("sweep.reduction_range") && msg.contains("min < max"),
        "{msg}"
    );
}

#[test]
fn explore_scores_every_sensor_set_with_intervals_and_refuses_bad_sizes() {
    let d = scratch("explore");
    let s = d.join("sweep");
    let o = sweep(&s, FLEET);
    assert!(o.status.success(), "{}", text(&o));
    let out = d.join("ex");
    let runs = s.join("runs.csv");
    let explore = |out: &std::path::Path, extra: &[&str]| {
        let mut args = vec![
            "explore",
            "--runs",
            runs.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        run(&args)
    };
    let o = explore(&out, &["--max-sensors", "1", "--replicates", "20"]);
    assert!(o.status.success(), "{}", text(&o));
    let (h, rows) = csv_rows(&out.join("sensor_sets.csv"));
    // Every point of the 20-DOF model is a sensor; one set each, plus the paper's four, in two
    // monitoring modes.
    let points = railfault::model::ModelKind::Dof20.point_names().len();
    assert_eq!(rows.len(), 2 * (points + 1));
    for col in ["c11_min_loss_lo", "mean_reached_loss_hi", "isolation_lo"] {
        assert!(h.iter().any(|c| c == col), "{col}: {h:?}");
    }
    let chosen = h.iter().position(|c| c == "chosen").unwrap();
    let size = h.iter().position(|c| c == "size").unwrap();
    assert_eq!(
        rows.iter().filter(|r| r[chosen] == "true").count(),
        2,
        "one chosen set of size 1, in both modes"
    );
    assert!(rows
        .iter()
        .filter(|r| r[chosen] == "true")
        .all(|r| r[size] == "1"));
    assert!(std::fs::read_to_string(out.join("explore.md"))
        .unwrap()
        .contains("## Which sensors to buy"));
    // `--features broadband` offers the sets no band-passed, correlation or ratio feature of
    // the model's built-in ones (their kinds as the scenario resolves them), and every point.
    let broadband = |out: &std::path::Path| {
        let o = explore(
            out,
            &[
                "--max-sensors",
                "1",
                "--replicates",
                "0",
                "--features",
                "broadband",
            ],
        );
        assert!(o.status.success(), "{}", text(&o));
        std::fs::read(out.join("sensor_sets.csv")).unwrap()
    };
    let narrow = d.join("ex_broadband");
    let from_manifest = broadband(&narrow);
    let kind = railfault::model::ModelKind::Dof20;
    let new_kind: Vec<String> = railfault::scenario::features::builtin(kind, None)
        .unwrap()
        .into_iter()
        .filter(|f| f.band_hz.is_some() || f.kind != railfault::scenario::features::Kind::Rms)
        .map(|f| f.name)
        .collect();
    assert!(!new_kind.is_empty());
    let used = |dir: &std::path::Path| -> Vec<String> {
        let (h, rows) = csv_rows(&dir.join("sensor_sets.csv"));
        let c = h.iter().position(|c| c == "columns").unwrap();
        rows.iter()
            .flat_map(|r| r[c].split(' ').map(str::to_string).collect::<Vec<_>>())
            .collect()
    };
    let (wide, broad) = (used(&out), used(&narrow));
    assert!(wide.iter().any(|c| new_kind.contains(c)), "{wide:?}");
    assert!(!broad.iter().any(|c| new_kind.contains(c)), "{broad:?}");
    for p in kind.point_names() {
        assert!(broad.iter().any(|c| c == p), "{p}");
    }
    // The column roles travel with the data: the manifest names the points each feature reads
    // (and whether the sweep drifts), and explore reads the same roles from it alone, without
    // the scenario.toml beside runs.csv.
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(s.join("manifest.json")).unwrap()).unwrap();
    let names = kind.point_names();
    let mut checked = 0;
    for f in railfault::scenario::features::builtin(kind, None).unwrap() {
        let Some(got) = manifest["feature_points"][&f.name].as_array() else {
            continue;
        };
        let got: Vec<&str> = got.iter().map(|v| v.as_str().unwrap()).collect();
        let want: Vec<&str> = f.points().into_iter().map(|p| names[p]).collect();
        assert_eq!(got, want, "{}", f.name);
        checked += 1;
    }
    assert!(
        checked > 10,
        "the built-in features are in the manifest: {checked}"
    );
    assert!(manifest["drifts"].is_boolean(), "{manifest}");
    // Without the scenario.toml: the manifest alone.
    let toml = s.join("scenario.toml");
    std::fs::rename(&toml, d.join("scenario.toml.away")).unwrap();
    let alone = broadband(&d.join("ex_manifest_alone"));
    std::fs::rename(d.join("scenario.toml.away"), &toml).unwrap();
    assert_eq!(alone, from_manifest, "the manifest alone gives the roles");
    // A manifest without the roles (an earlier version's): read off the scenario, the same.
    let mpath = s.join("manifest.json");
    let full = std::fs::read(&mpath).unwrap();
    let mut old = manifest.clone();
    old.as_object_mut().unwrap().remove("feature_points");
    std::fs::write(&mpath, serde_json::to_vec_pretty(&old).unwrap()).unwrap();
    let from_scenario = broadband(&d.join("ex_scenario_roles"));
    std::fs::write(&mpath, full).unwrap();
    assert_eq!(
        from_scenario, from_manifest,
        "the scenario gives the same roles"
    );
    for bad in ["0", "7"] {
        let o = explore(&d.join("bad"), &["--max-sensors", bad]);
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        assert!(text(&o).contains("--max-sensors"), "{}", text(&o));
    }
}

/// `detect --runs` `table` into `out` in `mode`.
fn detect(
    detector: &std::path::Path,
    table: &std::path::Path,
    out: &std::path::Path,
    mode: &str,
) -> std::process::Output {
    run(&[
        "detect",
        "--detector",
        detector.to_str().unwrap(),
        "--runs",
        table.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--mode",
        mode,
    ])
}

/// Writes `rows` under `header` as a CSV at `path`, each row edited by `edit` first (None
/// drops it).
fn rewrite(
    path: &std::path::Path,
    header: &[String],
    rows: &[Vec<String>],
    edit: impl Fn(&[String]) -> Option<Vec<String>>,
) {
    let mut w = csv::Writer::from_path(path).unwrap();
    w.write_record(header).unwrap();
    for r in rows {
        if let Some(r) = edit(r) {
            w.write_record(&r).unwrap();
        }
    }
    w.flush().unwrap();
}

/// Measured rows whose condition is unknown leave their damping fields empty: `detect` scores
/// them but counts them in no rate (before, every unlabelled row was "healthy" and its alarms
/// false ones). With no healthy row there is no false-alarm rate; with no row to score in the
/// per-vehicle mode it refuses, exit 2; a row with some factors empty, an unlabelled row in a
/// table to learn from, and a detector.json with an impossible held-out rate or two detectors
/// of one damper are refused naming what is wrong.
#[test]
fn unlabelled_rows_are_scored_but_counted_in_no_rate() {
    let d = scratch("unlabelled");
    let train = d.join("train");
    let o = sweep(&train, FLEET);
    assert!(o.status.success(), "{}", text(&o));
    let analysis = d.join("analysis");
    roc(&train, &analysis);
    let detector = analysis.join("detector.json");
    let mut other = FLEET.to_vec();
    other.extend(["--set", "sweep.seed=7"]);
    let test = d.join("test");
    let o = sweep(&test, &other);
    assert!(o.status.success(), "{}", text(&o));
    let (header, rows) = csv_rows(&test.join("runs.csv"));
    let damping: Vec<usize> = ["c11", "c12", "c21", "c22"]
        .iter()
        .map(|c| header.iter().position(|h| h == c).unwrap())
        .collect();
    let blank = |r: &[String]| {
        let mut r = r.to_vec();
        for &c in &damping {
            r[c].clear();
        }
        r
    };
    // Config 0 (the known-healthy baseline) keeps its label; every other row is unlabelled.
    let measured = d.join("measured.csv");
    rewrite(&measured, &header, &rows, |r| {
        Some(if r[0] == "0" { r.to_vec() } else { blank(r) })
    });
    let baseline_rows = rows.iter().filter(|r| r[0] == "0").count();
    let out = d.join("alarms");
    let o = detect(&detector, &measured, &out, "baseline");
    assert!(o.status.success(), "{}", text(&o));
    let unlabelled = rows.len() - baseline_rows;
    assert!(
        text(&o).contains(&format!("{unlabelled} of them unlabelled")),
        "{}",
        text(&o)
    );
    let (_, alarms) = csv_rows(&out.join("alarms.csv"));
    assert_eq!(alarms.len(), rows.len(), "every row scored or marked");
    let (_, achieved) = csv_rows(&out.join("achieved.csv"));
    let labels: Vec<&str> = achieved.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(labels, ["healthy"], "no fault rate from unlabelled rows");
    // The healthy rows are config 0's own, those with another baseline section to refer to.
    let healthy_n: usize = achieved[0][1].parse().unwrap();
    assert!(healthy_n > 0 && healthy_n <= baseline_rows, "{achieved:?}");
    let (_, transfer) = csv_rows(&out.join("transfer.csv"));
    assert_eq!(transfer.len(), 1);

    // Unlabelled rows alone: the fleet mode scores them and states no rate; the per-vehicle
    // mode has no baseline to refer them to and refuses.
    let unknown = d.join("unknown.csv");
    rewrite(&unknown, &header, &rows, |r| {
        (r[0] != "0").then(|| blank(r))
    });
    let out = d.join("fleet");
    let o = detect(&detector, &unknown, &out, "fleet");
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("no false-alarm rate"), "{}", text(&o));
    let (_, achieved) = csv_rows(&out.join("achieved.csv"));
    assert!(achieved.is_empty(), "{achieved:?}");
    let (_, transfer) = csv_rows(&out.join("transfer.csv"));
    assert!(transfer.is_empty(), "{transfer:?}");
    let never = d.join("never");
    let o = detect(&detector, &unknown, &never, "baseline");
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("none of its"), "{}", text(&o));
    assert!(!never.exists());

    // Refusals: some factors empty, an unlabelled baseline row, an unlabelled row to learn from.
    let partly = d.join("partly.csv");
    rewrite(&partly, &header, &rows, |r| {
        let mut r = r.to_vec();
        if r[0] == "1" {
            r[damping[1]].clear();
        }
        Some(r)
    });
    let o = detect(&detector, &partly, &never, "fleet");
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("column \"c12\" is empty"), "{}", text(&o));
    let base = d.join("base.csv");
    rewrite(&base, &header, &rows, |r| Some(blank(r)));
    let o = detect(&detector, &base, &never, "fleet");
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("line 2: config 0"), "{}", text(&o));
    // (Without its manifest a table's correlation columns would be read as RMS values: drop
    // them, so that the refusal is the unlabelled row's.)
    let plain: Vec<usize> = (0..header.len())
        .filter(|&i| !header[i].starts_with("corr_"))
        .collect();
    let pick = |r: &[String]| plain.iter().map(|&i| r[i].clone()).collect::<Vec<_>>();
    let learn = d.join("learn.csv");
    rewrite(&learn, &pick(&header), &rows, |r| {
        Some(pick(&if r[0] == "0" { r.to_vec() } else { blank(r) }))
    });
    let o = run(&[
        "roc",
        "--runs",
        learn.to_str().unwrap(),
        "--out",
        never.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("an unlabelled row"), "{}", text(&o));
    assert!(!never.exists());

    // A detector.json whose held-out rate is no rate, or with two detectors of one damper.
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&detector).unwrap()).unwrap();
    let good = json.clone();
    json["modes"][0]["monitor_pfa"]["value"] = serde_json::json!(3.0);
    let bad = d.join("bad.json");
    std::fs::write(&bad, json.to_string()).unwrap();
    let o = detect(&bad, &test.join("runs.csv"), &never, "fleet");
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("monitor_pfa 3"), "{}", text(&o));
    let mut json = good;
    let first = json["modes"][0]["detectors"][0].clone();
    json["modes"][0]["detectors"]
        .as_array_mut()
        .unwrap()
        .push(first);
    std::fs::write(&bad, json.to_string()).unwrap();
    let o = detect(&bad, &test.join("runs.csv"), &never, "fleet");
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("has two detectors"), "{}", text(&o));
    assert!(!never.exists());
}
