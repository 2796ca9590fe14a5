//! The types of the scenario's one declarative key table: a [`Key`] is a path with its [`Rule`]
//! (what it takes, its allowed range) and its meaning; key paths as steps ([`Seg`]). The list
//! itself is `table::KEYS`; the queries over it (the path lookup, the known keys, the "did you
//! mean" hints and docs/scenario.md's key table) are `keys.rs`. Rules between keys (a wheelbase
//! shorter than the carbody, a damper the model has) are code in `validate.rs`.

use toml_edit::{Item, Value};

use super::bounds::Lower;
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

/// Where a number may lie: above or from `lo` up to `hi` inclusive.
#[derive(Debug, Clone, Copy)]
pub struct Span {
    pub lo: Lower,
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
        lo: Lower::Above(lo),
        hi: Limit::Value(hi),
    }
}

/// lo <= value <= hi.
pub const fn from(lo: f64, hi: f64) -> Span {
    Span {
        lo: Lower::From(lo),
        hi: Limit::Value(hi),
    }
}

/// 0 <= value <= the value of `key`.
pub const fn up_to_key(key: &'static str) -> Span {
    Span {
        lo: Lower::From(0.0),
        hi: Limit::Key(key),
    }
}

impl std::fmt::Display for Span {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (lo, op) = (self.lo.value(), self.lo.op());
        match self.hi {
            Limit::Value(hi) => write!(f, "{lo} {op} value <= {hi}"),
            Limit::Key(k) => write!(f, "{lo} {op} value <= {k}"),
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

/// A short name of a TOML value's kind.
pub(super) fn kind_of(item: &Item) -> &'static str {
    match item {
        Item::None => "nothing",
        Item::Value(Value::String(_)) => "a string",
        Item::Value(Value::Integer(_) | Value::Float(_)) => "a number",
        Item::Value(Value::Boolean(_)) => "a boolean",
        Item::Value(Value::Datetime(_)) => "a date",
        Item::Value(Value::Array(_)) => "an array",
        Item::Value(Value::InlineTable(_)) | Item::Table(_) => "a table",
        Item::ArrayOfTables(_) => "an array of tables",
    }
}
