//! `runs.csv`: reading, validation and classification of damping configurations.

use std::collections::HashMap;
use std::io::Read;
use std::path::Path;

use serde::Serialize;

use super::DetectError;

pub use crate::model::Damper;
use crate::runs_csv::FieldError;
pub use crate::runs_csv::{RunRow, LEADING_COLUMNS};

/// A whole `runs.csv`: point names and rows.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct RunTable {
    /// Measurement point names (the columns after `speed_kmh`).
    pub points: Vec<String>,
    /// The rows, in file order.
    pub rows: Vec<RunRow>,
}

/// What a damping configuration is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum ConfigKind {
    /// All four factors are 1.
    Healthy,
    /// Exactly one factor is below 1.
    Single {
        /// The damper with the reduced factor.
        damper: Damper,
        /// 1 − factor (rounded to 1e-12).
        reduction: f64,
    },
    /// Two or more factors below 1.
    Multi,
}

impl ConfigKind {
    /// Classify damping factors: c11, c12, c21, c22 and, where given, c31, c32, c41, c42
    /// ([`crate::runs_csv::RunRow::factors`]).
    pub fn classify(damping: &[f64]) -> ConfigKind {
        let reduced: Vec<Damper> = Damper::EVERY
            .into_iter()
            .take(damping.len())
            .filter(|d| damping[d.index()] < 1.0)
            .collect();
        match reduced.as_slice() {
            [] => ConfigKind::Healthy,
            [d] => ConfigKind::Single {
                damper: *d,
                reduction: round12(1.0 - damping[d.index()]),
            },
            _ => ConfigKind::Multi,
        }
    }

    /// The damper of a single-damper fault.
    pub fn damper(&self) -> Option<Damper> {
        match self {
            ConfigKind::Single { damper, .. } => Some(*damper),
            _ => None,
        }
    }

    /// The reduction of a single-damper fault.
    pub fn reduction(&self) -> Option<f64> {
        match self {
            ConfigKind::Single { reduction, .. } => Some(*reduction),
            _ => None,
        }
    }
}

/// Round to 1e-12 so that 1 − 0.9 reads 0.1 (a non-zero value never rounds to zero).
fn round12(x: f64) -> f64 {
    let r = (x * 1e12).round() / 1e12;
    if r == 0.0 {
        x
    } else {
        r
    }
}

/// A factor with two decimals when that is exact, else in full.
fn fmt_factor(f: f64) -> String {
    let short = format!("{f:.2}");
    if short.parse::<f64>().is_ok_and(|s| (s - f).abs() < 1e-9) {
        short
    } else {
        format!("{}", round12(f))
    }
}

/// Label of a configuration: `healthy`, `c11=0.50`, or `multi:c11=0.50,c22=0.75`.
pub fn config_label(damping: &[f64]) -> String {
    let parts: Vec<String> = Damper::EVERY
        .into_iter()
        .take(damping.len())
        .filter(|d| damping[d.index()] < 1.0)
        .map(|d| format!("{}={}", d.name(), fmt_factor(damping[d.index()])))
        .collect();
    match parts.len() {
        0 => "healthy".to_string(),
        1 => parts[0].clone(),
        _ => format!("multi:{}", parts.join(",")),
    }
}

/// Whom each row's per-vehicle baseline is drawn from: its vehicle, and where the table runs
/// both ways its vehicle in its own direction of travel (2·vehicle + 1 in reverse), so a
/// reversed section is never compared with the forward baseline (reversing the coach moves
/// ln(B11/B21) by several times a fault's signature).
pub fn baseline_keys(rows: &[RunRow]) -> Vec<u32> {
    let both = rows
        .iter()
        .any(|r| r.direction == crate::model::Direction::Reverse)
        && rows
            .iter()
            .any(|r| r.direction == crate::model::Direction::Forward);
    rows.iter()
        .map(|r| {
            if both {
                2 * r.vehicle + u32::from(r.direction == crate::model::Direction::Reverse)
            } else {
                r.vehicle
            }
        })
        .collect()
}

