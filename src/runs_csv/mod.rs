//! The runs.csv schema: its columns, header and row type, with the one row formatter (used by
//! the sweep) and the one row parser (used by resume, merge and the detection reader).
//!
//! A row is one window of one run: `config,realization,vehicle,window,c11,c12,c21,c22,sigma_mm,
//! speed_kmh,payload_kg`, then the measured RMS at every measurement point (m/s²: the sensor's
//! gain and noise applied). Numbers are written in Rust's shortest round-trip form, so a row read
//! back is bit-identical to the one written. Tables of earlier versions, without `vehicle` and
//! `payload_kg` ([`Layout::Legacy`]), are still read (vehicle 0, no payload). A sweep of the
//! 25-DOF model or one that runs in reverse writes [`Layout::Directed`]: a `direction` column
//! (`forward` / `reverse`) after `window` and the rear bogie's dampers c31, c32, c41, c42 after
//! c22; the other layouts read as forward with the rear dampers at 1.
//!
//! Beside it, covariance.csv ([`COVARIANCE_FILE`]) holds per row the measured window covariance
//! of every pair of points (`config,realization,vehicle,window,cov_<i>_<j>…`), from which the
//! RMS of any linear combination of points follows; runs.csv's columns after the points are the
//! scenario's named features, computed from it.
//!
//! Every table is read through [`reader::Table`], so a sweep's resume, a merge and the
//! detection reader accept the same files.
//!
//! Must not: know where the rows come from (sweep, merge, measured data) or what they are used
//! for.

use std::fmt::Write as _;

pub mod reader;
pub use reader::{Record, Table, TableError, MAX_LINE_BYTES};

use serde::Serialize;

use crate::model::Direction;

/// The leading columns of runs.csv, in order; every later column is a measurement point or a
/// named feature (an RMS in m/s² either way).
pub const LEADING_COLUMNS: [&str; 11] = [
    "config",
    "realization",
    "vehicle",
    "window",
    "c11",
    "c12",
    "c21",
    "c22",
    "sigma_mm",
    "speed_kmh",
    "payload_kg",
];

/// The leading columns of runs.csv before the fleet (no vehicle, no payload).
pub const LEGACY_COLUMNS: [&str; 9] = [
    "config",
    "realization",
    "window",
    "c11",
    "c12",
    "c21",
    "c22",
    "sigma_mm",
    "speed_kmh",
];

/// The leading columns of a table with the direction of travel and all eight primary dampers.
pub const DIRECTED_COLUMNS: [&str; 16] = [
    "config",
    "realization",
    "vehicle",
    "window",
    "direction",
    "c11",
    "c12",
    "c21",
    "c22",
    "c31",
    "c32",
    "c41",
    "c42",
    "sigma_mm",
    "speed_kmh",
    "payload_kg",
];

/// Which leading columns a table has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// [`LEADING_COLUMNS`] (what railfault writes for a forward sweep of the 15- or 20-DOF
    /// model).
    Fleet,
    /// [`LEGACY_COLUMNS`] (tables of earlier versions).
    Legacy,
    /// [`DIRECTED_COLUMNS`] (a sweep of the 25-DOF model, or one that runs in reverse).
    Directed,
}

impl Layout {
    /// The leading column names.
    pub fn columns(self) -> &'static [&'static str] {
        match self {
            Layout::Fleet => &LEADING_COLUMNS,
            Layout::Legacy => &LEGACY_COLUMNS,
            Layout::Directed => &DIRECTED_COLUMNS,
        }
    }
    /// The layout whose leading columns begin `names`, if any.
    pub fn detect<S: AsRef<str>>(names: &[S]) -> Option<Layout> {
        [Layout::Directed, Layout::Fleet, Layout::Legacy]
            .into_iter()
            .find(|l| {
                l.columns().len() <= names.len()
                    && l.columns().iter().zip(names).all(|(a, b)| *a == b.as_ref())
            })
    }
}

/// The header line of a [`Layout::Fleet`] runs.csv for `points`, with its newline.
pub fn header<S: AsRef<str>>(points: &[S]) -> String {
    header_in(Layout::Fleet, points)
}

/// The header line of a `layout` runs.csv for `points`, with its newline.
pub fn header_in<S: AsRef<str>>(layout: Layout, points: &[S]) -> String {
    let mut cols: Vec<&str> = layout.columns().to_vec();
    cols.extend(points.iter().map(|p| p.as_ref()));
    cols.join(",") + "\n"
}

