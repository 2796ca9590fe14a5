//! The table in the form the held-out analysis needs, the split into training and held-out
//! units, and the views (one side of one replicate, in fleet or baseline form).

use std::collections::{BTreeMap, BTreeSet};

use rand::Rng;

use super::{History, Mode};
use crate::detect::features::ln_rms;
use crate::detect::{ConfigKind, Damper, RunTable};

/// A row's role.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Role {
    Healthy,
    /// A tested level (a configuration of fixed factors); `damper` indexes [`AnalysisTable::dampers`].
    Fault {
        damper: usize,
        level: usize,
    },
    /// A run whose reduction was drawn for it (`sweep.reduction_range`).
    Drawn {
        damper: usize,
        reduction: f64,
    },
    Skip,
}

/// A unit of the split: a vehicle (or, with one vehicle, a track realization) and its clusters.
#[derive(Debug, Clone)]
pub(super) struct Unit {
    /// Rank among the units by id: even ranks train, odd are held out; folds are rank / 2 mod K.
    pub rank: usize,
    pub clusters: Vec<usize>,
}

/// The table in analysis form.
pub(super) struct AnalysisTable {
    pub p: usize,
    pub points: Vec<String>,
    /// ln RMS, `p` per row.
    pub x: Vec<f64>,
    pub role: Vec<Role>,
    pub vehicle: Vec<u32>,
    /// Whose healthy rows a row's baseline averages (`detect::runs::baseline_keys`:
    /// its vehicle, in its own direction where the table runs both ways).
    pub baseline_key: Vec<u32>,
    pub realization: Vec<u64>,
    pub window: Vec<u32>,
    /// Speed of each row (km/h).
    pub speed: Vec<f64>,
    /// The dampers with a single-damper fault in the table, in damper order.
    pub dampers: Vec<Damper>,
    /// Tested reductions of each damper, increasing.
    pub levels: Vec<Vec<f64>>,
    /// Clusters (realizations): their rows.
    pub clusters: Vec<Vec<usize>>,
    /// Per side: its units.
    pub sides: [Vec<Unit>; 2],
    pub multi_vehicle: bool,
}

impl AnalysisTable {
    pub fn new(table: &RunTable) -> AnalysisTable {
        let p = table.points.len();
        let kinds: Vec<ConfigKind> = table
            .rows
            .iter()
            .map(|r| ConfigKind::classify(&r.factors()))
            .collect();
        // A configuration whose rows differ in their factors drew its reduction per run.
        let mut first: BTreeMap<u32, [f64; 8]> = BTreeMap::new();
        let mut drawn = BTreeSet::new();
        for r in &table.rows {
            if *first.entry(r.config).or_insert(r.factors()) != r.factors() {
                drawn.insert(r.config);
            }
        }
        let dampers: Vec<Damper> = Damper::EVERY
            .into_iter()
            .filter(|d| kinds.iter().any(|k| k.damper() == Some(*d)))
            .collect();
        let index = |d: Damper| dampers.iter().position(|x| *x == d).expect("listed above");
        let mut levels: Vec<Vec<f64>> = vec![Vec::new(); dampers.len()];
        for (k, r) in kinds.iter().zip(&table.rows) {
            if let ConfigKind::Single { damper, reduction } = *k {
                let l = &mut levels[index(damper)];
                if !drawn.contains(&r.config) && !l.contains(&reduction) {
                    l.push(reduction);
                }
            }
        }
        for l in &mut levels {
            l.sort_by(f64::total_cmp);
        }
        let role: Vec<Role> = kinds
            .iter()
            .zip(&table.rows)
            .map(|(k, row)| match *k {
                ConfigKind::Healthy => Role::Healthy,
                ConfigKind::Single { damper, reduction } if drawn.contains(&row.config) => {
                    Role::Drawn {
                        damper: index(damper),
                        reduction,
                    }
                }
                ConfigKind::Single { damper, reduction } => {
                    let d = index(damper);
                    Role::Fault {
                        damper: d,
                        level: levels[d]
                            .iter()
                            .position(|&r| r == reduction)
                            .expect("collected above"),
                    }
                }
                ConfigKind::Multi => Role::Skip,
            })
            .collect();
        let mut x = Vec::with_capacity(table.rows.len() * p);
        for r in &table.rows {
            x.extend(r.rms.iter().map(|&v| ln_rms(v)));
        }
        let mut by_real: BTreeMap<u64, Vec<usize>> = BTreeMap::new();
        for (i, r) in table.rows.iter().enumerate() {
            by_real.entry(r.realization).or_default().push(i);
        }
        let clusters: Vec<Vec<usize>> = by_real.into_values().collect();
        let mut vehicles: Vec<u32> = table.rows.iter().map(|r| r.vehicle).collect();
        vehicles.sort_unstable();
        vehicles.dedup();
        let multi_vehicle = vehicles.len() > 1;
        let mut units: BTreeMap<u64, Vec<usize>> = BTreeMap::new();
        for (c, rows) in clusters.iter().enumerate() {
            let r0 = &table.rows[rows[0]];
            let unit = if multi_vehicle {
                u64::from(r0.vehicle)
            } else {
                r0.realization
            };
            units.entry(unit).or_default().push(c);
        }
        let mut sides: [Vec<Unit>; 2] = Default::default();
        for (rank, clusters) in units.into_values().enumerate() {
            sides[rank % 2].push(Unit { rank, clusters });
        }
        AnalysisTable {
            p,
            points: table.points.clone(),
            x,
            role,
            vehicle: table.rows.iter().map(|r| r.vehicle).collect(),
            baseline_key: crate::detect::runs::baseline_keys(&table.rows),
            realization: table.rows.iter().map(|r| r.realization).collect(),
            window: table.rows.iter().map(|r| r.window).collect(),
            speed: table.rows.iter().map(|r| r.speed_kmh).collect(),
            dampers,
            levels,
            clusters,
            sides,
            multi_vehicle,
        }
    }