/// Read and validate a `runs.csv` file (see the module docs for the format).
///
/// Every malformed input is an error naming the file, the 1-based line and, where it applies, the
/// column and the offending text; no input makes this panic.
///
/// The file is streamed, not read whole: memory holds the rows, and a file over the table cap
/// (`RAILFAULT_MAX_TABLE_MIB`), a device, a NUL byte or a line over 16 MiB is
/// refused as soon as it is seen.
pub fn read_runs(path: &Path) -> Result<RunTable, DetectError> {
    let reader = open_table(path)?;
    let roles = Roles {
        correlations: &correlation_columns(path),
        labels: Labels::Required,
        only: None,
    };
    let (table, _) = parse_runs_with(reader, path, &roles)?;
    Ok(table)
}

/// `path` opened for [`parse_runs_with`], within the table cap, as a text stream.
fn open_table(path: &Path) -> Result<crate::files::CappedReader, DetectError> {
    let file = crate::files::open_capped(
        path,
        crate::files::max_table_bytes(),
        "a table (set RAILFAULT_MAX_TABLE_MIB to raise it)",
    )
    .map_err(|e| match e {
        crate::files::FileError::Io { source, .. } => DetectError::Io {
            path: path.to_path_buf(),
            source,
        },
        other => DetectError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::new(std::io::ErrorKind::InvalidData, strip(&other, path)),
        },
    })?;
    Ok(file)
}

/// Whether a table's rows must state their damping factors.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Labels {
    /// Every row states its factors: a sweep, which `roc`, `explore` and `study` learn from.
    Required,
    /// A row may leave every damping field empty: a measured row whose condition is not known,
    /// which `detect` scores but counts in no false-alarm rate or Pd.
    Optional,
}

/// Rows to score: a table whose rows may be unlabelled ([`Labels::Optional`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ScoredTable {
    /// The rows; an unlabelled row holds factors 1, which mean nothing.
    pub table: RunTable,
    /// Per row, whether its damping fields were given.
    pub labelled: Vec<bool>,
}

/// [`read_runs`] for rows a detector scores: a row whose damping fields are all empty is read
/// as unlabelled (not as healthy), and a config-0 row, the vehicle's known-healthy baseline,
/// must state its factors. Only the columns in `reads` (the detector's points) are kept and
/// checked as RMS values, or as correlations for those in `correlations` (the detector's, and
/// those a manifest.json beside `path` names); any other column need only be a finite number.
pub fn read_scored(
    path: &Path,
    reads: &[String],
    correlations: &[String],
) -> Result<ScoredTable, DetectError> {
    let reader = open_table(path)?;
    let mut all_correlations = correlation_columns(path);
    all_correlations.extend(correlations.iter().cloned());
    let roles = Roles {
        correlations: &all_correlations,
        labels: Labels::Optional,
        only: Some(reads),
    };
    let (table, labelled) = parse_runs_with(reader, path, &roles)?;
    Ok(ScoredTable { table, labelled })
}

/// The correlation columns a sweep's manifest.json beside `runs` names (none where there is
/// no manifest or it names none: measured data, earlier sweeps).
pub fn correlation_columns(runs: &Path) -> Vec<String> {
    let m = runs.with_file_name("manifest.json");
    let Ok(bytes) = crate::files::read_capped(&m, 1 << 20, "a manifest.json") else {
        return Vec::new();
    };
    serde_json::from_slice::<serde_json::Value>(&bytes)
        .ok()
        .and_then(|v| {
            v.get("correlations")?
                .as_array()?
                .iter()
                .map(|c| c.as_str().map(str::to_string))
                .collect()
        })
        .unwrap_or_default()
}

/// A correlation ρ on the scale the scores take: every score is linear in the ln of a column,
/// so a correlation column is held as e^{atanh ρ} (its ln is Fisher's z, unbounded and near
/// normal where an RMS's ln is), with |ρ| kept below 1 − 1e-12.
pub fn correlation_as_column(rho: f64) -> f64 {
    rho.clamp(-1.0 + 1e-12, 1.0 - 1e-12).atanh().exp()
}

/// `e`'s message without the leading path (the caller's error names it).
fn strip(e: &crate::files::FileError, path: &Path) -> String {
    let m = e.to_string();
    let prefix = format!("{}: ", path.display());
    m.strip_prefix(&prefix).map(str::to_string).unwrap_or(m)
}

