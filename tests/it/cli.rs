//! The binary as a user runs it: outputs, exit codes and messages for bad input, sweeps that are
//! sharded, merged, killed and resumed.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

pub(crate) fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_railfault"))
}

pub(crate) fn run(args: &[&str]) -> Output {
    bin()
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("railfault runs")
}

pub(crate) fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// A fresh empty folder under the target dir.
pub(crate) fn scratch(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A small but complete sweep: 5 configurations × 6 realizations, 400 m runs, 4 s windows.
pub(crate) const SMALL: &[&str] = &[
    "--set",
    "sweep.realizations=6",
    "--set",
    "sweep.reductions=[1.0]",
    "--set",
    "track.length_m=400",
    "--set",
    "sweep.window_s=4",
    "--set",
    "sweep.batch=4",
    "--set",
    "sweep.speed_kmh={dist=\"uniform\", min=120, max=150}",
    "--set",
    "sweep.sigma_mm={dist=\"lognormal\", median=1.55, cv=0.12}",
];

/// The arguments of a small quiet CPU sweep into `out`, with `extra` after SMALL's.
pub(crate) fn sweep_args<'a>(out: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec!["sweep", "--backend", "cpu", "--quiet", "--out", out];
    a.extend_from_slice(SMALL);
    a.extend_from_slice(extra);
    a
}

pub(crate) fn sweep(out: &Path, extra: &[&str]) -> Output {
    run(&sweep_args(out.to_str().unwrap(), extra))
}

