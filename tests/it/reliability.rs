//! Round three of the fault campaign: a sweep folder holds only its own plan's rows (resume and
//! merge check each row's draws and covariance.csv's diagonal), analyses refuse what is not a
//! whole sweep, every long command stops within seconds of a signal without leaving staging
//! folders, inputs are read with caps, and the scenario's draws stay in range.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use super::cli::{bin, rows, run, scratch, sweep, sweep_args, text};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Replaces field `col` of line `line` (0-based, 0 = header) of `path`.
fn edit_field(path: &Path, line: usize, col: usize, value: &str) {
    let t = std::fs::read_to_string(path).unwrap();
    let mut lines: Vec<String> = t.lines().map(str::to_string).collect();
    let mut f: Vec<&str> = lines[line].split(',').collect();
    f[col] = value;
    lines[line] = f.join(",");
    std::fs::write(path, lines.join("\n") + "\n").unwrap();
}

/// The sweep's arguments with --resume, not quiet (a resume's notes say what it cut).
fn resume_args(out: &Path, extra: &[&str]) -> Vec<String> {
    let mut a: Vec<String> = sweep_args(s(out), extra)
        .into_iter()
        .filter(|a| *a != "--quiet")
        .map(String::from)
        .collect();
    a.push("--resume".into());
    a
}

fn run_owned(args: &[String]) -> std::process::Output {
    run(&args.iter().map(String::as_str).collect::<Vec<_>>())
}

fn manifest(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("manifest.json")).unwrap()
}

/// A synthetic 14-point table of `configs` damping configurations (healthy first, then single
/// dampers reduced) × `reals` realizations × `windows` windows, with fault signatures on the
/// bogie points: large enough that `roc` and `explore` run for seconds.
fn synthetic_table(path: &Path, configs: usize, reals: usize, windows: usize) {
    use std::fmt::Write as _;
    let pts = [
        "B11", "B21", "Bw11", "Bw21", "B12", "B22", "Bw12", "Bw22", "B3", "B4", "Bw3", "Bw4", "C1",
        "C2",
    ];
    let mut out = railfault::runs_csv::header(&pts);
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut noise = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for c in 0..configs {
        let mut d = [1.0f64; 4];
        if c > 0 {
            d[(c - 1) % 4] = 1.0 - 0.25 * (1 + (c - 1) / 4 % 4) as f64;
        }
        for r in 0..reals {
            let sig = 1.5 + 0.01 * (r % 13) as f64;
            for w in 0..windows {
                let _ = write!(
                    out,
                    "{c},{r},{},{w},{},{},{},{},{sig},137,0",
                    r % 32,
                    d[0],
                    d[1],
                    d[2],
                    d[3]
                );
                for i in 0..pts.len() {
                    let fault = d.get(i).map_or(1.0, |f| 1.0 + 0.3 * (1.0 - f));
                    let v = sig * (1.0 + 0.05 * i as f64) * fault * (1.0 + 0.1 * noise());
                    let _ = write!(out, ",{v}");
                }
                out.push('\n');
            }
        }
    }
    std::fs::write(path, out).unwrap();
}

/// Every entry of `dir` whose name starts with a dot and is not a lock of a finished writer.
fn hidden(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect()
}

