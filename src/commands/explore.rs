//! `railfault explore`: which k sensors detect each damper best, and how well.

use std::path::Path;

use crate::detect::explore::{explore_reusing, Column, Exploration, ExploreOptions, FeatureFamily};
use crate::detect::{History, RunTable};
use crate::files::{write_atomic, OutputSet};
use crate::model::ModelKind;
use crate::report::explore::{section, PARETO_SVG, SENSOR_SETS_CSV};
use crate::scenario::Scenario;

/// The files `explore` writes.
pub const FILES: [&str; 3] = [SENSOR_SETS_CSV, PARETO_SVG, "explore.md"];

/// The paper's four sensors (one side of the front bogie).
pub const PAPER_SENSORS: [&str; 4] = ["B11", "B21", "Bw11", "Bw21"];

/// The scenario of the sweep whose `runs` these are (its scenario.toml beside them), if any
/// (measured rows have none).
pub fn sweep_scenario(runs: &Path) -> anyhow::Result<Option<Scenario>> {
    let sc_path = runs.with_file_name("scenario.toml");
    if !sc_path.is_file() {
        return Ok(None);
    }
    let bytes = crate::files::read_capped(
        &sc_path,
        crate::files::MAX_SCENARIO_BYTES,
        "the scenario.toml beside runs.csv",
    )?;
    let text = String::from_utf8(bytes)
        .map_err(|_| anyhow::anyhow!("{}: not UTF-8 text", sc_path.display()))?;
    Ok(Some(Scenario::from_toml(
        &text,
        &sc_path.display().to_string(),
        &[],
    )?))
}

/// The per-vehicle baseline's history for `runs`: earlier sections only where the sweep's
/// sensors or dampers drift between sections (its manifest says so; a folder of an earlier
/// version, its scenario.toml), else every other section (measured rows too).
pub fn baseline_history(runs: &Path) -> anyhow::Result<History> {
    let drifts = match crate::sweep::store::manifest_beside(runs)?.and_then(|m| m.drifts) {
        Some(d) => d,
        None => sweep_scenario(runs)?.is_some_and(|sc| sc.drifts()),
    };
    Ok(if drifts {
        History::EarlierSections
    } else {
        History::OtherSections
    })
}

/// The table's sensors (its columns that are model points) and named features of `family`, with
/// the sensors each needs: as the sweep's manifest.json states their roles, or (a folder of an
/// earlier version, measured rows) as the scenario next to `runs` or the model's built-in
/// features define them. A column that is neither is a sensor of its own (measured data).
pub fn columns(
    table: &RunTable,
    runs: &Path,
    family: FeatureFamily,
) -> anyhow::Result<(Vec<usize>, Vec<Column>)> {
    let roles = match crate::sweep::store::manifest_beside(runs)? {
        Some(m) if m.features.iter().all(|f| m.feature_points.contains_key(f)) => {
            Roles::of_manifest(&m)
        }
        _ => Roles::of_scenario(table, sweep_scenario(runs)?.as_ref())?,
    };
    Ok(roles.columns(table, family))
}

/// What a table's value columns are: the model's points, and each named feature with the
/// points it reads and whether it is broadband (an RMS without a band-pass).
struct Roles {
    points: Vec<String>,
    /// (name, the points it reads, broadband), in the table's order.
    features: Vec<(String, Vec<String>, bool)>,
}

impl Roles {
    /// As a sweep's manifest states them.
    fn of_manifest(m: &crate::sweep::Manifest) -> Self {
        let broadband = |f: &String| {
            !m.correlations.contains(f) && !m.ratios.contains(f) && !m.bands_hz.contains_key(f)
        };
        Roles {
            points: m.points.clone(),
            features: m
                .features
                .iter()
                .map(|f| (f.clone(), m.feature_points[f].clone(), broadband(f)))
                .collect(),
        }
    }

    /// As the sweep's scenario (where there is one) or the model's built-in features define
    /// them; the model of measured rows is told by their points.
    fn of_scenario(table: &RunTable, sc: Option<&Scenario>) -> anyhow::Result<Self> {
        let model = sc.map(|s| s.sweep.model).unwrap_or_else(|| {
            if table.points.iter().any(|p| p == "B42") {
                ModelKind::Dof25
            } else if table.points.iter().any(|p| p == "B11") {
                ModelKind::Dof20
            } else {
                ModelKind::Dof15
            }
        });
        let points = model.point_names();
        let features = match sc {
            Some(s) => s.features()?,
            None => crate::scenario::features::builtin(model, None)
                .map_err(|(k, v, why)| anyhow::anyhow!("{k} = {v}: {why}"))?,
        };
        Ok(Roles {
            points: points.iter().map(|p| p.to_string()).collect(),
            features: features
                .into_iter()
                .map(|f| {
                    let reads = f.points().into_iter().map(|p| points[p].to_string());
                    let broadband =
                        f.kind == crate::scenario::features::Kind::Rms && f.band_hz.is_none();
                    (f.name, reads.collect(), broadband)
                })
                .collect(),
        })
    }

