//! `railfault merge`: the shards of one sweep into one folder.

use std::path::{Path, PathBuf};

/// Merges the shard folders (or their runs.csv) `inputs` into `out`.
pub fn run(inputs: &[PathBuf], out: &Path) -> anyhow::Result<()> {
    let s = crate::sweep::merge(inputs, out)?;
    eprintln!(
        "merged {} shards: {} rows into {}",
        inputs.len(),
        s.rows,
        s.runs_csv.display()
    );
    Ok(())
}