    /// The unit a name is given to in reports.
    pub fn unit_name(&self) -> &'static str {
        if self.multi_vehicle {
            "vehicle"
        } else {
            "realization"
        }
    }
}

/// One drawn cluster of a side's sample.
#[derive(Debug, Clone, Copy)]
pub(super) struct Draw {
    /// Which copy of a unit (the point estimate draws each unit once).
    pub unit_copy: u32,
    /// Its unit's rank (folds follow it, so copies of a unit share a fold).
    pub rank: usize,
    pub cluster: usize,
    /// Which copy of a cluster within its unit copy.
    pub cluster_copy: u32,
}

/// Every unit and cluster of a side once.
pub(super) fn whole(units: &[Unit]) -> Vec<Draw> {
    let mut out = Vec::new();
    for (u, unit) in units.iter().enumerate() {
        for (k, &c) in unit.clusters.iter().enumerate() {
            out.push(Draw {
                unit_copy: u as u32,
                rank: unit.rank,
                cluster: c,
                cluster_copy: k as u32,
            });
        }
    }
    out
}

/// A two-stage resample: units with replacement, then each drawn unit's clusters with
/// replacement.
pub(super) fn resample_draws(units: &[Unit], rng: &mut impl Rng) -> Vec<Draw> {
    let mut out = Vec::new();
    for u in 0..units.len() {
        let unit = &units[rng.gen_range(0..units.len())];
        for k in 0..unit.clusters.len() {
            out.push(Draw {
                unit_copy: u as u32,
                rank: unit.rank,
                cluster: unit.clusters[rng.gen_range(0..unit.clusters.len())],
                cluster_copy: k as u32,
            });
        }
    }
    out
}

/// A two-stage resample of plain units (vehicles, then what they hold).
pub(crate) fn resample<T: Copy>(units: &[Vec<T>], rng: &mut impl Rng) -> Vec<T> {
    let mut out = Vec::new();
    for _ in 0..units.len() {
        let u = &units[rng.gen_range(0..units.len())];
        for _ in 0..u.len() {
            out.push(u[rng.gen_range(0..u.len())]);
        }
    }
    out
}

/// The rows of one side of one replicate, with their (possibly baseline-corrected) ln RMS.
pub(super) struct SideRows {
    pub p: usize,
    /// ln RMS as scored: raw (fleet) or minus the vehicle's baseline (baseline mode).
    pub x: Vec<f64>,
    /// ln RMS before the baseline (as measured, referred to one speed where conditioned).
    pub raw: Vec<f64>,
    pub role: Vec<Role>,
    /// A copy-aware vehicle id (two copies of a unit are two vehicles of the sample).
    pub unit: Vec<u64>,
    /// A copy-aware section id.
    pub section: Vec<u64>,
    /// The unit's rank (for folds).
    pub rank: Vec<usize>,
    /// The table's vehicle and realization (baselines never use a row's own track section).
    pub vehicle: Vec<u32>,
    pub realization: Vec<u64>,
    pub window: Vec<u32>,
    /// Baseline mode: the number of other sections the row's baseline averages.
    pub baseline_sections: Vec<usize>,
    /// Indices of the healthy rows, of each damper's faulty rows per loss level, and of its runs
    /// with a drawn reduction.
    pub healthy: Vec<usize>,
    pub faulty: Vec<Vec<Vec<usize>>>,
    pub drawn: Vec<Vec<usize>>,
}

