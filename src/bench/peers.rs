//! The peers in benches/peers/: finding them and running one.

use super::*;

/// The repository's benches/peers folder (next to the sources this binary was built from, or
/// under the current folder).
pub(super) fn peers_dir() -> Option<PathBuf> {
    [
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("benches/peers"),
        PathBuf::from("benches/peers"),
    ]
    .into_iter()
    .find(|p| p.join("numpy_peer.py").is_file())
}

/// Runs a peer script with `--json`; its last stdout line is a JSON object.
pub(super) fn peer(script: &Path, args: &[&str]) -> anyhow::Result<serde_json::Value> {
    let out = Command::new("python3")
        .arg(script)
        .args(args)
        .arg("--json")
        .output()
        .map_err(|e| anyhow::anyhow!("python3 not runnable: {e}"))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        anyhow::bail!("{}", err.lines().last().unwrap_or("failed").trim());
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().rev().find(|l| l.trim_start().starts_with('{'));
    line.and_then(|l| serde_json::from_str(l).ok())
        .ok_or_else(|| anyhow::anyhow!("{} printed no JSON", script.display()))
}

pub(super) fn num(v: &serde_json::Value, k: &str) -> Option<f64> {
    v.get(k).and_then(|x| x.as_f64())
}
