//! `merge`: the shards of one sweep into one folder, byte for byte the rows a one-shot sweep
//! writes. Coverage is checked against the scenario's plan (every configuration × realization
//! once, with its planned windows, from shards of one shard count), and the output folder is
//! replaced as a set, never over an input or another sweep's results.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::store::{read_manifest, scenario_hash, Manifest};
use super::{Shard, SweepError, SweepSummary, Windows};
use crate::files::{OutputSet, LOCK_FILE};
use crate::jobs::{run_index, run_parts};
use crate::remedy::{Refusal, Remedy};
use crate::runs_csv;
use crate::scenario::Scenario;

/// One input shard, read and checked.
struct Input {
    csv: PathBuf,
    dir: PathBuf,
    manifest: Manifest,
    shard: Shard,
}

fn locate(input: &Path) -> Result<Input, SweepError> {
    let csv = if input.is_dir() {
        input.join("runs.csv")
    } else {
        input.to_path_buf()
    };
    let dir = csv.parent().unwrap_or(Path::new(".")).to_path_buf();
    let mpath = dir.join("manifest.json");
    if !mpath.exists() {
        return Err(SweepError::Conflict(format!(
            "{}: no manifest.json beside it; merge takes the runs.csv of railfault sweeps",
            csv.display()
        )));
    }
    if dir.join(LOCK_FILE).exists() {
        return Err(SweepError::Conflict(format!(
            "{}: the shard is still being written (lock {}); wait for it to finish",
            csv.display(),
            dir.join(LOCK_FILE).display()
        )));
    }
    let manifest = read_manifest(&mpath)?;
    let shard = Shard::parse(&manifest.shard).map_err(|_| SweepError::Parse {
        path: mpath.clone(),
        line: 1,
        message: format!("shard {:?} is not K/N", manifest.shard),
    })?;
    if let Some(why) = manifest.order_mismatch() {
        return Err(SweepError::Conflict(format!(
            "{}: {why}; run its shard again with this version",
            csv.display()
        )));
    }
    if manifest.complete == Some(false) {
        return Err(Refusal::new(
            format!(
                "{}: shard {} is not complete",
                csv.display(),
                manifest.shard
            ),
            Remedy::ResumeShard,
        )
        .into());
    }
    Ok(Input {
        csv,
        dir,
        manifest,
        shard,
    })
}

