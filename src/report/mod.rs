//! Reports: figures (on plotters, [`chart`]), the study report and the paper reproduction,
//! drawn and written from what detection and the model hand them. Writes files only through
//! temporary files and renames.
mod bogies;
pub mod chart;
mod context;
pub mod explore;
pub mod figures;
pub mod heldout;
pub mod paper;
mod realism;
pub mod study;
mod text;
