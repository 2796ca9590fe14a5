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
        e.starts_with("--set track.sigma_band_m=[3.0]: track.sigma_band_m = [3.0]: allowed"),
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

/// Guards the refusals' wording: each names the key path, its value, what is allowed and where
/// the value came from — the line of the file that holds it (still right after a `--set` added
/// a key above it) or the `--set` that gave it.
#[test]
fn refusals_name_key_value_allowed_and_origin() {
    let long_seed = "sweep.seed=9223372036854775808";
    for (text, sets, want) in [
        (
            "[run]\n\nspeed_kmh = 0\n",
            &[][..],
            "f.toml line 3: run.speed_kmh = 0: allowed: 0 < value <= 600",
        ),
        (
            "[run]\nseed = 3\n[track]\n# many\ncomponents = \"many\"\n",
            &["run.dt_s=0.001"][..],
            "f.toml line 5: track.components = \"many\": expected a whole number 1 ..= 100000, \
             found a string",
        ),
        (
            "[sweep]\nseed = 1\n\n[sweep.speed_kmh]\ndist = \"uniform\"\nmin = \"x\"\nmax = 5\n",
            &[][..],
            "f.toml line 6: sweep.speed_kmh.min = \"x\": allowed: a number",
        ),
        (
            "[[sweep.configs]]\nc11 = 0.5\n[[sweep.configs]]\nc21 = 2\n",
            &[][..],
            "f.toml line 4: sweep.configs[1].c21 = 2: allowed: 0 <= value <= 1",
        ),
        (
            "[sweep]\nreduction_range = { min = 0.1 }\n",
            &[][..],
            "f.toml line 2: sweep.reduction_range = { min = 0.1 }: missing field `max`",
        ),
        (
            "[track]\nsigma_band_m = [3.0]\n",
            &[][..],
            "f.toml line 2: track.sigma_band_m = [3.0]: allowed: [min, max] with min < max, \
             each 0 < value <= 10000",
        ),
        (
            "[track]\nlength_m = 0\n",
            &["track.length_m=500", "run.speed_kmh=0"][..],
            "--set run.speed_kmh=0: run.speed_kmh = 0: allowed: 0 < value <= 600",
        ),
        (
            "",
            &["track.sigma_band_m=[3.0]"][..],
            "--set track.sigma_band_m=[3.0]: track.sigma_band_m = [3.0]: allowed: [min, max] \
             with min < max, each 0 < value <= 10000",
        ),
        (
            "",
            &["sweep.reduction_range={min=0.1}"][..],
            "--set sweep.reduction_range={min=0.1}: sweep.reduction_range = {min=0.1}: missing \
             field `max`",
        ),
        (
            "",
            &["sweep.speed_kmh={dist=\"uniform\", min=150}"][..],
            "--set sweep.speed_kmh={dist=\"uniform\", min=150}: sweep.speed_kmh.max = missing: \
             this distribution needs min and max",
        ),
        (
            "",
            &[long_seed][..],
            "--set sweep.seed=9223372036854775808: sweep.seed = 9223372036854775808: out of range \
             for a whole number; allowed: a whole number 0 ..= 9223372036854775807",
        ),
        (
            "[sweep]\nmodel = \"20\"\n",
            &["sweep.dampers=[\"c11\", \"c42\"]"][..],
            "--set sweep.dampers=[\"c11\", \"c42\"]: sweep.dampers = \"c42\": allowed damper names \
             with sweep.model = \"20\": c11, c12, c21, c22 (the rear bogie's c31, c32, c41, c42 \
             need sweep.model = \"25\")",
        ),
        (
            "[sweep]\nspeed_kmh = 100\n",
            &["sweep.speed_kmh.max=150"][..],
            "--set sweep.speed_kmh.max=150: sweep.speed_kmh is a number in the scenario, not a \
             table: set it whole",
        ),
    ] {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let e = Scenario::from_toml(text, "f.toml", &sets).unwrap_err();
        assert_eq!(e.to_string(), want, "{text:?} {sets:?}");
    }
}