/// One row of runs.csv: one window of one track realization under one damping configuration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunRow {
    /// Damping configuration id.
    pub config: u32,
    /// Track realization index.
    pub realization: u64,
    /// Fleet vehicle index (0 in a table without a vehicle column).
    pub vehicle: u32,
    /// Window index within the run.
    pub window: u32,
    /// Damping factors c11, c12, c21, c22 (fractions of c_b; 1 = healthy, 0 = removed).
    pub damping: [f64; 4],
    /// The rear bogie's c31, c32, c41, c42 (1 in a table without their columns).
    pub rear: [f64; 4],
    /// Direction of travel (forward in a table without the column).
    pub direction: Direction,
    /// Track irregularity standard deviation (mm).
    pub sigma_mm: f64,
    /// Vehicle speed (km/h).
    pub speed_kmh: f64,
    /// Payload (kg; 0 in a table without the column).
    pub payload_kg: f64,
    /// Measured RMS acceleration at each measurement point (m/s²), in header order.
    pub rms: Vec<f64>,
}

impl RunRow {
    /// All eight damping factors, c11…c42.
    pub fn factors(&self) -> [f64; 8] {
        std::array::from_fn(|k| {
            if k < 4 {
                self.damping[k]
            } else {
                self.rear[k - 4]
            }
        })
    }

    /// Appends the row in `layout` ([`Layout::Fleet`] or [`Layout::Directed`]), with its
    /// newline, to `buf`.
    pub fn write_in(&self, layout: Layout, buf: &mut String) {
        if layout != Layout::Directed {
            return self.write_to(buf);
        }
        let (d, r) = (self.damping, self.rear);
        let _ = write!(
            buf,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            self.config,
            self.realization,
            self.vehicle,
            self.window,
            self.direction.label(),
            d[0],
            d[1],
            d[2],
            d[3],
            r[0],
            r[1],
            r[2],
            r[3],
            self.sigma_mm,
            self.speed_kmh,
            self.payload_kg
        );
        for v in &self.rms {
            let _ = write!(buf, ",{v}");
        }
        buf.push('\n');
    }

    /// Appends the row in [`Layout::Fleet`], with its newline, to `buf`.
    pub fn write_to(&self, buf: &mut String) {
        let d = self.damping;
        let _ = write!(
            buf,
            "{},{},{},{},{},{},{},{},{},{},{}",
            self.config,
            self.realization,
            self.vehicle,
            self.window,
            d[0],
            d[1],
            d[2],
            d[3],
            self.sigma_mm,
            self.speed_kmh,
            self.payload_kg
        );
        for v in &self.rms {
            let _ = write!(buf, ",{v}");
        }
        buf.push('\n');
    }
}

/// What is wrong with one field of a row; `column` is the 0-based field index.
#[derive(Debug, Clone, PartialEq)]
pub enum FieldError {
    /// The row has `found` fields where the header has `expected`.
    Count { expected: usize, found: usize },
    /// An id column that is not a non-negative integer of its range.
    Integer { column: usize },
    /// A value that is not a finite number.
    Number { column: usize },
    /// A σ, speed, payload or RMS below zero.
    Negative { column: usize },
    /// A damping factor outside 0..=1.
    Damping { column: usize },
    /// A direction other than `forward` or `reverse`.
    Direction { column: usize },
}

impl FieldError {
    /// The column the error is in, if it is about one column.
    pub fn column(&self) -> Option<usize> {
        match *self {
            FieldError::Count { .. } => None,
            FieldError::Integer { column }
            | FieldError::Number { column }
            | FieldError::Negative { column }
            | FieldError::Damping { column }
            | FieldError::Direction { column } => Some(column),
        }
    }

    /// A message naming the column (`names` are the header's column names).
    pub fn describe(&self, names: &[&str], fields: &[&str]) -> String {
        let name = |c: usize| names.get(c).copied().unwrap_or("?");
        let text = |c: usize| fields.get(c).copied().unwrap_or("");
        match *self {
            FieldError::Count { expected, found } => {
                format!("{found} fields, expected {expected}")
            }
            FieldError::Integer { column } => format!(
                "column {}: {:?} is not a non-negative integer",
                name(column),
                text(column)
            ),
            FieldError::Number { column } => format!(
                "column {}: {:?} is not a finite number",
                name(column),
                text(column)
            ),
            FieldError::Negative { column } => {
                format!("column {}: {:?} is negative", name(column), text(column))
            }
            FieldError::Damping { column } => format!(
                "column {}: {:?} is not a damping factor in 0..=1",
                name(column),
                text(column)
            ),
            FieldError::Direction { column } => format!(
                "column {}: {:?} is not a direction (allowed: forward, reverse)",
                name(column),
                text(column)
            ),
        }
    }
}

