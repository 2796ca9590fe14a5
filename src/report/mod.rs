//! Reports: SVG charts, the paper reproduction, the study report, the bench table. Writes files
//! only through temporary files and renames; computes no physics of its own.
pub mod bench;
pub mod chart;
pub mod export;
pub mod figures;
pub mod paper;
pub mod study;