#[test]
fn resume_and_merge_refuse_rows_that_contradict_the_plan() {
    let d = scratch("plan_rows");
    let reference = d.join("ref");
    assert!(sweep(&reference, &[]).status.success());
    // A row whose σ is not its realization's draw (the first row of run 1) is cut by resume.
    let edited = d.join("edited");
    assert!(sweep(&edited, &[]).status.success());
    let first_run_rows = rows(&reference)
        .lines()
        .skip(1)
        .take_while(|l| l.starts_with("0,0,"))
        .count();
    edit_field(&edited.join("runs.csv"), first_run_rows + 1, 8, "1.234");
    let o = run_owned(&resume_args(&edited, &[]));
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("sigma_mm 1.234 is not the plan's draw"),
        "{}",
        text(&o)
    );
    assert_eq!(rows(&edited), rows(&reference));
    // A covariance.csv of another seed, same keys: its diagonal is not runs.csv's points.
    let other = d.join("other_seed");
    assert!(sweep(&other, &["--set", "sweep.seed=99"]).status.success());
    let mixed = d.join("mixed");
    assert!(sweep(&mixed, &[]).status.success());
    std::fs::copy(other.join("covariance.csv"), mixed.join("covariance.csv")).unwrap();
    let o = run_owned(&resume_args(&mixed, &[]));
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("diagonal"), "{}", text(&o));
    assert_eq!(
        std::fs::read(mixed.join("covariance.csv")).unwrap(),
        std::fs::read(reference.join("covariance.csv")).unwrap()
    );
    // Merge: a shard whose runs.csv carries another scenario's draws is refused, naming the line.
    let s1 = d.join("s1");
    let s2 = d.join("s2");
    assert!(sweep(&s1, &["--shard", "1/2"]).status.success());
    assert!(sweep(&s2, &["--shard", "2/2"]).status.success());
    edit_field(&s2.join("runs.csv"), 1, 10, "777");
    let o = run(&["merge", s(&s1), s(&s2), "--out", s(&d.join("merged"))]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("line 2") && text(&o).contains("payload_kg 777"),
        "{}",
        text(&o)
    );
    // ... and a covariance.csv of another seed in a shard.
    assert!(sweep(&s2, &["--shard", "2/2", "--resume"]).status.success());
    let o2 = d.join("o2");
    assert!(sweep(&o2, &["--shard", "2/2", "--set", "sweep.seed=99"])
        .status
        .success());
    std::fs::copy(o2.join("covariance.csv"), s2.join("covariance.csv")).unwrap();
    let o = run(&["merge", s(&s1), s(&s2), "--out", s(&d.join("merged"))]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("diagonal"), "{}", text(&o));
    assert!(!d.join("merged").exists());
}

/// Guards: runs.csv lists runs realization-major (every configuration of realization 0, then
/// of 1, …), the order its manifest names; a folder of the earlier configuration-major order
/// (a manifest without `run_order`) is neither resumed nor merged (exit 2, naming the order,
/// its rows untouched), and a run of it is regenerated in the new order by a plain sweep.
#[test]
fn sweeps_of_the_earlier_run_order_are_refused_by_resume_and_merge() {
    let d = scratch("run_order");
    let full = d.join("full");
    assert!(sweep(&full, &[]).status.success());
    assert!(manifest(&full).contains("\"run_order\": \"realization-major\""));
    let keys: Vec<(u64, u64, u64)> = rows(&full)
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<u64> = l.split(',').take(4).map(|v| v.parse().unwrap()).collect();
            (f[1], f[0], f[3])
        })
        .collect();
    let mut sorted = keys.clone();
    sorted.sort_unstable();
    assert_eq!(keys, sorted, "rows by (realization, config, window)");
    assert!(keys.iter().any(|k| k.1 > 0) && keys.iter().any(|k| k.0 > 0));
    // The same folder as an earlier version wrote it (no run_order in its manifest).
    let strip = |dir: &Path| {
        let m = manifest(dir);
        let kept: Vec<&str> = m.lines().filter(|l| !l.contains("run_order")).collect();
        std::fs::write(dir.join("manifest.json"), kept.join("\n")).unwrap();
    };
    let old = d.join("old");
    assert!(sweep(&old, &[]).status.success());
    strip(&old);
    // ... with its rows configuration-major, as those versions wrote them.
    for f in ["runs.csv", "covariance.csv"] {
        let t = std::fs::read_to_string(old.join(f)).unwrap();
        let mut lines: Vec<&str> = t.lines().collect();
        let key = |l: &str| -> Vec<u64> {
            let v: Vec<u64> = l.split(',').take(4).map(|x| x.parse().unwrap()).collect();
            vec![v[0], v[1], v[3]]
        };
        lines[1..].sort_by_key(|l| key(l));
        std::fs::write(old.join(f), lines.join("\n") + "\n").unwrap();
    }
    assert_ne!(rows(&old), rows(&full));
    // Its analysis is the same, file for file: no statistic depends on the row order.
    let (roc_new, roc_old) = (d.join("roc_new"), d.join("roc_old"));
    for (dir, out) in [(&full, &roc_new), (&old, &roc_old)] {
        let o = run(&["roc", "--runs", s(&dir.join("runs.csv")), "--out", s(out)]);
        assert!(o.status.success(), "{}", text(&o));
    }
    for f in [
        "roc.csv",
        "auc.csv",
        "heldout.csv",
        "min_detectable.csv",
        "detector.json",
    ] {
        assert_eq!(
            std::fs::read(roc_new.join(f)).unwrap(),
            std::fs::read(roc_old.join(f)).unwrap(),
            "{f}"
        );
    }
    let before = rows(&old);
    let o = run_owned(&resume_args(&old, &[]));
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let want = "configuration-major run order (an earlier railfault); this version writes them \
                realization-major";
    assert!(text(&o).contains(want), "{}", text(&o));
    assert_eq!(rows(&old), before);
    let (s1, s2) = (d.join("s1"), d.join("s2"));
    assert!(sweep(&s1, &["--shard", "1/2"]).status.success());
    assert!(sweep(&s2, &["--shard", "2/2"]).status.success());
    strip(&s2);
    let o = run(&["merge", s(&s1), s(&s2), "--out", s(&d.join("merged"))]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("configuration-major run order"),
        "{}",
        text(&o)
    );
    assert!(!d.join("merged").exists());
}