/// Guards the hints: a near miss is looked for in the typed key's own table only (the unit
/// first), and the same name in another section is named with that section, never a near
/// miss of another section (`track.realizations` is not `run.realization`).
#[test]
fn unknown_keys_are_hinted_within_their_table() {
    let msg = |text: &str, set: &[&str]| {
        let sets: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        Scenario::from_toml(text, "f.toml", &sets)
            .unwrap_err()
            .to_string()
    };
    assert_eq!(
        msg("", &["track.realizations=3"]),
        "--set track.realizations=3: unknown key `track.realizations` (`realizations` is a key \
         of [sweep]: did you mean `sweep.realizations`?)"
    );
    assert_eq!(
        msg("", &["sweep.realization=3"]),
        "--set sweep.realization=3: unknown key `sweep.realization` (did you mean \
         `sweep.realizations`?)"
    );
    assert_eq!(
        msg("[run]\nseed = 1\nspeed = 100\n", &[]),
        "f.toml line 3: unknown key `run.speed` (did you mean `run.speed_kmh`?)"
    );
    assert_eq!(
        msg("[trak]\n", &[]),
        "f.toml line 1: unknown key `trak` (did you mean `track`?)"
    );
    assert_eq!(
        msg("[[sweep.configs]]\nc13 = 0.5\n", &[]),
        "f.toml line 2: unknown key `sweep.configs[0].c13` (did you mean `sweep.configs[0].c11`?)"
    );
    assert_eq!(
        msg("[sweep.spread]\nbogie_mas = 0.1\n", &[]),
        "f.toml line 2: unknown key `sweep.spread.bogie_mas`: sweep.spread takes [vehicle] keys \
         (did you mean `sweep.spread.bogie_mass`?)"
    );
    assert_eq!(
        msg("", &["damping.bogus=1"]),
        "--set damping.bogus=1: unknown key `damping.bogus`"
    );
}

/// Guards the serde enums: a model is 15 or "15", a quality any case of QN1/QN2 (and never a
/// NaN σ), dampers are read by name, a distribution by its `dist`.
#[test]
fn models_qualities_dampers_and_distributions_are_typed() {
    for text in ["[run]\nmodel = 15\n", "[run]\nmodel = \"15\"\n"] {
        let sc = Scenario::from_toml(text, "f.toml", &[]).unwrap();
        assert_eq!(sc.run.model, ModelKind::Dof15, "{text}");
    }
    let sc = Scenario::defaults_with(&["track.quality=qn1".into()]).unwrap();
    assert_eq!(sc.track.quality, Quality::QN1);
    assert_eq!(sc.sigma_mm(), 1.4);
    let sc = Scenario::defaults_with(&[
        "sweep.model=25".into(),
        "sweep.dampers=[\"c42\", \"c11\"]".into(),
        "sweep.speed_kmh={max=150, dist=\"uniform\", min=130}".into(),
    ])
    .unwrap();
    assert_eq!(sc.sweep.dampers, vec![Damper::C42, Damper::C11]);
    assert_eq!(
        sc.sweep.speed_kmh,
        Dist::Tagged(dist::Tagged::Uniform {
            min: 130.0,
            max: 150.0
        })
    );
    assert!(sc
        .to_toml()
        .contains("dampers = [\n    \"c42\",\n    \"c11\",\n]"));
}

