//! Command-line interface: clap definitions and their conversion into validated library values.
//! No clap type leaves this module.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, Parser, Subcommand, ValueEnum};

use crate::backend::BackendChoice;
use crate::commands::{self, rms::Method, Format};
use crate::scenario::{Scenario, STUDY_TOML};

/// Monte Carlo detectability of primary-suspension damper faults from bogie accelerometers
/// (vehicle–track models after Dumitriu, Sensors 2022, 22, 3290).
#[derive(Parser, Debug)]
#[command(name = "railfault", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Natural frequencies, damping ratios and dominant DOFs of the model.
    Modes {
        #[command(flatten)]
        common: Common,
        #[arg(long, value_enum, default_value_t = FormatArg::Table)]
        format: FormatArg,
    },
    /// RMS accelerations at the measurement points (exact stationary spectral method by default).
    Rms {
        #[command(flatten)]
        common: Common,
        /// spectral: exact stationary RMS over the synthesis lines; time: one simulated realization.
        #[arg(long, value_enum, default_value_t = MethodArg::Spectral)]
        method: MethodArg,
        #[arg(long, value_enum, default_value_t = FormatArg::Table)]
        format: FormatArg,
        #[command(flatten)]
        backend: BackendArgs,
    },
    /// One run's accelerations (and track input) to CSV, optionally an SVG plot.
    Simulate {
        #[command(flatten)]
        common: Common,
        /// CSV output file.
        #[arg(long, default_value = "simulate.csv")]
        out: PathBuf,
        /// Also draw the accelerations to this SVG file.
        #[arg(long)]
        svg: Option<PathBuf>,
        /// Integrate realization R of the scenario's sweep instead of its [run] (the same track,
        /// vehicle and system as the sweep), each sample marked with the window it counts in.
        #[arg(long, value_name = "R")]
        realization: Option<u64>,
        /// With --realization: the sweep's configuration (0 = healthy, in runs.csv's order).
        #[arg(long, value_name = "K", requires = "realization")]
        config: Option<usize>,
    },
    /// Regenerates the paper's Table 2 and Figs 13, 16–20 side by side with hers.
    Reproduce {
        #[command(flatten)]
        common: Common,
        /// Output folder: new, empty, or an earlier `reproduce` output (replaced whole).
        #[arg(long, default_value = "results/paper")]
        out: PathBuf,
    },
    /// Runs a Monte Carlo sweep into DIR/runs.csv.
    Sweep {
        #[command(flatten)]
        common: Common,
        /// Output folder DIR: new or empty (runs.csv, covariance.csv, manifest.json, the
        /// scenario and the drawn vehicles and sections), or with --resume this sweep's own.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        #[command(flatten)]
        backend: BackendArgs,
        /// Run only shard K of N (runs whose index % N == K−1); merge the shards afterwards.
        #[arg(long, value_name = "K/N")]
        shard: Option<String>,
        /// Complete an interrupted sweep in DIR.
        #[arg(long)]
        resume: bool,
        /// No progress bar or messages.
        #[arg(long, short)]
        quiet: bool,
    },
    /// Detection statistics (ROC, AUC, Pd at Pfa, sensitivity, isolation) from a runs.csv.
    Roc {
        /// runs.csv of a sweep (or measured rows in its format).
        #[arg(long)]
        runs: PathBuf,
        /// Output folder: new, empty, or an earlier `roc` output (replaced whole).
        #[arg(long)]
        out: PathBuf,
        /// Analyse a sweep that is not complete (its manifest expects more rows); says what is
        /// missing.
        #[arg(long)]
        allow_partial: bool,
        #[command(flatten)]
        targets: TargetArgs,
    },
    /// Which sensors to buy: every set of up to K sensors, its detectors fitted on training
    /// units and scored held out (smallest detectable loss per damper, isolation), the best set
    /// of each size chosen on training units; sensor_sets.csv, a figure and explore.md.
    Explore {
        /// runs.csv of a sweep (its scenario.toml beside it names the features), or measured
        /// rows in its format.
        #[arg(long)]
        runs: PathBuf,
        /// Output folder: new, empty, or an earlier `explore` output (replaced whole).
        #[arg(long)]
        out: PathBuf,
        /// Largest set size (1 ..= 6; sets grow fast: 14 points give 469 sets of up to 3).
        #[arg(long, default_value_t = 2)]
        max_sensors: usize,
        /// Bootstrap replicates per set (0: point estimates only).
        #[arg(long, default_value_t = 100)]
        replicates: usize,
        /// Which named features the sets may use: all, or broadband RMS features only (no
        /// band-pass, correlation or transmissibility), to see what those buy.
        #[arg(long, value_enum, default_value_t = FeaturesArg::All)]
        features: FeaturesArg,
        /// Explore a sweep that is not complete (unfinished, still locked, or one shard); says
        /// what is missing.
        #[arg(long)]
        allow_partial: bool,
    },
    /// Applies a detector.json (written by `roc` and `study`) to new rows: another sweep, or
    /// measured RMS values in the runs.csv format (config 0 marks each vehicle's healthy
    /// baseline rows; see docs/design.md). Writes alarms.csv (one row per input row),
    /// vehicles_alarms.csv and, where the rows carry labels, achieved.csv with intervals.
    Detect {
        /// detector.json of a `roc` or `study` output.
        #[arg(long)]
        detector: PathBuf,
        /// runs.csv to score. A row whose condition is unknown leaves every damping field
        /// empty: it is scored, but counted in no false-alarm rate or Pd.
        #[arg(long)]
        runs: PathBuf,
        /// Output folder: new, empty, or an earlier `detect` output (replaced whole).
        #[arg(long)]
        out: PathBuf,
        /// fleet: one threshold for every vehicle; baseline: each vehicle against its own
        /// healthy baseline rows on other track sections.
        #[arg(long, value_enum, default_value_t = ModeArg::Baseline)]
        mode: ModeArg,
        /// Score a sweep that is not complete (unfinished, still locked, or one shard); says
        /// what is missing.
        #[arg(long)]
        allow_partial: bool,
    },
    /// Merges the runs.csv of shards of one sweep into DIR.
    Merge {
        /// runs.csv files (or their folders).
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// Output folder DIR: new or empty; receives the whole sweep as one would have written
        /// it.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
    /// The main job: the embedded default scenario → sweep → detection statistics → report.
    Study {
        #[command(flatten)]
        common: Common,
        /// Output folder: new, empty, or an earlier `study` output (its sweep/ kept for
        /// --resume, the analysis replaced whole).
        #[arg(long, default_value = "results/study")]
        out: PathBuf,
        #[command(flatten)]
        backend: BackendArgs,
        /// Complete an interrupted study's sweeps (OUT/sweep, OUT/ideal-sweep), then analyse.
        #[arg(long)]
        resume: bool,
        /// No progress bar or messages.
        #[arg(long, short)]
        quiet: bool,
        #[command(flatten)]
        targets: TargetArgs,
    },
    /// Exports the discrete matrices and the track inputs of N runs (for the peer benchmarks).
    Export {
        #[command(flatten)]
        common: Common,
        /// Realizations to export (0..N of run.seed; each is also run once by the CPU engine
        /// for the reference mean squares).
        #[arg(long, default_value_t = 8)]
        runs: usize,
        /// Output folder: new, empty, or an earlier export (replaced whole).
        #[arg(long)]
        out: PathBuf,
    },
    /// Throughput of the engines (system-steps/s, fraction of the measured ceiling).
    Bench {
        #[command(flatten)]
        common: Common,
        /// Runs per engine (full-length runs of the `[run]` configuration, 20-DOF by default).
        #[arg(long, default_value_t = 64)]
        runs: usize,
        #[command(flatten)]
        backend: BackendArgs,
        /// Also write the table here (markdown).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Only the GPU kernel rows (dense, modal, fleet layout), not the CPU engines and peers.
        #[arg(long)]
        gpu_only: bool,
        /// Only list the Vulkan adapters present (hardware or software), then exit.
        #[arg(long)]
        adapters: bool,
        /// Only the host's share of a sweep at GPU rates (per-run CPU cost of each stage
        /// around the kernels, with a backend that returns at once).
        #[arg(long)]
        host_share: bool,
        /// Only the default study's time by stage (its sweeps, explorer, analysis) against its
        /// two-minute budget: a whole `study` on the embedded scenario (or --scenario, with
        /// --set) into a temporary folder, removed afterwards; ~4 minutes on 2 cores.
        #[arg(long, conflicts_with_all = ["gpu_only", "host_share", "adapters", "runs"])]
        study: bool,
    },
}