impl RunTable {
    /// Refuses a table without healthy rows or without faulty ones (e.g. a healthy-only sweep):
    /// detection statistics compare the two, and would be NaN.
    pub fn require_healthy_and_faulty(&self, path: &Path) -> anyhow::Result<()> {
        let healthy = self
            .rows
            .iter()
            .filter(|r| ConfigKind::classify(&r.factors()) == ConfigKind::Healthy)
            .count();
        let (what, fix) = match (healthy, self.rows.len() - healthy) {
            (0, _) => ("no healthy rows (config 0)", "the sweep always has them"),
            (_, 0) => (
                "no faulty rows (every row is healthy)",
                "give the sweep dampers and reductions",
            ),
            _ => return Ok(()),
        };
        anyhow::bail!(
            "{}: {what}; the detection statistics compare healthy and faulty rows ({fix})",
            path.display()
        )
    }
}

/// [`read_runs`] on any reader; `path` is used in messages only.
#[cfg(test)]
pub(crate) fn parse_runs<R: Read>(reader: R, path: &Path) -> Result<RunTable, DetectError> {
    let roles = Roles {
        correlations: &[],
        labels: Labels::Required,
        only: None,
    };
    parse_runs_with(reader, path, &roles).map(|(t, _)| t)
}

/// How a table's columns and rows are read.
pub(crate) struct Roles<'a> {
    /// Value columns read as correlations (signed, held as [`correlation_as_column`]).
    pub correlations: &'a [String],
    /// Whether a row may leave its damping fields empty.
    pub labels: Labels,
    /// Where given, the value columns kept; the others need only be finite numbers.
    pub only: Option<&'a [String]>,
}

