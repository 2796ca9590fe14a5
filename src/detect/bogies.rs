//! What sensors on one bogie see of a fault on either: per failed damper, each of the paper's
//! sensors' descriptive AUC at the largest tested loss, and the held-out smallest detectable
//! loss of the paper's set and of the explorer's best set of each size, in both modes. Typed
//! findings for the report's rear-bogie section (25-DOF sweeps, whose rear dampers can fail).
//!
//! Selects from [`DetectResults`] and [`Exploration`] and fits nothing: every interval is the one
//! those analyses formed (descriptive AUC: cluster bootstrap on all rows; losses: held out).

use super::explore::Exploration;
use super::{Damper, DetectResults, Interval, Mode};

/// One sensor set's held-out smallest detectable loss for one damper, per mode.
#[derive(Debug, Clone, PartialEq)]
pub struct SetSight {
    /// "the paper's" or "best of k".
    pub label: String,
    pub sensors: Vec<String>,
    /// Per mode: the set's detector for the damper (its feature) and its smallest loss with
    /// Pd ≥ the target (+∞ where not reached).
    pub modes: Vec<(Mode, String, Interval)>,
}

impl SetSight {
    /// The smallest loss in `mode`, if the set has a detector for the damper there.
    pub fn loss(&self, mode: Mode) -> Option<&(Mode, String, Interval)> {
        self.modes.iter().find(|m| m.0 == mode)
    }
}

/// What the sensors see of one damper's fault.
#[derive(Debug, Clone, PartialEq)]
pub struct DamperSight {
    pub damper: Damper,
    /// Whether the damper is on the rear bogie (wheelsets 3 and 4).
    pub rear: bool,
    /// The largest tested loss, at which `point_auc` is taken.
    pub loss: f64,
    /// Each of the paper's sensors as a feature on its own: AUC (healthy against this fault at
    /// `loss`) with its 95 % interval; 0.5 is chance.
    pub point_auc: Vec<(String, Interval)>,
    /// The paper's set first, then the explorer's best set of each size.
    pub sets: Vec<SetSight>,
}

/// The findings for every damper that fails alone in the sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct BogieSight {
    /// The paper's sensors (the explorer's reference set).
    pub paper_sensors: Vec<String>,
    /// The mode the explorer chose its best sets in.
    pub selection_mode: Mode,
    pub dampers: Vec<DamperSight>,
}

impl BogieSight {
    /// Of the rear-bogie dampers, how many set `set` (its position in [`DamperSight::sets`])
    /// reaches in `mode`, out of how many it has a detector for.
    pub fn rear_reached(&self, set: usize, mode: Mode) -> (usize, usize) {
        let losses: Vec<f64> = self
            .dampers
            .iter()
            .filter(|d| d.rear)
            .filter_map(|d| d.sets.get(set)?.loss(mode).map(|m| m.2.value))
            .collect();
        (
            losses.iter().filter(|x| x.is_finite()).count(),
            losses.len(),
        )
    }
}

/// The findings of a sweep in which some rear-bogie damper fails alone; `None` otherwise, or
/// without an exploration holding the paper's set.
pub fn bogie_sight(res: &DetectResults, e: &Exploration) -> Option<BogieSight> {
    let dampers = res.dampers();
    if !dampers.iter().any(|d| is_rear(*d)) {
        return None;
    }
    let reference = e.reference?;
    let names = |i: usize| -> Vec<String> {
        e.sets[i]
            .sensors
            .iter()
            .map(|&k| e.sensors[k].clone())
            .collect()
    };
    let paper_sensors = names(reference);
    let mut chosen = vec![("the paper's".to_string(), reference)];
    for (k, b) in e.best.iter().enumerate() {
        if let Some(i) = *b {
            chosen.push((format!("best of {}", k + 1), i));
        }
    }
    let dampers = dampers
        .into_iter()
        .filter_map(|d| {
            let &(loss, config) = res.levels(d).last()?;
            let point_auc = paper_sensors
                .iter()
                .filter_map(|p| Some((p.clone(), res.feature(p, config)?.auc_ci)))
                .collect();
            let sets = chosen
                .iter()
                .map(|(label, i)| SetSight {
                    label: label.clone(),
                    sensors: names(*i),
                    modes: e.sets[*i]
                        .modes
                        .iter()
                        .filter_map(|m| {
                            let (_, f, l) = m.min_loss.iter().find(|x| x.0 == d)?;
                            Some((m.mode, f.clone(), *l))
                        })
                        .collect(),
                })
                .collect();
            Some(DamperSight {
                damper: d,
                rear: is_rear(d),
                loss,
                point_auc,
                sets,
            })
        })
        .collect();
    Some(BogieSight {
        paper_sensors,
        selection_mode: e.selection_mode,
        dampers,
    })
}

/// Whether `d` is on the rear bogie (wheelsets 3 and 4).
fn is_rear(d: Damper) -> bool {
    Damper::EVERY[4..].contains(&d)
}
