//! The sweep's folder: `runs.csv` (whole rows appended per batch), `covariance.csv` (the window
//! covariance of the same rows, where the engine accumulates it), `scenario.toml` (the resolved
//! scenario) and `manifest.json` (version, seed, scenario hash, shard, points, features, rows
//! expected, and whether the sweep is complete).
//!
//! Every other file is written to a temporary file and renamed. runs.csv and covariance.csv only
//! ever grow by whole batches, together; a failed write is rolled back to the last whole batch
//! in both, and on `--resume` every kept row of both is validated (field count, UTF-8, finite
//! numbers, plan order) and both are cut back to the last valid complete run they share, which
//! the summary reports.

use std::fs::{self, File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use super::features::FeaturePlan;
use super::{ShardRuns, SweepError, SweepOptions, Windows};
use crate::engine::RunOutput;
use crate::files::{is_within, write_atomic, DirLock, LOCK_FILE};
use crate::jobs::{configurations, PlannedRun, SweepJobs};
use crate::remedy::{Refusal, Remedy};
use crate::runs_csv::{self, CovarianceRow, RunRow, COVARIANCE_FILE};
use crate::scenario::features::Feature;
use crate::scenario::Scenario;

pub use super::manifest::{manifest_beside, scenario_hash, Manifest, MAX_MANIFEST_BYTES};
pub(crate) use super::manifest::{merged_backends, read_manifest};
pub use super::tables::{sections_csv, vehicles_csv, SECTIONS_FILE, VEHICLES_FILE};

pub(crate) fn io(path: &Path) -> impl FnOnce(std::io::Error) -> SweepError + '_ {
    move |source| SweepError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Whether `dir` holds a sweep (complete or not) of exactly this scenario, unsharded.
pub fn is_sweep_of(dir: &Path, sc: &Scenario) -> Result<bool, SweepError> {
    let mpath = dir.join("manifest.json");
    if !mpath.exists() {
        return Ok(false);
    }
    let m = read_manifest(&mpath)?;
    Ok(m.scenario_hash == scenario_hash(sc) && m.shard == "1/1")
}

/// Empties a sweep folder of its rows and manifest so the sweep starts again (the study does
/// this to its own earlier output; never to a folder another process holds).
pub fn retire(dir: &Path) -> Result<(), SweepError> {
    let _lock = DirLock::acquire(dir)?;
    for f in ["manifest.json", "runs.csv", COVARIANCE_FILE] {
        match fs::remove_file(dir.join(f)) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(io(&dir.join(f))(e)),
            _ => {}
        }
    }
    Ok(())
}

/// What an analysis of `runs_csv` would miss: `None` when the sweep beside it is complete
/// (or there is no manifest: measured rows in the runs.csv format), else what is missing.
pub fn missing(runs_csv: &Path) -> Result<Option<String>, SweepError> {
    let dir = runs_csv.parent().unwrap_or(Path::new("."));
    let mpath = dir.join("manifest.json");
    if !mpath.exists() {
        return Ok(None);
    }
    let m = read_manifest(&mpath)?;
    if dir.join(LOCK_FILE).exists() {
        return Ok(Some(format!(
            "{} is still being written (lock {})",
            dir.display(),
            dir.join(LOCK_FILE).display()
        )));
    }
    if m.shard != "1/1" {
        return Ok(Some(format!(
            "it is shard {} of a sharded sweep; merge every shard with `railfault merge` and \
             analyse the merged folder",
            m.shard
        )));
    }
    // Count lines in fixed-size reads: the analysis reads (and caps) the table itself, so this
    // check holds no second copy of it.
    let mut f = File::open(runs_csv).map_err(io(runs_csv))?;
    let mut buf = vec![0u8; 1 << 16];
    let mut lines = 0u64;
    loop {
        let n = f.read(&mut buf).map_err(io(runs_csv))?;
        if n == 0 {
            break;
        }
        lines += buf[..n].iter().filter(|&&b| b == b'\n').count() as u64;
    }
    let rows = lines.saturating_sub(1);
    if rows > m.rows_expected {
        return Ok(Some(format!(
            "{rows} rows where the manifest plans {}; the table holds rows of something else",
            m.rows_expected
        )));
    }
    if rows < m.rows_expected || m.complete == Some(false) {
        return Ok(Some(format!(
            "{rows} of {} rows; the manifest does not mark it complete",
            m.rows_expected
        )));
    }
    Ok(None)
}

