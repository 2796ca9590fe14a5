//! Reading a scenario: the TOML text parsed with its spans (`toml_edit`), the `--set` overrides
//! written into the document, the document read by serde through `serde_path_to_error`, and
//! every refusal worded from the key table: key path, value, what is allowed, and where the
//! value came from (`FILE line N` from the text's spans, or `--set ARG`).

use std::ops::Range;

use serde_path_to_error::Segment;
use toml_edit::{ImDocument, Item, Value};

use super::keys;
use super::schema::{kind_of, parse_path, show_path, Rule, Seg};
use super::set::apply_set;
use super::{dist, Scenario, ScenarioError};

/// Parses `text` (`origin` names it), applies the `--set` overrides, reads and validates.
pub(super) fn load(text: &str, origin: &str, sets: &[String]) -> Result<Scenario, ScenarioError> {
    let parsed = ImDocument::parse(text).map_err(|e| ScenarioError::Syntax {
        origin: origin.into(),
        message: e.message().to_string() + &span_line(text, e.span()),
    })?;
    let mut doc = parsed.clone().into_mut();
    let mut src = Sources {
        text,
        origin,
        file: parsed.as_item(),
        sets: Vec::new(),
    };
    for s in sets {
        src.sets.push((apply_set(&mut doc, s)?, s));
    }
    let de = toml_edit::de::Deserializer::from(doc.clone());
    let sc: Scenario =
        serde_path_to_error::deserialize(de).map_err(|e| src.refusal(doc.as_item(), &e))?;
    sc.validate().map_err(|e| src.locate(e))?;
    Ok(sc)
}

/// Where the values of the document came from.
struct Sources<'a> {
    text: &'a str,
    origin: &'a str,
    /// The document as the text has it, with its spans.
    file: &'a Item,
    /// Each `--set`'s key path and argument, in order.
    sets: Vec<(Vec<String>, &'a str)>,
}

impl Sources<'_> {
    /// A refusal of serde's, worded from the key table: the unknown key with a hint, or the
    /// key, its value in `doc` and what it allows, or the deserializer's own message.
    fn refusal(
        &self,
        doc: &Item,
        e: &serde_path_to_error::Error<toml_edit::de::Error>,
    ) -> ScenarioError {
        let segs: Vec<Seg> = e
            .path()
            .iter()
            .map_while(|s| match s {
                Segment::Map { key } => Some(Seg::Key(key.clone())),
                Segment::Seq { index } => Some(Seg::Index(*index)),
                _ => None,
            })
            .collect();
        let Some((key, n)) = keys::lookup(&segs) else {
            let typed = match segs.first() {
                Some(Seg::Key(k)) => k.clone(),
                _ => String::new(),
            };
            return ScenarioError::UnknownKey {
                origin: self.origin_of(&segs[..segs.len().min(1)]),
                hint: keys::hint("", "", &typed),
                key: typed,
            };
        };
        // A key that deny_unknown_fields refused: the table has none of that name there either.
        let unknown = match (&key.rule, &segs[n..]) {
            (Rule::Section | Rule::Table, [Seg::Key(k), ..]) => Some((n + 1, key.path.into(), k)),
            (Rule::Tables, [Seg::Index(_), Seg::Key(k), ..]) => {
                Some((n + 2, format!("{}[]", key.path), k))
            }
            _ => None,
        };
        if let Some((m, parent, typed)) = unknown {
            return ScenarioError::UnknownKey {
                origin: self.origin_of(&segs[..m]),
                key: show_path(&segs[..m]),
                hint: keys::hint(&parent, &show_path(&segs[..m - 1]), typed),
            };
        }
        let tells = key.rule.tells_refusals();
        let at = if tells { &segs[..n] } else { &segs[..] };
        let shown = show_path(at);
        let message = match item_at(doc, at) {
            Some(item) if at.len() == n && !key.rule.takes_kind_of(item) => {
                let (expected, allowed) = (key.rule.expected(&shown), key.rule.allowed());
                let (expected, allowed) = if allowed.starts_with(&expected) {
                    (allowed, String::new())
                } else if tells || matches!(key.rule, Rule::Dist(..)) {
                    (expected, format!(" (allowed: {allowed})"))
                } else {
                    (expected, String::new())
                };
                format!(
                    "{shown} = {}: expected {expected}, found {}{allowed}",
                    show_value(item),
                    kind_of(item)
                )
            }
            // A distribution's missing parameter is named as its key (`sweep.speed_kmh.max`).
            Some(item) if at.len() == n && matches!(key.rule, Rule::Dist(..)) => {
                match item.as_table_like().and_then(dist::missing_parameter) {
                    Some(p) => format!("{shown}.{p} = missing: {}", e.inner().message()),
                    None => format!("{shown} = {}: {}", show_value(item), e.inner().message()),
                }
            }
            Some(item) if tells => {
                format!(
                    "{shown} = {}: allowed: {}",
                    show_value(item),
                    key.rule.allowed()
                )
            }
            Some(item) => format!("{shown} = {}: {}", show_value(item), e.inner().message()),
            None => format!("{shown}: {}", e.inner().message()),
        };
        ScenarioError::Type {
            origin: self.origin_of(at),
            message,
        }
    }

    /// A refusal of [`Scenario::validate`] with where its key's value came from.
    fn locate(&self, e: ScenarioError) -> ScenarioError {
        match e {
            ScenarioError::Range { ref key, .. } => {
                let at = self.origin_of(&parse_path(key));
                ScenarioError::Located {
                    at,
                    error: Box::new(e),
                }
            }
            ScenarioError::UnknownKey { key, hint, .. } => ScenarioError::UnknownKey {
                origin: self.origin_of(&parse_path(&key)),
                key,
                hint,
            },
            e => e,
        }
    }

    /// Where the value at `at` came from: the last `--set` of it or of a table holding it,
    /// else the line of the text that holds it, else a `--set` of a key under it, else the
    /// line of the nearest table of the text that holds it.
    fn origin_of(&self, at: &[Seg]) -> String {
        let begins = |long: &[Seg], short: &[String]| {
            short.len() <= long.len()
                && short
                    .iter()
                    .zip(long)
                    .all(|(s, l)| matches!(l, Seg::Key(k) if k == s))
        };
        let set = |f: &dyn Fn(&[String]) -> bool| {
            self.sets
                .iter()
                .rev()
                .find(|(path, _)| f(path))
                .map(|(_, arg)| format!("--set {arg}"))
        };
        let line = |span: Range<usize>| {
            let n = self.text[..span.start.min(self.text.len())]
                .matches('\n')
                .count();
            format!("{} line {}", self.origin, n + 1)
        };
        if let Some(s) = set(&|path| begins(at, path)) {
            return s;
        }
        let (depth, span) = span_in(self.file, at);
        if let (true, Some(span)) = (depth == at.len(), span.clone()) {
            return line(span);
        }
        let under = |path: &[String]| {
            let segs: Vec<Seg> = path.iter().cloned().map(Seg::Key).collect();
            segs.starts_with(at)
        };
        if let Some(s) = set(&under) {
            return s;
        }
        match span {
            Some(span) if depth > 0 => line(span),
            _ => self.origin.to_string(),
        }
    }
}

