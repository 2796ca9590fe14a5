//! The cells of the output tables and the header each row struct implies: a row is a serde
//! struct of [`Num`], [`Iv`], integers and strings, and its header is read off its field names
//! ([`header_of`]), an [`Iv`] field `x` giving the three columns `x, x_lo, x_hi`. So a table's
//! header and its rows cannot fall out of step.
//!
//! Numbers keep the form every table has had: Rust's shortest round-trip `Display` (`inf` for
//! +∞, `NaN` for a rate of nothing); an absent value ([`OptNum`]) is empty.

use serde::ser::{self, Impossible, Serialize, SerializeStruct, SerializeTuple, Serializer};

/// A number cell: shortest round-trip `Display`.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Num(pub f64);

impl std::fmt::Display for Num {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)
    }
}

impl Serialize for Num {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// A number cell that may be absent: empty then.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct OptNum(pub Option<f64>);

impl Serialize for OptNum {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self.0 {
            Some(x) => Num(x).serialize(s),
            None => s.serialize_str(""),
        }
    }
}

/// An interval's three cells: value, lower and upper end.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Iv(pub Num, pub Num, pub Num);

impl From<&crate::detect::Interval> for Iv {
    fn from(x: &crate::detect::Interval) -> Self {
        Iv(Num(x.value), Num(x.lo), Num(x.hi))
    }
}

impl Serialize for Iv {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut t = s.serialize_tuple(3)?;
        t.serialize_element(&self.0)?;
        t.serialize_element(&self.1)?;
        t.serialize_element(&self.2)?;
        t.end()
    }
}

/// The header of row struct `T`: its field names in order, an [`Iv`] field expanded to three.
pub(super) fn header_of<T: Serialize + Default>() -> Vec<String> {
    columns_of(&T::default()).expect("an output row is a struct of cells")
}

/// The columns `row` writes, or why it is not a row (not a struct of cells and intervals).
fn columns_of<T: Serialize>(row: &T) -> Result<Vec<String>, ProbeError> {
    let mut names = Vec::new();
    row.serialize(Columns {
        out: &mut names,
        at: At::Row,
    })?;
    Ok(names)
}

#[derive(Debug)]
pub(super) struct ProbeError(String);

impl std::fmt::Display for ProbeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ProbeError {}

impl ser::Error for ProbeError {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        ProbeError(msg.to_string())
    }
}

fn not_a_row() -> ProbeError {
    ProbeError("an output row must be a struct of cells".into())
}

/// Where the serializer is in a row.
enum At {
    /// The row itself: a struct.
    Row,
    /// A field: one cell, or the three of an interval.
    Field(&'static str),
    /// One cell of an interval, by its column name.
    Cell(String),
}

/// Writes the column names of what it serializes into `out`.
struct Columns<'a> {
    out: &'a mut Vec<String>,
    at: At,
}

impl Columns<'_> {
    /// A cell: its column's name.
    fn cell(self) -> Result<(), ProbeError> {
        match self.at {
            At::Field(key) => self.out.push(key.to_string()),
            At::Cell(name) => self.out.push(name),
            At::Row => return Err(not_a_row()),
        }
        Ok(())
    }
}

/// An interval's cells: `key`, `key_lo`, `key_hi`.
struct IntervalColumns<'a> {
    out: &'a mut Vec<String>,
    key: &'static str,
    cells: usize,
}

impl SerializeStruct for Columns<'_> {
    type Ok = ();
    type Error = ProbeError;
    fn serialize_field<V: Serialize + ?Sized>(
        &mut self,
        key: &'static str,
        value: &V,
    ) -> Result<(), ProbeError> {
        value.serialize(Columns {
            out: self.out,
            at: At::Field(key),
        })
    }
    fn end(self) -> Result<(), ProbeError> {
        Ok(())
    }
}

impl SerializeTuple for IntervalColumns<'_> {
    type Ok = ();
    type Error = ProbeError;
    fn serialize_element<V: Serialize + ?Sized>(&mut self, value: &V) -> Result<(), ProbeError> {
        let suffix = ["", "_lo", "_hi"].get(self.cells).ok_or_else(not_a_row)?;
        self.cells += 1;
        value.serialize(Columns {
            out: self.out,
            at: At::Cell(format!("{}{suffix}", self.key)),
        })
    }
    fn end(self) -> Result<(), ProbeError> {
        if self.cells == 3 {
            Ok(())
        } else {
            Err(not_a_row())
        }
    }
}