/// Whether an analysis (`roc`, `explore`, `detect`, the study) may read `runs_csv`: refused,
/// naming what is missing and how to complete it, when the sweep beside it is incomplete,
/// locked, a shard or holds more rows than planned, unless `allow_partial`; then the warning
/// to print is returned.
pub fn analysable(runs_csv: &Path, allow_partial: bool) -> Result<Option<String>, SweepError> {
    let Some(missing) = missing(runs_csv)? else {
        return Ok(None);
    };
    let dir = runs_csv.parent().unwrap_or(Path::new("."));
    let sharded = read_manifest(&dir.join("manifest.json"))?.shard != "1/1";
    if !allow_partial {
        return Err(Refusal::new(
            format!(
                "{}: the sweep is incomplete ({missing})",
                runs_csv.display()
            ),
            Remedy::FinishOrPartial { sharded },
        )
        .into());
    }
    Ok(Some(format!(
        "{}: analysing an incomplete sweep ({missing})",
        runs_csv.display()
    )))
}

/// covariance.csv opened for appending beside runs.csv.
struct CovFile {
    path: PathBuf,
    file: File,
}

/// One run's text for runs.csv and covariance.csv, and its rows.
#[derive(Default)]
struct RunText {
    runs: String,
    covariance: String,
    rows: u64,
}

/// runs.csv (and covariance.csv) opened for appending, with the folder locked.
pub struct RunsFile {
    dir: PathBuf,
    path: PathBuf,
    file: File,
    cov: Option<CovFile>,
    plan: FeaturePlan,
    manifest: Manifest,
    /// The leading columns the rows are written in ([`layout_of`]).
    layout: runs_csv::Layout,
    completed: u64,
    rows: u64,
    notes: Vec<String>,
    _lock: DirLock,
}

/// The runs.csv layout of a sweep: [`runs_csv::Layout::Directed`] (the direction and all eight
/// primary dampers) for the 25-DOF model or a sweep that runs in reverse, else the fleet
/// layout of earlier sweeps (byte for byte).
pub fn layout_of(sc: &Scenario) -> runs_csv::Layout {
    if sc.sweep.model == crate::model::ModelKind::Dof25
        || sc.sweep.direction != crate::scenario::SweepDirection::Forward
    {
        runs_csv::Layout::Directed
    } else {
        runs_csv::Layout::Fleet
    }
}

/// Opens `path` for writing at its end after cutting it to `keep` bytes.
fn open_at(path: &Path, keep: u64) -> Result<File, SweepError> {
    let mut file = OpenOptions::new()
        .read(true)
        .write(true)
        .open(path)
        .map_err(io(path))?;
    file.set_len(keep).map_err(io(path))?;
    file.seek(SeekFrom::End(0)).map_err(io(path))?;
    Ok(file)
}