/// Parses the fields of one row of a [`Layout::Fleet`] table with `n_points` point columns.
pub fn parse_fields(fields: &[&str], n_points: usize) -> Result<RunRow, FieldError> {
    parse_fields_in(Layout::Fleet, fields, n_points)
}

/// [`parse_fields`] where the value columns marked in `signed` (one flag per value column, or
/// none) may be negative: a correlation feature lies in [−1, 1].
pub fn parse_fields_signed(
    fields: &[&str],
    n_points: usize,
    signed: &[bool],
) -> Result<RunRow, FieldError> {
    parse_fields_in_signed(Layout::Fleet, fields, n_points, signed)
}

/// Field `c` as a whole number.
fn field_integer(fields: &[&str], c: usize) -> Result<u64, FieldError> {
    fields[c]
        .parse::<u64>()
        .map_err(|_| FieldError::Integer { column: c })
}

/// Field `c` as a whole number that fits 32 bits.
fn field_small(fields: &[&str], c: usize) -> Result<u32, FieldError> {
    u32::try_from(field_integer(fields, c)?).map_err(|_| FieldError::Integer { column: c })
}

/// Field `c` as a finite number.
fn field_real(fields: &[&str], c: usize) -> Result<f64, FieldError> {
    match fields[c].parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(FieldError::Number { column: c }),
    }
}

/// Parses the fields of one row of a `layout` table with `n_points` point columns.
pub fn parse_fields_in(
    layout: Layout,
    fields: &[&str],
    n_points: usize,
) -> Result<RunRow, FieldError> {
    parse_fields_in_signed(layout, fields, n_points, &[])
}

/// [`parse_fields_in`] where the value columns marked in `signed` may be negative.
pub fn parse_fields_in_signed(
    layout: Layout,
    fields: &[&str],
    n_points: usize,
    signed: &[bool],
) -> Result<RunRow, FieldError> {
    let lead = layout.columns().len();
    let expected = lead + n_points;
    if fields.len() != expected {
        return Err(FieldError::Count {
            expected,
            found: fields.len(),
        });
    }
    let integer = |c: usize| field_integer(fields, c);
    let small = |c: usize| field_small(fields, c);
    let real = |c: usize| field_real(fields, c);
    let non_negative = |c: usize| -> Result<f64, FieldError> {
        let v = real(c)?;
        if v < 0.0 {
            return Err(FieldError::Negative { column: c });
        }
        Ok(v)
    };
    // Column offset after `realization`: the fleet layout has `vehicle` there, the directed one
    // `vehicle` and, after `window`, `direction`.
    let o = usize::from(layout != Layout::Legacy);
    let directed = layout == Layout::Directed;
    let config = small(0)?;
    let realization = integer(1)?;
    let vehicle = if o == 1 { small(2)? } else { 0 };
    let window = small(2 + o)?;
    let direction = match (directed, fields[4]) {
        (false, _) => Direction::Forward,
        (true, "forward") => Direction::Forward,
        (true, "reverse") => Direction::Reverse,
        (true, _) => return Err(FieldError::Direction { column: 4 }),
    };
    // First damper column, and how many there are.
    let (first, n_dampers) = if directed { (5, 8) } else { (3 + o, 4) };
    let mut factors = [1.0; 8];
    for (k, d) in factors.iter_mut().take(n_dampers).enumerate() {
        let v = real(first + k)?;
        if !(0.0..=1.0).contains(&v) {
            return Err(FieldError::Damping { column: first + k });
        }
        *d = v;
    }
    let after = first + n_dampers;
    let sigma_mm = non_negative(after)?;
    let speed_kmh = non_negative(after + 1)?;
    let payload_kg = if o == 1 {
        non_negative(after + 2)?
    } else {
        0.0
    };
    let damping = [factors[0], factors[1], factors[2], factors[3]];
    let rear = [factors[4], factors[5], factors[6], factors[7]];
    let rms = (lead..expected)
        .map(|c| {
            if signed.get(c - lead).copied().unwrap_or(false) {
                real(c)
            } else {
                non_negative(c)
            }
        })
        .collect::<Result<Vec<f64>, _>>()?;
    Ok(RunRow {
        config,
        realization,
        vehicle,
        window,
        damping,
        rear,
        direction,
        sigma_mm,
        speed_kmh,
        payload_kg,
        rms,
    })
}