/// The serializer methods of a cell: each names one column.
macro_rules! one_cell {
    ($($name:ident($t:ty)),* $(,)?) => {
        $(fn $name(self, _: $t) -> Result<(), ProbeError> { self.cell() })*
    };
}

impl<'a> Serializer for Columns<'a> {
    type Ok = ();
    type Error = ProbeError;
    type SerializeSeq = Impossible<(), ProbeError>;
    type SerializeTuple = IntervalColumns<'a>;
    type SerializeTupleStruct = Impossible<(), ProbeError>;
    type SerializeTupleVariant = Impossible<(), ProbeError>;
    type SerializeMap = Impossible<(), ProbeError>;
    type SerializeStruct = Self;
    type SerializeStructVariant = Impossible<(), ProbeError>;
    one_cell!(
        serialize_bool(bool),
        serialize_i8(i8),
        serialize_i16(i16),
        serialize_i32(i32),
        serialize_i64(i64),
        serialize_u8(u8),
        serialize_u16(u16),
        serialize_u32(u32),
        serialize_u64(u64),
        serialize_f32(f32),
        serialize_f64(f64),
        serialize_char(char),
        serialize_str(&str),
        serialize_bytes(&[u8]),
    );
    fn serialize_none(self) -> Result<(), ProbeError> {
        Err(not_a_row())
    }
    fn serialize_unit(self) -> Result<(), ProbeError> {
        Err(not_a_row())
    }
    fn serialize_unit_struct(self, _: &'static str) -> Result<(), ProbeError> {
        Err(not_a_row())
    }
    fn serialize_some<V: Serialize + ?Sized>(self, _: &V) -> Result<(), ProbeError> {
        Err(not_a_row())
    }
    fn serialize_unit_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
    ) -> Result<(), ProbeError> {
        Err(not_a_row())
    }
    fn serialize_newtype_struct<V: Serialize + ?Sized>(
        self,
        _: &'static str,
        v: &V,
    ) -> Result<(), ProbeError> {
        v.serialize(self)
    }
    fn serialize_newtype_variant<V: Serialize + ?Sized>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &V,
    ) -> Result<(), ProbeError> {
        Err(not_a_row())
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Self::SerializeSeq, ProbeError> {
        Err(not_a_row())
    }
    /// An interval, in a field of the row.
    fn serialize_tuple(self, _: usize) -> Result<IntervalColumns<'a>, ProbeError> {
        match self.at {
            At::Field(key) => Ok(IntervalColumns {
                out: self.out,
                key,
                cells: 0,
            }),
            _ => Err(not_a_row()),
        }
    }
    fn serialize_tuple_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleStruct, ProbeError> {
        Err(not_a_row())
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, ProbeError> {
        Err(not_a_row())
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, ProbeError> {
        Err(not_a_row())
    }
    /// The row itself.
    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Self, ProbeError> {
        match self.at {
            At::Row => Ok(self),
            _ => Err(not_a_row()),
        }
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, ProbeError> {
        Err(not_a_row())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Serialize;

    #[derive(Serialize, Default)]
    struct Row {
        mode: String,
        n: u64,
        threshold: Num,
        auc: Iv,
    }

    #[test]
    fn a_header_follows_the_fields_and_an_interval_gives_three_columns() {
        assert_eq!(
            header_of::<Row>(),
            ["mode", "n", "threshold", "auc", "auc_lo", "auc_hi"]
        );
        let mut w = csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(Vec::new());
        w.serialize(Row {
            mode: "fleet".into(),
            n: 3,
            threshold: Num(0.1),
            auc: Iv(Num(0.5), Num(f64::NAN), Num(f64::INFINITY)),
        })
        .unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        assert_eq!(text, "fleet,3,0.1,0.5,NaN,inf\n");
    }

    #[test]
    fn what_is_not_a_struct_of_cells_and_intervals_has_no_header() {
        #[derive(Serialize)]
        struct Pair {
            x: (Num, Num),
        }
        #[derive(Serialize)]
        struct Nested {
            row: Row,
        }
        assert!(columns_of(&Pair {
            x: (Num(1.0), Num(2.0))
        })
        .is_err());
        assert!(columns_of(&Nested {
            row: Row::default()
        })
        .is_err());
        assert!(columns_of(&Num(1.0)).is_err());
    }
}
