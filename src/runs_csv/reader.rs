//! The one reader of railfault's tables: runs.csv and covariance.csv as a sweep, a resume and
//! a merge read them, and measured rows as `roc`, `explore` and `detect` read them, so that all
//! of them accept the same files.
//!
//! What it accepts: comma-separated fields, each trimmed of spaces and optionally quoted; LF or
//! CRLF line ends; blank lines skipped; a UTF-8 byte-order mark before the header. Every record
//! is told with the line it ends on and whether its line end was there (a last line without
//! one is torn, however well it parses). What it
//! refuses, naming the line: a NUL byte anywhere (a binary file, /dev/zero), a line longer than
//! [`MAX_LINE_BYTES`], a field that is not UTF-8, a malformed quote. The field count of a row is
//! the caller's to check against its header.
//!
//! Must not: know the columns (that is the schema's, [`super`]) or what a row means.

use std::io::Read;

/// Longest line of a table (bytes): a header of ~1 million columns, a row of as many numbers.
pub const MAX_LINE_BYTES: usize = 16 << 20;

/// What is wrong with a table's text, at which line (the message leaves the line and the
/// path to the caller's error).
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    #[error("{source}")]
    Csv { line: u64, source: csv::Error },
    #[error("field {index} is not UTF-8")]
    NotUtf8 { line: u64, index: usize },
}

impl TableError {
    /// The 1-based line the problem is on.
    pub fn line(&self) -> u64 {
        match self {
            TableError::Csv { line, .. } | TableError::NotUtf8 { line, .. } => *line,
        }
    }
}

/// One row of a table: its 1-based line, its fields (trimmed, unquoted) and where it ends.
pub struct Record<'a> {
    pub line: u64,
    pub fields: Vec<&'a str>,
    /// The byte offset just past the record and its line end.
    pub end: u64,
    /// Whether the record's line end is there (false only for a last line without one).
    pub terminated: bool,
}

/// A table read record by record ([`Table::header`] first, then [`Table::next_record`]).
pub struct Table<R: Read> {
    rdr: csv::Reader<TextGuard<R>>,
    record: csv::ByteRecord,
    /// The last record's line and whether its line end was read.
    line: u64,
    terminated: bool,
    /// Line ends before the last record's end.
    lines_before: u64,
}

impl<R: Read> Table<R> {
    pub fn new(reader: R) -> Self {
        // Records end at LF alone: a CRLF's CR is trimmed with the spaces, and so a record's
        // end offset always lies past its whole line end.
        let rdr = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .trim(csv::Trim::All)
            .terminator(csv::Terminator::Any(b'\n'))
            .from_reader(TextGuard::new(reader));
        Self {
            rdr,
            record: csv::ByteRecord::new(),
            line: 0,
            terminated: true,
            lines_before: 0,
        }
    }

    /// The next record with a field that is not empty (a CRLF file's blank line is one empty
    /// field), its line and line end noted; `false` at the end.
    fn advance(&mut self) -> Result<bool, TableError> {
        loop {
            match self.rdr.read_byte_record(&mut self.record) {
                Ok(false) => return Ok(false),
                Ok(true) => {
                    let end = self.rdr.position().byte();
                    let guard = self.rdr.get_mut();
                    let mut last = None;
                    while guard.newlines.front().is_some_and(|&at| at < end) {
                        last = guard.newlines.pop_front();
                        self.lines_before += 1;
                    }
                    self.terminated = last == Some(end - 1);
                    self.line = self.lines_before + 1 - u64::from(self.terminated);
                    if !(self.record.len() == 1 && self.record[0].is_empty()) {
                        return Ok(true);
                    }
                }
                Err(source) => {
                    return Err(TableError::Csv {
                        line: source.position().map_or(self.line + 1, |pos| pos.line()),
                        source,
                    })
                }
            }
        }
    }

    /// The first record as column names (a leading byte-order mark dropped), with its line;
    /// `None` for an empty table.
    pub fn header(&mut self) -> Result<Option<(u64, Vec<String>)>, TableError> {
        if !self.advance()? {
            return Ok(None);
        }
        let line = self.line;
        let mut names = Vec::with_capacity(self.record.len());
        for (i, field) in self.record.iter().enumerate() {
            let field = if i == 0 {
                field.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(field)
            } else {
                field
            };
            let name = std::str::from_utf8(field)
                .map_err(|_| TableError::NotUtf8 { line, index: i + 1 })?;
            names.push(name.trim().to_string());
        }
        Ok(Some((line, names)))
    }

    /// The next record, `None` at the end of the table.
    pub fn next_record(&mut self) -> Result<Option<Record<'_>>, TableError> {
        if !self.advance()? {
            return Ok(None);
        }
        let line = self.line;
        let mut fields = Vec::with_capacity(self.record.len());
        for (i, field) in self.record.iter().enumerate() {
            fields.push(
                std::str::from_utf8(field)
                    .map_err(|_| TableError::NotUtf8 { line, index: i + 1 })?,
            );
        }
        Ok(Some(Record {
            line,
            fields,
            end: self.rdr.position().byte(),
            terminated: self.terminated,
        }))
    }

    /// The byte offset just past the last record read and its line end: where the next record
    /// starts.
    pub fn offset(&self) -> u64 {
        self.rdr.position().byte()
    }

    /// Whether the last record read (the header, after [`Table::header`]) had its line end.
    pub fn terminated(&self) -> bool {
        self.terminated
    }
}