    /// The sensors (model points, and columns no feature defines) and the named features of
    /// `family` present in `table`, with the sensors each needs (a feature that reads a point
    /// the table lacks is left out).
    fn columns(&self, table: &RunTable, family: FeatureFamily) -> (Vec<usize>, Vec<Column>) {
        let sensors: Vec<usize> = (0..table.points.len())
            .filter(|&c| {
                let name = &table.points[c];
                self.points.contains(name) || !self.features.iter().any(|f| f.0 == *name)
            })
            .collect();
        let offered = |broadband: bool| match family {
            FeatureFamily::All => true,
            FeatureFamily::Broadband => broadband,
        };
        let mut named = Vec::new();
        for (name, reads, broadband) in &self.features {
            if !table.points.contains(name) || !offered(*broadband) {
                continue;
            }
            let needs: Option<Vec<usize>> = reads
                .iter()
                .map(|point| {
                    let col = table.points.iter().position(|x| x == point)?;
                    sensors.iter().position(|&s| s == col)
                })
                .collect();
            if let Some(needs) = needs {
                named.push(Column {
                    name: name.clone(),
                    needs,
                });
            }
        }
        (sensors, named)
    }
}

/// Explores `table` (read from `runs`) with sets of up to `max_sensors`, taking from `earlier`
/// (an exploration of the same table, e.g. with another feature family) every set it holds
/// with the same columns ([`crate::detect::explore::explore_reusing`]).
pub fn exploration(
    table: &RunTable,
    runs: &Path,
    opts: &ExploreOptions,
    earlier: Option<&Exploration>,
) -> anyhow::Result<Exploration> {
    let (sensors, features) = columns(table, runs, opts.family)?;
    if sensors.is_empty() {
        anyhow::bail!("{}: no sensor columns to explore", runs.display());
    }
    let reference: Vec<usize> = PAPER_SENSORS
        .iter()
        .filter_map(|p| table.points.iter().position(|x| x == p))
        .collect();
    explore_reusing(table, &sensors, &features, &reference, opts, earlier).ok_or_else(|| {
        anyhow::anyhow!(
            "{}: the held-out analysis needs at least two units (vehicles or realizations) with \
             healthy and faulty rows",
            runs.display()
        )
    })
}

/// Writes the explorer's files into `dir`; the report section is returned too.
pub fn write(e: &Exploration, dir: &Path) -> anyhow::Result<String> {
    crate::report::explore::write_files(e, dir)?;
    let mut md = String::new();
    section(&mut md, e);
    write_atomic(&dir.join("explore.md"), md.as_bytes())?;
    Ok(md)
}

/// What `explore` is asked for.
pub struct Request {
    /// Largest set size.
    pub max_sensors: usize,
    /// Bootstrap replicates per set.
    pub replicates: usize,
    /// Which named features the sets may use.
    pub family: FeatureFamily,
    /// Whether an incomplete sweep may be explored (saying what is missing).
    pub allow_partial: bool,
}

/// `railfault explore --runs FILE --out DIR [--max-sensors K] [--replicates N]
/// [--features all|broadband] [--allow-partial]`.
pub fn run(runs: &Path, out: &Path, req: &Request) -> anyhow::Result<()> {
    let &Request {
        max_sensors,
        replicates,
        family,
        allow_partial,
    } = req;
    if !(1..=6).contains(&max_sensors) {
        anyhow::bail!("--max-sensors {max_sensors}: allowed 1 ..= 6");
    }
    if replicates > 2000 {
        anyhow::bail!("--replicates {replicates}: allowed 0 ..= 2000");
    }
    if let Some(warning) = crate::sweep::analysable(runs, allow_partial)? {
        eprintln!("warning: {warning}");
    }
    crate::files::OutputSet::check(out, "explore", &[runs], &[])?;
    let table = crate::detect::read_runs(runs)?;
    table.require_healthy_and_faulty(runs)?;
    let opts = ExploreOptions {
        max_sensors,
        replicates,
        history: baseline_history(runs)?,
        family,
        ..ExploreOptions::default()
    };
    let n_sets = {
        let (s, _) = columns(&table, runs, opts.family)?;
        crate::detect::explore::subsets(s.len(), max_sensors).len()
    };
    eprintln!("explore: {n_sets} sensor sets of up to {max_sensors}, {replicates} bootstrap replicates each");
    let e = exploration(&table, runs, &opts, None)?;
    let set = OutputSet::begin(out, "explore", &[runs], &[])?;
    let md = write(&e, set.dir())?;
    set.commit()?;
    eprintln!("{md}");
    Ok(())
}