impl SideRows {
    /// The rows of `draws` with their ln RMS `x` (the table's, `p` per row, as conditioned).
    pub fn build(
        prep: &AnalysisTable,
        x: &[f64],
        draws: &[Draw],
        mode: Mode,
        history: History,
    ) -> SideRows {
        let p = prep.p;
        let mut rows: Vec<(usize, u64, u64, usize)> = Vec::new();
        for d in draws {
            let unit = u64::from(d.unit_copy);
            let section = (unit << 32) | u64::from(d.cluster_copy);
            for &r in &prep.clusters[d.cluster] {
                rows.push((r, unit, section, d.rank));
            }
        }
        let ids: Vec<usize> = rows.iter().map(|t| t.0).collect();
        let bases: Option<Vec<Baseline>> = (mode == Mode::Baseline).then(|| {
            let healthy = |r: usize| prep.role[r] == Role::Healthy;
            section_baselines(
                x,
                p,
                &ids,
                &prep.baseline_key,
                &prep.realization,
                &healthy,
                history,
            )
        });
        let mut v = SideRows {
            p,
            x: Vec::with_capacity(rows.len() * p),
            raw: Vec::with_capacity(rows.len() * p),
            role: Vec::with_capacity(rows.len()),
            unit: Vec::new(),
            section: Vec::new(),
            rank: Vec::new(),
            vehicle: Vec::new(),
            realization: Vec::new(),
            window: Vec::new(),
            baseline_sections: Vec::new(),
            healthy: Vec::new(),
            faulty: prep
                .levels
                .iter()
                .map(|l| vec![Vec::new(); l.len()])
                .collect(),
            drawn: vec![Vec::new(); prep.dampers.len()],
        };
        for (k, &(r, unit, section, rank)) in rows.iter().enumerate() {
            let xr = &x[r * p..(r + 1) * p];
            let n_base = match &bases {
                None => {
                    v.x.extend_from_slice(xr);
                    0
                }
                Some(b) => {
                    // None: no healthy run of this vehicle on another section.
                    let Some((base, n)) = &b[k] else { continue };
                    v.x.extend(xr.iter().zip(base).map(|(a, b)| a - b));
                    *n
                }
            };
            v.raw.extend_from_slice(xr);
            v.role.push(prep.role[r]);
            v.unit.push(unit);
            v.section.push(section);
            v.rank.push(rank);
            v.vehicle.push(prep.vehicle[r]);
            v.realization.push(prep.realization[r]);
            v.window.push(prep.window[r]);
            v.baseline_sections.push(n_base);
        }
        for (i, r) in v.role.iter().enumerate() {
            match *r {
                Role::Healthy => v.healthy.push(i),
                Role::Fault { damper, level } => v.faulty[damper][level].push(i),
                Role::Drawn { damper, .. } => v.drawn[damper].push(i),
                Role::Skip => {}
            }
        }
        v
    }

    pub fn len(&self) -> usize {
        self.role.len()
    }

    pub fn row(&self, i: usize) -> &[f64] {
        &self.x[i * self.p..(i + 1) * self.p]
    }

    pub fn raw_row(&self, i: usize) -> &[f64] {
        &self.raw[i * self.p..(i + 1) * self.p]
    }

    /// The faulty rows of `damper` in groups: each tested level, then the drawn runs.
    pub fn fault_groups(&self, damper: usize) -> Vec<&[usize]> {
        let mut g: Vec<&[usize]> = self.faulty[damper].iter().map(|r| &r[..]).collect();
        if !self.drawn[damper].is_empty() {
            g.push(&self.drawn[damper]);
        }
        g
    }

    /// The reduction of row `i` (its level's or its drawn one; 0 when healthy).
    pub fn reduction(&self, prep: &AnalysisTable, i: usize) -> f64 {
        match self.role[i] {
            Role::Drawn { reduction, .. } => reduction,
            Role::Fault { damper, level } => prep.levels[damper][level],
            _ => 0.0,
        }
    }
}

/// A row's baseline: the mean ln RMS of its vehicle's other sections, and how many sections.
pub type Baseline = Option<(Vec<f64>, usize)>;

