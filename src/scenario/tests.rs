//! Scenario parsing and validation.

use super::*;

#[test]
fn defaults_are_table1_and_valid() {
    let sc = Scenario::defaults_with(&[]).unwrap();
    assert_eq!(sc.vehicle.carbody_mass, 41_000.0);
    assert_eq!(sc.vehicle.carbody_pitch_inertia, 1.84e6);
    assert_eq!(sc.sigma_mm(), 1.7);
    assert_eq!(sc.run.speed_kmh, 137.0);
    // mc·Lc²/12 ≈ 2.05e6: the corrected J_cθ is of that order, the printed 1.84e3 is not.
    let slender = sc.vehicle.carbody_mass * sc.vehicle.carbody_length.powi(2) / 12.0;
    assert!((sc.vehicle.carbody_pitch_inertia / slender - 0.9).abs() < 0.1);
}

#[test]
fn study_scenario_parses() {
    let sc = Scenario::from_toml(STUDY_TOML, "study", &[]).unwrap();
    assert_eq!(sc.sweep.model, ModelKind::Dof20);
    assert_eq!(sc.sweep.reductions, vec![0.25, 0.5, 0.75, 1.0]);
}

#[test]
fn resolved_scenario_round_trips() {
    let sc = Scenario::from_toml(STUDY_TOML, "study", &["track.sigma_mm=1.5".into()]).unwrap();
    let again = Scenario::from_toml(&sc.to_toml(), "resolved", &[]).unwrap();
    assert_eq!(sc, again);
}

#[test]
fn set_overrides_and_partial_sections() {
    let sc = Scenario::defaults_with(&[
        "track.quality=QN1".into(),
        "damping.c21=0.25".into(),
        "vehicle.bogie_roll_inertia=2100".into(),
        "sweep.sigma_mm={dist=\"uniform\", min=1.2, max=2.0}".into(),
    ])
    .unwrap();
    assert_eq!(sc.sigma_mm(), 1.4);
    assert_eq!(sc.damping.c21, 0.25);
    assert_eq!(sc.damping.c11, 1.0);
    assert_eq!(sc.vehicle.bogie_roll_inertia, 2100.0);
    assert_eq!(sc.vehicle.bogie_mass, 2700.0);
}

#[test]
fn unknown_keys_name_the_closest() {
    let e = Scenario::from_toml("[track]\nsigmamm = 1.0\n", "f.toml", &[]).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("track.sigmamm") && msg.contains("track.sigma_mm"),
        "{msg}"
    );
    let e = Scenario::defaults_with(&["run.sped_kmh=100".into()]).unwrap_err();
    assert!(e.to_string().contains("run.speed_kmh"), "{e}");
    let e = Scenario::from_toml("[trak]\n", "f.toml", &[]).unwrap_err();
    assert!(e.to_string().contains("`trak`"), "{e}");
}

#[test]
fn out_of_range_values_name_key_value_and_range() {
    for (set, key) in [
        ("run.speed_kmh=0", "run.speed_kmh"),
        ("run.speed_kmh=nan", "run.speed_kmh"),
        ("run.dt_s=-1", "run.dt_s"),
        ("track.components=0", "track.components"),
        ("track.length_m=0", "track.length_m"),
        ("track.sigma_band_m=[25, 3]", "track.sigma_band_m"),
        ("damping.c11=1.5", "damping.c11"),
        ("vehicle.bogie_mass=-2700", "vehicle.bogie_mass"),
        ("vehicle.primary_damping=inf", "vehicle.primary_damping"),
        ("sweep.dampers=[\"c13\"]", "sweep.dampers"),
        ("sweep.reductions=[0]", "sweep.reductions"),
        ("sweep.realizations=0", "sweep.realizations"),
        (
            "sweep.speed_kmh={dist=\"uniform\", min=150, max=120}",
            "sweep.speed_kmh",
        ),
        ("track.quality=QN7", "track.quality"),
    ] {
        let e = Scenario::defaults_with(&[set.into()]).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains(key), "{set}: {msg}");
        assert!(
            msg.contains("allowed") || msg.contains("must"),
            "{set}: {msg}"
        );
    }
}

#[test]
fn malformed_toml_and_types_are_errors() {
    let e = Scenario::from_toml("[track\nx=1", "bad.toml", &[]).unwrap_err();
    assert!(matches!(e, ScenarioError::Syntax { .. }), "{e}");
    assert!(e.to_string().contains("bad.toml"));
    let e = Scenario::from_toml("[track]\ncomponents = \"many\"\n", "bad.toml", &[]).unwrap_err();
    assert!(
        e.to_string().contains("components") || e.to_string().contains("invalid"),
        "{e}"
    );
    let e = Scenario::defaults_with(&["trackcomponents=3".into()]).unwrap_err();
    assert!(matches!(e, ScenarioError::Set { .. }), "{e}");
}

