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
    let mut names = Vec::new();
    T::default()
        .serialize(HeaderProbe(&mut names))
        .expect("an output row is a struct of cells");
    names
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

/// Collects a struct's field names.
struct HeaderProbe<'a>(&'a mut Vec<String>);

/// Counts the cells a field's value writes (1, or 3 for an [`Iv`]).
struct CellCount<'a>(&'a mut usize);

impl SerializeStruct for HeaderProbe<'_> {
    type Ok = ();
    type Error = ProbeError;
    fn serialize_field<V: Serialize + ?Sized>(
        &mut self,
        key: &'static str,
        value: &V,
    ) -> Result<(), ProbeError> {
        let mut n = 0;
        value.serialize(CellCount(&mut n))?;
        match n {
            1 => self.0.push(key.to_string()),
            3 => self
                .0
                .extend([key.to_string(), format!("{key}_lo"), format!("{key}_hi")]),
            _ => return Err(not_a_row()),
        }
        Ok(())
    }
    fn end(self) -> Result<(), ProbeError> {
        Ok(())
    }
}

impl SerializeTuple for CellCount<'_> {
    type Ok = ();
    type Error = ProbeError;
    fn serialize_element<V: Serialize + ?Sized>(&mut self, value: &V) -> Result<(), ProbeError> {
        let mut n = 0;
        value.serialize(CellCount(&mut n))?;
        *self.0 += n;
        Ok(())
    }
    fn end(self) -> Result<(), ProbeError> {
        Ok(())
    }
}

/// The serializer methods a probe refuses: everything but what a row is made of.
macro_rules! refuse {
    ($($name:ident($($t:ty),*)),* $(,)?) => {
        $(fn $name(self, $(_: $t),*) -> Result<Self::Ok, ProbeError> { Err(not_a_row()) })*
    };
}

/// The serializer methods of a cell: each writes one.
macro_rules! one_cell {
    ($($name:ident($t:ty)),* $(,)?) => {
        $(fn $name(self, _: $t) -> Result<(), ProbeError> { *self.0 += 1; Ok(()) })*
    };
}

impl<'a> Serializer for CellCount<'a> {
    type Ok = ();
    type Error = ProbeError;
    type SerializeSeq = Impossible<(), ProbeError>;
    type SerializeTuple = Self;
    type SerializeTupleStruct = Impossible<(), ProbeError>;
    type SerializeTupleVariant = Impossible<(), ProbeError>;
    type SerializeMap = Impossible<(), ProbeError>;
    type SerializeStruct = Impossible<(), ProbeError>;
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
    refuse!(
        serialize_none(),
        serialize_unit(),
        serialize_unit_struct(&'static str)
    );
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
    fn serialize_tuple(self, _: usize) -> Result<Self, ProbeError> {
        Ok(self)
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
    fn serialize_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStruct, ProbeError> {
        Err(not_a_row())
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

impl<'a> Serializer for HeaderProbe<'a> {
    type Ok = ();
    type Error = ProbeError;
    type SerializeSeq = Impossible<(), ProbeError>;
    type SerializeTuple = Impossible<(), ProbeError>;
    type SerializeTupleStruct = Impossible<(), ProbeError>;
    type SerializeTupleVariant = Impossible<(), ProbeError>;
    type SerializeMap = Impossible<(), ProbeError>;
    type SerializeStruct = Self;
    type SerializeStructVariant = Impossible<(), ProbeError>;
    refuse!(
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
        serialize_none(),
        serialize_unit(),
        serialize_unit_struct(&'static str),
        serialize_unit_variant(&'static str, u32, &'static str),
    );
    fn serialize_some<V: Serialize + ?Sized>(self, _: &V) -> Result<(), ProbeError> {
        Err(not_a_row())
    }
    fn serialize_newtype_struct<V: Serialize + ?Sized>(
        self,
        _: &'static str,
        _: &V,
    ) -> Result<(), ProbeError> {
        Err(not_a_row())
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
    fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, ProbeError> {
        Err(not_a_row())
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
    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Self, ProbeError> {
        Ok(self)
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
}