/// A reader of text tables that fails on a NUL byte (never in a CSV file: /dev/zero, a binary
/// file) and on a line longer than [`MAX_LINE_BYTES`], so one endless line cannot fill memory;
/// it notes where each line end lies, for the records' lines (the CSV reader reads ahead, so
/// only those the records have not yet passed are kept).
struct TextGuard<R> {
    inner: R,
    line: usize,
    offset: u64,
    newlines: std::collections::VecDeque<u64>,
}

impl<R: Read> TextGuard<R> {
    fn new(inner: R) -> Self {
        Self {
            inner,
            line: 0,
            offset: 0,
            newlines: std::collections::VecDeque::new(),
        }
    }
}

impl<R: Read> Read for TextGuard<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        for &b in &buf[..n] {
            match b {
                0 => {
                    return Err(std::io::Error::new(
                        std::io::ErrorKind::InvalidData,
                        format!("a NUL byte at byte {}: not a text table", self.offset),
                    ))
                }
                b'\n' => {
                    self.line = 0;
                    self.newlines.push_back(self.offset);
                }
                _ => self.line += 1,
            }
            self.offset += 1;
            if self.line > MAX_LINE_BYTES {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::InvalidData,
                    format!(
                        "a line longer than the {} MiB a table's line may have",
                        MAX_LINE_BYTES >> 20
                    ),
                ));
            }
        }
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A record read back: its line, fields and end offset.
    type ReadBack = (u64, Vec<String>, u64);

    fn records(text: &[u8]) -> (Vec<String>, Vec<ReadBack>) {
        let mut t = Table::new(text);
        let (_, names) = t.header().unwrap().unwrap();
        let mut rows = Vec::new();
        while let Some(r) = t.next_record().unwrap() {
            let (line, fields) = (r.line, r.fields.iter().map(|f| f.to_string()).collect());
            rows.push((line, fields, t.offset()));
        }
        (names, rows)
    }

    #[test]
    fn lf_crlf_bom_quotes_and_spaces_read_alike_with_their_lines() {
        let (names, rows) = records(b"a,b\n1,2\n3,4\n");
        assert_eq!(names, ["a", "b"]);
        assert_eq!(rows[0], (2, vec!["1".into(), "2".into()], 8));
        assert_eq!(rows[1], (3, vec!["3".into(), "4".into()], 12));
        let saved = b"\xEF\xBB\xBFa , b\r\n\"1\", 2\r\n\r\n3,4\r\n\r\n";
        let (names2, rows2) = records(saved);
        assert_eq!(names2, names);
        let fields =
            |r: &[ReadBack]| -> Vec<Vec<String>> { r.iter().map(|x| x.1.clone()).collect() };
        assert_eq!(fields(&rows2), fields(&rows));
        assert_eq!((rows2[0].0, rows2[1].0), (2, 4));
        assert_eq!(
            rows2[0].2 as usize,
            saved.iter().position(|&b| b == b'4').unwrap() - 4
        );
        // A blank line of an LF file is skipped too, and the lines still counted.
        let (_, rows3) = records(b"a,b\n\n\n1,2\n");
        assert_eq!(rows3[0].0, 4);
    }

    #[test]
    fn the_offset_is_where_the_next_record_starts_and_a_torn_line_is_told() {
        let text = b"a,b\n1,2\n3,4";
        let mut t = Table::new(&text[..]);
        t.header().unwrap();
        let r = t.next_record().unwrap().unwrap();
        assert!(r.terminated);
        let at = r.end as usize;
        assert_eq!(&text[at..], b"3,4");
        let r = t.next_record().unwrap().unwrap();
        assert_eq!(
            (r.line, r.terminated, r.end as usize),
            (3, false, text.len())
        );
        assert!(t.next_record().unwrap().is_none());
    }

    #[test]
    fn a_nul_byte_and_bad_utf8_are_refused() {
        let mut t = Table::new(&b"a\n1\n\0\n"[..]);
        let e = (|| -> Result<(), TableError> {
            t.header()?;
            while t.next_record()?.is_some() {}
            Ok(())
        })()
        .expect_err("a NUL byte is refused");
        assert!(e.to_string().contains("NUL byte at byte 4"), "{e}");
        let mut t = Table::new(&b"a,b\n1,\xFF\n"[..]);
        t.header().unwrap();
        match t.next_record() {
            Err(TableError::NotUtf8 { line: 2, index: 2 }) => {}
            other => panic!("expected line 2 field 2 not UTF-8, got {:?}", other.err()),
        }
    }
}
