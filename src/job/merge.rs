//! `bimanus merge`: join the shards of a dataset, report what is missing, failed or
//! damaged, and normalise once nothing is.

use crate::dataset::{Dataset, Manifest, Normalisation, Settings, Shard};
use crate::error::{Error, Result};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// What `merge` found in a dataset written by one or many runs.
#[derive(Debug, Default, serde::Serialize)]
pub struct MergeSummary {
    /// Objects some manifest lists (planned, run or failed), or that have a marker.
    pub objects_listed: usize,
    pub objects_complete: usize,
    /// Listed but neither complete nor failed: a shard that has not finished.
    pub missing: Vec<String>,
    /// Missing objects whose lease another run holds: `(id, the lease and its holder)`.
    pub leased: Vec<(String, String)>,
    pub failed: Vec<String>,
    /// Objects whose marker or files are damaged, with what is wrong; rerun their shard.
    pub damaged: Vec<(String, String)>,
    /// Shards of the recorded plans that never ran (no manifest), with their missing objects.
    pub shards_never_run: Vec<(Shard, Vec<String>)>,
    /// Complete objects whose input files changed since they were done, with what changed.
    pub changed: Vec<(String, String)>,
    pub normalisation: Option<Normalisation>,
}

/// Refuses manifests whose settings (seed, schedule with its metric weights, hands, version)
/// differ from the dataset's, naming each difference.
fn check_manifest_settings(settings: &Settings, manifests: &[(PathBuf, Manifest)]) -> Result<()> {
    for (path, m) in manifests {
        let differences = settings.differences(&m.settings);
        if !differences.is_empty() {
            return Err(Error::Output {
                path: path.clone(),
                message: format!(
                    "this shard was run with other settings than the dataset, so its objects cannot be merged: {}",
                    differences.join("; ")
                ),
            });
        }
    }
    Ok(())
}

/// Joins the shards of a dataset: checks that they share the dataset's settings, verifies
/// every object, reports missing, failed and damaged objects and, when none is missing or
/// damaged, normalises the metrics over the complete objects.
pub fn merge(root: &Path, lease_timeout: std::time::Duration) -> Result<MergeSummary> {
    Dataset::open(root)?;
    let dataset = Dataset::create(root)?.with_lease_timeout(lease_timeout);
    let manifests = crate::dataset::read_manifests(root)?;
    let Some(settings) = dataset.settings()?.filter(|_| !manifests.is_empty()) else {
        return Err(Error::Output {
            path: root.to_path_buf(),
            message: "no manifest*.json or _settings.json here: is this a bimanus dataset directory?".into(),
        });
    };
    check_manifest_settings(&settings, &manifests)?;
    let plan = dataset.plan()?;
    plan.check_one_shard_count()?;
    let scan = dataset.scan()?;
    let mut listed: BTreeSet<String> = plan.objects.keys().cloned().collect();
    let mut failed = BTreeSet::new();
    for (_, m) in &manifests {
        listed.extend(m.planned.iter().chain(m.objects.keys()).cloned());
        for f in &m.failures {
            failed.insert(f.object_id.clone());
        }
    }
    listed.extend(
        failed
            .iter()
            .chain(scan.complete.keys())
            .chain(scan.damaged.keys())
            .cloned(),
    );
    failed.retain(|id| !scan.complete.contains_key(id) && !scan.damaged.contains_key(id));
    let (changed, _) = dataset.changed_inputs(&scan.complete);
    let missing: Vec<String> = listed
        .iter()
        .filter(|id| !scan.complete.contains_key(*id) && !failed.contains(*id) && !scan.damaged.contains_key(*id))
        .cloned()
        .collect();
    let leased = missing
        .iter()
        .filter_map(|id| dataset.lease_holder(id).map(|h| (id.clone(), h.to_string())))
        .collect();
    let mut summary = MergeSummary {
        changed: changed.into_iter().collect(),
        shards_never_run: plan.shards_never_run(&missing, &manifests),
        objects_listed: listed.len(),
        objects_complete: scan.complete.len(),
        missing,
        leased,
        failed: failed.into_iter().collect(),
        damaged: scan.damaged.into_iter().collect(),
        normalisation: None,
    };
    let nothing_pending = summary.missing.is_empty() && summary.shards_never_run.is_empty();
    if nothing_pending && summary.damaged.is_empty() && summary.changed.is_empty() {
        let weights = settings.weights().ok_or_else(|| Error::Output {
            path: root.to_path_buf(),
            message: "the dataset's settings hold no valid metric weights".into(),
        })?;
        summary.normalisation = Some(crate::dataset::normalise(&dataset, &weights)?);
    }
    Ok(summary)
}