impl RunsFile {
    /// Prepares `dir` for the sweep described by `manifest` (runs `mine`, with `windows`
    /// rows each, and `features` after the points); with `resume`, keeps the valid complete runs
    /// already there (in runs.csv and covariance.csv alike) and cuts the rest.
    pub(crate) fn open(
        dir: &Path,
        sc: &Scenario,
        manifest: &Manifest,
        features: Vec<Feature>,
        mine: ShardRuns,
        windows: &Windows,
        opts: &SweepOptions,
    ) -> Result<Self, SweepError> {
        fs::create_dir_all(dir).map_err(io(dir))?;
        let lock = DirLock::acquire(dir)?;
        let mpath = dir.join("manifest.json");
        let path = dir.join("runs.csv");
        let cpath = dir.join(COVARIANCE_FILE);
        let columns = manifest.columns();
        let layout = layout_of(sc);
        let head = runs_csv::header_in(layout, &columns);
        let chead = runs_csv::covariance_header(&manifest.points);
        let ours = mpath.exists();
        for input in opts.inputs {
            if is_within(input, dir) && !ours {
                return Err(Refusal::new(
                    format!(
                        "{} holds the input {}, and the sweep writes its own scenario.toml there",
                        dir.display(),
                        input.display()
                    ),
                    Remedy::Elsewhere,
                )
                .into());
            }
        }
        let old = if ours {
            Some(read_manifest(&mpath)?)
        } else {
            None
        };
        if let Some(old) = &old {
            if old.scenario_hash != manifest.scenario_hash || old.shard != manifest.shard {
                return Err(Refusal::new(
                    format!(
                        "{} holds the results of another scenario or shard (scenario hash {}, \
                         shard {}; this sweep: {}, shard {})",
                        dir.display(),
                        old.scenario_hash,
                        old.shard,
                        manifest.scenario_hash,
                        manifest.shard
                    ),
                    Remedy::Elsewhere,
                )
                .into());
            }
            if let Some(why) = old.order_mismatch().filter(|_| opts.resume) {
                return Err(Refusal::new(
                    format!(
                        "{}: {why}; run the sweep again from the start",
                        dir.display()
                    ),
                    Remedy::Elsewhere,
                )
                .into());
            }
            if !opts.resume && path.exists() {
                return Err(Refusal::new(
                    format!("{} already holds this sweep's results", dir.display()),
                    Remedy::ResumeOrElsewhere,
                )
                .into());
            }
            if path.exists() && old.covariance != manifest.covariance {
                let (had, has) = if old.covariance {
                    ("with", "an engine without it")
                } else {
                    (
                        "without",
                        "an engine with it (every engine of this version has it)",
                    )
                };
                return Err(Refusal::new(
                    format!(
                        "{} was started {had} the window covariance (covariance.csv and the \
                         feature columns); this resume runs on {has}, whose rows would not \
                         match",
                        dir.display(),
                    ),
                    Remedy::Elsewhere,
                )
                .into());
            }
        } else if path.exists() {
            return Err(Refusal::new(
                format!(
                    "{} has a runs.csv without manifest.json (not written by this sweep)",
                    dir.display()
                ),
                Remedy::Elsewhere,
            )
            .into());
        }
        let mut manifest = manifest.clone();
        manifest.complete = Some(false);
        if let Some(old) = old.filter(|_| path.exists()) {
            // A resume: the engines that wrote the rows kept, then this one.
            manifest.backends = merged_backends([&old.backends, &manifest.backends]);
        }
        let mut notes = Vec::new();
        let n_cols = columns.len();
        let n_points = manifest.points.len();
        let signed = manifest.signed_columns();
        let runs_key = |fields: &[&str]| -> Result<Key, runs_csv::FieldError> {
            let r = runs_csv::parse_fields_in_signed(layout, fields, n_cols, &signed)?;
            Ok(Key {
                config: r.config,
                realization: r.realization,
                window: r.window,
                vehicle: r.vehicle,
                damping: Some(r.factors()),
                drawn: Some(super::Drawn {
                    vehicle: r.vehicle,
                    sigma_mm: r.sigma_mm,
                    speed_kmh: r.speed_kmh,
                    payload_kg: r.payload_kg,
                }),
                points_rms: r.rms[..n_points].to_vec(),
            })
        };
        let cov_key = |fields: &[&str]| -> Result<Key, runs_csv::FieldError> {
            let r = runs_csv::parse_covariance_fields(fields, n_points)?;
            Ok(Key {
                config: r.config,
                realization: r.realization,
                window: r.window,
                vehicle: r.vehicle,
                damping: None,
                drawn: None,
                points_rms: runs_csv::diagonal(&r.cov, n_points)
                    .map(f64::sqrt)
                    .collect(),
            })
        };
        let mut names: Vec<String> = layout.columns().iter().map(|c| c.to_string()).collect();
        names.extend(columns.iter().cloned());
        let mut cnames: Vec<String> = runs_csv::COVARIANCE_KEY_COLUMNS
            .iter()
            .map(|c| c.to_string())
            .collect();
        cnames.extend(runs_csv::covariance_columns(&manifest.points));
        let plan = Plan { sc, mine, windows };
        let write_meta = |manifest: &Manifest| -> Result<(), SweepError> {
            write_atomic(&mpath, &manifest.to_json())?;
            write_atomic(&dir.join("scenario.toml"), sc.to_toml().as_bytes())?;
            write_atomic(&dir.join(VEHICLES_FILE), vehicles_csv(sc).as_bytes())?;
            write_atomic(&dir.join(SECTIONS_FILE), sections_csv(sc).as_bytes())?;
            Ok(())
        };
        let resuming = path.exists();
        if !resuming {
            write_meta(&manifest)?;
        }
        let (completed, rows, keep, ckeep) = if resuming {
            let mut points = Vec::new();
            let mut scan = scan_existing(
                &path,
                &head,
                &plan,
                &names,
                u64::MAX,
                &runs_key,
                Points::Record(&mut points),
            )?;
            let mut ckeep = None;
            if manifest.covariance {
                let cscan = if cpath.exists() {
                    scan_existing(
                        &cpath,
                        &chead,
                        &plan,
                        &cnames,
                        scan.runs,
                        &cov_key,
                        Points::Compare(&points),
                    )?
                } else {
                    Scan {
                        runs: 0,
                        rows: 0,
                        keep: chead.len() as u64,
                        cut: None,
                    }
                };
                if !cpath.exists() {
                    write_atomic(&cpath, chead.as_bytes())?;
                }
                if cscan.runs < scan.runs {
                    scan = scan_existing(
                        &path,
                        &head,
                        &plan,
                        &names,
                        cscan.runs,
                        &runs_key,
                        Points::Ignore,
                    )?;
                }
                if let Some(note) = cscan.cut {
                    notes.push(note);
                }
                ckeep = Some(cscan.keep);
            }
            if let Some(note) = scan.cut {
                notes.push(note);
            }
            (scan.runs, scan.rows, scan.keep, ckeep)
        } else {
            write_atomic(&path, head.as_bytes())?;
            let ckeep = manifest.covariance.then_some(chead.len() as u64);
            if manifest.covariance {
                write_atomic(&cpath, chead.as_bytes())?;
            }
            (0, 0, head.len() as u64, ckeep)
        };
        if resuming {
            // Written only now that the kept rows passed: a resume that fails leaves an intact
            // folder's manifest (complete or not) as it was.
            write_meta(&manifest)?;
        }
        let file = open_at(&path, keep)?;
        let cov = match ckeep {
            Some(k) => Some(CovFile {
                file: open_at(&cpath, k)?,
                path: cpath,
            }),
            None => None,
        };
        Ok(Self {
            dir: dir.to_path_buf(),
            path,
            file,
            cov,
            plan: FeaturePlan::new(features, sc.run.dt_s),
            manifest,
            layout,
            completed,
            rows,
            notes,
            _lock: lock,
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
    /// What opening the folder did that the user should know.
    pub fn notes(&self) -> &[String] {
        &self.notes
    }

    /// Appends the rows of one batch as one write to each file; on failure both are cut back
    /// to their length before the batch, so only whole rows of whole runs remain.
    pub fn append(
        &mut self,
        factory: &SweepJobs,
        runs: &[PlannedRun],
        outputs: &[RunOutput],
    ) -> Result<(), SweepError> {
        // Each run's rows formatted in parallel (at GPU speeds formatting is the sweep's
        // bottleneck: ~90 ns a number, ~260 numbers a 20-DOF run), joined in run order.
        use rayon::prelude::*;
        let per_run: Vec<Result<RunText, SweepError>> = runs
            .par_iter()
            .zip(outputs.par_iter())
            .map(|(p_run, out)| self.run_text(factory, p_run, out))
            .collect();
        let mut buf = String::new();
        let mut cbuf = String::new();
        let mut rows = 0;
        for r in per_run {
            let t = r?;
            buf.push_str(&t.runs);
            cbuf.push_str(&t.covariance);
            rows += t.rows;
        }
        // A signal's watcher waits for the batch: both tables hold it whole or not at all.
        let _critical = crate::engine::cancel::critical();
        let before = self.file.stream_position().map_err(io(&self.path))?;
        let cbefore = match &mut self.cov {
            Some(c) => Some(c.file.stream_position().map_err(io(&c.path))?),
            None => None,
        };
        let rollback = |this: &mut Self| {
            let _ = this.file.set_len(before);
            let _ = this.file.seek(SeekFrom::Start(before));
            if let (Some(c), Some(cb)) = (&mut this.cov, cbefore) {
                let _ = c.file.set_len(cb);
                let _ = c.file.seek(SeekFrom::Start(cb));
            }
        };
        let res = self
            .file
            .write_all(buf.as_bytes())
            .and_then(|_| self.file.flush());
        if let Err(e) = res {
            rollback(self);
            return Err(SweepError::Write {
                path: self.path.clone(),
                runs: self.completed,
                source: e,
            });
        }
        if let Some(c) = &mut self.cov {
            let res = c
                .file
                .write_all(cbuf.as_bytes())
                .and_then(|_| c.file.flush());
            if let Err(e) = res {
                let path = c.path.clone();
                rollback(self);
                return Err(SweepError::Write {
                    path,
                    runs: self.completed,
                    source: e,
                });
            }
        }
        self.completed += runs.len() as u64;
        self.rows += rows;
        Ok(())
    }

    /// The runs.csv rows and covariance.csv rows of one run, and how many windows they are.
    fn run_text(
        &self,
        factory: &SweepJobs,
        p_run: &PlannedRun,
        out: &RunOutput,
    ) -> Result<RunText, SweepError> {
        let mut text = RunText::default();
        let p = self.manifest.points.len();
        let factors = factory.configs()[p_run.config].damping_of(p_run.realization);
        let damping = factors.as_array();
        let vehicle = factory.vehicles()[p_run.draw.vehicle_index as usize]
            .drifted(&p_run.draw.section.gain_drift);
        let cov = match (&self.cov, &out.covariance) {
            (None, _) => None,
            (Some(_), Some(c)) => Some(c),
            (Some(_), None) => {
                return Err(SweepError::Conflict(
                    "the engine returned no window covariance for a sweep that writes \
                     covariance.csv"
                        .into(),
                ))
            }
        };
        for (w, ms) in out.mean_square.iter().enumerate() {
            let mut rms: Vec<f64> = ms
                .iter()
                .enumerate()
                .map(|(q, v)| vehicle.measured(q, *v).sqrt())
                .collect();
            if let Some(cov) = cov {
                let measured = vehicle.measured_covariance(&cov[w]);
                let band: Vec<Vec<f64>> = out
                    .band_covariance
                    .iter()
                    .enumerate()
                    .map(|(s, b)| {
                        self.plan
                            .measured_band(s, &b[w], &vehicle.gain, &vehicle.noise_m_s2)
                    })
                    .collect();
                if band.len() != self.plan.bands().len() {
                    return Err(SweepError::Conflict(
                        "the engine returned no band covariance for a sweep with band-limited \
                         features"
                            .into(),
                    ));
                }
                rms.extend(self.plan.values(&measured, p, &band));
                CovarianceRow {
                    config: p_run.config as u32,
                    realization: p_run.realization,
                    vehicle: p_run.draw.vehicle_index,
                    window: w as u32,
                    cov: measured,
                }
                .write_to(&mut text.covariance);
            }
            if let Some(c) = rms.iter().position(|v| !v.is_finite()) {
                let column = self.manifest.columns().get(c).cloned().unwrap_or_default();
                return Err(SweepError::Conflict(format!(
                    "run config {} realization {} window {w}: column {column} is {} (not a \
                     finite number); no row of its batch was written",
                    p_run.config, p_run.realization, rms[c]
                )));
            }
            RunRow {
                config: p_run.config as u32,
                realization: p_run.realization,
                vehicle: p_run.draw.vehicle_index,
                window: w as u32,
                damping,
                rear: factors.rear(),
                direction: p_run.draw.direction,
                sigma_mm: p_run.draw.sigma_mm,
                speed_kmh: p_run.draw.speed_kmh,
                payload_kg: p_run.draw.payload_kg,
                rms,
            }
            .write_in(self.layout, &mut text.runs);
            text.rows += 1;
        }
        Ok(text)
    }

    /// The band sets the engine must filter for this sweep's features.
    pub fn bands(&self) -> &[crate::engine::band::BandSet] {
        self.plan.bands()
    }

    /// Marks the sweep complete in its manifest (after the last row is on disk).
    pub fn finish(&mut self) -> Result<(), SweepError> {
        let _critical = crate::engine::cancel::critical();
        self.file.sync_all().map_err(io(&self.path))?;
        if let Some(c) = &self.cov {
            c.file.sync_all().map_err(io(&c.path))?;
        }
        self.manifest.complete = Some(true);
        write_atomic(&self.dir.join("manifest.json"), &self.manifest.to_json())?;
        Ok(())
    }
}

/// What [`scan_existing`] keeps of a runs.csv or covariance.csv.
struct Scan {
    runs: u64,
    rows: u64,
    /// Byte length to keep.
    keep: u64,
    /// Why and where the file was cut, if it was.
    cut: Option<String>,
}

/// What a scan checks of a row against the plan.
struct Key {
    config: u32,
    realization: u64,
    window: u32,
    vehicle: u32,
    /// runs.csv rows carry their damping and draws; covariance.csv rows do not.
    damping: Option<[f64; 8]>,
    drawn: Option<super::Drawn>,
    /// The RMS at each point (covariance.csv: the square root of its diagonal).
    points_rms: Vec<f64>,
}

/// What a scan does with each kept row's point RMS: the runs.csv scan records them, the
/// covariance.csv scan checks its diagonal against them.
enum Points<'a> {
    Ignore,
    Record(&'a mut Vec<f32>),
    Compare(&'a [f32]),
}

/// Relative tolerance between a point's RMS in runs.csv and the square root of covariance.csv's
/// diagonal: the CPU engines write both from one number (equal to rounding), the f32 GPU engine
/// from two accumulators (~1e-6 apart); a row of another scenario or seed differs by percent.
pub(crate) const DIAGONAL_RTOL: f64 = 1e-4;

/// Whether a covariance row's diagonal (as RMS) agrees with its runs.csv row's points.
pub(crate) fn diagonal_agrees(runs_rms: impl Iterator<Item = f64>, cov_rms: &[f64]) -> bool {
    runs_rms
        .zip(cov_rms)
        .all(|(a, &b)| (a - b).abs() <= DIAGONAL_RTOL * a.abs().max(b.abs()) + 1e-12)
}

/// The plan the kept rows are checked against.
struct Plan<'a> {
    sc: &'a Scenario,
    mine: ShardRuns,
    windows: &'a Windows,
}

/// Reads an existing runs.csv (or covariance.csv: `parse` reads a row's key) and validates
/// every row against the plan: the header, then for each run of `plan.mine` its rows in order,
/// each with the right key (and damping) and finite values, at most `max_runs` runs.
/// Everything from the first row that fails (or the first incomplete run, or the first run past
/// `max_runs`) on is cut.
fn scan_existing(
    path: &Path,
    head: &str,
    plan: &Plan,
    names: &[String],
    max_runs: u64,
    parse: &dyn Fn(&[&str]) -> Result<Key, runs_csv::FieldError>,
    mut points: Points,
) -> Result<Scan, SweepError> {
    let bytes = crate::files::read_capped(
        path,
        crate::files::max_table_bytes(),
        "a table (set RAILFAULT_MAX_TABLE_MIB to raise it)",
    )?;
    let mut table = runs_csv::Table::new(&bytes[..]);
    let parse_error = |line: u64, message: String| SweepError::Parse {
        path: path.to_path_buf(),
        line,
        message,
    };
    let header = table
        .header()
        .map_err(|e| parse_error(e.line(), e.to_string()))?;
    if header.as_ref().map(|(_, found)| found.as_slice()) != Some(names) {
        return Err(parse_error(
            1,
            format!(
                "the header does not match this sweep (expected {})",
                head.trim()
            ),
        ));
    }
    if !table.terminated() {
        return Err(parse_error(
            1,
            "the header has no line end (rows would be appended to it)".into(),
        ));
    }
    let (sc, mine, windows) = (plan.sc, plan.mine, plan.windows);
    let configs = configurations(sc);
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    let mut scan = Scan {
        runs: 0,
        rows: 0,
        keep: table.offset(),
        cut: None,
    };
    let mut in_run = 0u64;
    let mut problem: Option<(u64, String)> = None;
    loop {
        let record = match table.next_record() {
            Ok(Some(r)) => r,
            Ok(None) => break,
            Err(e) => {
                problem = Some((e.line(), e.to_string()));
                break;
            }
        };
        let (line_no, fields, end) = (record.line, record.fields, record.end);
        // A last line without its line end is torn, however well it parses.
        if !record.terminated {
            break;
        }
        if scan.runs >= mine.len() {
            problem = Some((line_no, "more rows than the sweep plans".into()));
            break;
        }
        if scan.runs >= max_runs {
            problem = Some((
                line_no,
                format!("the other table of the folder holds only {max_runs} complete runs"),
            ));
            break;
        }
        let i = mine.get(scan.runs);
        let row = match parse(&fields) {
            Ok(r) => r,
            Err(e) => {
                problem = Some((line_no, e.describe(&names, &fields)));
                break;
            }
        };
        let (config, realization) = crate::jobs::run_parts(i, configs.len());
        let config = config as u32;
        let want_damping = configs[config as usize].damping_of(realization).all();
        if (row.config, row.realization, row.window) != (config, realization, in_run as u32) {
            problem = Some((
                line_no,
                format!(
                    "expected config {config} realization {realization} window {in_run}, found \
                     config {} realization {} window {}",
                    row.config, row.realization, row.window
                ),
            ));
            break;
        }
        if row.damping.is_some_and(|d| d != want_damping) {
            problem = Some((
                line_no,
                format!(
                    "damping {:?} is not configuration {config}'s",
                    row.damping.unwrap_or_default()
                ),
            ));
            break;
        }
        let drawn = windows.drawn(i);
        let why = match &row.drawn {
            Some(found) => drawn.mismatch(found),
            None if row.vehicle != drawn.vehicle => Some(format!(
                "vehicle {} is not the plan's vehicle {} for this realization",
                row.vehicle, drawn.vehicle
            )),
            None => None,
        };
        if let Some(why) = why {
            problem = Some((line_no, why));
            break;
        }
        let p = row.points_rms.len();
        let k = (scan.rows + in_run) as usize;
        match &mut points {
            Points::Ignore => {}
            Points::Record(v) => v.extend(row.points_rms.iter().map(|&x| x as f32)),
            Points::Compare(v) => {
                let runs_rms = v.get(k * p..(k + 1) * p).unwrap_or(&[]);
                if runs_rms.len() != p
                    || !diagonal_agrees(runs_rms.iter().map(|&x| f64::from(x)), &row.points_rms)
                {
                    problem = Some((
                        line_no,
                        "the diagonal is not the square of runs.csv's point columns on the same \
                         row (a covariance.csv of another scenario or seed)"
                            .into(),
                    ));
                    break;
                }
            }
        }
        in_run += 1;
        if in_run == windows.of_run(i) {
            scan.runs += 1;
            scan.rows += in_run;
            scan.keep = end;
            in_run = 0;
        }
    }
    let dropped = bytes.len() as u64 - scan.keep;
    if dropped > 0 {
        let why = match problem {
            Some((line, why)) => format!("line {line}: {why}"),
            None => "an incomplete last run (a torn tail)".into(),
        };
        scan.cut = Some(format!(
            "resume kept {} complete runs ({} rows) of {} and cut {dropped} bytes after them \
             ({why})",
            scan.runs,
            scan.rows,
            path.display()
        ));
    }
    Ok(scan)
}
