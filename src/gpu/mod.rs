//! GPU batch engine (work in progress).
mod error;
pub mod layout;
pub mod mirror;
pub use error::{GpuError, PartialRun};