/// The window-covariance table of a sweep, beside its runs.csv.
pub const COVARIANCE_FILE: &str = "covariance.csv";

/// The key columns of covariance.csv (those of runs.csv that name a row).
pub const COVARIANCE_KEY_COLUMNS: [&str; 4] = ["config", "realization", "vehicle", "window"];

/// The value columns of covariance.csv for `points`: `cov_<i>_<j>` for every pair i ≤ j in
/// packed order (`engine::pairs`).
pub fn covariance_columns<S: AsRef<str>>(points: &[S]) -> Vec<String> {
    let p = points.len();
    (0..p)
        .flat_map(|i| (i..p).map(move |j| (i, j)))
        .map(|(i, j)| format!("cov_{}_{}", points[i].as_ref(), points[j].as_ref()))
        .collect()
}

/// The header line of covariance.csv for `points`, with its newline.
pub fn covariance_header<S: AsRef<str>>(points: &[S]) -> String {
    let mut cols: Vec<String> = COVARIANCE_KEY_COLUMNS
        .iter()
        .map(|c| c.to_string())
        .collect();
    cols.extend(covariance_columns(points));
    cols.join(",") + "\n"
}

/// One row of covariance.csv: the measured window covariance of one window of one run, keyed
/// as its runs.csv row.
#[derive(Debug, Clone, PartialEq)]
pub struct CovarianceRow {
    pub config: u32,
    pub realization: u64,
    pub vehicle: u32,
    pub window: u32,
    /// Mean of y_i·y_j over the window for every pair i ≤ j, packed ((m/s²)², sensor gains and
    /// noise applied); the diagonal is the square of the runs.csv point column.
    pub cov: Vec<f64>,
}

impl CovarianceRow {
    /// Appends the row, with its newline, to `buf`.
    pub fn write_to(&self, buf: &mut String) {
        let _ = write!(
            buf,
            "{},{},{},{}",
            self.config, self.realization, self.vehicle, self.window
        );
        for v in &self.cov {
            let _ = write!(buf, ",{v}");
        }
        buf.push('\n');
    }
}

/// The diagonal (C_ii, i in point order) of a packed covariance of `n_points` points.
pub fn diagonal(cov: &[f64], n_points: usize) -> impl Iterator<Item = f64> + '_ {
    (0..n_points).map(move |i| cov[i * n_points - i * (i.saturating_sub(1)) / 2])
}

