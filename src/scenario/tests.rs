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