#[test]
fn what_is_drawn_stays_in_range_or_the_scenario_is_refused() {
    let set = |s: &str| Scenario::defaults_with(&[s.to_string()]);
    // Payload median 20 t, cv 1.5: the median is inside the 41 t cap, the draws are not.
    let e = set("fleet.payload_kg={dist=\"lognormal\", median=20000, cv=1.5}")
        .unwrap_err()
        .to_string();
    assert!(e.contains("fleet.payload_kg") && e.contains("41000"), "{e}");
    // The independent truth: sampling it puts a large share of the draws above the cap.
    let d = Dist::Tagged(dist::Tagged::Lognormal {
        median: 20000.0,
        cv: 1.5,
    });
    let n = 10_000;
    let above = (0..n)
        .filter(|&i| {
            let (u, u2) = (
                (i as f64 + 0.5) / n as f64,
                ((i * 7919) % n) as f64 / n as f64,
            );
            d.sample(u, u2) > 41_000.0
        })
        .count();
    assert!(above > n / 10, "{above} of {n} draws above the cap");
    for s in [
        "fleet.primary_damping={dist=\"lognormal\", median=1.0, cv=0.5}",
        "sensors.gain={dist=\"lognormal\", median=1.5, cv=0.3}",
    ] {
        let e = set(s).unwrap_err().to_string();
        assert!(e.contains("+4σ") && e.contains("at most 3"), "{s}: {e}");
    }
    // The study's own spreads stay well inside their ranges.
    assert!(set("fleet.primary_damping={dist=\"lognormal\", median=1.0, cv=0.1}").is_ok());
}

#[test]
fn repeated_dampers_or_reductions_are_refused() {
    for (s, key) in [
        ("sweep.dampers=[\"c11\", \"c21\", \"c11\"]", "sweep.dampers"),
        ("sweep.reductions=[0.5, 0.25, 0.5]", "sweep.reductions"),
    ] {
        let e = Scenario::defaults_with(&[s.into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains(key) && e.contains("at most once"), "{s}: {e}");
    }
}

#[test]
fn set_messages_name_the_argument_and_key() {
    let err = |s: &str| {
        Scenario::defaults_with(&[s.to_string()])
            .unwrap_err()
            .to_string()
    };
    let e = err("track.sigma_band_m=[3.0]");
    assert!(
        e.starts_with("--set track.sigma_band_m=[3.0]: track.sigma_band_m:"),
        "{e}"
    );
    let e = err("sweep.reduction_range={min=0.1}");
    assert!(
        e.contains("sweep.reduction_range") && e.contains("max"),
        "{e}"
    );
    let e = err("sweep.seed=9223372036854775808");
    assert!(
        e.contains("9223372036854775807") && !e.contains("string"),
        "{e}"
    );
    let e = err("track.realizations=3");
    assert!(e.contains("`sweep.realizations`"), "{e}");
    // A huge number is written short (the argument itself is echoed as given).
    let e = err(&format!("track.sigma_mm=1{}", "0".repeat(300)));
    assert!(e.contains("= 1e300"), "{e}");
    assert_eq!(e.matches(&"0".repeat(300)).count(), 1, "{e}");
}

#[test]
fn features_may_not_take_a_point_name_of_either_model_nor_overflow() {
    let err = |s: &str| {
        Scenario::defaults_with(&["sweep.model=\"20\"".into(), s.to_string()])
            .unwrap_err()
            .to_string()
    };
    for name in ["B1", "Bw2", "B11"] {
        let e = err(&format!("features.{name}=B11 - B12"));
        assert!(e.contains(&format!("features.{name}")), "{name}: {e}");
    }
    let e = err("features.big=1e200*B11");
    assert!(e.contains("features.big") && e.contains("1e6"), "{e}");
}

/// Guards the sweep folders: `scenario.toml` is `to_toml()`, and `--resume` and the scenario hash
/// compare it byte for byte, so the committed sweeps' files (the default study, both bogies,
/// each with its idealized population) and the paper's defaults and ideal.toml as written today
/// must come out unchanged.
#[test]
fn written_scenarios_stay_byte_identical() {
    let parse = |text: &str| Scenario::from_toml(text, "pinned", &[]).unwrap();
    let study = parse(STUDY_TOML);
    let both = parse(include_str!("../../scenarios/both-bogies.toml"));
    let ideal = parse(include_str!("../../scenarios/ideal.toml"));
    for (written, pinned) in [
        (
            study.to_toml(),
            include_str!("../../results/study/sweep/scenario.toml"),
        ),
        (
            study.idealized().to_toml(),
            include_str!("../../results/study/ideal-sweep/scenario.toml"),
        ),
        (
            both.to_toml(),
            include_str!("../../results/both-bogies/sweep/scenario.toml"),
        ),
        (
            both.idealized().to_toml(),
            include_str!("../../results/both-bogies/ideal-sweep/scenario.toml"),
        ),
        (
            Scenario::defaults_with(&[]).unwrap().to_toml(),
            include_str!("../../tests/data/scenario_defaults.toml"),
        ),
        (
            ideal.to_toml(),
            include_str!("../../tests/data/scenario_ideal.toml"),
        ),
    ] {
        assert!(written == pinned, "written:\n{written}\npinned:\n{pinned}");
    }
}
