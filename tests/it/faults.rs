//! One fault-injection test per class of defect a fault campaign found: concurrent writers,
//! merges that overwrite or accept the wrong shards, outputs not replaced as a set (a full disk
//! part-way), partial data analysed silently, resume trusting corrupt rows, unbounded inputs
//! and outputs that replace inputs. Each asserts that nothing is lost, doubled or mixed.
//! (Signals: `cli::each_signal_keeps_finished_rows_exits_128_plus_signal_and_resumes`.)

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use super::cli::{bin, rows, run, scratch, sweep, sweep_args, text};

/// A sweep in `d/sweep` analysed by `roc` into `d/analysis`; returns (runs.csv, the analysis
/// folder, the roc arguments that made it).
fn analysed_sweep(d: &Path) -> (PathBuf, PathBuf, Vec<String>) {
    let s = d.join("sweep");
    assert!(sweep(&s, &[]).status.success());
    let csv = s.join("runs.csv");
    let out = d.join("analysis");
    let roc: Vec<String> = [
        "roc",
        "--runs",
        csv.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]
    .map(String::from)
    .to_vec();
    let o = run(&strs(&roc));
    assert!(o.status.success(), "{}", text(&o));
    (csv, out, roc)
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

/// The pid of a process that has exited (for locks and leftovers of a gone writer).
fn dead_pid() -> u32 {
    let mut child = Command::new("true").spawn().unwrap();
    let pid = child.id();
    child.wait().unwrap();
    pid
}

/// Every file under `dir` with its bytes, sorted (to compare folders).
fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().display().to_string();
                out.push((rel, std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

/// Names in `dir` that look like a staging or retired folder left behind.
fn leftovers(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("-tmp-") || n.contains("-old-") || n.ends_with(".lock"))
        .collect()
}

#[test]
fn two_sweeps_into_one_folder_never_mix_scenarios() {
    // Two sweeps of different seeds started together into one --out: one holds the folder
    // (its lock), the other is refused; the folder ends with one scenario's manifest and that
    // scenario's rows, never a mix.
    let d = scratch("concurrent");
    let ref_a = d.join("ref_a");
    let ref_b = d.join("ref_b");
    assert!(sweep(&ref_a, &["--seed", "11"]).status.success());
    assert!(sweep(&ref_b, &["--seed", "12"]).status.success());
    for attempt in 0..6 {
        let out = d.join(format!("shared{attempt}"));
        let o = out.to_str().unwrap().to_string();
        let spawn = |seed: &str| {
            bin()
                .args(sweep_args(&o, &["--seed", seed]))
                .stdin(Stdio::null())
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        };
        let (a, b) = (spawn("11"), spawn("12"));
        let (oa, ob) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
        for o in [&oa, &ob] {
            let code = o.status.code();
            assert!(
                code == Some(0) || code == Some(2),
                "attempt {attempt}: {}",
                text(o)
            );
            if code == Some(2) {
                let t = text(o);
                assert!(
                    t.contains("being written") || t.contains("another scenario"),
                    "attempt {attempt}: {t}"
                );
            }
        }
        assert!(
            oa.status.success() || ob.status.success(),
            "attempt {attempt}: neither sweep finished"
        );
        let manifest = std::fs::read_to_string(out.join("manifest.json")).unwrap();
        let want = if manifest.contains("\"seed\": 11") {
            &ref_a
        } else {
            &ref_b
        };
        assert_eq!(
            rows(&out),
            rows(want),
            "attempt {attempt}: rows of another scenario"
        );
        assert!(!out.join(".railfault.lock").exists());
    }
}

#[test]
fn a_lock_is_recovered_only_when_its_holder_is_provably_gone() {
    let d = scratch("locks");
    let reference = d.join("ref");
    assert!(sweep(&reference, &[]).status.success());
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .unwrap()
        .trim()
        .to_string();
    // A holder on this host that has exited: its lock is taken over.
    let dead_pid = dead_pid();
    let out = d.join("stale");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(
        out.join(".railfault.lock"),
        format!("{host}\n{dead_pid}\n1\n"),
    )
    .unwrap();
    let o = sweep(&out, &[]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(rows(&out), rows(&reference));
    // A holder on another host cannot be proved gone: refused, with how to clear it.
    let out = d.join("foreign");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join(".railfault.lock"), "elsewhere\n4242\n7\n").unwrap();
    let o = sweep(&out, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let t = text(&o);
    assert!(
        t.contains("pid 4242") && t.contains("elsewhere") && t.contains("remove"),
        "{t}"
    );
    assert!(!out.join("runs.csv").exists());
}

#[test]
fn merge_refuses_foreign_folders_inputs_mixed_shard_counts_and_gaps() {
    let d = scratch("merge_faults");
    let whole = d.join("whole");
    assert!(sweep(&whole, &[]).status.success());
    let shard = |name: &str, k: &str| {
        let p = d.join(name);
        assert!(sweep(&p, &["--shard", k]).status.success());
        p
    };
    let (s1, s2) = (shard("s1", "1/2"), shard("s2", "2/2"));
    let t3 = shard("t3", "3/3");
    let arg = |p: &Path| p.to_str().unwrap().to_string();
    let merge = |inputs: &[&Path], out: &Path| {
        let mut a = vec!["merge".to_string()];
        a.extend(inputs.iter().map(|p| arg(p)));
        a.push("--out".into());
        a.push(arg(out));
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        run(&a)
    };
    // Into a folder holding another sweep's results: refused, the folder untouched.
    let before = snapshot(&whole);
    let o = merge(&[&s1, &s2], &whole);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert_eq!(snapshot(&whole), before);
    // Into an input shard's own folder: refused.
    let before = snapshot(&s1);
    let o = merge(&[&s1, &s2], &s1);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert_eq!(snapshot(&s1), before);
    // Shards of different shard counts: refused, nothing written.
    let out = d.join("mixed");
    let o = merge(&[&s1, &t3], &out);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("shard count"), "{}", text(&o));
    assert!(!out.exists());
    // A shard with rows missing (a run cut away, manifest still "complete"): refused.
    let cut = d.join("cut");
    std::fs::create_dir_all(&cut).unwrap();
    for f in ["manifest.json", "scenario.toml"] {
        std::fs::copy(s2.join(f), cut.join(f)).unwrap();
    }
    let text2 = rows(&s2);
    let keep: Vec<&str> = text2.lines().collect();
    let short = keep[..keep.len() - 3].join("\n") + "\n";
    std::fs::write(cut.join("runs.csv"), short).unwrap();
    let out = d.join("gap");
    let o = merge(&[&s1, &cut], &out);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("missing"), "{}", text(&o));
    assert!(
        text(&o).contains("resume that shard's sweep in its folder first")
            && text(&o).contains("hint: finish the shard with `railfault sweep"),
        "the merge says what to do, and the command line how: {}",
        text(&o)
    );
    assert!(!out.exists());
    // The good merge equals the one-shot sweep, and a second merge replaces its own output.
    let out = d.join("merged");
    for _ in 0..2 {
        let o = merge(&[&s2, &s1], &out);
        assert!(o.status.success(), "{}", text(&o));
        assert_eq!(rows(&out), rows(&whole));
    }
    assert!(leftovers(&d).is_empty(), "{:?}", leftovers(&d));
}

#[test]
fn roc_refuses_an_incomplete_sweep_unless_allowed() {
    let d = scratch("partial");
    let full = d.join("full");
    assert!(sweep(&full, &[]).status.success());
    // An interrupted sweep: the manifest is not marked complete and rows are missing.
    let part = d.join("part");
    std::fs::create_dir_all(&part).unwrap();
    for f in ["scenario.toml", "manifest.json"] {
        std::fs::copy(full.join(f), part.join(f)).unwrap();
    }
    let m = std::fs::read_to_string(part.join("manifest.json")).unwrap();
    std::fs::write(
        part.join("manifest.json"),
        m.replace("\"complete\": true", "\"complete\": false"),
    )
    .unwrap();
    let all = rows(&full);
    let lines: Vec<&str> = all.lines().collect();
    std::fs::write(
        part.join("runs.csv"),
        lines[..lines.len() / 2].join("\n") + "\n",
    )
    .unwrap();
    let csv = part.join("runs.csv");
    let out = d.join("analysis");
    let args = [
        "roc",
        "--runs",
        csv.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let o = run(&args);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("incomplete"), "{}", text(&o));
    assert!(!out.exists());
    let mut allow = args.to_vec();
    allow.push("--allow-partial");
    let o = run(&allow);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("incomplete"), "{}", text(&o));
    // A shard alone is incomplete too.
    let s = d.join("shard");
    assert!(sweep(&s, &["--shard", "1/2"]).status.success());
    let csv = s.join("runs.csv");
    let o = run(&[
        "roc",
        "--runs",
        csv.to_str().unwrap(),
        "--out",
        d.join("a2").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("shard"), "{}", text(&o));
}

#[test]
fn an_analysis_is_replaced_as_a_set_or_not_at_all() {
    let d = scratch("sets");
    let (csv, out, roc) = analysed_sweep(&d);
    let roc = strs(&roc);
    // A stale figure of an earlier analysis does not survive the next one.
    std::fs::write(out.join("roc_c99_B11.svg"), "stale").unwrap();
    assert!(run(&roc).status.success());
    assert!(!out.join("roc_c99_B11.svg").exists());
    let before = snapshot(&out);
    // A full disk part-way (file-size limit, SIGXFSZ ignored so writes fail with EFBIG): the
    // earlier analysis stays exactly as it was and no staging folder is left.
    let script = format!(
        "trap '' XFSZ; ulimit -f 8; exec '{}' roc --runs '{}' --out '{}'",
        env!("CARGO_BIN_EXE_railfault"),
        csv.display(),
        out.display()
    );
    let o = Command::new("bash").args(["-c", &script]).output().unwrap();
    assert!(
        !o.status.success(),
        "the limited roc succeeded: {}",
        text(&o)
    );
    assert_eq!(
        snapshot(&out),
        before,
        "a failed analysis changed the folder"
    );
    assert!(leftovers(&d).is_empty(), "{:?}", leftovers(&d));
    // A folder of someone else's files is refused and left alone.
    let foreign = d.join("mine");
    std::fs::create_dir_all(&foreign).unwrap();
    std::fs::write(foreign.join("notes.txt"), "mine").unwrap();
    let o = run(&[
        "roc",
        "--runs",
        csv.to_str().unwrap(),
        "--out",
        foreign.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert_eq!(
        std::fs::read_to_string(foreign.join("notes.txt")).unwrap(),
        "mine"
    );
}

#[test]
fn resume_validates_every_kept_row_and_cuts_back_to_the_last_valid_run() {
    let d = scratch("corrupt");
    let reference = d.join("ref");
    assert!(sweep(&reference, &[]).status.success());
    let all = rows(&reference);
    let lines: Vec<&str> = all.lines().collect();
    let keep = 1 + 2 * 4; // header + a few whole runs (2 windows each at these sizes)
    let good = lines[..keep].join("\n") + "\n";
    let bad_tails: [(&str, Vec<u8>); 4] = [
        ("extra field", format!("{},9\n", lines[keep]).into_bytes()),
        ("invalid UTF-8", {
            let mut b = lines[keep].as_bytes().to_vec();
            b[2] = 0xff;
            b.push(b'\n');
            b
        }),
        (
            "torn row",
            format!("{}\n", &lines[keep][..lines[keep].len() / 2]).into_bytes(),
        ),
        ("NaN", {
            let mut f: Vec<&str> = lines[keep].split(',').collect();
            let n = f.len();
            f[n - 1] = "NaN";
            (f.join(",") + "\n").into_bytes()
        }),
    ];
    for (what, tail) in bad_tails {
        let out = d.join(what.replace(' ', "_"));
        assert!(sweep(&out, &[]).status.success());
        let mut bytes = good.clone().into_bytes();
        bytes.extend_from_slice(&tail);
        // Valid rows after the bad one are cut too: order is part of the plan.
        bytes.extend_from_slice((lines[keep + 1..keep + 3].join("\n") + "\n").as_bytes());
        std::fs::write(out.join("runs.csv"), bytes).unwrap();
        let mut args = sweep_args(out.to_str().unwrap(), &["--resume"]);
        args.retain(|a| *a != "--quiet");
        let o = run(&args);
        assert!(o.status.success(), "{what}: {}", text(&o));
        assert!(text(&o).contains("cut"), "{what}: {}", text(&o));
        assert_eq!(rows(&out), all, "{what}: resumed rows differ");
    }
}

#[test]
fn unbounded_inputs_and_outputs_over_inputs_are_refused() {
    let d = scratch("bounds");
    // A special file as --scenario: refused at the cap, not read without end.
    let o = run(&["rms", "--scenario", "/dev/zero"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("larger than"), "{}", text(&o));
    // A table above the (lowered) table cap.
    let o = bin()
        .args([
            "roc",
            "--runs",
            "/dev/zero",
            "--out",
            d.join("z").to_str().unwrap(),
        ])
        .env("RAILFAULT_MAX_TABLE_MIB", "1")
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("larger than"), "{}", text(&o));
    // A seed beyond the documented range is refused by the flag itself.
    let o = run(&["rms", "--seed", "18446744073709551615"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("--seed"), "{}", text(&o));
    // simulate --svg naming the CSV: refused, nothing written.
    let f = d.join("run.csv");
    let fs = f.to_str().unwrap();
    let o = run(&[
        "simulate",
        "--set",
        "track.length_m=300",
        "--out",
        fs,
        "--svg",
        fs,
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(!f.exists());
    // A sweep into the folder holding the user's own scenario file: refused, the file kept.
    let own = d.join("own");
    std::fs::create_dir_all(&own).unwrap();
    let user = "[sweep]\nrealizations = 2\n";
    std::fs::write(own.join("scenario.toml"), user).unwrap();
    let scen = own.join("scenario.toml");
    let o = run(&[
        "sweep",
        "--scenario",
        scen.to_str().unwrap(),
        "--out",
        own.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert_eq!(std::fs::read_to_string(&scen).unwrap(), user);
}

#[test]
fn parse_errors_name_the_key_and_where_its_value_came_from() {
    let d = scratch("messages");
    let f = d.join("s.toml");
    std::fs::write(
        &f,
        "[run]\nseed = 3\n\n[sweep]\nrealizations = 4\nspeed_kmh = {dist = \"gauss\"}\n",
    )
    .unwrap();
    let fs = f.to_str().unwrap();
    let good = d.join("good.toml");
    std::fs::write(&good, "[run]\nspeed_kmh = 100\n").unwrap();
    let gs = good.to_str().unwrap();
    let o_dir = d.join("o");
    let od = o_dir.to_str().unwrap();
    let cases: [(Vec<&str>, &[&str]); 5] = [
        // A distribution of the wrong shape: the key and the file's line, not serde's words.
        (
            vec!["sweep", "--out", od, "--scenario", fs],
            &["line 6", "sweep.speed_kmh.dist", "uniform"],
        ),
        // A value given with --set is blamed on the --set, not on the scenario file.
        (
            vec!["rms", "--scenario", gs, "--set", "run.speed_kmh=-9"],
            &["--set run.speed_kmh=-9", "0 < value <= 600"],
        ),
        (
            vec![
                "sweep",
                "--out",
                od,
                "--set",
                "sweep.speed_kmh={dist=\"uniform\", min=1}",
            ],
            &["--set sweep.speed_kmh=", "sweep.speed_kmh.max"],
        ),
        // A key with its unit left off suggests the key with the unit, not a nearer spelling
        // of another meaning (run.seed).
        (vec!["rms", "--set", "run.speed=100"], &["run.speed_kmh"]),
        (
            vec!["rms", "--set", "track.length=100"],
            &["track.length_m"],
        ),
    ];
    for (args, want) in cases {
        let o = run(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        let t = text(&o);
        for w in want {
            assert!(t.contains(w), "{args:?}: {w:?} not in {t}");
        }
        assert!(!t.contains("untagged"), "{args:?}: {t}");
        assert!(!t.contains("run.seed"), "{args:?}: {t}");
    }
}

#[test]
fn simulate_stops_on_sigterm_and_leaves_no_half_written_csv() {
    let d = scratch("simulate_signal");
    let out = d.join("long.csv");
    let child = bin()
        .args([
            "simulate",
            "--set",
            "track.length_m=400000",
            "--out",
            out.to_str().unwrap(),
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until the run is under way (its temporary file grows), then signal it.
    let mut started = false;
    for _ in 0..2000 {
        std::thread::sleep(std::time::Duration::from_millis(5));
        let growing = std::fs::read_dir(&d)
            .unwrap()
            .filter_map(|e| e.ok())
            .any(|e| e.metadata().is_ok_and(|m| m.len() > 100_000));
        if growing {
            started = true;
            break;
        }
    }
    assert!(started, "simulate never started writing");
    let st = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(143), "{}", text(&o));
    assert!(!out.exists(), "a half-written CSV was left as the output");
    let left: Vec<_> = std::fs::read_dir(&d).unwrap().collect();
    assert!(left.is_empty(), "temporary files left: {left:?}");
}

#[test]
fn a_writer_killed_mid_swap_is_recovered_by_the_next_one() {
    // What `kill -9` leaves at the worst moments of an output swap, laid out by hand with the
    // pid of a process that has exited: a staging folder (killed while writing) and a retired
    // folder with the output missing (killed between its two renames).
    let d = scratch("midswap");
    let (_, out, roc) = analysed_sweep(&d);
    let roc = strs(&roc);
    let dead = dead_pid();
    let staging = d.join(format!(".analysis.roc-tmp-{dead}"));
    std::fs::create_dir_all(&staging).unwrap();
    std::fs::write(staging.join("auc.csv"), "half").unwrap();
    let retired = d.join(format!(".analysis.roc-old-{dead}"));
    std::fs::rename(&out, &retired).unwrap();
    let before = snapshot(&retired);
    // The next writer puts the retired output back (then replaces it as usual) and clears the
    // staging folder.
    let o = run(&roc);
    assert!(o.status.success(), "{}", text(&o));
    assert!(leftovers(&d).is_empty(), "{:?}", leftovers(&d));
    assert_eq!(snapshot(&out), before, "the recovered analysis differs");
}

#[test]
fn a_study_killed_between_its_renames_gets_its_sweep_back() {
    // The worst moment of a study's swap: its kept sweep/ already moved into the staging
    // folder, the old output retired, the new one not yet renamed in. The next study puts the
    // output and its sweep back and resumes the sweep instead of running it again.
    let d = scratch("study_midswap");
    let out = d.join("st");
    let mut args = vec!["study", "--backend", "cpu", "--out", out.to_str().unwrap()];
    args.extend_from_slice(super::cli::SMALL);
    let o = run(&args);
    assert!(o.status.success(), "{}", text(&o));
    let want = rows(&out.join("sweep"));
    let dead = dead_pid();
    let staging = d.join(format!(".st.study-tmp-{dead}"));
    std::fs::create_dir_all(&staging).unwrap();
    std::fs::rename(out.join("sweep"), staging.join("sweep")).unwrap();
    std::fs::rename(&out, d.join(format!(".st.study-old-{dead}"))).unwrap();
    let mut resume = args.clone();
    resume.push("--resume");
    let o = run(&resume);
    assert!(o.status.success(), "{}", text(&o));
    // SMALL on the study: 9 configurations (healthy, 4 × 100 %, 4 with a drawn loss) × 6
    // realizations, all found complete.
    let t = text(&o);
    assert!(t.contains("54 runs (54 resumed)"), "{t}");
    assert_eq!(rows(&out.join("sweep")), want);
    assert!(leftovers(&d).is_empty(), "{:?}", leftovers(&d));
}
