//! The report's rear-bogie section: what the paper's front-bogie sensors can and cannot see of
//! a fault on either bogie, and what the explorer's best sets buy for the rear one. Renders
//! [`BogieSight`]; computes nothing.

use std::fmt::Write as _;

use super::heldout::{loss, value};
use super::text::pct;
use crate::detect::bogies::BogieSight;
use crate::detect::Mode;
use crate::scenario::SweepDirection;

/// Writes the section.
pub(super) fn section(md: &mut String, b: &BogieSight, direction: SweepDirection) {
    let _ = writeln!(md, "## Rear-bogie faults\n");
    let paper = b.paper_sensors.join(", ");
    let ways = match direction {
        SweepDirection::Both => {
            "The coaches run both ways (forward on even sections, reverse on odd ones), so each \
             coach's baseline is kept per direction of travel; the numbers pool both directions."
        }
        SweepDirection::Forward => "Every run is forward: the front bogie leads.",
        SweepDirection::Reverse => "Every run is in reverse: the rear bogie leads.",
    };
    let _ = writeln!(
        md,
        "The paper's sensors ({paper}) sit on the front bogie. A rear-bogie damper (c31 … c42) \
         acts on the other bogie, which reaches them only through the carbody. {ways}\n"
    );
    let Some(first) = b.dampers.first() else {
        return;
    };
    let _ = writeln!(
        md,
        "Each of the paper's sensors on its own, at the largest tested loss (descriptive AUC with \
         its 95 % interval, 0.5 = chance):\n"
    );
    let head: String = first
        .point_auc
        .iter()
        .map(|(p, _)| format!(" {p} |"))
        .collect();
    let seps = "---|".repeat(first.point_auc.len());
    let _ = writeln!(md, "| damper | bogie | loss |{head}\n|---|---|---|{seps}");
    for d in &b.dampers {
        let cells: String = d
            .point_auc
            .iter()
            .map(|(_, a)| format!(" {} |", value(a)))
            .collect();
        let _ = writeln!(
            md,
            "| {} | {} | {} |{cells}",
            d.damper,
            if d.rear { "rear" } else { "front" },
            pct(d.loss)
        );
    }
    let Some(sets) = b.dampers.iter().find(|d| d.rear).map(|d| &d.sets) else {
        return;
    };
    let modes = [Mode::Fleet, Mode::Baseline];
    let mut head = String::new();
    let mut seps = String::new();
    for s in sets {
        for m in modes {
            let _ = write!(
                head,
                " {} ({}), {} |",
                s.label,
                s.sensors.join(" "),
                m.label()
            );
            seps += "---|";
        }
    }
    let _ = writeln!(
        md,
        "\nThe smallest loss detected with Pd ≥ 90 % (held out, each set's own detector, its \
         feature in brackets) for the rear-bogie dampers:\n\n| damper |{head}\n|---|{seps}"
    );
    for d in b.dampers.iter().filter(|d| d.rear) {
        let mut line = format!("| {} |", d.damper);
        for s in &d.sets {
            for m in modes {
                match s.loss(m) {
                    Some((_, f, l)) => {
                        let _ = write!(line, " {} ({f}) |", loss(l));
                    }
                    None => line += " – |",
                }
            }
        }
        let _ = writeln!(md, "{line}");
    }
    let mode = b.selection_mode;
    let reach: Vec<String> = sets
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let (n, of) = b.rear_reached(i, mode);
            format!("{} ({}): {n} of {of}", s.label, s.sensors.join(" + "))
        })
        .collect();
    let _ = writeln!(
        md,
        "\nRear-bogie dampers reached ({}, point estimates): {}. A loss \"not reached\" is not \
         reached within the tested losses; where intervals overlap, the data do not separate \
         the sets.\n",
        mode.label(),
        reach.join("; ")
    );
}
