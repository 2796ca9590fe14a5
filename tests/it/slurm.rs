//! The Slurm recipe of docs/cluster.md on a real one-node cluster (tests/slurm/cluster.sh): its
//! `sweep.sh` and `merge.sh`, taken from the doc's text, submitted as a user would (sizes on the
//! sbatch command line), one array task requeued in the middle of its shard as a pre-empting
//! scheduler does (SIGTERM, SIGKILL after KillWait, a later restart), and the merge job run on
//! `--dependency=afterok`. The truth is a one-shot sweep of the same scenario: `merged/runs.csv`
//! must equal its runs.csv byte for byte, and `analysis/` what `roc` writes from it.
//!
//! Needs root and Debian's slurmctld, slurmd, slurm-client and munge; where the cluster cannot
//! start, the test says why and passes, unless RAILFAULT_REQUIRE_SLURM=1 (as `.ci/run` sets),
//! which makes it a failure. About 25 s on two cores, most of it the shards and Slurm's delay
//! before a requeued task may start again (10 s here).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use crate::cli::{bin, scratch, text};

/// The study the array runs: 5 configurations × 8 realizations, 16 km each so that a shard of 10
/// runs takes seconds (the requeue must land in the middle of one), one run per batch so rows
/// reach the disk run by run.
const STUDY_TOML: &str = r#"
[track]
length_m = 16000.0

[sweep]
realizations = 8
reductions = [1.0]
window_s = 8.0
batch = 1
speed_kmh = { dist = "uniform", min = 120.0, max = 150.0 }
sigma_mm = { dist = "lognormal", median = 1.55, cv = 0.12 }
"#;

/// Array tasks, hence shards.
const TASKS: u32 = 4;
/// The task that is requeued mid-run.
const PREEMPTED: u32 = 2;

/// The bounds of the waits. None is expected to be reached; each only keeps a broken cluster or
/// recipe from hanging the suite.
const FIRST_ROW: Duration = Duration::from_secs(180);
const REQUEUED: Duration = Duration::from_secs(60);
const ARRAY_DONE: Duration = Duration::from_secs(420);
const MERGE_DONE: Duration = Duration::from_secs(180);

/// Slurm's final job states.
const FINAL: &[&str] = &[
    "COMPLETED",
    "FAILED",
    "CANCELLED",
    "TIMEOUT",
    "NODE_FAIL",
    "PREEMPTED",
    "BOOT_FAIL",
    "DEADLINE",
    "OUT_OF_MEMORY",
];

/// The fenced `sh` block of docs/cluster.md whose first comment names `file` ("# sweep.sh: ...").
fn recipe(file: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/cluster.md");
    let doc = std::fs::read_to_string(&path).unwrap();
    let mut blocks = Vec::new();
    let mut block: Option<Vec<&str>> = None;
    for line in doc.lines() {
        match (&mut block, line.trim_end()) {
            (None, "```sh") => block = Some(Vec::new()),
            (Some(b), "```") => {
                blocks.push(b.join("\n") + "\n");
                block = None;
            }
            (Some(b), _) => b.push(line),
            (None, _) => {}
        }
    }
    let tag = format!("# {file}:");
    let mut found = blocks
        .into_iter()
        .filter(|b| b.lines().nth(1).is_some_and(|l| l.starts_with(&tag)));
    let script = found
        .next()
        .unwrap_or_else(|| panic!("{}: no ```sh block starting `{tag}`", path.display()));
    assert!(
        found.next().is_none(),
        "{}: two blocks start `{tag}`",
        path.display()
    );
    script
}

/// A running cluster, stopped (by tests/slurm/cluster.sh, by pid) when dropped, also when the
/// test panics. Should the test process die without unwinding, the script's watchdog stops it.
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
    /// Where `railfault` is, put first on the jobs' PATH.
    bin_dir: PathBuf,
}

fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/slurm/cluster.sh")
}