/// For each of `rows` (row ids into the flat `x`, `p` values per row; repeats count as often as
/// they appear), the mean of `x` over the baseline rows (`is_base`) among `rows` of the same
/// vehicle on other track sections — with [`History::EarlierSections`] those before the row's own
/// only (sections are realizations, in time order within a vehicle) — with the number of those
/// sections; `None` where that vehicle has none there. The per-vehicle reference of the baseline
/// mode, shared by the analysis and by `detect`.
pub fn section_baselines(
    x: &[f64],
    p: usize,
    rows: &[usize],
    vehicle: &[u32],
    section: &[u64],
    is_base: &dyn Fn(usize) -> bool,
    history: History,
) -> Vec<Baseline> {
    if history == History::EarlierSections {
        return earlier_baselines(x, p, rows, vehicle, section, is_base);
    }
    let mut by_vehicle: BTreeMap<u32, (Vec<f64>, usize)> = BTreeMap::new();
    let mut by_section: BTreeMap<(u32, u64), (Vec<f64>, usize)> = BTreeMap::new();
    let mut sections: BTreeMap<u32, BTreeSet<u64>> = BTreeMap::new();
    let add = |e: &mut (Vec<f64>, usize), xr: &[f64]| {
        for (s, v) in e.0.iter_mut().zip(xr) {
            *s += v;
        }
        e.1 += 1;
    };
    for &r in rows.iter().filter(|&&r| is_base(r)) {
        let xr = &x[r * p..(r + 1) * p];
        let fresh = || (vec![0.0; p], 0);
        add(by_vehicle.entry(vehicle[r]).or_insert_with(fresh), xr);
        add(
            by_section
                .entry((vehicle[r], section[r]))
                .or_insert_with(fresh),
            xr,
        );
        sections.entry(vehicle[r]).or_default().insert(section[r]);
    }
    let zeros = (vec![0.0; p], 0);
    rows.iter()
        .map(|&r| {
            let (sv, nv) = by_vehicle.get(&vehicle[r])?;
            let (ss, ns) = by_section.get(&(vehicle[r], section[r])).unwrap_or(&zeros);
            let n = nv - ns;
            let own = usize::from(*ns > 0);
            let n_sections = sections.get(&vehicle[r]).map_or(0, |s| s.len()) - own;
            (n > 0).then(|| {
                (
                    (0..p).map(|q| (sv[q] - ss[q]) / n as f64).collect(),
                    n_sections,
                )
            })
        })
        .collect()
}

/// [`section_baselines`] from the sections before each row's own only.
fn earlier_baselines(
    x: &[f64],
    p: usize,
    rows: &[usize],
    vehicle: &[u32],
    section: &[u64],
    is_base: &dyn Fn(usize) -> bool,
) -> Vec<Baseline> {
    // Per vehicle, per section in order: the sum of x over its baseline rows and their count.
    let mut by_section: BTreeMap<u32, BTreeMap<u64, (Vec<f64>, usize)>> = BTreeMap::new();
    for &r in rows.iter().filter(|&&r| is_base(r)) {
        let e = by_section
            .entry(vehicle[r])
            .or_default()
            .entry(section[r])
            .or_insert_with(|| (vec![0.0; p], 0));
        for (s, v) in e.0.iter_mut().zip(&x[r * p..(r + 1) * p]) {
            *s += v;
        }
        e.1 += 1;
    }
    // Per vehicle and section: the running sums over the sections before it (sum, rows,
    // sections), and the vehicle's total.
    type Prefix = (Vec<f64>, usize, usize);
    let mut prefix: BTreeMap<u32, (BTreeMap<u64, Prefix>, Prefix)> = BTreeMap::new();
    for (&v, secs) in &by_section {
        let mut run: Prefix = (vec![0.0; p], 0, 0);
        let mut before = BTreeMap::new();
        for (&s, (sum, n)) in secs {
            before.insert(s, run.clone());
            for (a, b) in run.0.iter_mut().zip(sum) {
                *a += b;
            }
            run.1 += n;
            run.2 += 1;
        }
        prefix.insert(v, (before, run));
    }
    rows.iter()
        .map(|&r| {
            let (before, total) = prefix.get(&vehicle[r])?;
            // The sums before the first baseline section at or after the row's own.
            let (sum, n, n_sections) = before
                .range(section[r]..)
                .next()
                .map_or(total, |(_, pre)| pre);
            (*n > 0).then(|| (sum.iter().map(|s| s / *n as f64).collect(), *n_sections))
        })
        .collect()
}
