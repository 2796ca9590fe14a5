//! The paper's fixed-limit rule: alarm when a point's RMS exceeds the upper limit of its normal
//! operating area, per point and for `any` point.
//!
//! Owns: matching the given limits to the table's points and counting alarms per configuration.
//! It must not choose the limits ([`DetectOptions::paper_limits`] carries them).

use super::bootstrap::{weighted_rate, Bootstrap};
use super::{DetectOptions, Groups, PaperRuleResult, RuleDetection, RunTable};

pub(super) fn paper_rule(
    table: &RunTable,
    groups: &Groups,
    opts: &DetectOptions,
    boot: &Bootstrap,
    warnings: &mut Vec<String>,
) -> Vec<PaperRuleResult> {
    // (point index, point name, limit in m/s²)
    type Limit = (usize, String, f64);
    let mut known: Vec<Limit> = Vec::new();
    for (name, limit) in &opts.paper_limits {
        match table.points.iter().position(|p| p == name) {
            Some(i) => known.push((i, name.clone(), *limit)),
            None => warnings.push(format!(
                "paper rule: no point \"{name}\" in the table (points: {}); limit ignored",
                table.points.join(" ")
            )),
        }
    }
    if known.is_empty() {
        return Vec::new();
    }
    let mut rules: Vec<(String, Vec<Limit>)> = known
        .iter()
        .map(|k| (k.1.clone(), vec![k.clone()]))
        .collect();
    rules.push(("any".to_string(), known));
    rules
        .into_iter()
        .map(|(rule, limits)| {
            let alarm = |r: usize| limits.iter().any(|&(i, _, l)| table.rows[r].rms[i] > l);
            let hits = |rows: &[usize]| -> Vec<(usize, bool)> {
                rows.iter()
                    .map(|&r| (boot.cluster_of[r], alarm(r)))
                    .collect()
            };
            let healthy_hits = hits(&groups.healthy);
            let false_alarms = healthy_hits.iter().filter(|h| h.1).count();
            let per_config = groups
                .configs
                .iter()
                .map(|c| {
                    let rows = &groups.rows_of[&c.config];
                    let h = hits(rows);
                    let alarms = h.iter().filter(|x| x.1).count();
                    RuleDetection {
                        rate_ci: boot.interval(|w| weighted_rate(&h, w)),
                        config: c.config,
                        label: c.label.clone(),
                        fault: c.kind,
                        n: rows.len(),
                        alarms,
                        rate: alarms as f64 / rows.len() as f64,
                    }
                })
                .collect();
            PaperRuleResult {
                rule,
                limits: limits.into_iter().map(|(_, n, l)| (n, l)).collect(),
                n_healthy: groups.healthy.len(),
                false_alarms,
                false_alarm_rate: false_alarms as f64 / groups.healthy.len() as f64,
                false_alarm_ci: boot.interval(|w| weighted_rate(&healthy_hits, w)),
                per_config,
            }
        })
        .collect()
}