/// What the detectors are calibrated for.
#[derive(Args, Debug, Clone)]
pub struct TargetArgs {
    /// Target false-alarm rate of every detector and of the monitor on vehicles the study never
    /// saw, as a fraction (0.05 = 5 %; 0 < pfa <= 0.5); written into detector.json.
    #[arg(long, default_value_t = 0.05)]
    pub pfa: f64,
    /// Usable 20 s windows a vehicle records per day: the duty behind the report's false alarms
    /// per vehicle per year and days to the first alarm.
    #[arg(long, default_value_t = 24.0)]
    pub windows_per_day: f64,
}

impl TargetArgs {
    fn targets(&self) -> anyhow::Result<crate::detect::Targets> {
        let t = crate::detect::Targets {
            pfa: self.pfa,
            windows_per_day: self.windows_per_day,
        };
        t.validate()?;
        Ok(t)
    }
}

/// Options shared by most commands.
#[derive(Args, Debug, Clone, Default)]
pub struct Common {
    /// Scenario TOML file (default: the paper's vehicle and track; for `study`, the embedded
    /// realistic study, src/scenario/study.toml, whose resolved form every study writes as
    /// OUT/sweep/scenario.toml).
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Override a scenario value, e.g. --set track.sigma_mm=1.5 (repeatable).
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    pub sets: Vec<String>,
    /// Model: 15, 20 or 25 degrees of freedom (25: both bogies roll, every primary damper).
    #[arg(long, value_parser = ["15", "20", "25"])]
    pub model: Option<String>,
    /// Direction of travel: forward (wheelset 1 leads), reverse (wheelset 4 leads) or, for a
    /// sweep, both (alternating by track section).
    #[arg(long, value_parser = ["forward", "reverse", "both"])]
    pub direction: Option<String>,
    /// Track quality (UIC 518): QN1 (σ = 1.4 mm) or QN2 (1.7 mm).
    #[arg(long, value_parser = ["QN1", "QN2"], ignore_case = true)]
    pub quality: Option<String>,
    /// σ of the track irregularities over 3–25 m, in mm (overrides --quality).
    #[arg(long, value_name = "MM", allow_hyphen_values = true)]
    pub sigma_mm: Option<f64>,
    /// Speed (km/h).
    #[arg(long, value_name = "KMH", allow_hyphen_values = true)]
    pub speed: Option<f64>,
    /// Damping factors of c_b, e.g. c11=0.5,c21=1.
    #[arg(long, value_name = "cJK=F,...")]
    pub damping: Option<String>,
    /// Seed of the random track phases (0 ..= 9223372036854775807, a TOML integer).
    #[arg(long, value_parser = clap::value_parser!(u64).range(0..=i64::MAX as u64))]
    pub seed: Option<u64>,
}