#[test]
fn rms_json_gives_the_points_in_m_s2() {
    let o = run(&[
        "rms",
        "--model",
        "15",
        "--quality",
        "QN2",
        "--speed",
        "137",
        "--format",
        "json",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // Table 2 (QN2): the frame RMS is the measured mean +7.69 % / +8.87 %, within 1 point.
    let b1 = v["points"]["B1"].as_f64().unwrap();
    let b2 = v["points"]["B2"].as_f64().unwrap();
    assert!((100.0 * (b1 / 1.56 - 1.0) - 7.69).abs() < 1.0, "B1 {b1}");
    assert!((100.0 * (b2 / 1.69 - 1.0) - 8.87).abs() < 1.0, "B2 {b2}");
    assert_eq!(v["points"].as_object().unwrap().len(), 10);
    let o = run(&[
        "rms",
        "--model",
        "20",
        "--damping",
        "c11=0",
        "--format",
        "json",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let p = v["points"].as_object().unwrap();
    assert_eq!(p.len(), 14);
    // The removed damper raises the frame point above it (B11) more than its twin (B12).
    assert!(p["B11"].as_f64().unwrap() > p["B12"].as_f64().unwrap());
}

#[test]
fn simulate_writes_csv_and_svg() {
    let d = scratch("simulate");
    let csv = d.join("run.csv");
    let svg = d.join("run.svg");
    let o = run(&[
        "simulate",
        "--set",
        "track.length_m=300",
        "--out",
        csv.to_str().unwrap(),
        "--svg",
        svg.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let body = std::fs::read_to_string(&csv).unwrap();
    let mut lines = body.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t_s,eta1_m,eta2_m,eta3_m,eta4_m,B1_m_s2,B2_m_s2,Bw1_m_s2,Bw2_m_s2,B3_m_s2,B4_m_s2,\
         Bw3_m_s2,Bw4_m_s2,C1_m_s2,C2_m_s2"
    );
    let n = lines.count();
    // 300 m at 137 km/h and 2048 samples/s.
    assert_eq!(n, (300.0 / (137.0 / 3.6) * 2048.0) as usize + 1);
    let svg = std::fs::read_to_string(&svg).unwrap();
    let (roots, longest_line) = svg_outline(&svg);
    assert_eq!(roots, ["svg"]);
    // 300 m are about 16 000 samples per point; the chart draws them min/max decimated.
    assert!(
        (1000..=4000).contains(&longest_line),
        "{longest_line} points"
    );
    assert!(svg.contains("Bw2") && !svg.contains("NaN"));
}

/// The root elements of a well-formed XML document (panics on malformed XML) and the most
/// vertices of any of its polylines.
fn svg_outline(xml: &str) -> (Vec<String>, usize) {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(xml);
    let (mut depth, mut roots, mut longest) = (0usize, Vec::new(), 0);
    loop {
        let (e, opens) = match reader.read_event().expect("well-formed XML") {
            Event::Start(e) => (e, true),
            Event::Empty(e) => (e, false),
            Event::End(_) => {
                depth -= 1;
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        if depth == 0 {
            roots.push(e.name().as_ref().to_string());
        }
        for a in e.attributes() {
            let a = a.expect("well-formed attribute");
            if e.name().as_ref() == "polyline" && a.key.as_ref() == "points" {
                longest = longest.max(a.value.split_whitespace().count());
            }
        }
        depth += usize::from(opens);
    }
    assert_eq!(depth, 0, "unclosed elements");
    (roots, longest)
}

/// Each bad input: exit code 2, a message naming the problem, no panic.
#[test]
fn bad_inputs_exit_2_with_a_message() {
    let d = scratch("bad");
    let bad_toml = d.join("bad.toml");
    std::fs::write(&bad_toml, "[track\nlength_m = 3").unwrap();
    let unknown = d.join("unknown.toml");
    std::fs::write(&unknown, "[track]\nsigmamm = 1.2\n").unwrap();
    let truncated = d.join("truncated.csv");
    std::fs::write(&truncated, "config,realization,window,c11,c12,c21,c22,sigma_mm,speed_kmh,B1\n0,0,0,1,1,1,1,1.7,137,1.6\n1,0,0,0.5,1,1,1,1.7,13").unwrap();
    let nan = d.join("nan.csv");
    std::fs::write(&nan, "config,realization,window,c11,c12,c21,c22,sigma_mm,speed_kmh,B1\n0,0,0,1,1,1,1,1.7,137,NaN\n").unwrap();
    let missing_col = d.join("cols.csv");
    std::fs::write(&missing_col, "config,realization,c11\n0,0,1\n").unwrap();
    let (b, u, t, n, m) = (
        bad_toml.to_str().unwrap(),
        unknown.to_str().unwrap(),
        truncated.to_str().unwrap(),
        nan.to_str().unwrap(),
        missing_col.to_str().unwrap(),
    );
    let out = d.join("o");
    let o_s = out.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["rms", "--scenario", b], "malformed TOML"),
        (vec!["rms", "--scenario", u], "track.sigma_mm"),
        (
            vec!["rms", "--scenario", "/nonexistent/x.toml"],
            "/nonexistent/x.toml",
        ),
        (vec!["rms", "--speed", "0"], "run.speed_kmh"),
        (vec!["rms", "--speed", "-4"], "run.speed_kmh"),
        (vec!["rms", "--set", "run.speed_kmh=nan"], "run.speed_kmh"),
        (vec!["rms", "--set", "run.speed_kmh=inf"], "run.speed_kmh"),
        (vec!["rms", "--sigma-mm", "-1"], "track.sigma_mm"),
        (
            vec!["rms", "--set", "track.components=0"],
            "track.components",
        ),
        (vec!["rms", "--set", "track.length_m=0"], "track.length_m"),
        (
            vec!["rms", "--set", "track.wavelength_m=[120, 3]"],
            "track.wavelength_m",
        ),
        (
            vec!["rms", "--set", "track.sigma_band_m=[25, 3]"],
            "track.sigma_band_m",
        ),
        (vec!["rms", "--damping", "c11=1.5"], "damping.c11"),
        (vec!["rms", "--damping", "c31=0.5"], "c31"),
        (vec!["rms", "--damping", "c11=abc"], "abc"),
        (
            vec!["rms", "--model", "15", "--damping", "c11=0"],
            "--model 20",
        ),
        (vec!["rms", "--set", "track.bogus=1"], "track.bogus"),
        (vec!["rms", "--set", "run.speed_kmh"], "section.key=value"),
        (vec!["rms", "--set", "run.speed_kmh=[1,"], "run.speed_kmh"),
        (vec!["rms", "--set", "run.dt_s=0.005"], "run.dt_s"),
        (
            vec!["rms", "--method", "time", "--set", "track.length_m=50"],
            "too short",
        ),
        (
            vec!["modes", "--set", "vehicle.bogie_mass=-1"],
            "vehicle.bogie_mass",
        ),
        (vec!["modes", "--format", "xml"], "xml"),
        (
            vec!["simulate", "--set", "track.ramp_m=-5", "--out", o_s],
            "track.ramp_m",
        ),
        (
            vec!["sweep", "--out", o_s, "--set", "sweep.dampers=[\"c13\"]"],
            "sweep.dampers",
        ),
        (
            vec!["sweep", "--out", o_s, "--set", "sweep.realizations=0"],
            "sweep.realizations",
        ),
        (vec!["sweep", "--out", o_s, "--shard", "3/2"], "--shard"),
        (
            vec!["sweep", "--out", o_s, "--set", "sweep.model=\"15\""],
            "sweep.model",
        ),
        (
            vec!["sweep", "--out", o_s, "--set", "sweep.spread.bogie_mas=0.1"],
            "bogie_mas",
        ),
        (vec!["roc", "--runs", t, "--out", o_s], "line 3"),
        (vec!["roc", "--runs", n, "--out", o_s], "line 2"),
        (vec!["roc", "--runs", m, "--out", o_s], "cols.csv"),
        (
            vec!["roc", "--runs", "/nonexistent/runs.csv", "--out", o_s],
            "/nonexistent/runs.csv",
        ),
        (vec!["merge", t, "--out", o_s], "manifest.json"),
        (
            vec!["study", "--set", "sweep.window_s=-1", "--out", o_s],
            "sweep.window_s",
        ),
        (vec!["bench", "--set", "run.speed_kmh=0"], "run.speed_kmh"),
        (vec!["bench", "--runs", "0"], "--runs 0"),
        (
            vec![
                "export",
                "--runs",
                "2",
                "--out",
                o_s,
                "--set",
                "track.components=-3",
            ],
            "track.components",
        ),
        (
            vec![
                "rms",
                "--method",
                "time",
                "--set",
                "track.length_m=300",
                "--backend",
                "tpu",
            ],
            "tpu",
        ),
    ];
    for (args, needle) in cases {
        let o = run(&args);
        let msg = text(&o);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{args:?}: expected exit 2, got {:?}\n{msg}",
            o.status.code()
        );
        assert!(
            msg.contains(needle),
            "{args:?}: message lacks {needle:?}:\n{msg}"
        );
        assert!(!msg.contains("panicked"), "{args:?} panicked:\n{msg}");
    }
    // Nothing half-written: the failed commands left no output folder contents.
    assert!(!out.join("runs.csv").exists());
}

#[test]
fn unwritable_output_folder_is_exit_2() {
    let d = scratch("unwritable");
    let file = d.join("a_file");
    std::fs::write(&file, "x").unwrap();
    let target = file.join("sub");
    let o = sweep(&target, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("a_file"), "{}", text(&o));
}

#[test]
fn sweep_refuses_another_scenarios_folder() {
    let d = scratch("other");
    let o = sweep(&d, &[]);
    assert!(o.status.success(), "{}", text(&o));
    let o = sweep(&d, &["--set", "sweep.seed=99", "--resume"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("another scenario"), "{}", text(&o));
    // The sweep says what to do in its own words; the command line gives the flag.
    let o = sweep(&d, &[]);
    assert_eq!(o.status.code(), Some(2));
    let t = text(&o);
    assert!(
        t.contains("already holds this sweep's results; resume the sweep in its folder"),
        "{t}"
    );
    assert!(
        t.contains("hint: rerun with --resume to complete it, or choose another --out folder"),
        "{t}"
    );
}

pub(crate) fn rows(p: &Path) -> String {
    std::fs::read_to_string(p.join("runs.csv")).unwrap()
}

#[test]
fn sharded_sweep_merged_equals_one_shot_and_batch_size_does_not_matter() {
    let d = scratch("shards");
    let one = d.join("one");
    assert!(sweep(&one, &[]).status.success());
    let other_batch = d.join("batch1");
    assert!(sweep(&other_batch, &["--set", "sweep.batch=1"])
        .status
        .success());
    assert_eq!(
        rows(&one),
        rows(&other_batch),
        "rows depend on the batch size"
    );
    let mut shard_files = Vec::new();
    for k in 1..=3 {
        let s = d.join(format!("s{k}"));
        let o = sweep(&s, &["--shard", &format!("{k}/3")]);
        assert!(o.status.success(), "{}", text(&o));
        shard_files.push(s.join("runs.csv").to_str().unwrap().to_string());
    }
    let merged = d.join("merged");
    let mut args = vec!["merge".to_string()];
    args.extend(shard_files.iter().rev().cloned());
    args.extend(["--out".to_string(), merged.to_str().unwrap().to_string()]);
    let o = bin().args(&args).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(
        rows(&one),
        rows(&merged),
        "merged shards differ from the one-shot sweep"
    );
    // A shard given twice, or shards missing, are refused.
    let o = run(&[
        "merge",
        &shard_files[0],
        &shard_files[0],
        &shard_files[1],
        "--out",
        d.join("m2").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let o = run(&[
        "merge",
        &shard_files[0],
        &shard_files[1],
        "--out",
        d.join("m3").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("shards"), "{}", text(&o));
    // Shards of different scenarios are refused.
    let alien = d.join("alien");
    assert!(sweep(&alien, &["--shard", "2/3", "--set", "sweep.seed=5"])
        .status
        .success());
    let o = run(&[
        "merge",
        &shard_files[0],
        alien.join("runs.csv").to_str().unwrap(),
        &shard_files[2],
        "--out",
        d.join("m4").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("another scenario"), "{}", text(&o));
}

#[test]
fn sigkilled_sweep_resumes_to_the_uninterrupted_rows() {
    let d = scratch("kill");
    let reference = d.join("ref");
    let extra = vec![
        "--set",
        "sweep.batch=1",
        "--set",
        "sweep.realizations=8",
        "--set",
        "track.length_m=800",
    ];
    assert!(sweep(&reference, &extra).status.success());
    let killed = d.join("killed");
    let args = sweep_args(killed.to_str().unwrap(), &extra);
    let mut child = bin()
        .args(&args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Kill once some rows are on disk (or after a while, whichever comes first).
    let csv = killed.join("runs.csv");
    for _ in 0..400 {
        std::thread::sleep(std::time::Duration::from_millis(10));
        if std::fs::read_to_string(&csv)
            .map(|s| s.lines().count() > 6)
            .unwrap_or(false)
        {
            break;
        }
    }
    child.kill().unwrap();
    let _ = child.wait();
    // Simulate a torn last row as well.
    {
        use std::io::Write;
        let mut f = std::fs::OpenOptions::new().append(true).open(&csv).unwrap();
        f.write_all(b"3,1,0,1,1,0.5,1,1.6").unwrap();
    }
    let o = run(&{
        let mut a = args.clone();
        a.push("--resume");
        a
    });
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(
        rows(&reference),
        rows(&killed),
        "resumed sweep differs from the uninterrupted one"
    );
}

#[test]
fn roc_auc_matches_a_pair_count() {
    // The AUC of B11 for each fault, recomputed here by brute-force pair counting from runs.csv.
    let d = scratch("roc");
    assert!(sweep(&d, &[]).status.success());
    // Into the folder holding its input: refused (replacing it would destroy the sweep).
    let o = run(&[
        "roc",
        "--runs",
        d.join("runs.csv").to_str().unwrap(),
        "--out",
        d.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("holds the input"), "{}", text(&o));
    let o = run(&[
        "roc",
        "--runs",
        d.join("runs.csv").to_str().unwrap(),
        "--out",
        d.join("analysis").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let mut runs = csv::Reader::from_path(d.join("runs.csv")).unwrap();
    let head = runs.headers().unwrap().clone();
    let b11 = head.iter().position(|h| h == "B11").unwrap();
    let mut by_config: std::collections::BTreeMap<u32, Vec<f64>> = Default::default();
    for r in runs.records() {
        let r = r.unwrap();
        by_config
            .entry(r[0].parse().unwrap())
            .or_default()
            .push(r[b11].parse().unwrap());
    }
    let healthy = &by_config[&0];
    let mut auc = csv::Reader::from_path(d.join("analysis/auc.csv")).unwrap();
    let ah = auc.headers().unwrap().clone();
    let (fi, ci, ai) = (
        ah.iter().position(|h| h == "feature").unwrap(),
        ah.iter().position(|h| h == "config").unwrap(),
        ah.iter().position(|h| h == "auc").unwrap(),
    );
    let mut checked = 0;
    for r in auc.records() {
        let r = r.unwrap();
        if &r[fi] != "B11" {
            continue;
        }
        let c: u32 = r[ci].parse().unwrap();
        let faulty = &by_config[&c];
        let mut wins = 0.0;
        for f in faulty {
            for h in healthy {
                wins += if f > h {
                    1.0
                } else if f == h {
                    0.5
                } else {
                    0.0
                };
            }
        }
        let expect = wins / (faulty.len() * healthy.len()) as f64;
        let got: f64 = r[ai].parse().unwrap();
        assert!(
            (got - expect).abs() < 1e-12,
            "config {c}: {got} vs {expect}"
        );
        checked += 1;
    }
    assert_eq!(checked, 4);
    for f in [
        "report.md",
        "confusion.csv",
        "sensitivity.csv",
        "roc.csv",
        "paper_rule.csv",
    ] {
        assert!(d.join("analysis").join(f).exists(), "{f} missing");
    }
}

#[test]
fn each_signal_keeps_finished_rows_exits_128_plus_signal_and_resumes() {
    // SIGINT (Ctrl-C), SIGTERM (what Slurm sends on pre-emption) and SIGHUP each stop the
    // sweep at the next chunk: every row on disk is whole and a prefix of the uninterrupted
    // sweep, the exit code is 128 + the signal, and --resume completes it exactly. The sweep is
    // long enough (hundreds of batches) that the signal always lands before it ends.
    let d = scratch("signals");
    let extra = [
        "--set",
        "sweep.batch=4",
        "--set",
        "sweep.realizations=120",
        "--set",
        "track.length_m=1200",
    ];
    let reference = d.join("ref");
    assert!(sweep(&reference, &extra).status.success());
    for (name, code) in [("INT", 130), ("TERM", 143), ("HUP", 129)] {
        let out = d.join(format!("sig{name}"));
        let args = sweep_args(out.to_str().unwrap(), &extra);
        let child = bin()
            .args(&args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let csv = out.join("runs.csv");
        let mut started = false;
        for _ in 0..2000 {
            std::thread::sleep(std::time::Duration::from_millis(5));
            if std::fs::read_to_string(&csv)
                .map(|s| s.lines().count() > 4)
                .unwrap_or(false)
            {
                started = true;
                break;
            }
        }
        assert!(started, "SIG{name}: the sweep wrote no rows");
        let st = Command::new("kill")
            .args([&format!("-{name}"), &child.id().to_string()])
            .status()
            .unwrap();
        assert!(st.success());
        let o = child.wait_with_output().unwrap();
        let msg = text(&o);
        assert_eq!(o.status.code(), Some(code), "SIG{name}: {msg}");
        assert!(msg.contains("--resume"), "SIG{name}: {msg}");
        let partial = rows(&out);
        assert!(partial.ends_with('\n'), "SIG{name}: a torn row on disk");
        assert!(
            partial.len() < rows(&reference).len(),
            "SIG{name}: the sweep was not stopped"
        );
        assert!(rows(&reference).starts_with(&partial), "SIG{name}");
        assert!(
            !out.join(".railfault.lock").exists(),
            "SIG{name}: the folder lock was left behind"
        );
        let mut again = args.clone();
        again.push("--resume");
        assert!(run(&again).status.success(), "SIG{name}");
        assert_eq!(rows(&reference), rows(&out), "SIG{name}");
    }
}

#[test]
fn a_failing_writer_keeps_the_rows_already_written() {
    // The file-size limit makes writes fail with EFBIG (a full disk, simulated) part-way.
    let d = scratch("fulldisk");
    let extra = [
        "--set",
        "sweep.batch=2",
        "--set",
        "sweep.realizations=8",
        "--set",
        "track.length_m=800",
    ];
    let reference = d.join("ref");
    assert!(sweep(&reference, &extra).status.success());
    let out = d.join("full");
    let args: Vec<String> = sweep_args(out.to_str().unwrap(), &extra)
        .iter()
        .map(|s| s.to_string())
        .collect();
    let quoted: Vec<String> = args.iter().map(|a| format!("'{a}'")).collect();
    let script = format!(
        "trap '' XFSZ; ulimit -f 8; exec '{}' {}",
        env!("CARGO_BIN_EXE_railfault"),
        quoted.join(" ")
    );
    let o = Command::new("sh").args(["-c", &script]).output().unwrap();
    let msg = text(&o);
    // The machine's fault, not the input's: exit 1.
    assert_eq!(o.status.code(), Some(1), "{msg}");
    // covariance.csv, the larger file, may be the one the limit stops first.
    assert!(
        msg.contains("runs.csv") || msg.contains("covariance.csv"),
        "{msg}"
    );
    let cov =
        |d: &Path| std::fs::read_to_string(d.join(railfault::runs_csv::COVARIANCE_FILE)).unwrap();
    let partial = rows(&out);
    assert!(partial.ends_with('\n'), "a torn row was left behind");
    assert!(rows(&reference).starts_with(&partial));
    let partial_cov = cov(&out);
    assert!(
        partial_cov.ends_with('\n'),
        "a torn covariance row was left behind"
    );
    assert!(cov(&reference).starts_with(&partial_cov));
    assert_eq!(
        partial.lines().count(),
        partial_cov.lines().count(),
        "both tables keep the same whole batches"
    );
    let mut again: Vec<&str> = args.iter().map(String::as_str).collect();
    again.push("--resume");
    let o = run(&again);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(rows(&reference), rows(&out));
    assert_eq!(cov(&reference), cov(&out));
}

#[test]
fn export_refuses_zero_runs_and_foreign_folders_and_replaces_its_own() {
    let d = scratch("export_cli");
    let out = d.join("exp");
    let out_s = out.to_str().unwrap();
    let o = run(&["export", "--runs", "0", "--out", out_s]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("--runs 0"), "{}", text(&o));
    assert!(!out.exists(), "a refused export left {}", out.display());

    // A folder with someone else's file is refused and left as it was.
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let o = run(&["export", "--runs", "1", "--out", out_s]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("files railfault did not write"),
        "{}",
        text(&o)
    );
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );

    // Under a file: unwritable, exit 2 naming the path.
    let o = run(&[
        "export",
        "--runs",
        "1",
        "--out",
        out.join("notes.txt/x").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("notes.txt"), "{}", text(&o));

    // An earlier export is replaced whole, and no temporary sibling is left behind.
    std::fs::remove_file(out.join("notes.txt")).unwrap();
    let short = ["--set", "track.length_m=300", "--out", out_s];
    for runs in ["2", "1"] {
        let mut args = vec!["export", "--runs", runs];
        args.extend_from_slice(&short);
        let o = run(&args);
        assert!(o.status.success(), "{}", text(&o));
    }
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("meta.json")).unwrap()).unwrap();
    assert_eq!(meta["runs"], 1);
    let left: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(
        left,
        vec![std::ffi::OsString::from("exp")],
        "left behind: {left:?}"
    );
}

/// Guards `bench --study`: a whole study (here SMALL's) runs into a temporary folder that is
/// gone afterwards, and the table's stages add up to its total (each to 0.1 s); combined with
/// another bench mode or --runs it is refused (exit 2).
#[test]
fn bench_study_times_a_whole_study_and_leaves_nothing_behind() {
    let d = scratch("bench_study");
    let table = d.join("study_time.md");
    let mut args = vec![
        "bench",
        "--study",
        "--backend",
        "cpu",
        "--out",
        table.to_str().unwrap(),
    ];
    args.extend_from_slice(SMALL);
    let o = run(&args);
    assert!(o.status.success(), "{}", text(&o));
    let md = std::fs::read_to_string(&table).unwrap();
    let seconds: Vec<f64> = md
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| stage"))
        .map(|l| {
            let cell = l.split('|').nth(2).unwrap().trim().trim_matches('*');
            cell.parse().unwrap()
        })
        .collect();
    let (total, stages) = seconds.split_last().unwrap();
    assert_eq!(stages.len(), 4, "{md}");
    assert!((stages.iter().sum::<f64>() - total).abs() <= 0.25, "{md}");
    // SMALL on the study: 9 configurations (healthy, 4 × 100 %, 4 with a drawn loss) × 6.
    assert!(md.contains("realistic sweep (54 runs)"), "{md}");
    let left: Vec<_> = std::fs::read_dir(std::env::temp_dir())
        .unwrap()
        .flatten()
        .filter(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            name.starts_with("railfault-bench-study-")
        })
        .collect();
    assert!(left.is_empty(), "{left:?}");
    for other in ["--gpu-only", "--host-share", "--runs=5"] {
        let o = run(&["bench", "--study", other]);
        assert_eq!(o.status.code(), Some(2), "{other}: {}", text(&o));
        assert!(
            text(&o).contains("cannot be used with"),
            "{other}: {}",
            text(&o)
        );
    }
}
