//! `--set section.key=value`: one override parsed into the scenario document, and a value of
//! the wrong shape blamed on the override that brought it in.

use super::{check_types, hint, known_keys, Scenario, ScenarioError};

/// A value of the wrong shape (`track.sigma_band_m=[3.0]`) found when the document becomes a
/// [`Scenario`], blamed on the first `--set` that brings it in (naming its key) where the file
/// alone is well formed, else on the file.
pub(super) fn blame_type_error(
    text: &str,
    origin: &str,
    sets: &[String],
    e: &toml::de::Error,
) -> ScenarioError {
    let well_formed = |n: usize| -> bool {
        let Ok(mut doc) = text.parse::<toml::Table>() else {
            return false;
        };
        for s in &sets[..n] {
            if apply_set(&mut doc, s).is_err() {
                return false;
            }
        }
        check_types(&mut doc, origin).is_ok()
            && toml::Value::Table(doc).try_into::<Scenario>().is_ok()
    };
    if well_formed(0) {
        if let Some(n) = (1..=sets.len()).find(|&n| !well_formed(n)) {
            let key = sets[n - 1].split_once('=').map_or("", |(k, _)| k.trim());
            return ScenarioError::Set {
                arg: sets[n - 1].clone(),
                message: format!("{key}: {}", e.message()),
            };
        }
    }
    ScenarioError::Type {
        origin: origin.into(),
        message: e.message().to_string(),
    }
}

/// Parses a `--set section.key=value` argument into the document.
pub(super) fn apply_set(doc: &mut toml::Table, arg: &str) -> Result<(), ScenarioError> {
    let err = |m: &str| ScenarioError::Set {
        arg: arg.into(),
        message: m.into(),
    };
    let (key, raw) = arg
        .split_once('=')
        .ok_or_else(|| err("expected section.key=value"))?;
    let (sec, k) = key
        .trim()
        .split_once('.')
        .ok_or_else(|| err("the key must be section.key, e.g. track.sigma_mm"))?;
    let full = format!("{sec}.{k}");
    let spread_key = (sec == "sweep" && k.starts_with("spread.")) || sec == "features";
    if !spread_key && !known_keys().contains(&full) {
        return Err(ScenarioError::UnknownKey {
            origin: "--set".into(),
            key: full.clone(),
            hint: hint(&full),
        });
    }
    let raw = raw.trim();
    // An integer key given an integer TOML cannot hold (it would be read as a string).
    let digits = raw.strip_prefix(['-', '+']).unwrap_or(raw);
    let integer_key = || {
        toml::Value::try_from(Scenario::default())
            .ok()
            .and_then(|d| d.get(sec)?.get(k).map(toml::Value::is_integer))
            .unwrap_or(false)
    };
    let long_integer = !digits.is_empty()
        && digits.bytes().all(|b| b.is_ascii_digit())
        && raw.parse::<i64>().is_err();
    if long_integer && integer_key() {
        return Err(err(&format!(
            "{full} = {}: outside the integers a scenario holds ({} ..= {})",
            short_digits(raw),
            i64::MIN,
            i64::MAX
        )));
    }
    // A TOML value if it parses as one (a long integer for a real-valued key: that number),
    // else a bare string (e.g. QN1).
    let value = match format!("v = {raw}").parse::<toml::Table>() {
        Ok(mut t) => t.remove("v").expect("parsed key"),
        Err(_) if long_integer => toml::Value::Float(raw.parse::<f64>().unwrap_or(f64::INFINITY)),
        Err(_) => {
            if raw.is_empty() {
                return Err(err("empty value"));
            }
            toml::Value::String(raw.to_string())
        }
    };
    let section = doc
        .entry(sec.to_string())
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    let toml::Value::Table(t) = section else {
        return Err(err("section is not a table"));
    };
    if let Some(sub) = k.strip_prefix("spread.") {
        let spread = t
            .entry("spread".to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if let toml::Value::Table(st) = spread {
            st.insert(sub.to_string(), value);
        }
    } else {
        t.insert(k.to_string(), value);
    }
    Ok(())
}

/// A run of digits as written in a message: whole up to 24 digits, else its first and last.
fn short_digits(raw: &str) -> String {
    if raw.len() <= 24 {
        raw.to_string()
    } else {
        format!(
            "{}…{} ({} digits)",
            &raw[..8],
            &raw[raw.len() - 4..],
            raw.len()
        )
    }
}