/// Parses the fields of one covariance.csv row of `n_points` points: integer keys, finite
/// numbers, a non-negative diagonal.
pub fn parse_covariance_fields(
    fields: &[&str],
    n_points: usize,
) -> Result<CovarianceRow, FieldError> {
    let lead = COVARIANCE_KEY_COLUMNS.len();
    let expected = lead + n_points * (n_points + 1) / 2;
    if fields.len() != expected {
        return Err(FieldError::Count {
            expected,
            found: fields.len(),
        });
    }
    let integer = |c: usize| field_integer(fields, c);
    let small = |c: usize| field_small(fields, c);
    let mut cov = Vec::with_capacity(expected - lead);
    let mut c = lead;
    for i in 0..n_points {
        for j in i..n_points {
            let v = field_real(fields, c)?;
            if i == j && v < 0.0 {
                return Err(FieldError::Negative { column: c });
            }
            cov.push(v);
            c += 1;
        }
    }
    Ok(CovarianceRow {
        config: small(0)?,
        realization: integer(1)?,
        vehicle: small(2)?,
        window: small(3)?,
        cov,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_written_row_parses_back_bit_for_bit() {
        // 0.1 + 0.2 has no short decimal form: only a shortest round-trip writer keeps it.
        let row = RunRow {
            config: 3,
            realization: 17,
            vehicle: 5,
            window: 1,
            damping: [1.0, 0.25, 1.0, 1.0],
            rear: [1.0; 4],
            direction: Direction::Forward,
            sigma_mm: 0.1 + 0.2,
            speed_kmh: 137.0,
            payload_kg: 1234.5,
            rms: vec![1.0 / 3.0, 2.0_f64.sqrt()],
        };
        let mut s = String::new();
        row.write_to(&mut s);
        assert!(s.ends_with('\n'));
        let fields: Vec<&str> = s.trim_end().split(',').collect();
        assert_eq!(parse_fields(&fields, 2), Ok(row.clone()));
        // The directed layout keeps the direction and the rear dampers.
        let row = RunRow {
            rear: [1.0, 0.5, 1.0, 0.1 + 0.2],
            direction: Direction::Reverse,
            ..row
        };
        let mut s = String::new();
        row.write_in(Layout::Directed, &mut s);
        let fields: Vec<&str> = s.trim_end().split(',').collect();
        assert_eq!(fields[4], "reverse");
        assert_eq!(parse_fields_in(Layout::Directed, &fields, 2), Ok(row));
        let mut bad = fields.clone();
        bad[4] = "sideways";
        assert_eq!(
            parse_fields_in(Layout::Directed, &bad, 2),
            Err(FieldError::Direction { column: 4 })
        );
        let names = header_in(Layout::Directed, &["B11", "B42"]);
        let names: Vec<&str> = names.trim_end().split(',').collect();
        assert_eq!(Layout::detect(&names), Some(Layout::Directed));
    }

    #[test]
    fn each_bad_field_names_its_column() {
        let good = [
            "0", "1", "3", "0", "1", "1", "1", "1", "1.7", "137", "0", "1.5",
        ];
        let cases: [(usize, &str, FieldError); 8] = [
            (0, "-1", FieldError::Integer { column: 0 }),
            (2, "x", FieldError::Integer { column: 2 }),
            (3, "4294967296", FieldError::Integer { column: 3 }),
            (5, "1.5", FieldError::Damping { column: 5 }),
            (8, "NaN", FieldError::Number { column: 8 }),
            (9, "-3", FieldError::Negative { column: 9 }),
            (10, "-1", FieldError::Negative { column: 10 }),
            (11, "inf", FieldError::Number { column: 11 }),
        ];
        for (c, text, want) in cases {
            let mut f = good;
            f[c] = text;
            assert_eq!(parse_fields(&f, 1), Err(want), "field {c} = {text}");
        }
        assert_eq!(
            parse_fields(&good[..11], 1),
            Err(FieldError::Count {
                expected: 12,
                found: 11
            })
        );
    }

    #[test]
    fn a_covariance_row_parses_back_bit_for_bit_and_names_a_bad_column() {
        let row = CovarianceRow {
            config: 2,
            realization: 9,
            vehicle: 1,
            window: 3,
            cov: vec![0.1 + 0.2, -1.0 / 3.0, 2.0],
        };
        let mut s = String::new();
        row.write_to(&mut s);
        let fields: Vec<&str> = s.trim_end().split(',').collect();
        assert_eq!(parse_covariance_fields(&fields, 2), Ok(row));
        assert_eq!(
            covariance_header(&["A", "B"]),
            "config,realization,vehicle,window,cov_A_A,cov_A_B,cov_B_B\n"
        );
        // The off-diagonal may be negative, the diagonal not.
        let bad = ["2", "9", "1", "3", "1", "-1", "-2"];
        assert_eq!(
            parse_covariance_fields(&bad, 2),
            Err(FieldError::Negative { column: 6 })
        );
        assert_eq!(
            parse_covariance_fields(&bad[..6], 2),
            Err(FieldError::Count {
                expected: 7,
                found: 6
            })
        );
    }

    #[test]
    fn a_legacy_row_reads_as_vehicle_zero_without_payload() {
        assert_eq!(
            Layout::detect(&LEGACY_COLUMNS[..7]),
            None,
            "a truncated header has no layout"
        );
        assert_eq!(Layout::detect(&LEGACY_COLUMNS), Some(Layout::Legacy));
        assert_eq!(Layout::detect(&LEADING_COLUMNS), Some(Layout::Fleet));
        let f = ["2", "7", "1", "1", "0.5", "1", "1", "1.6", "130", "1.25"];
        let row = parse_fields_in(Layout::Legacy, &f, 1).expect("a legacy row parses");
        assert_eq!((row.config, row.realization, row.window), (2, 7, 1));
        assert_eq!((row.vehicle, row.payload_kg), (0, 0.0));
        assert_eq!(row.damping, [1.0, 0.5, 1.0, 1.0]);
        assert_eq!(
            (row.sigma_mm, row.speed_kmh, row.rms[0]),
            (1.6, 130.0, 1.25)
        );
    }
}