impl Cluster {
    /// Starts a cluster in a fresh folder under the target dir (where slurmd must be able to run
    /// the batch scripts it writes), or under the system's temporary folder where that path is
    /// too long for the munge socket's address; or says why it cannot.
    fn start() -> Result<Self, String> {
        let near = Path::new(env!("CARGO_TARGET_TMPDIR")).join("slurm-cluster");
        let dir = if near.as_os_str().len() + "/munge/munge.socket".len() < 100 {
            near
        } else {
            std::env::temp_dir().join(format!("railfault-slurm-{}", std::process::id()))
        };
        // A cluster left there by a run killed before its cleanup: stopped, then removed.
        let _ = Command::new("bash")
            .arg(script())
            .arg("stop")
            .arg(&dir)
            .stdin(Stdio::null())
            .output();
        let _ = std::fs::remove_dir_all(&dir);
        let o = Command::new("bash")
            .arg(script())
            .arg("start")
            .arg(&dir)
            .arg(std::process::id().to_string())
            .stdin(Stdio::null())
            .output()
            .map_err(|e| format!("bash {}: {e}", script().display()))?;
        if !o.status.success() {
            let _ = std::fs::remove_dir_all(&dir);
            return Err(format!(
                "tests/slurm/cluster.sh start failed ({}):\n{}",
                o.status,
                text(&o)
            ));
        }
        let conf = PathBuf::from(String::from_utf8_lossy(&o.stdout).trim());
        let exe = PathBuf::from(env!("CARGO_BIN_EXE_railfault"));
        Ok(Self {
            dir,
            conf,
            bin_dir: exe.parent().unwrap().to_path_buf(),
        })
    }

    /// A Slurm client command (bounded by `timeout`) aimed at this cluster, with `railfault` first
    /// on PATH and none of the caller's own Slurm variables (a suite run inside a job).
    fn cmd(&self, program: &str) -> Command {
        let mut c = Command::new("timeout");
        c.args(["60", program]);
        for (k, _) in std::env::vars_os() {
            let k = k.to_string_lossy();
            if ["SLURM_", "SBATCH_", "SRUN_", "SQUEUE_", "SCONTROL_"]
                .iter()
                .any(|p| k.starts_with(p))
            {
                c.env_remove(&*k);
            }
        }
        let path = std::env::var_os("PATH").unwrap_or_default();
        let mut dirs = vec![self.bin_dir.clone()];
        dirs.extend(std::env::split_paths(&path));
        c.env("PATH", std::env::join_paths(dirs).unwrap())
            .env("SLURM_CONF", &self.conf)
            .stdin(Stdio::null());
        c
    }

    fn ok(&self, program: &str, args: &[&str]) -> Output {
        let o = self.cmd(program).args(args).output().unwrap();
        assert!(o.status.success(), "{program} {args:?}: {}", text(&o));
        o
    }

    /// `sbatch --parsable ARGS`: the job id.
    fn sbatch(&self, args: &[&str]) -> String {
        let mut a = vec!["--parsable"];
        a.extend_from_slice(args);
        let o = self.ok("sbatch", &a);
        let out = String::from_utf8_lossy(&o.stdout);
        out.trim().split(';').next().unwrap().to_string()
    }

    /// The records of job `id` (an array: one per task), each as its fields.
    fn jobs(&self, id: &str) -> Vec<BTreeMap<String, String>> {
        let o = self.ok("scontrol", &["-o", "show", "job", id]);
        String::from_utf8_lossy(&o.stdout)
            .lines()
            .filter(|l| !l.trim().is_empty())
            .map(|l| {
                l.split_whitespace()
                    .filter_map(|f| f.split_once('='))
                    .map(|(k, v)| (k.to_string(), v.to_string()))
                    .collect()
            })
            .collect()
    }

    fn state(&self, id: &str) -> String {
        let jobs = self.jobs(id);
        assert_eq!(jobs.len(), 1, "job {id}: {jobs:?}");
        jobs[0]["JobState"].clone()
    }

    /// What went on: the jobs, their logs and the daemons' logs, for a failure message.
    fn report(&self, work: &Path) -> String {
        let mut s = String::new();
        if let Ok(o) = self.cmd("scontrol").args(["show", "job"]).output() {
            s += &format!("---- scontrol show job\n{}", text(&o));
        }
        let mut logs: Vec<PathBuf> = Vec::new();
        for d in [work.join("logs"), self.dir.join("log")] {
            if let Ok(rd) = std::fs::read_dir(d) {
                logs.extend(rd.flatten().map(|e| e.path()));
            }
        }
        logs.sort();
        for p in logs {
            let body = std::fs::read_to_string(&p).unwrap_or_default();
            let tail: Vec<&str> = body.lines().rev().take(25).collect();
            s += &format!("---- {} (end)\n", p.display());
            for l in tail.iter().rev() {
                s += l;
                s += "\n";
            }
        }
        s
    }

