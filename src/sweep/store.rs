//! The sweep's folder: `runs.csv` (whole rows appended per batch), `scenario.toml` (the resolved
//! scenario) and `manifest.json` (version, seed, scenario hash, shard, rows expected).
//!
//! Every file but runs.csv is written to a temporary file and renamed. runs.csv only ever grows
//! by whole batches; a failed write is rolled back to the last whole batch, and on `--resume` a
//! torn tail (from SIGKILL or a full disk) is cut back to the last complete run.

use std::fs::{self, File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{JobFactory, PlannedRun, Shard, SweepError, SweepSummary};
use crate::engine::RunOutput;
use crate::scenario::Scenario;

/// The leading columns of runs.csv, before one column per measurement point.
pub const LEAD_COLUMNS: [&str; 9] = [
    "config",
    "realization",
    "window",
    "c11",
    "c12",
    "c21",
    "c22",
    "sigma_mm",
    "speed_kmh",
];

/// `manifest.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub railfault_version: String,
    pub scenario_hash: String,
    pub seed: u64,
    pub model: String,
    pub points: Vec<String>,
    pub configs: u64,
    pub realizations: u64,
    /// "K/N".
    pub shard: String,
    pub runs_expected: u64,
    pub rows_expected: u64,
}

/// FNV-1a 64 of the resolved scenario (batch size excluded: it does not change any row).
pub fn scenario_hash(sc: &Scenario) -> String {
    let mut s = sc.clone();
    s.sweep.batch = crate::scenario::SweepSection::default().batch;
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in s.to_toml().bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

impl Manifest {
    /// The manifest of `sc`'s sweep (or one shard of it).
    pub fn new(sc: &Scenario, shard: Shard, windows: &[u64]) -> Self {
        let configs = super::configurations(sc).len() as u64;
        Self {
            railfault_version: env!("CARGO_PKG_VERSION").to_string(),
            scenario_hash: scenario_hash(sc),
            seed: sc.sweep.seed,
            model: sc.sweep.model.label().to_string(),
            points: sc
                .sweep
                .model
                .point_names()
                .iter()
                .map(|s| s.to_string())
                .collect(),
            configs,
            realizations: sc.sweep.realizations as u64,
            shard: format!("{}/{}", shard.k, shard.n),
            runs_expected: windows.len() as u64,
            rows_expected: windows.iter().sum(),
        }
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> SweepError + '_ {
    move |source| SweepError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Writes `bytes` to `path` through a temporary file and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), SweepError> {
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    let mut f = File::create(&tmp).map_err(io(&tmp))?;
    f.write_all(bytes).map_err(io(&tmp))?;
    f.sync_all().map_err(io(&tmp))?;
    drop(f);
    fs::rename(&tmp, path).map_err(io(path))
}

fn read_manifest(path: &Path) -> Result<Manifest, SweepError> {
    let text = fs::read_to_string(path).map_err(io(path))?;
    serde_json::from_str(&text).map_err(|e| SweepError::Parse {
        path: path.to_path_buf(),
        line: e.line() as u64,
        message: format!("not a railfault manifest: {e}"),
    })
}

/// The header line of runs.csv for `points`.
pub fn header(points: &[&str]) -> String {
    let mut cols: Vec<&str> = LEAD_COLUMNS.to_vec();
    cols.extend_from_slice(points);
    cols.join(",") + "\n"
}

/// runs.csv opened for appending.
pub struct RunsFile {
    path: PathBuf,
    file: File,
    completed: u64,
    rows: u64,
}

impl RunsFile {
    /// Prepares `dir` for the sweep described by `manifest`; with `resume`, keeps the complete
    /// runs already there (checked against the plan) and cuts any torn tail.
    pub fn open(
        dir: &Path,
        sc: &Scenario,
        manifest: &Manifest,
        points: &[&str],
        windows: &[u64],
        resume: bool,
    ) -> Result<Self, SweepError> {
        fs::create_dir_all(dir).map_err(io(dir))?;
        let mpath = dir.join("manifest.json");
        let path = dir.join("runs.csv");
        let head = header(points);
        if mpath.exists() {
            let old = read_manifest(&mpath)?;
            if old.scenario_hash != manifest.scenario_hash || old.shard != manifest.shard {
                return Err(SweepError::Conflict(format!(
                    "{} holds the results of another scenario or shard (scenario hash {}, shard \
                     {}; this sweep: {}, shard {}); choose another --out folder",
                    dir.display(),
                    old.scenario_hash,
                    old.shard,
                    manifest.scenario_hash,
                    manifest.shard
                )));
            }
            if !resume && path.exists() {
                return Err(SweepError::Conflict(format!(
                    "{} already holds this sweep's results; use --resume to complete it, or \
                     another --out folder",
                    dir.display()
                )));
            }
        } else if path.exists() {
            return Err(SweepError::Conflict(format!(
                "{} has a runs.csv without manifest.json (not written by this sweep); choose \
                 another --out folder",
                dir.display()
            )));
        }
        write_atomic(
            &mpath,
            serde_json::to_string_pretty(manifest).unwrap().as_bytes(),
        )?;
        write_atomic(&dir.join("scenario.toml"), sc.to_toml().as_bytes())?;
        let (completed, rows, keep) = if path.exists() {
            scan_existing(&path, &head, windows)?
        } else {
            write_atomic(&path, head.as_bytes())?;
            (0, 0, head.len() as u64)
        };
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .open(&path)
            .map_err(io(&path))?;
        file.set_len(keep).map_err(io(&path))?;
        file.seek(SeekFrom::End(0)).map_err(io(&path))?;
        Ok(Self {
            path,
            file,
            completed,
            rows,
        })
    }

    /// Runs already complete in the file.
    pub fn completed_runs(&self) -> u64 {
        self.completed
    }
    /// Rows in the file.
    pub fn rows_written(&self) -> u64 {
        self.rows
    }
    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Appends the rows of one batch as one write; on failure the file is cut back to its
    /// length before the batch, so only whole rows remain.
    pub fn append(
        &mut self,
        factory: &JobFactory,
        runs: &[PlannedRun],
        outputs: &[RunOutput],
    ) -> Result<(), SweepError> {
        let mut buf = String::new();
        let mut rows = 0;
        for (p, out) in runs.iter().zip(outputs) {
            let d = factory.configs()[p.config].damping.as_array();
            for (w, ms) in out.mean_square.iter().enumerate() {
                use std::fmt::Write as _;
                let _ = write!(
                    buf,
                    "{},{},{},{},{},{},{},{},{}",
                    p.config,
                    p.realization,
                    w,
                    d[0],
                    d[1],
                    d[2],
                    d[3],
                    p.draw.sigma_mm,
                    p.draw.speed_kmh
                );
                for v in ms {
                    let _ = write!(buf, ",{}", v.sqrt());
                }
                buf.push('\n');
                rows += 1;
            }
        }
        let before = self.file.stream_position().map_err(io(&self.path))?;
        let res = self
            .file
            .write_all(buf.as_bytes())
            .and_then(|_| self.file.flush());
        if let Err(e) = res {
            let _ = self.file.set_len(before);
            let _ = self.file.seek(SeekFrom::Start(before));
            return Err(SweepError::Io {
                path: self.path.clone(),
                source: e,
            });
        }
        self.completed += runs.len() as u64;
        self.rows += rows;
        Ok(())
    }
}

/// Reads an existing runs.csv: returns (complete runs, rows, byte length to keep).
fn scan_existing(path: &Path, head: &str, windows: &[u64]) -> Result<(u64, u64, u64), SweepError> {
    let mut bytes = Vec::new();
    File::open(path)
        .and_then(|mut f| f.read_to_end(&mut bytes))
        .map_err(io(path))?;
    if !bytes.starts_with(head.as_bytes()) {
        return Err(SweepError::Parse {
            path: path.to_path_buf(),
            line: 1,
            message: format!(
                "the header does not match this sweep (expected {})",
                head.trim()
            ),
        });
    }
    let mut pos = head.len();
    let mut line_no = 1u64;
    let (mut runs, mut rows, mut keep) = (0u64, 0u64, head.len() as u64);
    let mut in_run = 0u64;
    while let Some(nl) = bytes[pos..].iter().position(|&b| b == b'\n') {
        let line = String::from_utf8_lossy(&bytes[pos..pos + nl]).to_string();
        line_no += 1;
        pos += nl + 1;
        let window: u64 = line
            .split(',')
            .nth(2)
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| SweepError::Parse {
                path: path.to_path_buf(),
                line: line_no,
                message: "malformed row (no window column)".into(),
            })?;
        let Some(&expect) = windows.get(runs as usize) else {
            return Err(SweepError::Parse {
                path: path.to_path_buf(),
                line: line_no,
                message: "more rows than the sweep plans".into(),
            });
        };
        if window != in_run {
            return Err(SweepError::Parse {
                path: path.to_path_buf(),
                line: line_no,
                message: format!("expected window {in_run}, found {window}"),
            });
        }
        in_run += 1;
        if in_run == expect {
            runs += 1;
            rows += expect;
            keep = pos as u64;
            in_run = 0;
        }
    }
    Ok((runs, rows, keep))
}

/// One row of a shard file, kept as its exact text.
struct Row {
    key: (u64, u64, u64),
    text: String,
}

pub(super) fn merge(inputs: &[PathBuf], out_dir: &Path) -> Result<SweepSummary, SweepError> {
    if inputs.is_empty() {
        return Err(SweepError::Conflict("merge: no input files".into()));
    }
    let mut first: Option<(Manifest, PathBuf)> = None;
    let mut shards_seen = Vec::new();
    let mut rows: Vec<(Row, usize)> = Vec::new();
    for (fi, input) in inputs.iter().enumerate() {
        let csv_path = if input.is_dir() {
            input.join("runs.csv")
        } else {
            input.clone()
        };
        let dir = csv_path.parent().unwrap_or(Path::new(".")).to_path_buf();
        let mpath = dir.join("manifest.json");
        if !mpath.exists() {
            return Err(SweepError::Conflict(format!(
                "{}: no manifest.json beside it; merge takes the runs.csv of railfault sweeps",
                csv_path.display()
            )));
        }
        let m = read_manifest(&mpath)?;
        match &first {
            None => first = Some((m.clone(), dir.clone())),
            Some((m0, _)) if m0.scenario_hash != m.scenario_hash => {
                return Err(SweepError::Conflict(format!(
                    "{} is from another scenario (hash {}) than {} (hash {})",
                    csv_path.display(),
                    m.scenario_hash,
                    inputs[0].display(),
                    m0.scenario_hash
                )))
            }
            _ => {}
        }
        if shards_seen.contains(&m.shard) {
            return Err(SweepError::Conflict(format!(
                "{}: shard {} is given twice",
                csv_path.display(),
                m.shard
            )));
        }
        shards_seen.push(m.shard.clone());
        let text = fs::read_to_string(&csv_path).map_err(io(&csv_path))?;
        let points: Vec<&str> = m.points.iter().map(String::as_str).collect();
        let head = header(&points);
        if !text.starts_with(&head) {
            return Err(SweepError::Parse {
                path: csv_path.clone(),
                line: 1,
                message: format!("header does not match the manifest ({})", head.trim()),
            });
        }
        if !text.ends_with('\n') {
            return Err(SweepError::Parse {
                path: csv_path.clone(),
                line: text.lines().count() as u64,
                message: "the last row is truncated; finish the shard with --resume first".into(),
            });
        }
        let ncols = super::store::LEAD_COLUMNS.len() + points.len();
        let mut count = 0u64;
        for (i, line) in text.lines().enumerate().skip(1) {
            let fields: Vec<&str> = line.split(',').collect();
            let bad = |msg: String| SweepError::Parse {
                path: csv_path.clone(),
                line: i as u64 + 1,
                message: msg,
            };
            if fields.len() != ncols {
                return Err(bad(format!("{} fields, expected {ncols}", fields.len())));
            }
            let num = |j: usize| -> Result<u64, SweepError> {
                fields[j].parse().map_err(|_| {
                    bad(format!(
                        "column {}: {:?} is not an integer",
                        LEAD_COLUMNS[j], fields[j]
                    ))
                })
            };
            for (j, f) in fields.iter().enumerate().skip(3) {
                let ok = f.parse::<f64>().map(f64::is_finite).unwrap_or(false);
                if !ok {
                    let name = if j < LEAD_COLUMNS.len() {
                        LEAD_COLUMNS[j]
                    } else {
                        points[j - LEAD_COLUMNS.len()]
                    };
                    return Err(bad(format!("column {name}: {f:?} is not a finite number")));
                }
            }
            rows.push((
                Row {
                    key: (num(0)?, num(1)?, num(2)?),
                    text: line.to_string(),
                },
                fi,
            ));
            count += 1;
        }
        if count != m.rows_expected {
            return Err(SweepError::Conflict(format!(
                "{}: shard {} has {count} rows of {} expected; finish it with --resume first",
                csv_path.display(),
                m.shard,
                m.rows_expected
            )));
        }
    }
    let (m0, dir0) = first.expect("at least one input");
    let n: u64 = m0
        .shard
        .split('/')
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    if shards_seen.len() as u64 != n {
        return Err(SweepError::Conflict(format!(
            "merge: {} of {n} shards given ({}); all shards are needed",
            shards_seen.len(),
            shards_seen.join(", ")
        )));
    }
    let r = m0.realizations;
    rows.sort_by_key(|(row, _)| (row.key.0 * r + row.key.1, row.key.2));
    for pair in rows.windows(2) {
        if pair[0].0.key == pair[1].0.key {
            let (c, re, w) = pair[0].0.key;
            return Err(SweepError::Conflict(format!(
                "overlapping rows: config {c} realization {re} window {w} is in both {} and {}",
                inputs[pair[0].1].display(),
                inputs[pair[1].1].display()
            )));
        }
    }
    fs::create_dir_all(out_dir).map_err(io(out_dir))?;
    let points: Vec<&str> = m0.points.iter().map(String::as_str).collect();
    let mut out = header(&points);
    for (row, _) in &rows {
        out.push_str(&row.text);
        out.push('\n');
    }
    let runs_csv = out_dir.join("runs.csv");
    let scenario_text = fs::read(dir0.join("scenario.toml")).map_err(io(&dir0))?;
    let mut m = m0.clone();
    m.shard = "1/1".into();
    m.rows_expected = rows.len() as u64;
    m.runs_expected = m0.configs * m0.realizations;
    write_atomic(&out_dir.join("scenario.toml"), &scenario_text)?;
    write_atomic(&runs_csv, out.as_bytes())?;
    write_atomic(
        &out_dir.join("manifest.json"),
        serde_json::to_string_pretty(&m).unwrap().as_bytes(),
    )?;
    Ok(SweepSummary {
        runs: m.runs_expected,
        rows: rows.len() as u64,
        resumed_from: 0,
        runs_csv,
        backend: "merge of shards".into(),
    })
}
