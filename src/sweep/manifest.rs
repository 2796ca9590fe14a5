//! A sweep folder's `manifest.json`: the version, seed, scenario hash and shard, the schema of
//! runs.csv (its points, its features with their kinds, bands and the points each reads, which
//! `explore` takes the column roles from), whether the sensors or dampers drift between
//! sections, the rows expected, the engines that wrote them and whether the sweep is complete.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{Shard, ShardRuns, SweepError, Windows};
use crate::jobs::configurations;
use crate::scenario::features::{Feature, Kind};
use crate::scenario::Scenario;

/// `manifest.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub railfault_version: String,
    pub scenario_hash: String,
    pub seed: u64,
    pub model: String,
    pub points: Vec<String>,
    /// The named features, the runs.csv columns after the points (absent in folders of earlier
    /// versions: none).
    #[serde(default)]
    pub features: Vec<String>,
    /// Whether covariance.csv is written beside runs.csv (by every engine of this version, unless
    /// told not to; false in folders of earlier GPU sweeps).
    #[serde(default)]
    pub covariance: bool,
    /// The features that are correlations (in [−1, 1]; absent: none): every other column after
    /// the leading ones is a non-negative RMS (m/s²) or, for those in `ratios`, a ratio of two.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub correlations: Vec<String>,
    /// The features that are ratios of two RMS values (dimensionless; absent: none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub ratios: Vec<String>,
    /// The features that are band-limited (absent: none), with their band in Hz.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub bands_hz: BTreeMap<String, [f64; 2]>,
    /// The points each feature reads (absent in folders of earlier versions): with the points
    /// and the kinds above, every column's role, which `explore` reads from here.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub feature_points: BTreeMap<String, Vec<String>>,
    /// Whether the sensors' gains or the dampers drift between a vehicle's sections, so that
    /// a per-vehicle baseline may use earlier sections only (absent in folders of earlier
    /// versions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drifts: Option<bool>,
    pub configs: u64,
    pub realizations: u64,
    /// How runs.csv orders its runs ([`crate::jobs::RUN_ORDER`]; absent in folders of earlier
    /// versions, which were configuration-major).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run_order: Option<String>,
    /// "K/N".
    pub shard: String,
    pub runs_expected: u64,
    pub rows_expected: u64,
    /// The engines that wrote its rows (their one-line descriptions), in the order they first
    /// did: one for a sweep run in one go, more where a resume or a merge of shards brought in
    /// another (absent in folders of earlier versions).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub backends: Vec<String>,
    /// Set when the last row is in (absent in folders of earlier versions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub complete: Option<bool>,
}

impl Manifest {
    /// Why rows of this sweep cannot be extended or merged by this version: they are in another
    /// run order ([`crate::jobs::RUN_ORDER`]); `None` if they can.
    pub fn order_mismatch(&self) -> Option<String> {
        let order = self.run_order.as_deref().unwrap_or("configuration-major");
        (order != crate::jobs::RUN_ORDER).then(|| {
            format!(
                "its rows are in {order} run order (an earlier railfault); this version writes \
                 them {} and cannot add to them",
                crate::jobs::RUN_ORDER
            )
        })
    }
}

/// The engines of several lists, each once, in the order they first appear.
pub(crate) fn merged_backends<'a>(lists: impl IntoIterator<Item = &'a Vec<String>>) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for b in lists.into_iter().flatten() {
        if !out.contains(b) {
            out.push(b.clone());
        }
    }
    out
}

/// FNV-1a 64 of the resolved scenario (batch size excluded: it does not change any row).
pub fn scenario_hash(sc: &Scenario) -> String {
    let mut s = sc.clone();
    s.sweep.batch = crate::scenario::SweepSection::default().batch;
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in s.to_toml().bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

impl Manifest {
    /// The manifest of `sc`'s sweep (or one shard of it).
    /// With `features` written after the points, and covariance.csv if `covariance`.
    pub(crate) fn new(
        sc: &Scenario,
        shard: Shard,
        runs: ShardRuns,
        windows: &Windows,
        features: &[Feature],
        covariance: bool,
        backend: &str,
    ) -> Self {
        let named = |k: Kind| -> Vec<String> {
            features
                .iter()
                .filter(|f| f.kind == k)
                .map(|f| f.name.clone())
                .collect()
        };
        let point_names = sc.sweep.model.point_names();
        Self {
            railfault_version: env!("CARGO_PKG_VERSION").to_string(),
            scenario_hash: scenario_hash(sc),
            seed: sc.sweep.seed,
            model: sc.sweep.model.label().to_string(),
            points: point_names.iter().map(|s| s.to_string()).collect(),
            features: features.iter().map(|f| f.name.clone()).collect(),
            covariance,
            correlations: named(Kind::Correlation),
            ratios: named(Kind::Ratio),
            bands_hz: features
                .iter()
                .filter_map(|f| Some((f.name.clone(), f.band_hz?)))
                .collect(),
            feature_points: features
                .iter()
                .map(|f| {
                    let points = f.points().into_iter().map(|p| point_names[p].to_string());
                    (f.name.clone(), points.collect())
                })
                .collect(),
            drifts: Some(sc.drifts()),
            configs: configurations(sc).len() as u64,
            realizations: sc.sweep.realizations as u64,
            run_order: Some(crate::jobs::RUN_ORDER.to_string()),
            shard: format!("{}/{}", shard.k, shard.n),
            runs_expected: runs.len(),
            rows_expected: (0..runs.len()).map(|j| windows.of_run(runs.get(j))).sum(),
            backends: vec![backend.to_string()],
            complete: Some(false),
        }
    }

    /// The runs.csv columns after the leading ones: the points, then the features.
    pub fn columns(&self) -> Vec<String> {
        self.points.iter().chain(&self.features).cloned().collect()
    }

    /// Per column of [`Self::columns`]: whether it may be negative (a correlation).
    pub fn signed_columns(&self) -> Vec<bool> {
        self.columns()
            .iter()
            .map(|c| self.correlations.contains(c))
            .collect()
    }

    /// The shard count N of "K/N".
    pub fn shard_count(&self) -> Option<u64> {
        self.shard.split_once('/').and_then(|(_, n)| n.parse().ok())
    }

    pub(crate) fn to_json(&self) -> Vec<u8> {
        (serde_json::to_string_pretty(self).expect("a manifest serialises") + "\n").into_bytes()
    }
}

/// Largest manifest.json read (bytes): a manifest is a small JSON file.
pub const MAX_MANIFEST_BYTES: u64 = 1 << 20;

/// The manifest.json of the sweep folder that holds `runs` (its runs.csv), if there is one
/// (measured rows have none).
pub fn manifest_beside(runs: &Path) -> Result<Option<Manifest>, SweepError> {
    let path = runs.with_file_name("manifest.json");
    if !path.is_file() {
        return Ok(None);
    }
    read_manifest(&path).map(Some)
}

pub(crate) fn read_manifest(path: &Path) -> Result<Manifest, SweepError> {
    let bytes = crate::files::read_capped(path, MAX_MANIFEST_BYTES, "a manifest.json")?;
    let text = String::from_utf8(bytes).map_err(|_| SweepError::Parse {
        path: path.to_path_buf(),
        line: 1,
        message: "not a railfault manifest: not UTF-8 text".into(),
    })?;
    serde_json::from_str(&text).map_err(|e| SweepError::Parse {
        path: path.to_path_buf(),
        line: e.line() as u64,
        message: format!("not a railfault manifest: {e}"),
    })
}