#[test]
fn analyses_refuse_extra_rows_shards_locks_and_healthy_only_sweeps() {
    let d = scratch("analysable");
    let full = d.join("full");
    assert!(sweep(&full, &[]).status.success());
    let roc_out = d.join("roc");
    let o = run(&[
        "roc",
        "--runs",
        s(&full.join("runs.csv")),
        "--out",
        s(&roc_out),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let detector = roc_out.join("detector.json");
    let commands = |runs: &Path, out: &Path| -> Vec<Vec<String>> {
        let (r, o) = (s(runs).to_string(), s(out).to_string());
        vec![
            vec![
                "roc".into(),
                "--runs".into(),
                r.clone(),
                "--out".into(),
                o.clone(),
            ],
            vec![
                "explore".into(),
                "--runs".into(),
                r.clone(),
                "--out".into(),
                o.clone(),
                "--replicates".into(),
                "0".into(),
            ],
            vec![
                "detect".into(),
                "--mode".into(),
                "fleet".into(),
                "--detector".into(),
                s(&detector).into(),
                "--runs".into(),
                r,
                "--out".into(),
                o,
            ],
        ]
    };
    let refused = |runs: &Path, what: &str| {
        for args in commands(runs, &d.join("out")) {
            let a: Vec<&str> = args.iter().map(String::as_str).collect();
            let o = run(&a);
            assert_eq!(o.status.code(), Some(2), "{}: {}", a[0], text(&o));
            assert!(text(&o).contains(what), "{}: {}", a[0], text(&o));
            assert!(!d.join("out").exists(), "{}", a[0]);
        }
    };
    // More rows than the manifest plans.
    let extra = d.join("extra");
    assert!(sweep(&extra, &[]).status.success());
    let mut t = rows(&extra);
    let last = t.lines().last().unwrap().to_string();
    let mut f: Vec<&str> = last.split(',').collect();
    f[3] = "99";
    t += &(f.join(",") + "\n");
    std::fs::write(extra.join("runs.csv"), t).unwrap();
    refused(&extra.join("runs.csv"), "where the manifest plans");
    // One shard: told to merge.
    let shard = d.join("shard");
    assert!(sweep(&shard, &["--shard", "1/2"]).status.success());
    refused(&shard.join("runs.csv"), "railfault merge");
    // A folder still locked.
    let locked = d.join("locked");
    assert!(sweep(&locked, &[]).status.success());
    std::fs::write(locked.join(".railfault.lock"), "elsewhere\n4242\n7\n").unwrap();
    refused(&locked.join("runs.csv"), "still being written");
    // --allow-partial lets explore and detect read the shard, with a warning.
    for mut args in commands(&shard.join("runs.csv"), &d.join("partial")) {
        args.push("--allow-partial".into());
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = run(&a);
        assert!(o.status.success(), "{}: {}", a[0], text(&o));
        assert!(text(&o).contains("incomplete"), "{}: {}", a[0], text(&o));
        let _ = std::fs::remove_dir_all(d.join("partial"));
    }
    // Healthy-only: roc and explore would report NaN statistics.
    let healthy = d.join("healthy");
    assert!(sweep(&healthy, &["--set", "sweep.dampers=[]"])
        .status
        .success());
    for args in &commands(&healthy.join("runs.csv"), &d.join("out"))[..2] {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = run(&a);
        assert_eq!(o.status.code(), Some(2), "{}: {}", a[0], text(&o));
        assert!(
            text(&o).contains("no faulty rows"),
            "{}: {}",
            a[0],
            text(&o)
        );
    }
}

#[test]
fn a_failed_resume_leaves_a_complete_manifest_complete() {
    let d = scratch("failed_resume");
    let out = d.join("sweep");
    assert!(sweep(&out, &[]).status.success());
    let before = manifest(&out);
    assert!(before.contains("\"complete\": true"));
    let cov = out.join("covariance.csv");
    let t = std::fs::read_to_string(&cov).unwrap();
    std::fs::write(&cov, t.replacen("cov_", "COV_", 1)).unwrap();
    let o = run(&[&sweep_args(s(&out), &[])[..], &["--resume"]].concat());
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert_eq!(manifest(&out), before);
    let o = run(&[
        "roc",
        "--runs",
        s(&out.join("runs.csv")),
        "--out",
        s(&d.join("roc")),
    ]);
    assert!(o.status.success(), "{}", text(&o));
}

#[test]
fn an_overflowing_feature_and_an_empty_shard_are_refused_before_any_row() {
    let d = scratch("refused_plans");
    let out = d.join("big");
    let o = sweep(&out, &["--set", "features.big=1e200*B11"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("features.big") && text(&o).contains("1e6"),
        "{}",
        text(&o)
    );
    assert!(!out.join("runs.csv").exists());
    // SMALL plans 5 × 6 = 30 runs: shard 31/40 would have none.
    let out = d.join("empty_shard");
    let o = sweep(&out, &["--shard", "31/40"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("only 30 runs"), "{}", text(&o));
    assert!(!out.join("runs.csv").exists());
}

/// Guards the scenario refusals the fault campaign found vague: a value of the wrong shape, a
/// table missing a key, a seed beyond what TOML holds and a key of another section are exit 2
/// naming the `--set`, the key and what is allowed; a scenario file's refusal names its line.
#[test]
fn scenario_refusals_name_the_set_the_key_and_the_line() {
    for (set, want) in [
        (
            "track.sigma_band_m=[3.0]",
            "--set track.sigma_band_m=[3.0]: track.sigma_band_m = [3.0]: allowed: [min, max]",
        ),
        (
            "sweep.reduction_range={min=0.1}",
            "--set sweep.reduction_range={min=0.1}: sweep.reduction_range = {min=0.1}: missing \
             field `max`",
        ),
        (
            "sweep.seed=9223372036854775808",
            "--set sweep.seed=9223372036854775808: sweep.seed = 9223372036854775808: out of range \
             for a whole number; allowed: a whole number 0 ..= 9223372036854775807",
        ),
        (
            "track.realizations=3",
            "unknown key `track.realizations` (`realizations` is a key of [sweep]: did you mean \
             `sweep.realizations`?)",
        ),
    ] {
        let o = run(&["rms", "--set", set]);
        assert_eq!(o.status.code(), Some(2), "{set}: {}", text(&o));
        assert!(text(&o).contains(want), "{set}: {}", text(&o));
        assert!(
            !text(&o).contains("run.realization`"),
            "{set}: {}",
            text(&o)
        );
    }
    let d = scratch("scenario_lines");
    let file = d.join("s.toml");
    std::fs::write(
        &file,
        "[sweep]\nseed = 1\n\n[sweep.speed_kmh]\ndist = \"uniform\"\nmin = \"x\"\n",
    )
    .unwrap();
    let o = run(&["rms", "--scenario", s(&file)]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let want = format!(
        "{} line 6: sweep.speed_kmh.min = \"x\": allowed: a number",
        s(&file)
    );
    assert!(text(&o).contains(&want), "{}", text(&o));
}

#[test]
fn study_refuses_an_unusable_out_before_sweeping() {
    let d = scratch("study_out");
    let out = d.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let mut args = vec!["study", "--backend", "cpu", "--quiet", "--out", s(&out)];
    args.extend_from_slice(super::cli::SMALL);
    let o = run(&args);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("did not write"), "{}", text(&o));
    assert!(
        !out.join("sweep").exists(),
        "the study swept before refusing"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );
}

#[test]
fn devices_and_oversized_manifests_or_scenarios_are_refused_by_their_limit() {
    let d = scratch("caps");
    let o = run(&["roc", "--runs", "/dev/zero", "--out", s(&d.join("a"))]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("device"), "{}", text(&o));
    // A manifest.json that is /dev/zero: roc, merge and resume name it, none runs out of memory.
    let full = d.join("full");
    assert!(sweep(&full, &[]).status.success());
    std::fs::remove_file(full.join("manifest.json")).unwrap();
    std::os::unix::fs::symlink("/dev/zero", full.join("manifest.json")).unwrap();
    for args in [
        vec![
            "roc",
            "--runs",
            s(&full.join("runs.csv")),
            "--out",
            s(&d.join("b")),
        ],
        vec!["merge", s(&full), "--out", s(&d.join("c"))],
        [&sweep_args(s(&full), &[])[..], &["--resume"]].concat(),
    ] {
        let o = run(&args);
        assert_eq!(o.status.code(), Some(2), "{}: {}", args[0], text(&o));
        assert!(
            text(&o).contains("manifest.json"),
            "{}: {}",
            args[0],
            text(&o)
        );
        assert!(text(&o).contains("device"), "{}: {}", args[0], text(&o));
    }
    // A 2 MiB scenario.toml beside measured rows: explore refuses it by the scenario limit.
    let m = d.join("measured");
    std::fs::create_dir_all(&m).unwrap();
    synthetic_table(&m.join("runs.csv"), 5, 4, 2);
    std::fs::write(m.join("scenario.toml"), "#".repeat(2 << 20)).unwrap();
    let o = run(&[
        "explore",
        "--runs",
        s(&m.join("runs.csv")),
        "--out",
        s(&d.join("e")),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("MiB allowed"), "{}", text(&o));
    // A NUL byte (a binary file) is refused naming it, not parsed.
    let mut bin_table = std::fs::read(m.join("runs.csv")).unwrap();
    bin_table.extend_from_slice(&[0u8; 64]);
    std::fs::write(d.join("bin.csv"), bin_table).unwrap();
    let o = run(&[
        "roc",
        "--runs",
        s(&d.join("bin.csv")),
        "--out",
        s(&d.join("f")),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("NUL byte"), "{}", text(&o));
}

/// Starts `args`, sends SIG`name` once `ready()` holds (or after `delay`), and returns the exit
/// code and how long the process took to exit after the signal.
fn signal_run(args: &[&str], name: &str, delay: Duration) -> (Option<i32>, Duration, String) {
    let mut child = bin()
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(delay);
    let st = Command::new("kill")
        .args([&format!("-{name}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let t0 = Instant::now();
    // A generous bound: the promise is 5 s; a process still running at 20 s is killed.
    loop {
        if child.try_wait().unwrap().is_some() || t0.elapsed() > Duration::from_secs(20) {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    let waited = t0.elapsed();
    let o = child.wait_with_output().unwrap();
    (o.status.code(), waited, text(&o))
}

#[test]
fn every_long_command_stops_soon_after_the_first_signal_and_leaves_no_staging_folder() {
    let d = scratch("stop_soon");
    let table = d.join("table");
    std::fs::create_dir_all(&table).unwrap();
    // roc on this table runs for several seconds without checking for signals itself.
    synthetic_table(&table.join("runs.csv"), 21, 128, 8);
    let csv = table.join("runs.csv");
    let outs = d.join("outs");
    std::fs::create_dir_all(&outs).unwrap();
    let cases: Vec<(Vec<String>, &str, i32)> = vec![
        (
            vec!["roc", "--runs", s(&csv), "--out", s(&outs.join("roc"))],
            "TERM",
            143,
        ),
        (
            vec![
                "explore",
                "--runs",
                s(&csv),
                "--out",
                s(&outs.join("explore")),
            ],
            "INT",
            130,
        ),
        (
            // Planning ten million realizations takes many seconds before the first run.
            sweep_args(
                s(&outs.join("plan")),
                &["--set", "sweep.realizations=10000000"],
            ),
            "HUP",
            129,
        ),
    ]
    .into_iter()
    .map(|(a, n, c)| (a.into_iter().map(String::from).collect(), n, c))
    .collect();
    for (args, name, code) in &cases {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        let (got, waited, msg) = signal_run(&a, name, Duration::from_millis(800));
        assert_eq!(got, Some(*code), "{} SIG{name}: {msg}", a[0]);
        // 5 s is the promise; 10 s leaves a loaded machine its margin.
        assert!(waited < Duration::from_secs(10), "{} took {waited:?}", a[0]);
        assert_eq!(
            hidden(&outs),
            Vec::<String>::new(),
            "{} left staging or locks",
            a[0]
        );
    }
    for f in ["roc", "explore"] {
        assert!(
            !outs.join(f).exists(),
            "{f}: a half-written output appeared"
        );
    }
}

#[test]
fn a_file_size_limit_is_a_full_disk_exit_1_with_whole_batches() {
    // No `trap '' XFSZ`: railfault ignores the signal itself, so the write fails with EFBIG.
    let d = scratch("xfsz");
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
    let quoted: Vec<String> = sweep_args(s(&out), &extra)
        .iter()
        .map(|a| format!("'{a}'"))
        .collect();
    let script = format!(
        "ulimit -f 8; exec '{}' {}",
        env!("CARGO_BIN_EXE_railfault"),
        quoted.join(" ")
    );
    let o = Command::new("sh").args(["-c", &script]).output().unwrap();
    let msg = text(&o);
    assert_eq!(o.status.code(), Some(1), "{msg}");
    assert!(msg.contains("cut back to the last whole batch"), "{msg}");
    let partial = rows(&out);
    assert!(partial.ends_with('\n') && rows(&reference).starts_with(&partial));
    let cov = |d: &PathBuf| std::fs::read_to_string(d.join("covariance.csv")).unwrap();
    assert!(cov(&reference).starts_with(&cov(&out)));
    assert_eq!(partial.lines().count(), cov(&out).lines().count());
}

#[test]
fn merge_reads_crlf_and_bom_tables_as_roc_does() {
    let d = scratch("crlf_merge");
    let reference = d.join("ref");
    assert!(sweep(&reference, &[]).status.success());
    let (s1, s2) = (d.join("s1"), d.join("s2"));
    assert!(sweep(&s1, &["--shard", "1/2"]).status.success());
    assert!(sweep(&s2, &["--shard", "2/2"]).status.success());
    // Shard 2's tables as a Windows editor saves them: a BOM, CRLF line ends.
    for f in ["runs.csv", "covariance.csv"] {
        let t = std::fs::read_to_string(s2.join(f)).unwrap();
        std::fs::write(s2.join(f), format!("\u{feff}{}", t.replace('\n', "\r\n"))).unwrap();
    }
    let o = run(&[
        "roc",
        "--runs",
        s(&s2.join("runs.csv")),
        "--out",
        s(&d.join("r")),
    ]);
    assert!(
        text(&o).contains("shard"),
        "roc reads the table: {}",
        text(&o)
    );
    let merged = d.join("merged");
    let o = run(&["merge", s(&s1), s(&s2), "--out", s(&merged)]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(rows(&merged), rows(&reference));
    assert_eq!(
        std::fs::read(merged.join("covariance.csv")).unwrap(),
        std::fs::read(reference.join("covariance.csv")).unwrap()
    );
}

/// A resume reads its tables as roc and merge do (one reader): a BOM, CRLF line ends, quoted
/// fields and spaces around them are the same rows, so only the torn tail is cut and the
/// resumed table holds the uninterrupted sweep's rows.
#[test]
fn resume_reads_a_saved_over_table_as_roc_and_merge_do() {
    let d = scratch("crlf_resume");
    let reference = d.join("ref");
    assert!(sweep(&reference, &[]).status.success());
    let out = d.join("out");
    assert!(sweep(&out, &[]).status.success());
    let keep = 1 + 6; // the header and six rows (whole runs: one window each at these sizes)
    for f in ["runs.csv", "covariance.csv"] {
        let t = std::fs::read_to_string(reference.join(f)).unwrap();
        let lines: Vec<&str> = t.lines().collect();
        // Every other field quoted, the others between spaces.
        let quoted = |l: &str| -> String {
            l.split(',')
                .enumerate()
                .map(|(i, x)| {
                    if i % 2 == 0 {
                        format!("\"{x}\"")
                    } else {
                        format!(" {x} ")
                    }
                })
                .collect::<Vec<_>>()
                .join(",")
        };
        let mut saved = String::from("\u{feff}");
        for l in &lines[..keep] {
            saved.push_str(&quoted(l));
            saved.push_str("\r\n");
        }
        // A torn row without its line end: cut however well its fields parse.
        saved.push_str(&lines[keep][..lines[keep].len() - 3]);
        std::fs::write(out.join(f), saved).unwrap();
    }
    let o = run_owned(&resume_args(&out, &[]));
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("kept 6 complete runs (6 rows)"),
        "the saved-over runs are kept: {}",
        text(&o)
    );
    // The resumed table, read back as roc reads it, is the reference's.
    let table = |dir: &Path| railfault::detect::read_runs(&dir.join("runs.csv")).unwrap();
    let (got, want) = (table(&out), table(&reference));
    assert_eq!(got.points, want.points);
    assert_eq!(got.rows, want.rows);
    // Its rows after the kept ones are appended as a sweep writes them.
    let resumed = rows(&out);
    let reference_rows = rows(&reference);
    let want_lines: Vec<&str> = reference_rows.lines().skip(keep).collect();
    let tail: Vec<&str> = resumed.lines().skip(keep).collect();
    assert_eq!(tail, want_lines);
}

/// The manifest records the engines that wrote a folder's rows: one for a sweep run in one go,
/// both where a shard ran on another (here, the CPU engine on one thread), in the merge.
#[test]
fn the_manifest_names_the_engines_that_wrote_its_rows() {
    let d = scratch("backends");
    let backends = |dir: &Path| -> Vec<String> {
        let m: serde_json::Value = serde_json::from_str(&manifest(dir)).unwrap();
        m["backends"]
            .as_array()
            .expect("a list of engines")
            .iter()
            .map(|b| b.as_str().unwrap().to_string())
            .collect()
    };
    let (s1, s2) = (d.join("s1"), d.join("s2"));
    assert!(sweep(&s1, &["--shard", "1/2"]).status.success());
    let o = bin()
        .args(sweep_args(s(&s2), &["--shard", "2/2"]))
        .env("RAYON_NUM_THREADS", "1")
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let (one, two) = (backends(&s1), backends(&s2));
    assert_eq!(one.len(), 1, "{one:?}");
    assert!(one[0].starts_with("CPU f64"), "{one:?}");
    assert!(two[0].contains("1 thread)"), "{two:?}");
    let merged = d.join("merged");
    let o = run(&["merge", s(&s1), s(&s2), "--out", s(&merged)]);
    assert!(o.status.success(), "{}", text(&o));
    let all = backends(&merged);
    if one == two {
        assert_eq!(all, one, "one engine, named once");
    } else {
        assert_eq!(all, [one[0].clone(), two[0].clone()]);
    }
}

/// One track section per vehicle leaves the per-vehicle baseline nothing to learn from: roc
/// writes its statistics as `null` in detector.json, which `detect` reads back (it once
/// refused the file) to score in the fleet mode; the baseline mode, with no row to score, is
/// refused (it once reported "0 alarms on 0 scored rows", exit 0).
#[test]
fn a_detector_with_undefined_statistics_is_read_back_and_scores_what_it_can() {
    let d = scratch("one_section");
    let out = d.join("sweep");
    let o = sweep(
        &out,
        &[
            "--set",
            "sweep.realizations=16",
            "--set",
            "fleet.vehicles=16",
            "--set",
            "sweep.dampers=[\"c11\"]",
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    let analysis = d.join("roc");
    let o = run(&[
        "roc",
        "--runs",
        s(&out.join("runs.csv")),
        "--out",
        s(&analysis),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let detector = analysis.join("detector.json");
    assert!(std::fs::read_to_string(&detector).unwrap().contains("null"));
    let detect = |mode: &str, into: &Path| {
        run(&[
            "detect",
            "--detector",
            s(&detector),
            "--runs",
            s(&out.join("runs.csv")),
            "--out",
            s(into),
            "--mode",
            mode,
        ])
    };
    let o = detect("fleet", &d.join("fleet"));
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("false-alarm rate on the"), "{}", text(&o));
    let never = d.join("never");
    let o = detect("baseline", &never);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("none of its"), "{}", text(&o));
    assert!(!never.exists());
}