/// How many steps of `at` the text holds, and the span of the deepest (its key's, where it
/// has one).
fn span_in(root: &Item, at: &[Seg]) -> (usize, Option<Range<usize>>) {
    let (mut item, mut span, mut depth) = (root, None, 0);
    for seg in at {
        let (next, s) = match seg {
            Seg::Key(k) => match item.as_table_like().and_then(|t| t.get_key_value(k)) {
                Some((key, it)) => (it, key.span().or_else(|| it.span())),
                None => break,
            },
            Seg::Index(i) => match item.get(*i) {
                Some(it) => (it, it.span()),
                None => break,
            },
        };
        item = next;
        depth += 1;
        span = s.or(span);
    }
    (depth, span)
}

/// The item at `at` in `root`.
fn item_at<'a>(root: &'a Item, at: &[Seg]) -> Option<&'a Item> {
    at.iter().try_fold(root, |item, seg| match seg {
        Seg::Key(k) => item.get(k.as_str()),
        Seg::Index(i) => item.get(*i),
    })
}

/// A value as a message shows it: as written, on one line.
fn show_value(item: &Item) -> String {
    let one_line = |mut v: Value| {
        v.decor_mut().clear();
        if v.to_string().contains('\n') {
            match &mut v {
                Value::Array(a) => a.fmt(),
                Value::InlineTable(t) => t.fmt(),
                _ => {}
            }
        }
        v.to_string()
    };
    match item {
        Item::None => String::new(),
        Item::Value(v) => one_line(v.clone()),
        Item::Table(t) => one_line(Value::InlineTable(t.clone().into_inline_table())),
        Item::ArrayOfTables(a) => one_line(Value::Array(a.clone().into_array())),
    }
}

/// " (line N)" of a syntax error's span.
fn span_line(text: &str, span: Option<Range<usize>>) -> String {
    match span {
        Some(r) => {
            let line = text[..r.start.min(text.len())].matches('\n').count() + 1;
            format!(" (line {line})")
        }
        None => String::new(),
    }
}