#[derive(Args, Debug, Clone)]
pub struct BackendArgs {
    /// auto: a hardware GPU if present, else the CPU engine.
    #[arg(long, value_enum, default_value_t = BackendArg::Auto)]
    pub backend: BackendArg,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum BackendArg {
    Auto,
    Cpu,
    Gpu,
}

/// `--features` of `explore`.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum FeaturesArg {
    All,
    Broadband,
}

/// `--mode` of `detect`.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModeArg {
    Fleet,
    Baseline,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum FormatArg {
    Table,
    Csv,
    Json,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum MethodArg {
    Spectral,
    Time,
}

/// A `--flag` turned into a scenario override, so every value goes through one validation.
fn flag_sets(c: &Common, sweep: bool) -> anyhow::Result<Vec<String>> {
    let mut sets = c.sets.clone();
    if let Some(m) = &c.model {
        sets.push(format!("run.model=\"{m}\""));
        if sweep {
            sets.push(format!("sweep.model=\"{m}\""));
        }
    }
    if let Some(d) = &c.direction {
        match (d.as_str(), sweep) {
            ("both", false) => anyhow::bail!(
                "--direction both: a single run goes one way (allowed here: forward, reverse); \
                 `both` is for a sweep"
            ),
            ("both", true) => {}
            _ => sets.push(format!("run.direction=\"{d}\"")),
        }
        if sweep {
            sets.push(format!("sweep.direction=\"{d}\""));
        }
    }
    if let Some(q) = &c.quality {
        sets.push(format!("track.quality=\"{}\"", q.to_ascii_uppercase()));
    }
    if let Some(s) = c.sigma_mm {
        sets.push(format!("track.sigma_mm={s:?}"));
        if sweep {
            sets.push(format!("sweep.sigma_mm={s:?}"));
        }
    }
    if let Some(v) = c.speed {
        sets.push(format!("run.speed_kmh={v:?}"));
        if sweep {
            sets.push(format!("sweep.speed_kmh={v:?}"));
        }
    }
    if let Some(d) = &c.damping {
        for part in d.split(',').filter(|p| !p.trim().is_empty()) {
            let (k, v) = part.split_once('=').ok_or_else(|| {
                anyhow::anyhow!(
                    "--damping {d}: expected cJK=FACTOR pairs such as c11=0.5,c21=1 (dampers \
                     c11, c12, c21, c22; c31, c32, c41, c42 with --model 25; factors 0..=1 of \
                     c_b)"
                )
            })?;
            let k = k.trim();
            if crate::model::DampingFactors::index_of_any(k).is_none() {
                anyhow::bail!(
                    "--damping {d}: unknown damper `{k}` (allowed: c11, c12, c21, c22, and c31, \
                     c32, c41, c42 with --model 25)"
                );
            }
            let f: f64 = v.trim().parse().map_err(|_| {
                anyhow::anyhow!(
                    "--damping {d}: `{}` is not a number (allowed: 0..=1)",
                    v.trim()
                )
            })?;
            sets.push(format!("damping.{k}={f:?}"));
        }
    }
    if let Some(s) = c.seed {
        sets.push(format!("run.seed={s}"));
        if sweep {
            sets.push(format!("sweep.seed={s}"));
        }
    }
    Ok(sets)
}

/// Loads the scenario named by the common options (`default_text` when no file is given).
fn scenario(c: &Common, sweep: bool, default_text: &str) -> anyhow::Result<Scenario> {
    let sets = flag_sets(c, sweep)?;
    let (text, origin) = match &c.scenario {
        Some(p) => {
            let bytes =
                crate::files::read_capped(p, crate::files::MAX_SCENARIO_BYTES, "a scenario file")
                    .map_err(|e| anyhow::anyhow!("--scenario: {e}"))?;
            let text = String::from_utf8(bytes)
                .map_err(|_| anyhow::anyhow!("--scenario {}: not UTF-8 text", p.display()))?;
            (text, p.display().to_string())
        }
        None => (default_text.to_string(), "defaults".to_string()),
    };
    Ok(Scenario::from_toml(&text, &origin, &sets)?)
}

fn backend(b: &BackendArgs) -> BackendChoice {
    match b.backend {
        BackendArg::Auto => BackendChoice::Auto,
        BackendArg::Cpu => BackendChoice::Cpu,
        BackendArg::Gpu => BackendChoice::Gpu,
    }
}

fn format(f: FormatArg) -> Format {
    match f {
        FormatArg::Table => Format::Table,
        FormatArg::Csv => Format::Csv,
        FormatArg::Json => Format::Json,
    }
}

/// The scenario file a command read, if any (no output may replace it).
fn inputs(c: &Common) -> Vec<&std::path::Path> {
    c.scenario.iter().map(|p| p.as_path()).collect()
}

/// Runs the parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Modes { common, format: f } => {
            commands::modes::run(&scenario(&common, false, "")?, format(f))
        }
        Command::Rms {
            common,
            method,
            format: f,
            backend: b,
        } => {
            let m = match method {
                MethodArg::Spectral => Method::Spectral,
                MethodArg::Time => Method::Time,
            };
            commands::rms::run(&scenario(&common, false, "")?, m, format(f), backend(&b))
        }
        Command::Simulate {
            common,
            out,
            svg,
            realization,
            config,
        } => {
            let which = match realization {
                Some(realization) => commands::simulate::Which::Sweep {
                    config: config.unwrap_or(0),
                    realization,
                },
                None => commands::simulate::Which::Run,
            };
            commands::simulate::run(
                &scenario(&common, which != commands::simulate::Which::Run, "")?,
                which,
                &out,
                svg.as_deref(),
                &inputs(&common),
            )
        }
        Command::Reproduce { common, out } => {
            commands::reproduce::run(&scenario(&common, false, "")?, &out, &inputs(&common))
        }
        Command::Sweep {
            common,
            out,
            backend: b,
            shard,
            resume,
            quiet,
        } => {
            let sc = scenario(&common, true, "")?;
            let shard = match shard {
                Some(s) => crate::sweep::Shard::parse(&s).context("--shard")?,
                None => crate::sweep::Shard::ALL,
            };
            commands::sweep::run(
                &sc,
                &out,
                backend(&b),
                shard,
                commands::RunMode { resume, quiet },
                &inputs(&common),
            )
            .map(|_| ())
        }
        Command::Roc {
            runs,
            out,
            allow_partial,
            targets,
        } => commands::roc::run(&runs, &out, allow_partial, &targets.targets()?),
        Command::Merge { inputs, out } => commands::merge::run(&inputs, &out),
        Command::Explore {
            runs,
            out,
            max_sensors,
            replicates,
            features,
            allow_partial,
        } => commands::explore::run(
            &runs,
            &out,
            &commands::explore::Request {
                max_sensors,
                replicates,
                family: match features {
                    FeaturesArg::All => crate::detect::explore::FeatureFamily::All,
                    FeaturesArg::Broadband => crate::detect::explore::FeatureFamily::Broadband,
                },
                allow_partial,
            },
        ),
        Command::Detect {
            detector,
            runs,
            out,
            mode,
            allow_partial,
        } => commands::detect::run(
            &detector,
            &runs,
            &out,
            match mode {
                ModeArg::Fleet => crate::detect::Mode::Fleet,
                ModeArg::Baseline => crate::detect::Mode::Baseline,
            },
            allow_partial,
        ),
        Command::Study {
            common,
            out,
            backend: b,
            resume,
            quiet,
            targets,
        } => commands::study::run(
            &scenario(&common, true, STUDY_TOML)?,
            &out,
            backend(&b),
            commands::RunMode { resume, quiet },
            &inputs(&common),
            &targets.targets()?,
        )
        .map(|_| ()),
        Command::Export { common, runs, out } => {
            commands::export::run(&scenario(&common, false, "")?, runs, &out)
        }
        Command::Bench { adapters: true, .. } => commands::bench::adapters(),
        Command::Bench {
            common,
            backend: b,
            out,
            study: true,
            ..
        } => commands::bench::study_time(
            &scenario(&common, true, STUDY_TOML)?,
            backend(&b),
            &inputs(&common),
            out.as_deref(),
        ),
        Command::Bench {
            common,
            runs,
            out,
            host_share: true,
            ..
        } => commands::bench::host_share(
            &scenario(&common, false, crate::bench::BENCH_TOML)?,
            runs,
            out.as_deref(),
        ),
        Command::Bench {
            common,
            runs,
            backend: b,
            out,
            gpu_only,
            ..
        } => commands::bench::run(
            &scenario(&common, false, crate::bench::BENCH_TOML)?,
            runs,
            backend(&b),
            gpu_only,
            out.as_deref(),
        ),
    }
}
