//! `railfault roc`: detection statistics, figures and a report from a runs.csv.

use std::path::Path;

use crate::detect;
use crate::files::OutputSet;
use crate::report::study::{write_report, StudyContext};

/// What an analysis writes and for which targets.
pub struct Analysis<'a> {
    /// The command whose output folder it is (`roc` or `study`).
    pub kind: &'a str,
    /// The study's context for its report (none for `roc`).
    pub ctx: Option<&'a StudyContext>,
    /// Entries of the output folder the set keeps (a study's sweeps).
    pub keep: &'a [&'a str],
    /// Further inputs the output folder must not hold.
    pub other_inputs: &'a [&'a Path],
    pub targets: detect::Targets,
}

/// Analyses `runs` into the folder `out`, replaced as a set; refuses an incomplete sweep unless
/// `allow_partial` (then says what is missing). Returns the headline summary.
pub fn analyse(
    runs: &Path,
    out: &Path,
    allow_partial: bool,
    a: &Analysis,
) -> anyhow::Result<String> {
    let (kind, ctx, keep, other_inputs, targets) =
        (a.kind, a.ctx, a.keep, a.other_inputs, &a.targets);
    if let Some(warning) = crate::sweep::analysable(runs, allow_partial)? {
        eprintln!("warning: {warning}");
    }
    let full = detect::read_runs(runs)?;
    full.require_healthy_and_faulty(runs)?;
    let history = super::explore::baseline_history(runs)?;
    let (table, res) = detect::analyze_paper_points(&full, targets, history)?;
    let mut inputs = vec![runs];
    inputs.extend_from_slice(other_inputs);
    let set = OutputSet::begin(out, kind, &inputs, keep)?;
    detect::write_outputs(&res, set.dir())?;
    if let Some(h) = &res.heldout {
        let correlations = detect::correlation_columns(runs);
        let file = detect::DetectorFile::from_heldout(h, &table.points, &correlations);
        let json = serde_json::to_string_pretty(&file).expect("a detector serialises");
        crate::files::write_atomic(&set.dir().join("detector.json"), json.as_bytes())?;
    }
    let bogies = ctx
        .and_then(|c| c.exploration.as_ref())
        .and_then(|e| detect::bogies::bogie_sight(&res, e));
    let found = detect::findings::StudyFindings::of(&table, &res, ctx.map(|c| &c.scenario));
    let headline = write_report(&table, &res, &found, bogies.as_ref(), set.dir(), ctx)?;
    set.commit()?;
    Ok(headline)
}

/// `railfault roc --runs FILE --out DIR [--allow-partial] [--pfa P]`.
pub fn run(
    runs: &Path,
    out: &Path,
    allow_partial: bool,
    targets: &detect::Targets,
) -> anyhow::Result<()> {
    let a = Analysis {
        kind: "roc",
        ctx: None,
        keep: &[],
        other_inputs: &[],
        targets: *targets,
    };
    let headline = analyse(runs, out, allow_partial, &a)?;
    eprintln!("{headline}");
    Ok(())
}
