//! The scenario's one declarative key table ([`KEYS`], listed in `scenario/table.rs`): every key
//! path with its rule (what it takes, its allowed range) and its meaning. From it derive the
//! range checks of [`super::Scenario::validate`], the known keys and the "did you mean" hints,
//! the wording of a refusal serde raised, and the key table of docs/scenario.md
//! ([`docs_table`]).
//!
//! Owns the rules' types, their texts, the path lookup and the hints; the list itself is in
//! `table.rs`. Rules between keys (a wheelbase shorter than the carbody, a damper the model
//! has) are code beside it, in `validate.rs`.

use toml_edit::Item;

pub use super::table::KEYS;
use super::{Dist, Scenario};

/// One key of the scenario: a path such as `run.speed_kmh`, `sweep.configs[].c11` (every
/// element of an array of tables) or `sweep.spread.*` (any key of that table).
#[derive(Debug)]
pub struct Key {
    pub path: &'static str,
    pub rule: Rule,
    /// What it means, with its unit (docs/scenario.md).
    pub doc: &'static str,
}

/// What a key takes. The numeric rules carry the reader of the value they check.
#[derive(Debug)]
pub enum Rule {
    /// A section: `[track]`.
    Section,
    /// A number in the span (one per element or key where the path has `[]` or `*`).
    Number(Span, fn(&Scenario) -> Vals),
    /// A whole number in lo ..= hi (absent: not checked).
    Whole(u64, u64, fn(&Scenario) -> Option<u64>),
    /// `[min, max]`, both in the span, min < max.
    Band(Span, fn(&Scenario) -> [f64; 2]),
    /// A list of numbers, each in the span and given once.
    Numbers(Span, fn(&Scenario) -> &[f64]),
    /// A number or a distribution whose draws stay in the span (absent: not checked).
    Dist(Span, fn(&Scenario) -> Option<&Dist>),
    /// One of these strings.
    Choice(&'static [&'static str]),
    /// A model: 15, 20 or 25, as a number or a string.
    Model,
    Bool,
    /// A list of damper names, each once, those of the rear bogie with the 25-DOF model only.
    Dampers,
    /// A table of the keys listed under it.
    Table,
    /// An array of tables of the keys listed under it (`[[sweep.configs]]`).
    Tables,
    /// A table of `[vehicle]` keys.
    Spread,
    /// A named feature: an expression or a feature table.
    Feature,
}

/// The values a [`Rule::Number`] checks: one (absent: not checked), one per array element, or
/// one per key of a table.
pub enum Vals {
    One(Option<f64>),
    Each(Vec<f64>),
    Named(Vec<(String, f64)>),
}

/// Where a number may lie: above `lo` (from it, where `lo_closed`) up to `hi` inclusive.
#[derive(Debug, Clone, Copy)]
pub struct Span {
    pub lo: f64,
    pub lo_closed: bool,
    pub hi: Limit,
}

/// The upper end of a [`Span`]: a number, or the value of another key.
#[derive(Debug, Clone, Copy)]
pub enum Limit {
    Value(f64),
    Key(&'static str),
}

/// lo < value <= hi.
pub const fn above(lo: f64, hi: f64) -> Span {
    Span {
        lo,
        lo_closed: false,
        hi: Limit::Value(hi),
    }
}

/// lo <= value <= hi.
pub const fn from(lo: f64, hi: f64) -> Span {
    Span {
        lo,
        lo_closed: true,
        hi: Limit::Value(hi),
    }
}

/// 0 <= value <= the value of `key`.
pub const fn up_to_key(key: &'static str) -> Span {
    Span {
        lo: 0.0,
        lo_closed: true,
        hi: Limit::Key(key),
    }
}

impl Span {
    /// (lo, lo_closed, hi) with `hi` read from `sc` where it is another key's value.
    pub(super) fn resolve(&self, sc: &Scenario) -> (f64, bool, f64) {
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
        (self.lo, self.lo_closed, hi)
    }
}

impl std::fmt::Display for Span {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let op = if self.lo_closed { "<=" } else { "<" };
        match self.hi {
            Limit::Value(hi) => write!(f, "{} {op} value <= {hi}", self.lo),
            Limit::Key(k) => write!(f, "{} {op} value <= {k}", self.lo),
        }
    }
}