/// Merges shard outputs into `out_dir` (see the module docs).
pub fn merge(inputs: &[PathBuf], out_dir: &Path) -> Result<SweepSummary, SweepError> {
    if inputs.is_empty() {
        return Err(SweepError::Conflict("merge: no input files".into()));
    }
    let shards: Vec<Input> = inputs.iter().map(|p| locate(p)).collect::<Result<_, _>>()?;
    let first = &shards[0];
    let n = first.shard.n;
    let mut seen = vec![None; n as usize];
    for (si, s) in shards.iter().enumerate() {
        if s.manifest.scenario_hash != first.manifest.scenario_hash {
            return Err(SweepError::Conflict(format!(
                "{} is from another scenario (hash {}) than {} (hash {})",
                s.csv.display(),
                s.manifest.scenario_hash,
                first.csv.display(),
                first.manifest.scenario_hash
            )));
        }
        if s.shard.n != n {
            return Err(SweepError::Conflict(format!(
                "{} is shard {} but {} is shard {}: shards of one merge share one shard count",
                s.csv.display(),
                s.manifest.shard,
                first.csv.display(),
                first.manifest.shard
            )));
        }
        let k = (s.shard.k - 1) as usize;
        if let Some(other) = seen[k] {
            let other: &Input = &shards[other];
            return Err(SweepError::Conflict(format!(
                "shard {} is given twice: {} and {}",
                s.manifest.shard,
                other.csv.display(),
                s.csv.display()
            )));
        }
        seen[k] = Some(si);
    }
    let absent: Vec<String> = seen
        .iter()
        .enumerate()
        .filter(|(_, s)| s.is_none())
        .map(|(k, _)| format!("{}/{n}", k + 1))
        .collect();
    if !absent.is_empty() {
        return Err(SweepError::Conflict(format!(
            "merge: {} of {n} shards given; missing {}",
            shards.len(),
            absent.join(", ")
        )));
    }

    // The plan, from the scenario the shards were run with.
    let scen_path = first.dir.join("scenario.toml");
    let scen_bytes =
        crate::files::read_capped(&scen_path, crate::files::MAX_SCENARIO_BYTES, "a scenario")?;
    let scen_text = String::from_utf8(scen_bytes).map_err(|_| SweepError::Parse {
        path: scen_path.clone(),
        line: 1,
        message: "not UTF-8 text".into(),
    })?;
    let sc = Scenario::from_toml(&scen_text, &scen_path.display().to_string(), &[])
        .map_err(|e| SweepError::Conflict(format!("{}: {e}", scen_path.display())))?;
    if scenario_hash(&sc) != first.manifest.scenario_hash {
        return Err(SweepError::Conflict(format!(
            "{} does not match the scenario hash of its manifest",
            scen_path.display()
        )));
    }
    let total = first.manifest.configs * first.manifest.realizations;
    let windows = Windows::of(&sc)?;
    let (nr, nc) = (first.manifest.realizations, first.manifest.configs);
    for s in &shards {
        if s.manifest.features != first.manifest.features
            || s.manifest.covariance != first.manifest.covariance
        {
            return Err(SweepError::Conflict(format!(
                "{} has the feature columns {:?} (covariance.csv: {}) but {} has {:?} ({}): \
                 shards of one merge come from one kind of engine",
                s.csv.display(),
                s.manifest.features,
                s.manifest.covariance,
                first.csv.display(),
                first.manifest.features,
                first.manifest.covariance
            )));
        }
    }
    let columns = first.manifest.columns();
    let points = &first.manifest.points;
    let layout = super::store::layout_of(&sc);
    let head = runs_csv::header_in(layout, &columns);
    let mut names: Vec<String> = layout.columns().iter().map(|c| c.to_string()).collect();
    names.extend(columns.iter().cloned());
    let n_points = points.len();
    let signed = first.manifest.signed_columns();
    let runs_key = |f: &[&str]| {
        runs_csv::parse_fields_in_signed(layout, f, columns.len(), &signed).map(|r| RowKey {
            config: r.config,
            realization: r.realization,
            window: r.window,
            vehicle: r.vehicle,
            drawn: Some(super::Drawn {
                vehicle: r.vehicle,
                sigma_mm: r.sigma_mm,
                speed_kmh: r.speed_kmh,
                payload_kg: r.payload_kg,
            }),
            points_rms: r.rms[..n_points].iter().map(|&x| x as f32).collect(),
        })
    };
    let plan = Plan {
        total,
        nr,
        nc,
        n,
        windows: &windows,
    };
    let rows = read_rows(&shards, "runs.csv", &head, &names, &plan, &runs_key)?;
    let cov = if first.manifest.covariance {
        let chead = runs_csv::covariance_header(points);
        let mut cnames: Vec<String> = runs_csv::COVARIANCE_KEY_COLUMNS
            .iter()
            .map(|c| c.to_string())
            .collect();
        cnames.extend(runs_csv::covariance_columns(points));
        let cov_key = |f: &[&str]| {
            runs_csv::parse_covariance_fields(f, points.len()).map(|r| RowKey {
                config: r.config,
                realization: r.realization,
                window: r.window,
                vehicle: r.vehicle,
                drawn: None,
                points_rms: runs_csv::diagonal(&r.cov, n_points)
                    .map(|x| x.sqrt() as f32)
                    .collect(),
            })
        };
        let cfile = runs_csv::COVARIANCE_FILE;
        let crows = read_rows(&shards, cfile, &chead, &cnames, &plan, &cov_key)?;
        for (k, (_, si, cov_rms)) in &crows {
            let (_, _, runs_rms) = &rows[k];
            let cov_rms: Vec<f64> = cov_rms.iter().map(|&x| f64::from(x)).collect();
            if !super::store::diagonal_agrees(runs_rms.iter().map(|&x| f64::from(x)), &cov_rms) {
                let (config, realization) = run_parts(k.0, nc as usize);
                return Err(SweepError::Conflict(format!(
                    "{}: config {} realization {} window {}: the diagonal is not the square of \
                     runs.csv's point columns on the same row (a covariance.csv of another \
                     scenario or seed)",
                    shards[*si].dir.join(cfile).display(),
                    config,
                    realization,
                    k.1
                )));
            }
        }
        Some((chead, crows))
    } else {
        None
    };
    let expected: u64 = (0..total).map(|r| windows.of_run(r)).sum();

    // Refuse to replace an earlier merge of another scenario; the set refuses the rest.
    let old_manifest = out_dir.join("manifest.json");
    if old_manifest.exists() {
        if let Ok(m) = read_manifest(&old_manifest) {
            if m.scenario_hash != first.manifest.scenario_hash {
                return Err(Refusal::new(
                    format!(
                        "{} holds a sweep of another scenario (hash {})",
                        out_dir.display(),
                        m.scenario_hash
                    ),
                    Remedy::Elsewhere,
                )
                .into());
            }
        }
    }
    let input_dirs: Vec<&Path> = shards.iter().map(|s| s.dir.as_path()).collect();
    let set = OutputSet::begin(out_dir, "merge", &input_dirs, &[])?;
    let canonical = |head: String, rows: &Rows| {
        let mut out = head;
        for run in 0..total {
            for w in 0..windows.of_run(run) {
                out.push_str(&rows[&(run, w)].0);
                out.push('\n');
            }
        }
        out
    };
    let out = canonical(head, &rows);
    let mut m = first.manifest.clone();
    m.backends = super::store::merged_backends(shards.iter().map(|s| &s.manifest.backends));
    m.shard = "1/1".into();
    m.rows_expected = expected;
    m.runs_expected = total;
    m.complete = Some(true);
    set.write("scenario.toml", scen_text.as_bytes())?;
    set.write(
        super::store::VEHICLES_FILE,
        super::store::vehicles_csv(&sc).as_bytes(),
    )?;
    set.write(
        super::store::SECTIONS_FILE,
        super::store::sections_csv(&sc).as_bytes(),
    )?;
    set.write("runs.csv", out.as_bytes())?;
    if let Some((chead, crows)) = &cov {
        set.write(
            runs_csv::COVARIANCE_FILE,
            canonical(chead.clone(), crows).as_bytes(),
        )?;
    }
    set.write("manifest.json", &m.to_json())?;
    set.commit()?;
    Ok(SweepSummary {
        runs: total,
        rows: expected,
        resumed_from: 0,
        runs_csv: out_dir.join("runs.csv"),
        backend: "merge of shards".into(),
        notes: Vec::new(),
    })
}

