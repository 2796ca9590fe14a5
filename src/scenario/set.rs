//! `--set section.key=value`: one override written into the scenario document (a
//! `toml_edit::DocumentMut`, so every other key keeps its place and the file's lines still
//! name them). The key is a path of any depth (`sweep.spread.bogie_mass`,
//! `sweep.speed_kmh.max` inside a distribution table); the value is a TOML value, or where it
//! does not parse as one, the text as a string (`track.quality=QN1`,
//! `features.roll1=B11 - B12`).

use toml_edit::{DocumentMut, Item, Value};

use super::keys;
use super::schema::{kind_of, Rule, Seg};
use super::ScenarioError;

/// Writes the override `arg` into `doc`; returns the key path it set.
pub(super) fn apply_set(doc: &mut DocumentMut, arg: &str) -> Result<Vec<String>, ScenarioError> {
    let err = |m: String| ScenarioError::Set {
        arg: arg.into(),
        message: m,
    };
    let (key, raw) = arg
        .split_once('=')
        .ok_or_else(|| err("expected section.key=value".into()))?;
    let path: Vec<String> = key.split('.').map(|k| k.trim().to_string()).collect();
    if path.len() < 2 || path.iter().any(String::is_empty) {
        return Err(err(
            "the key must be section.key, e.g. track.sigma_mm".into()
        ));
    }
    let full = path.join(".");
    let raw = raw.trim();
    if raw.is_empty() {
        return Err(err("empty value".into()));
    }
    let value = match parse_value(raw) {
        Some(v) => v,
        // An integer TOML cannot hold: out of range for a whole-number key, else that number.
        None if is_long_integer(raw) => {
            let segs: Vec<Seg> = path.iter().cloned().map(Seg::Key).collect();
            match keys::lookup(&segs) {
                Some((k, n)) if n == segs.len() && matches!(k.rule, Rule::Whole(..)) => {
                    return Err(err(format!(
                        "{full} = {}: out of range for a whole number; allowed: {}",
                        short_digits(raw),
                        k.rule.allowed()
                    )))
                }
                _ => Value::from(raw.parse::<f64>().unwrap_or(f64::INFINITY)),
            }
        }
        None => Value::from(raw),
    };
    let (last, parents) = path.split_last().expect("two keys or more");
    let mut table = doc.as_table_mut() as &mut dyn toml_edit::TableLike;
    for (depth, k) in parents.iter().enumerate() {
        if table.get(k).is_none() {
            table.insert(k, Item::Table(toml_edit::Table::new()));
        }
        let item = table.get_mut(k).expect("just inserted");
        let kind = kind_of(item);
        table = item.as_table_like_mut().ok_or_else(|| {
            err(format!(
                "{} is {kind} in the scenario, not a table: set it whole",
                path[..=depth].join(".")
            ))
        })?;
    }
    table.insert(last, Item::Value(value));
    Ok(path)
}

/// `raw` as a TOML value, if it is exactly one.
fn parse_value(raw: &str) -> Option<Value> {
    let doc: DocumentMut = format!("v = {raw}").parse().ok()?;
    if doc.len() != 1 {
        return None;
    }
    let mut v = doc.get("v")?.as_value()?.clone();
    v.decor_mut().clear();
    Some(v)
}

/// Whether `raw` is a (signed) run of digits that an i64, and so TOML, cannot hold.
fn is_long_integer(raw: &str) -> bool {
    let digits = raw.strip_prefix(['-', '+']).unwrap_or(raw);
    !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()) && raw.parse::<i64>().is_err()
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