impl Rule {
    /// The kind of TOML value the key takes, for "expected …, found …".
    pub fn expected(&self, path: &str) -> String {
        match self {
            Rule::Section => format!("a table ([{path}])"),
            Rule::Number(..) => "a number".into(),
            Rule::Whole(..) => "a whole number".into(),
            Rule::Band(..) => "two numbers [min, max]".into(),
            Rule::Numbers(..) => "a list of numbers".into(),
            Rule::Dist(..) => super::dist::SYNTAX.into(),
            Rule::Choice(_) => "a string".into(),
            Rule::Model => "a number or a string".into(),
            Rule::Bool => "a boolean".into(),
            Rule::Dampers => "a list of damper names".into(),
            Rule::Table | Rule::Spread => "a table".into(),
            Rule::Tables => "an array of tables".into(),
            Rule::Feature => format!(
                "a string ({}) or a table ({})",
                super::features::SYNTAX,
                super::features::TABLE_SYNTAX
            ),
        }
    }

    /// What the key allows (messages and docs/scenario.md).
    pub fn allowed(&self) -> String {
        let words = |w: &[&str]| {
            let quoted: Vec<String> = w.iter().map(|w| format!("\"{w}\"")).collect();
            match quoted.split_last() {
                Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
                _ => quoted.join(""),
            }
        };
        match self {
            Rule::Section => "a table of the keys below".into(),
            Rule::Number(s, _) => s.to_string(),
            Rule::Whole(lo, hi, _) => format!("a whole number {lo} ..= {hi}"),
            Rule::Band(s, _) => format!("[min, max] with min < max, each {s}"),
            Rule::Numbers(s, _) => format!("each {s}, each at most once"),
            Rule::Dist(s, _) => format!("a number or a distribution, every draw {s}"),
            Rule::Choice(w) => words(w),
            Rule::Model => "15, 20 or 25 (or \"15\", \"20\", \"25\")".into(),
            Rule::Bool => "true or false".into(),
            Rule::Dampers => "names among c11, c12, c21, c22 (and c31, c32, c41, c42 with \
                              sweep.model = \"25\"), each at most once"
                .into(),
            Rule::Table => "a table of the keys below".into(),
            Rule::Tables => "tables of the keys below".into(),
            Rule::Spread => "[vehicle] key = fraction, as below".into(),
            Rule::Feature => format!(
                "{} or {}",
                super::features::SYNTAX,
                super::features::TABLE_SYNTAX
            ),
        }
    }

    /// Whether a refusal of this key is told by the rule itself (the key's whole value and
    /// what it allows), not by the deserializer's own message (distributions, features and
    /// tables say which sub-key is wrong and why).
    pub(super) fn tells_refusals(&self) -> bool {
        matches!(
            self,
            Rule::Number(..)
                | Rule::Whole(..)
                | Rule::Band(..)
                | Rule::Numbers(..)
                | Rule::Choice(_)
                | Rule::Model
                | Rule::Bool
                | Rule::Dampers
        )
    }

    /// Whether a TOML value of `item`'s kind is the kind this key takes (so a refusal is of
    /// its value, not its type).
    pub(super) fn takes_kind_of(&self, item: &Item) -> bool {
        let number = item.is_integer() || item.is_float();
        let table = item.is_table_like();
        match self {
            Rule::Number(..) | Rule::Whole(..) => number,
            Rule::Band(..) | Rule::Numbers(..) | Rule::Dampers => item.is_array(),
            Rule::Dist(..) => number || table,
            Rule::Choice(_) => item.is_str(),
            Rule::Model => number || item.is_str(),
            Rule::Bool => item.is_bool(),
            Rule::Section | Rule::Table | Rule::Spread => table,
            Rule::Tables => item.is_array_of_tables() || item.is_array(),
            Rule::Feature => item.is_str() || table,
        }
    }
}

/// One step of a key path: a key of a table or an element of an array.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Seg {
    Key(String),
    Index(usize),
}

/// `sweep.configs[0].c11` as steps.
pub fn parse_path(path: &str) -> Vec<Seg> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let (name, mut rest) = part.split_once('[').map_or((part, ""), |(n, r)| (n, r));
        out.push(Seg::Key(name.to_string()));
        while let Some((i, r)) = rest.split_once(']') {
            if let Ok(i) = i.parse() {
                out.push(Seg::Index(i));
            }
            rest = r.strip_prefix('[').unwrap_or(r);
        }
    }
    out
}

/// Steps written as a path: `sweep.configs[0].c11`.
pub fn show_path(segs: &[Seg]) -> String {
    let mut out = String::new();
    for s in segs {
        match s {
            Seg::Key(k) if out.is_empty() => out.push_str(k),
            Seg::Key(k) => {
                out.push('.');
                out.push_str(k);
            }
            Seg::Index(i) => out.push_str(&format!("[{i}]")),
        }
    }
    out
}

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
