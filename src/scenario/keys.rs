//! Queries over the scenario's key table (`table::KEYS`): the key a path lies under
//! ([`lookup`]), the keys of a table ([`children`], [`known_keys`]), the "did you mean" hints
//! ([`hint`]) and the key table of docs/scenario.md ([`docs_table`]). From the table derive the
//! range checks of [`super::Scenario::validate`], the known keys and hints, and the docs.

use super::bounds::Bounds;
use super::schema::{Key, Limit, Rule, Seg, Span, Vals};
pub use super::table::KEYS;
use super::Scenario;

/// Whether the steps `segs` begin with the pattern `path` (`[]` any element, `*` any key).
fn pattern_prefix(path: &str, segs: &[Seg]) -> Option<usize> {
    let mut n = 0;
    for part in path.split('.') {
        let (name, elements) = match part.strip_suffix("[]") {
            Some(name) => (name, true),
            None => (part, false),
        };
        match segs.get(n) {
            Some(Seg::Key(k)) if name == "*" || k == name => n += 1,
            _ => return None,
        }
        if elements {
            match segs.get(n) {
                Some(Seg::Index(_)) => n += 1,
                _ => return None,
            }
        }
    }
    Some(n)
}

/// The key of the table that `segs` lies in or under, with how many steps it spans: the
/// longest match (`sweep.reduction_range.min` over `sweep.reduction_range`).
pub fn lookup(segs: &[Seg]) -> Option<(&'static Key, usize)> {
    KEYS.iter()
        .filter_map(|k| pattern_prefix(k.path, segs).map(|n| (k, n)))
        .max_by_key(|(_, n)| *n)
}

/// The key whose pattern is exactly `path`.
pub fn key(path: &str) -> Option<&'static Key> {
    KEYS.iter().find(|k| k.path == path)
}

/// The names of the keys directly under the pattern `parent` ("" for the sections).
pub fn children(parent: &str) -> Vec<&'static str> {
    KEYS.iter()
        .filter_map(|k| match parent {
            "" => (!k.path.contains('.')).then_some(k.path),
            p => k
                .path
                .strip_prefix(p)
                .and_then(|r| r.strip_prefix('.'))
                .filter(|r| !r.contains('.') && !r.contains('[')),
        })
        .collect()
}

/// Every known `section.key` (the table's keys without `[]` or `*`).
pub fn known_keys() -> Vec<String> {
    KEYS.iter()
        .filter(|k| k.path.contains('.') && !k.path.contains(['[', '*']))
        .map(|k| k.path.to_string())
        .collect()
}

/// The hint after "unknown key `…`": among the keys of the same table (`parent`, a pattern,
/// shown as `shown`), the key the typed one begins followed by a unit or qualifier
/// (`run.speed` → `run.speed_kmh`), else the closest by edit distance; failing both, the
/// section that does hold a key of that name (`track.realizations` → `[sweep]`).
pub fn hint(parent: &str, shown: &str, typed: &str) -> String {
    let names = children(parent);
    let full = |n: &str| match shown {
        "" => n.to_string(),
        s => format!("{s}.{n}"),
    };
    let extended = names
        .iter()
        .filter(|n| n.len() > typed.len() && n.starts_with(&format!("{typed}_")))
        .min_by_key(|n| n.len());
    let close = || {
        names
            .iter()
            .map(|n| (strsim::levenshtein(typed, n), n))
            .filter(|(d, _)| *d <= 2.max(typed.chars().count() / 3))
            .min_by_key(|(d, _)| *d)
            .map(|(_, n)| n)
    };
    if let Some(n) = extended.or_else(close) {
        return format!(" (did you mean `{}`?)", full(n));
    }
    // Only a section's own keys are suggested by spelling; the same name in another section is
    // named with that section, not offered as a near miss (`track.realizations` is not
    // `run.realization`).
    if !parent.is_empty() && !parent.contains('.') && shown == parent {
        if let Some(sec) = children("")
            .into_iter()
            .find(|s| *s != parent && children(s).contains(&typed))
        {
            return format!(" (`{typed}` is a key of [{sec}]: did you mean `{sec}.{typed}`?)");
        }
    }
    String::new()
}

/// The key table of docs/scenario.md: every key but the sections, with what it allows, its
/// default (as the defaults write it; — where they leave it out) and its meaning.
pub fn docs_table() -> String {
    let defaults = toml::Value::try_from(Scenario::default()).expect("defaults serialise");
    let mut out = String::from("| key | allowed | default | meaning |\n|---|---|---|---|\n");
    for k in KEYS.iter().filter(|k| !matches!(k.rule, Rule::Section)) {
        let default = k
            .path
            .split('.')
            .try_fold(&defaults, |v, part| v.get(part))
            .filter(|v| !v.is_table())
            .map_or("—".to_string(), |v| format!("`{v}`"));
        // Markdown would read `0.5*B11 + 0.5*B12` as emphasis.
        let text = |s: &str| s.replace('|', "\\|").replace('*', "\\*");
        out.push_str(&format!(
            "| `{}` | {} | {} | {} |\n",
            k.path,
            text(&k.rule.allowed()),
            default,
            text(k.doc)
        ));
    }
    out
}

/// A span's upper end can be another key's value, read through the table.
impl Span {
    /// The bounds, `hi` read from `sc` where it is another key's value.
    pub(super) fn resolve(&self, sc: &Scenario) -> Bounds {
        let hi = match self.hi {
            Limit::Value(x) => x,
            Limit::Key(k) => match key(k).map(|k| &k.rule) {
                Some(Rule::Number(_, get)) => match get(sc) {
                    Vals::One(Some(x)) => x.max(0.0),
                    _ => f64::INFINITY,
                },
                _ => f64::INFINITY,
            },
        };
        Bounds { lo: self.lo, hi }
    }
}