    /// Polls `done` every `every` until it gives a value, failing with the report after `limit`.
    fn wait<T>(
        &self,
        work: &Path,
        what: &str,
        limit: Duration,
        every: Duration,
        mut done: impl FnMut() -> Option<T>,
    ) -> T {
        let t0 = Instant::now();
        loop {
            if let Some(v) = done() {
                return v;
            }
            if t0.elapsed() > limit {
                panic!(
                    "no {what} after {} s\n{}",
                    limit.as_secs(),
                    self.report(work)
                );
            }
            std::thread::sleep(every);
        }
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let o = Command::new("bash")
            .arg(script())
            .arg("stop")
            .arg(&self.dir)
            .stdin(Stdio::null())
            .output();
        match o {
            Ok(o) if o.status.success() => {}
            Ok(o) => eprintln!("cluster.sh stop: {}", text(&o)),
            Err(e) => eprintln!("cluster.sh stop: {e}"),
        }
        if std::thread::panicking() {
            eprintln!("Slurm logs kept in {}", self.dir.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// Complete data rows (newline-terminated lines after the header) in `csv`; 0 while absent.
fn complete_rows(csv: &Path) -> usize {
    std::fs::read(csv)
        .map(|b| b.iter().filter(|&&c| c == b'\n').count().saturating_sub(1))
        .unwrap_or(0)
}

/// Every file in `dir`, by name.
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| {
            let p = e.unwrap().path();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&p).unwrap())
        })
        .collect()
}

fn railfault_in(work: &Path, args: &[&str]) {
    let o = bin()
        .current_dir(work)
        .args(args)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(o.status.success(), "railfault {args:?}: {}", text(&o));
}

