//! The detection module's one error type.
//!
//! Owns: [`DetectError`], a variant per way of failing, each carrying the file, line and value
//! involved so the CLI can name them. It must not format for a terminal (the CLI prints).

use std::path::PathBuf;

/// Everything that can go wrong in this module; each variant carries the facts.
#[derive(Debug, thiserror::Error)]
pub enum DetectError {
    /// The file could not be opened or read.
    #[error("{}: cannot read: {source}", .path.display())]
    Io {
        /// File that failed.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The CSV reader failed (an I/O error in mid-file).
    #[error("{} line {line}: {source}", .path.display())]
    Csv {
        /// File being read.
        path: PathBuf,
        /// 1-based line where the failure was noticed.
        line: u64,
        /// The underlying error.
        source: csv::Error,
    },
    /// The file is empty: not even a header line.
    #[error("{}: the file is empty (expected a header line starting with \"config\")", .path.display())]
    NoHeader {
        /// File being read.
        path: PathBuf,
    },
    /// The header ends before a required leading column.
    #[error("{} line {line}: missing column \"{expected}\" (column {index})", .path.display())]
    MissingColumn {
        /// File being read.
        path: PathBuf,
        /// 1-based line of the header.
        line: u64,
        /// 1-based column position.
        index: usize,
        /// The column that should be there.
        expected: &'static str,
    },
    /// A leading column has the wrong name.
    #[error("{} line {line}: column {index} should be \"{expected}\", found \"{found}\"", .path.display())]
    MisnamedColumn {
        /// File being read.
        path: PathBuf,
        /// 1-based line of the header.
        line: u64,
        /// 1-based column position.
        index: usize,
        /// The column that should be there.
        expected: &'static str,
        /// What the header has instead.
        found: String,
    },
    /// No measurement-point columns after `speed_kmh`.
    #[error("{} line {line}: no point columns after \"speed_kmh\"", .path.display())]
    NoPoints {
        /// File being read.
        path: PathBuf,
        /// 1-based line of the header.
        line: u64,
    },
    /// A point column has an empty name.
    #[error("{} line {line}: column {index} has an empty name", .path.display())]
    EmptyColumnName {
        /// File being read.
        path: PathBuf,
        /// 1-based line of the header.
        line: u64,
        /// 1-based column position.
        index: usize,
    },
    /// Two columns share a name.
    #[error("{} line {line}: column \"{column}\" appears twice", .path.display())]
    DuplicateColumn {
        /// File being read.
        path: PathBuf,
        /// 1-based line of the header.
        line: u64,
        /// The repeated name.
        column: String,
    },
    /// A field is not valid UTF-8.
    #[error("{} line {line}: column {index} is not valid UTF-8", .path.display())]
    NotUtf8 {
        /// File being read.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// 1-based column position.
        index: usize,
    },
    /// A row has the wrong number of fields (e.g. a truncated last line).
    #[error("{} line {line}: expected {expected} fields, found {found} (truncated or malformed row)", .path.display())]
    FieldCount {
        /// File being read.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// Number of header columns.
        expected: usize,
        /// Number of fields in the row.
        found: usize,
    },
    /// An integer column (config, realization, window) does not hold a non-negative integer.
    #[error("{} line {line}: column \"{column}\": \"{text}\" is not a non-negative integer", .path.display())]
    BadInteger {
        /// File being read.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// Column name.
        column: String,
        /// The offending text.
        text: String,
    },
    /// A `direction` cell other than `forward` or `reverse`.
    #[error("{} line {line}: column \"{column}\": \"{text}\" is not a direction (allowed: forward, reverse)", .path.display())]
    BadDirection {
        /// File being read.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// Column name.
        column: String,
        /// The offending text.
        text: String,
    },
    /// A real-valued column is unparsable, NaN or infinite.
    #[error("{} line {line}: column \"{column}\": \"{text}\" is not a finite number", .path.display())]
    BadNumber {
        /// File being read.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// Column name.
        column: String,
        /// The offending text.
        text: String,
    },
    /// An RMS, sigma or speed value is negative.
    #[error("{} line {line}: column \"{column}\": \"{text}\" is negative", .path.display())]
    Negative {
        /// File being read.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// Column name.
        column: String,
        /// The offending text.
        text: String,
    },
    /// A damping factor is outside [0, 1].
    #[error("{} line {line}: column \"{column}\": damping factor \"{text}\" is outside [0, 1]", .path.display())]
    DampingOutOfRange {
        /// File being read.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// Column name.
        column: String,
        /// The offending text.
        text: String,
    },
    /// A row leaves its damping fields empty where that is not allowed.
    #[error("{} line {line}: {why}", .path.display())]
    Unlabelled {
        /// File being read.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// Why it may not be unlabelled here.
        why: &'static str,
    },
    /// The rows lack a column the detector reads.
    #[error("the runs have no column \"{point}\", which the detector reads (it reads {reads})")]
    MissingPoint {
        /// The missing column.
        point: String,
        /// Every column the detector reads.
        reads: String,
    },
    /// A row leaves some of its damping fields empty, not all.
    #[error("{} line {line}: column \"{column}\" is empty: give every damping factor, or leave all of them empty for an unlabelled row", .path.display())]
    PartlyLabelled {
        /// File being read.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// The first empty damping column.
        column: String,
    },
    /// The same (config, realization, window) appears twice.
    #[error("{} line {line}: config {config}, realization {realization}, window {window} already appeared on line {first_line}", .path.display())]
    DuplicateRow {
        /// File being read.
        path: PathBuf,
        /// 1-based line of the repeat.
        line: u64,
        /// 1-based line of the first occurrence.
        first_line: u64,
        /// Configuration id.
        config: u32,
        /// Realization index.
        realization: u64,
        /// Window index.
        window: u32,
    },
    /// Rows with the same config id carry different damping factors.
    #[error("{} line {line}: config {config} has damping factors different from line {first_line} (a configuration's rows share their factors; only a reduction drawn per run may vary between its runs, on one damper)", .path.display())]
    InconsistentConfig {
        /// File being read.
        path: PathBuf,
        /// 1-based line of the disagreeing row.
        line: u64,
        /// 1-based line that first defined the config.
        first_line: u64,
        /// Configuration id.
        config: u32,
    },
    /// The file has a header but no data rows.
    #[error("{}: no data rows after the header", .path.display())]
    Empty {
        /// File being read.
        path: PathBuf,
    },
    /// An in-memory table row has a different number of RMS values than points.
    #[error("run table row {row}: {found} RMS values for {expected} points")]
    RowWidth {
        /// 0-based row index.
        row: usize,
        /// Number of points.
        expected: usize,
        /// Number of RMS values in the row.
        found: usize,
    },
    /// An in-memory table holds a value the file reader would have rejected.
    #[error("run table row {row}: {field} = {value} is invalid (RMS, sigma and speed must be finite and ≥ 0, damping in [0, 1])")]
    InvalidValue {
        /// 0-based row index.
        row: usize,
        /// Field or point name.
        field: String,
        /// The offending value.
        value: f64,
    },
    /// An in-memory table has no points or no rows, or duplicate point names.
    #[error("run table: {what}")]
    BadTable {
        /// What is wrong.
        what: &'static str,
    },
    /// Rows of one config id disagree on damping factors (in-memory table).
    #[error("run table: config {config} appears with different damping factors")]
    ConfigMismatch {
        /// Configuration id.
        config: u32,
    },
    /// No healthy row: there is nothing to measure false alarms on.
    #[error("no healthy rows (all four damping factors = 1): false-alarm rates need a healthy population")]
    NoHealthy,
    /// An option is out of range.
    #[error("option {name} = {value} is out of range ({expected})")]
    BadOption {
        /// Option name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range.
        expected: &'static str,
    },
    /// The isolation classifier could not be fitted.
    #[error("isolation classifier: the regularised pooled covariance is not positive definite")]
    Singular,
    /// An output file could not be written.
    #[error("{}: cannot write: {source}", .path.display())]
    Write {
        /// File being written.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
}