/// What the rows of a merge are checked against.
struct Plan<'a> {
    total: u64,
    nr: u64,
    nc: u64,
    n: u64,
    windows: &'a Windows,
}

/// Each row's text, the index of its shard and its points' RMS, by (run index, window).
type Rows = HashMap<(u64, u64), (String, usize, Vec<f32>)>;

/// What a merge checks of a row.
struct RowKey {
    config: u32,
    realization: u64,
    window: u32,
    vehicle: u32,
    /// runs.csv rows carry the realization's draws.
    drawn: Option<super::Drawn>,
    /// The RMS at each point (covariance.csv: the square root of its diagonal).
    points_rms: Vec<f32>,
}

/// The key of a row's fields, or what is wrong with them.
type KeyOf<'a> = dyn Fn(&[&str]) -> Result<RowKey, runs_csv::FieldError> + 'a;

/// Every row of `file` (runs.csv or covariance.csv) of every shard, keyed by (run index,
/// window), checked against the plan: the header, whole lines (a truncated last row is refused
/// naming its line), each row's fields (`key` parses them), its shard, no overlap, and every
/// planned row present.
fn read_rows(
    shards: &[Input],
    file: &str,
    head: &str,
    names: &[String],
    plan: &Plan,
    key: &KeyOf,
) -> Result<Rows, SweepError> {
    let (total, nr, nc, n, windows) = (plan.total, plan.nr, plan.nc, plan.n, plan.windows);
    let mut rows: Rows = HashMap::new();
    for (si, s) in shards.iter().enumerate() {
        let path = s.dir.join(file);
        if !path.exists() {
            return Err(SweepError::Conflict(format!(
                "{}: missing; its manifest says the shard has one",
                path.display()
            )));
        }
        let bytes = crate::files::read_capped(
            &path,
            crate::files::max_table_bytes(),
            "a table (set RAILFAULT_MAX_TABLE_MIB to raise it)",
        )?;
        let bad_at = |line: u64, message: String| SweepError::Parse {
            path: path.clone(),
            line,
            message,
        };
        // Read as every table is read (runs_csv::Table: a BOM, CRLF, quotes and spaces are
        // accepted), and written back as a sweep writes it (LF, fields joined by commas).
        let mut table = runs_csv::Table::new(&bytes[..]);
        let header = table
            .header()
            .map_err(|e| bad_at(e.line(), e.to_string()))?;
        if header.as_ref().map(|(_, found)| found.as_slice()) != Some(names) {
            return Err(bad_at(
                1,
                format!("header does not match the manifest ({})", head.trim()),
            ));
        }
        let short: Vec<&str> = names.iter().map(String::as_str).collect();
        while let Some(record) = table
            .next_record()
            .map_err(|e| bad_at(e.line(), e.to_string()))?
        {
            let (line, fields) = (record.line, record.fields);
            let bad = |message: String| bad_at(line, message);
            if !record.terminated {
                return Err(Refusal::new(
                    format!(
                        "{} line {line}: the last row is truncated (an unfinished shard)",
                        path.display()
                    ),
                    Remedy::ResumeShard,
                )
                .into());
            }
            let k = key(&fields).map_err(|e| bad(e.describe(&short, &fields)))?;
            let (config, realization, window) = (k.config, k.realization, k.window);
            let run = run_index(config as usize, realization, nc as usize);
            // Within the plan's configurations and realizations, the run is within its total.
            if u64::from(config) >= nc || realization >= nr || window as u64 >= windows.of_run(run)
            {
                return Err(bad(format!(
                    "config {config} realization {realization} window {window} is not in the \
                     sweep's plan"
                )));
            }
            if !s.shard.owns(run) {
                return Err(bad(format!(
                    "run {run} belongs to shard {}/{n}, not to this shard {}",
                    run % n + 1,
                    s.manifest.shard
                )));
            }
            let drawn = windows.drawn(run);
            let why = match &k.drawn {
                Some(found) => drawn.mismatch(found),
                None if k.vehicle != drawn.vehicle => Some(format!(
                    "vehicle {} is not the plan's vehicle {} for this realization",
                    k.vehicle, drawn.vehicle
                )),
                None => None,
            };
            if let Some(why) = why {
                return Err(bad(why));
            }
            let value = (fields.join(","), si, k.points_rms);
            if let Some((_, other, _)) = rows.insert((run, window as u64), value) {
                return Err(SweepError::Conflict(format!(
                    "overlapping rows: config {config} realization {realization} window {window} \
                     is in both {} and {}",
                    shards[other].dir.join(file).display(),
                    path.display()
                )));
            }
        }
    }
    let expected: u64 = (0..total).map(|r| windows.of_run(r)).sum();
    if rows.len() as u64 != expected {
        let missing = (0..total)
            .flat_map(|r| (0..windows.of_run(r)).map(move |w| (r, w)))
            .find(|k| !rows.contains_key(k))
            .expect("fewer rows than planned, so one is missing");
        let (missing_config, missing_realization) = run_parts(missing.0, nc as usize);
        return Err(Refusal::new(
            format!(
                "merge: {} of {expected} planned rows of {file} present; e.g. config {} \
                 realization {} window {} is missing (shard {}/{n} is unfinished)",
                rows.len(),
                missing_config,
                missing_realization,
                missing.1,
                missing.0 % n + 1
            ),
            Remedy::ResumeShard,
        )
        .into());
    }
    Ok(rows)
}