/// [`parse_runs`] with the columns and rows read as `roles` says; with, per row, whether it is
/// labelled.
pub(crate) fn parse_runs_with<R: Read>(
    reader: R,
    path: &Path,
    roles: &Roles,
) -> Result<(RunTable, Vec<bool>), DetectError> {
    let (correlations, labels) = (roles.correlations, roles.labels);
    let p = || path.to_path_buf();
    let mut rdr = crate::runs_csv::Table::new(reader);
    let table_error = |e: crate::runs_csv::TableError| match e {
        crate::runs_csv::TableError::Csv { line, source } => DetectError::Csv {
            path: p(),
            line,
            source,
        },
        crate::runs_csv::TableError::NotUtf8 { line, index } => DetectError::NotUtf8 {
            path: p(),
            line,
            index,
        },
    };
    let Some((header_line, names)) = rdr.header().map_err(table_error)? else {
        return Err(DetectError::NoHeader { path: p() });
    };
    // A table of an earlier version has no vehicle and payload columns: read it as one vehicle.
    let layout = crate::runs_csv::Layout::detect(&names).unwrap_or(crate::runs_csv::Layout::Fleet);
    let leading = layout.columns();
    for (i, &expected) in leading.iter().enumerate() {
        match names.get(i) {
            None => {
                return Err(DetectError::MissingColumn {
                    path: p(),
                    line: header_line,
                    index: i + 1,
                    expected,
                })
            }
            Some(found) if found != expected => {
                return Err(DetectError::MisnamedColumn {
                    path: p(),
                    line: header_line,
                    index: i + 1,
                    expected,
                    found: found.clone(),
                })
            }
            Some(_) => {}
        }
    }
    let points: Vec<String> = names[leading.len()..].to_vec();
    if points.is_empty() {
        return Err(DetectError::NoPoints {
            path: p(),
            line: header_line,
        });
    }
    let mut distinct = std::collections::HashSet::with_capacity(names.len());
    for (i, name) in names.iter().enumerate() {
        if name.is_empty() {
            return Err(DetectError::EmptyColumnName {
                path: p(),
                line: header_line,
                index: i + 1,
            });
        }
        if !distinct.insert(name.as_str()) {
            return Err(DetectError::DuplicateColumn {
                path: p(),
                line: header_line,
                column: name.clone(),
            });
        }
    }

    let ncols = names.len();
    let kept = |n: &String| roles.only.is_none_or(|only| only.contains(n));
    let correlation: Vec<bool> = points.iter().map(|n| correlations.contains(n)).collect();
    let signed: Vec<bool> = points
        .iter()
        .zip(&correlation)
        .map(|(n, &c)| c || !kept(n))
        .collect();
    let damping_cols: Vec<usize> = (0..leading.len())
        .filter(|&i| Damper::from_name(leading[i]).is_some())
        .collect();
    let mut rows = Vec::new();
    let mut labelled = Vec::new();
    let mut seen: HashMap<(u32, u64, u32), u64> = HashMap::new();
    let mut config_damping: HashMap<u32, ([f64; 8], u64)> = HashMap::new();
    let mut run_damping: HashMap<(u32, u64), ([f64; 8], u64)> = HashMap::new();
    while let Some(record) = rdr.next_record().map_err(table_error)? {
        let (line, mut text) = (record.line, record.fields);
        if text.len() != ncols {
            return Err(DetectError::FieldCount {
                path: p(),
                line,
                expected: ncols,
                found: text.len(),
            });
        }
        // A row with every damping field empty is unlabelled: read where `labels` allows it
        // (its factors then 1, standing for nothing), refused elsewhere; one with some empty
        // is refused at its first empty field below.
        let unlabelled =
            !damping_cols.is_empty() && damping_cols.iter().all(|&c| text[c].is_empty());
        if unlabelled {
            let config_zero = text[0].parse::<u32>() == Ok(0);
            let why = match labels {
                Labels::Required => Some(
                    "no damping factors (an unlabelled row): only `railfault detect` scores \
                     unlabelled rows; a table to learn from states every row's factors",
                ),
                Labels::Optional if config_zero => Some(
                    "config 0 is the vehicle's known-healthy baseline, yet its damping fields \
                     are empty: state them (1 = healthy) or give the row another config",
                ),
                Labels::Optional => None,
            };
            if let Some(why) = why {
                return Err(DetectError::Unlabelled {
                    path: p(),
                    line,
                    why,
                });
            }
            for &c in &damping_cols {
                text[c] = "1";
            }
        }
        let parsed =
            crate::runs_csv::parse_fields_in_signed(layout, &text, ncols - leading.len(), &signed);
        let row = parsed.map_err(|e| {
            let c = e.column().unwrap_or(0);
            let (column, text) = (names[c].clone(), text[c].to_string());
            match e {
                FieldError::Count { expected, found } => DetectError::FieldCount {
                    path: p(),
                    line,
                    expected,
                    found,
                },
                FieldError::Integer { .. } => DetectError::BadInteger {
                    path: p(),
                    line,
                    column,
                    text,
                },
                FieldError::Number { .. } if text.is_empty() && damping_cols.contains(&c) => {
                    DetectError::PartlyLabelled {
                        path: p(),
                        line,
                        column,
                    }
                }
                FieldError::Number { .. } => DetectError::BadNumber {
                    path: p(),
                    line,
                    column,
                    text,
                },
                FieldError::Negative { .. } => DetectError::Negative {
                    path: p(),
                    line,
                    column,
                    text,
                },
                FieldError::Damping { .. } => DetectError::DampingOutOfRange {
                    path: p(),
                    line,
                    column,
                    text,
                },
                FieldError::Direction { .. } => DetectError::BadDirection {
                    path: p(),
                    line,
                    column,
                    text,
                },
            }
        })?;
        let (config, realization, window, damping) =
            (row.config, row.realization, row.window, row.factors());
        if let Some(&first_line) = seen.get(&(config, realization, window)) {
            return Err(DetectError::DuplicateRow {
                path: p(),
                line,
                first_line,
                config,
                realization,
                window,
            });
        }
        seen.insert((config, realization, window), line);
        let mut row = row;
        for (v, &s) in row.rms.iter_mut().zip(&correlation) {
            if s {
                *v = correlation_as_column(*v);
            }
        }
        if unlabelled {
            rows.push(row);
            labelled.push(false);
            continue;
        }
        // A configuration's rows share their factors, except one whose reduction is drawn per
        // run: its runs reduce the same single damper, each by its own amount.
        match config_damping.get(&config) {
            Some(&(d, first_line)) if d != damping => {
                let same_damper = match (ConfigKind::classify(&d), ConfigKind::classify(&damping)) {
                    (
                        ConfigKind::Single { damper: a, .. },
                        ConfigKind::Single { damper: b, .. },
                    ) => a == b,
                    _ => false,
                };
                let run_first = run_damping.get(&(config, realization));
                if !same_damper || run_first.is_some_and(|&(rd, _)| rd != damping) {
                    return Err(DetectError::InconsistentConfig {
                        path: p(),
                        line,
                        first_line: run_first.map_or(first_line, |&(_, l)| l),
                        config,
                    });
                }
            }
            Some(_) => {}
            None => {
                config_damping.insert(config, (damping, line));
            }
        }
        run_damping
            .entry((config, realization))
            .or_insert((damping, line));
        rows.push(row);
        labelled.push(true);
    }
    if rows.is_empty() {
        return Err(DetectError::Empty { path: p() });
    }
    let table = RunTable { points, rows };
    let table = match roles.only {
        Some(only) => {
            let keep: Vec<&str> = only.iter().map(String::as_str).collect();
            super::keep_points(table, &keep)
        }
        None => table,
    };
    Ok((table, labelled))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    const HEADER: &str =
        "config,realization,window,c11,c12,c21,c22,sigma_mm,speed_kmh,B1,B2,Bw1,Bw2";

    fn valid() -> String {
        let mut s = format!("{HEADER}\n");
        for config in 0..2u32 {
            let c11 = if config == 0 { "1" } else { "0.5" };
            for real in 0..4 {
                s += &format!("{config},{real},0,{c11},1,1,1,1.4,137,1.68,1.55,3.1,3.0\n");
            }
        }
        s
    }

    fn parse(text: &str) -> Result<RunTable, DetectError> {
        parse_runs(text.as_bytes(), Path::new("runs.csv"))
    }

    /// The 1-based line of a malformed-row error.
    fn line_of(e: &DetectError) -> u64 {
        match e {
            DetectError::FieldCount { line, .. }
            | DetectError::BadInteger { line, .. }
            | DetectError::BadNumber { line, .. }
            | DetectError::Negative { line, .. }
            | DetectError::DampingOutOfRange { line, .. }
            | DetectError::DuplicateRow { line, .. }
            | DetectError::InconsistentConfig { line, .. }
            | DetectError::MissingColumn { line, .. }
            | DetectError::MisnamedColumn { line, .. }
            | DetectError::NoPoints { line, .. } => *line,
            other => panic!("unexpected error kind: {other}"),
        }
    }

    /// Replace field `col` of data row `row` (0-based; line = row + 2).
    fn with_field(row: usize, col: usize, value: &str) -> String {
        let mut lines: Vec<String> = valid().lines().map(str::to_string).collect();
        let mut fields: Vec<&str> = lines[row + 1].split(',').collect();
        fields[col] = value;
        lines[row + 1] = fields.join(",");
        lines.join("\n") + "\n"
    }

    #[test]
    fn valid_file_parses() {
        let t = parse(&valid()).unwrap();
        assert_eq!(t.points, ["B1", "B2", "Bw1", "Bw2"]);
        assert_eq!(t.rows.len(), 8);
        assert_eq!(t.rows[5].damping, [0.5, 1.0, 1.0, 1.0]);
        assert_eq!(t.rows[5].rms, [1.68, 1.55, 3.1, 3.0]);
        assert_eq!(t.rows[5].realization, 1);
    }

    #[test]
    fn missing_file_is_an_io_error_naming_the_file() {
        let e = read_runs(Path::new("/nonexistent/dir/runs.csv")).unwrap_err();
        assert!(matches!(e, DetectError::Io { .. }));
        assert!(e.to_string().contains("/nonexistent/dir/runs.csv"), "{e}");
    }

    #[test]
    fn header_errors() {
        let e = parse("").unwrap_err();
        assert!(matches!(e, DetectError::NoHeader { .. }), "{e}");
        let e = parse("config,realization\n0,0\n").unwrap_err();
        assert!(
            matches!(
                e,
                DetectError::MissingColumn {
                    index: 3,
                    expected: "vehicle",
                    ..
                }
            ),
            "{e}"
        );
        let e = parse(&valid().replacen("realization", "realisation", 1)).unwrap_err();
        assert!(
            matches!(&e, DetectError::MisnamedColumn { index: 2, found, .. } if found == "realisation"),
            "{e}"
        );
        assert_eq!(line_of(&e), 1);
        let e =
            parse("config,realization,window,c11,c12,c21,c22,sigma_mm,speed_kmh\n").unwrap_err();
        assert!(matches!(e, DetectError::NoPoints { line: 1, .. }), "{e}");
        let e = parse(&valid().replacen("Bw1,Bw2", "Bw1,Bw1", 1)).unwrap_err();
        assert!(matches!(e, DetectError::DuplicateColumn { .. }), "{e}");
        let e = parse(&format!("{HEADER}\n")).unwrap_err();
        assert!(matches!(e, DetectError::Empty { .. }), "{e}");
    }

    #[test]
    fn row_errors_carry_line_column_and_text() {
        // Truncated last line (data row 7 = line 9).
        let mut t = valid();
        t.truncate(t.len() - 9);
        let e = parse(&t).unwrap_err();
        assert!(
            matches!(
                e,
                DetectError::FieldCount {
                    line: 9,
                    expected: 13,
                    found: 11,
                    ..
                }
            ),
            "{e}"
        );

        let e = parse(&with_field(2, 10, "abc")).unwrap_err();
        assert!(
            matches!(&e, DetectError::BadNumber { line: 4, column, text, .. } if column == "B2" && text == "abc"),
            "{e}"
        );
        let e = parse(&with_field(5, 11, "nan")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "runs.csv line 7: column \"Bw1\": \"nan\" is not a finite number"
        );
        let e = parse(&with_field(0, 12, "inf")).unwrap_err();
        assert!(matches!(e, DetectError::BadNumber { line: 2, .. }), "{e}");
        let e = parse(&with_field(3, 9, "-0.1")).unwrap_err();
        assert!(
            matches!(&e, DetectError::Negative { line: 5, column, .. } if column == "B1"),
            "{e}"
        );
        let e = parse(&with_field(6, 4, "1.2")).unwrap_err();
        assert!(
            matches!(&e, DetectError::DampingOutOfRange { line: 8, column, .. } if column == "c12"),
            "{e}"
        );
        let e = parse(&with_field(6, 3, "-0.5")).unwrap_err();
        assert!(
            matches!(e, DetectError::DampingOutOfRange { line: 8, .. }),
            "{e}"
        );
        let e = parse(&with_field(1, 0, "x1")).unwrap_err();
        assert!(matches!(e, DetectError::BadInteger { line: 3, .. }), "{e}");
        let e = parse(&with_field(1, 1, "0")).unwrap_err();
        assert!(
            matches!(
                e,
                DetectError::DuplicateRow {
                    line: 3,
                    first_line: 2,
                    ..
                }
            ),
            "{e}"
        );
        let e = parse(&with_field(1, 3, "0.9")).unwrap_err();
        assert!(
            matches!(
                e,
                DetectError::InconsistentConfig {
                    line: 3,
                    first_line: 2,
                    ..
                }
            ),
            "{e}"
        );
        // Every row error's message names the file and the same line as the variant.
        for (e, line) in [
            (parse(&with_field(2, 10, "abc")).unwrap_err(), 4),
            (parse(&with_field(3, 9, "-0.1")).unwrap_err(), 5),
            (parse(&with_field(6, 4, "1.2")).unwrap_err(), 8),
            (parse(&t).unwrap_err(), 9),
        ] {
            assert_eq!(line_of(&e), line);
            let msg = e.to_string();
            assert!(msg.starts_with(&format!("runs.csv line {line}: ")), "{msg}");
        }
    }

    /// A table to score: unlabelled rows (every damping field empty) read and flagged, a
    /// correlation column the roles name read as e^{atanh ρ}, an unread column only checked to
    /// be a number and dropped; the same rows refused where labels are required.
    #[test]
    fn rows_to_score_may_be_unlabelled_and_carry_unread_columns() {
        let text = "config,realization,window,c11,c12,c21,c22,sigma_mm,speed_kmh,B1,r,x\n\
                    0,0,0,1,1,1,1,1.7,137,1.5,-0.5,-3\n\
                    1,0,0,,,,,1.7,137,1.25,0.25,-2\n";
        let (correlations, only) = (vec!["r".to_string()], vec!["B1".to_string(), "r".into()]);
        let roles = Roles {
            correlations: &correlations,
            labels: Labels::Optional,
            only: Some(&only),
        };
        let (t, labelled) = parse_runs_with(text.as_bytes(), Path::new("m.csv"), &roles).unwrap();
        assert_eq!(labelled, [true, false]);
        assert_eq!(t.points, ["B1", "r"]);
        assert_eq!(t.rows[1].rms[0], 1.25);
        // e^{atanh 0.25} = √((1 + ρ)/(1 − ρ)).
        assert!((t.rows[1].rms[1] - (1.25f64 / 0.75).sqrt()).abs() < 1e-15);
        let required = Roles {
            labels: Labels::Required,
            ..roles
        };
        let e = parse_runs_with(text.as_bytes(), Path::new("m.csv"), &required).unwrap_err();
        assert!(matches!(e, DetectError::Unlabelled { line: 3, .. }), "{e}");
        // A baseline row must be labelled; a row with some factors only is refused.
        let base = text.replace("\n0,0,0,1,1,1,1,", "\n0,0,0,,,,,");
        let e = parse_runs_with(base.as_bytes(), Path::new("m.csv"), &roles).unwrap_err();
        assert!(matches!(e, DetectError::Unlabelled { line: 2, .. }), "{e}");
        let partly = text.replace("1,0,0,,,,,", "1,0,0,1,,1,1,");
        let e = parse_runs_with(partly.as_bytes(), Path::new("m.csv"), &roles).unwrap_err();
        assert!(
            matches!(&e, DetectError::PartlyLabelled { line: 3, column, .. } if column == "c12"),
            "{e}"
        );
    }

    #[test]
    fn classification_and_labels() {
        assert_eq!(ConfigKind::classify(&[1.0; 4]), ConfigKind::Healthy);
        assert_eq!(
            ConfigKind::classify(&[1.0, 1.0, 0.9, 1.0]),
            ConfigKind::Single {
                damper: Damper::C21,
                reduction: 0.1
            }
        );
        assert_eq!(
            ConfigKind::classify(&[0.5, 1.0, 1.0, 0.75]),
            ConfigKind::Multi
        );
        assert_eq!(
            config_label(&[0.5, 1.0, 1.0, 0.75]),
            "multi:c11=0.50,c22=0.75"
        );
        assert_eq!(config_label(&[1.0, 0.0, 1.0, 1.0]), "c12=0.00");
        assert_eq!(config_label(&[1.0; 4]), "healthy");
        assert_eq!(config_label(&[1.0, 1.0, 1.0, 0.125]), "c22=0.125");
    }

    /// Random byte edits of a valid file: the reader returns Ok or Err, never panics.
    #[test]
    fn random_mutations_never_panic() {
        let base = valid().into_bytes();
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let alphabet = b"0123456789.,-+eEinfa\"\n\r \xff\xef";
        let mut n_ok = 0;
        for _ in 0..3000 {
            let mut bytes = base.clone();
            for _ in 0..rng.gen_range(1..4) {
                let len = bytes.len();
                let at = rng.gen_range(0..len.max(1));
                let byte = if rng.gen_bool(0.5) {
                    alphabet[rng.gen_range(0..alphabet.len())]
                } else {
                    rng.gen()
                };
                match rng.gen_range(0..4) {
                    0 if len > 0 => bytes[at.min(len - 1)] = byte,
                    1 => bytes.insert(at.min(len), byte),
                    2 if len > 0 => {
                        bytes.remove(at.min(len - 1));
                    }
                    _ => bytes.truncate(at),
                }
            }
            if parse_runs(bytes.as_slice(), Path::new("runs.csv")).is_ok() {
                n_ok += 1;
            }
        }
        // Some edits (e.g. a digit changed inside an RMS value) leave a valid file.
        assert!(n_ok > 0);
    }
}