/// Every key the structs write, in a scenario with every optional key given, and nothing else,
/// is in the key table (so the table is the schema), and every rule with a range is enforced:
/// a value above its upper end is refused naming the key.
#[test]
fn the_key_table_is_the_schema() {
    let mut full = Scenario::from_toml(STUDY_TOML, "study", &[]).unwrap();
    full.track.sigma_mm = Some(1.5);
    full.run.direction = Direction::Reverse;
    full.run.wheel_eccentricity_mm = 0.1;
    full.run.wheel_eccentricity_offset = 0.1;
    full.vehicle.wheel_diameter_m = 0.9;
    full.damping = DampingFactors::from_all([0.5; 8]);
    full.sweep.direction = SweepDirection::Both;
    full.sweep.configs = vec![ConfigSpec {
        c11: 0.5,
        c12: 1.0,
        c21: 1.0,
        c22: 1.0,
    }];
    full.sweep.random = Some(RandomDegradation {
        count: 2,
        min_factor: 0.5,
    });
    full.sweep.spread.insert("bogie_mass".into(), 0.1);
    full.features = Some(BTreeMap::from([(
        "zz".to_string(),
        features::Spec::Expr("B11 - B12".into()),
    )]));
    let written = toml::Value::try_from(&full).unwrap();
    let mut seen = Vec::new();
    fn walk(v: &toml::Value, at: Vec<schema::Seg>, seen: &mut Vec<&'static str>) {
        let (key, n) = keys::lookup(&at).unwrap_or_else(|| panic!("{at:?} not in the table"));
        assert_eq!(n, at.len(), "{} not in the table", schema::show_path(&at));
        seen.push(key.path);
        let descend = matches!(
            key.rule,
            schema::Rule::Section | schema::Rule::Table | schema::Rule::Spread
        );
        match v {
            toml::Value::Table(t) if descend => {
                for (k, x) in t {
                    let mut next = at.clone();
                    next.push(schema::Seg::Key(k.clone()));
                    walk(x, next, seen);
                }
            }
            toml::Value::Array(a) if matches!(key.rule, schema::Rule::Tables) => {
                for (i, x) in a.iter().enumerate() {
                    let mut next = at.clone();
                    next.push(schema::Seg::Index(i));
                    let toml::Value::Table(t) = x else { panic!() };
                    for (k, y) in t {
                        let mut deeper = next.clone();
                        deeper.push(schema::Seg::Key(k.clone()));
                        walk(y, deeper, seen);
                    }
                }
            }
            _ => {}
        }
    }
    let toml::Value::Table(root) = &written else {
        panic!()
    };
    for (sec, v) in root {
        walk(v, vec![schema::Seg::Key(sec.clone())], &mut seen);
    }
    for k in keys::KEYS {
        assert!(
            seen.contains(&k.path),
            "{} is not a key the structs write",
            k.path
        );
    }
    // Every upper end is enforced, naming the key.
    for k in keys::KEYS.iter().filter(|k| !k.path.contains(['[', '*'])) {
        let over = match k.rule {
            schema::Rule::Number(s, _) | schema::Rule::Dist(s, _) => match s.hi {
                schema::Limit::Value(hi) => format!("{}", hi * 2.0 + 1.0),
                schema::Limit::Key(_) => "1e30".into(),
            },
            schema::Rule::Whole(_, hi, _) if hi < i64::MAX as u64 => format!("{}", hi + 1),
            _ => continue,
        };
        // The members of an optional table are set with their table.
        let set = match k.path {
            "sweep.reduction_range.min" => format!("sweep.reduction_range={{min={over}, max=1}}"),
            "sweep.reduction_range.max" => format!("sweep.reduction_range={{min=0.5, max={over}}}"),
            "sweep.random.count" => format!("sweep.random={{count={over}, min_factor=0.5}}"),
            "sweep.random.min_factor" => format!("sweep.random={{count=2, min_factor={over}}}"),
            p => format!("{p}={over}"),
        };
        let e = Scenario::defaults_with(std::slice::from_ref(&set))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&format!("{} ", k.path)) && e.contains("allowed"),
            "{set}: {e}"
        );
    }
}

/// Guards docs/scenario.md: its key table is the one the key table generates.
#[test]
fn docs_scenario_md_shows_the_key_table() {
    let doc = include_str!("../../docs/scenario.md");
    let (_, rest) = doc
        .split_once("<!-- keys:begin -->\n")
        .expect("docs/scenario.md has the keys:begin marker");
    let (committed, _) = rest
        .split_once("<!-- keys:end -->")
        .expect("docs/scenario.md has the keys:end marker");
    let generated = keys::docs_table();
    assert!(
        committed == generated,
        "docs/scenario.md's key table differs from src/scenario/table.rs; put this between the \
         markers:\n{generated}"
    );
}