/// Guards docs/cluster.md's Slurm recipe end to end: a 4-task array with a task pre-empted in
/// the middle of its shard, then the dependent merge and roc, equal to the one-shot sweep.
#[test]
fn slurm_array_with_a_requeued_task_merges_to_the_one_shot_sweep() {
    let t0 = Instant::now();
    let sweep_sh = recipe("sweep.sh");
    let merge_sh = recipe("merge.sh");
    let cluster = match Cluster::start() {
        Ok(c) => c,
        Err(why) => {
            let _ = crate::common::skip::<()>("RAILFAULT_REQUIRE_SLURM", "a Slurm cluster", &why);
            return;
        }
    };
    let work = scratch("slurm");
    std::fs::create_dir(work.join("logs")).unwrap();
    std::fs::write(work.join("study.toml"), STUDY_TOML).unwrap();
    std::fs::write(work.join("sweep.sh"), &sweep_sh).unwrap();
    std::fs::write(work.join("merge.sh"), &merge_sh).unwrap();

    // The truth: one process, the whole sweep (in batches of 8, which changes no row), and roc.
    railfault_in(
        &work,
        &[
            "sweep",
            "--scenario",
            "study.toml",
            "--out",
            "one-shot",
            "--set",
            "sweep.batch=8",
            "--backend",
            "auto",
            "--quiet",
        ],
    );
    railfault_in(
        &work,
        &[
            "roc",
            "--runs",
            "one-shot/runs.csv",
            "--out",
            "one-shot-analysis",
        ],
    );

    // The recipe, sized on the command line for this node: one core per task.
    let w = work.to_str().unwrap();
    let array = format!("--array=1-{TASKS}");
    let chdir = format!("--chdir={w}");
    let array_id = cluster.sbatch(&[
        &array,
        "--cpus-per-task=1",
        &chdir,
        "--export=ALL",
        "--open-mode=append",
        &format!("--output={w}/logs/%x-%A_%a.out"),
        "sweep.sh",
    ]);
    let merge_id = cluster.sbatch(&[
        &format!("--dependency=afterok:{array_id}"),
        &chdir,
        "--export=ALL",
        &format!("--output={w}/logs/%x-%j.out"),
        "merge.sh",
    ]);

    // Pre-empt one task once its first rows are on disk: requeued, it gets SIGTERM (SIGKILL
    // after KillWait) and waits, pending, until Slurm lets it start again.
    let task = format!("{array_id}_{PREEMPTED}");
    let csv = work.join(format!("shards/{PREEMPTED}/runs.csv"));
    let mut checked = Instant::now();
    cluster.wait(
        &work,
        "first row of the task to pre-empt",
        FIRST_ROW,
        Duration::from_millis(20),
        || {
            if complete_rows(&csv) > 0 {
                return Some(());
            }
            // Once a second, make sure the task has not ended without writing a row.
            if checked.elapsed() > Duration::from_secs(1) {
                checked = Instant::now();
                let jobs = cluster.jobs(&task);
                if jobs.len() == 1 && FINAL.contains(&jobs[0]["JobState"].as_str()) {
                    panic!("task {task} ended without a row\n{}", cluster.report(&work));
                }
            }
            None
        },
    );
    cluster.ok("scontrol", &["requeue", &task]);
    cluster.wait(
        &work,
        "pending requeued task",
        REQUEUED,
        Duration::from_millis(100),
        || (cluster.state(&task) == "PENDING").then_some(()),
    );
    // Its processes are gone now (the job left the node): what it left is what it finished.
    let rows_when_preempted = complete_rows(&csv);

    // Every task, the requeued one after its restart, then the merge and roc.
    let tasks = cluster.wait(
        &work,
        "end of the array",
        ARRAY_DONE,
        Duration::from_millis(500),
        || {
            let jobs = cluster.jobs(&array_id);
            let done = jobs.len() == TASKS as usize
                && jobs.iter().all(|j| FINAL.contains(&j["JobState"].as_str()));
            done.then_some(jobs)
        },
    );
    for j in &tasks {
        assert!(
            j["JobState"] == "COMPLETED" && j["ExitCode"] == "0:0",
            "task {} ended {} (exit {})\n{}",
            j["ArrayTaskId"],
            j["JobState"],
            j["ExitCode"],
            cluster.report(&work)
        );
    }
    let requeued = tasks
        .iter()
        .find(|j| j["ArrayTaskId"] == PREEMPTED.to_string())
        .unwrap();
    assert_eq!(requeued["Restarts"], "1", "{requeued:?}");
    let shard_rows = complete_rows(&csv);
    assert!(
        rows_when_preempted > 0 && rows_when_preempted < shard_rows,
        "the requeue did not land in the middle of shard {PREEMPTED}: {rows_when_preempted} of \
         its {shard_rows} rows were written when it was pre-empted"
    );
    let merge_state = cluster.wait(
        &work,
        "end of the merge job",
        MERGE_DONE,
        Duration::from_millis(250),
        || {
            let s = cluster.state(&merge_id);
            FINAL.contains(&s.as_str()).then_some(s)
        },
    );
    assert_eq!(merge_state, "COMPLETED", "{}", cluster.report(&work));

    let one_shot = std::fs::read(work.join("one-shot/runs.csv")).unwrap();
    let merged = std::fs::read(work.join("merged/runs.csv")).unwrap();
    assert!(
        merged == one_shot,
        "merged/runs.csv ({} bytes) differs from the one-shot sweep's ({} bytes)",
        merged.len(),
        one_shot.len()
    );
    let want = files(&work.join("one-shot-analysis"));
    let got = files(&work.join("analysis"));
    assert_eq!(
        got.keys().collect::<Vec<_>>(),
        want.keys().collect::<Vec<_>>(),
        "roc wrote other files"
    );
    for (name, body) in &want {
        assert!(
            &got[name] == body,
            "analysis/{name} differs from roc on the one-shot rows"
        );
    }
    eprintln!(
        "slurm: {TASKS} tasks, task {PREEMPTED} pre-empted after {rows_when_preempted} of \
         {shard_rows} rows; {} rows merged; {:.1} s",
        complete_rows(&work.join("merged/runs.csv")),
        t0.elapsed().as_secs_f64()
    );
}
