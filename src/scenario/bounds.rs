//! The ends of an allowed range of numbers, which the key table, the validation and the
//! distributions share.

/// The lower end of a range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Lower {
    /// Values above it (it excluded).
    Above(f64),
    /// Values from it (it included).
    From(f64),
}

impl Lower {
    /// Its value.
    pub fn value(self) -> f64 {
        match self {
            Lower::Above(x) | Lower::From(x) => x,
        }
    }

    /// Whether `x` lies above (or from) it.
    pub fn admits(self, x: f64) -> bool {
        match self {
            Lower::Above(lo) => x > lo,
            Lower::From(lo) => x >= lo,
        }
    }

    /// The comparison, for messages: `<` or `<=`.
    pub fn op(self) -> &'static str {
        match self {
            Lower::Above(_) => "<",
            Lower::From(_) => "<=",
        }
    }
}

/// A range with both ends numbers: `lo` to `hi` inclusive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    pub lo: Lower,
    pub hi: f64,
}

impl Bounds {
    /// Whether `x` is finite and lies in the range.
    pub fn admits(self, x: f64) -> bool {
        x.is_finite() && self.lo.admits(x) && x <= self.hi
    }
}
