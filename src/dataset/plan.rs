//! The dataset's whole plan: every object of every run's full object list (before sharding)
//! and the shard count it was split into. Each run records its plan as
//! `_plans/<hash>.json` (identical runs, such as the tasks of one job array, write the same
//! file), so `merge` and `stats` can name the objects, and the shards, that never ran, and a
//! run can refuse a shard count that differs from the dataset's.

use super::records::{sha256_hex, Manifest, Shard};
use super::Dataset;
use crate::error::{Error, Result};
use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

/// Format tag of a plan record.
pub const PLAN_FORMAT: &str = "bimanus-plan/1";
const PLANS: &str = "_plans";

/// One run's plan: its full object list and the number of shards it is split into (1 for an
/// unsharded run).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunPlan {
    pub format: String,
    pub shard_count: usize,
    /// Object ids, sorted.
    pub objects: Vec<String>,
}

impl RunPlan {
    /// The plan of a run over `objects` (ids) in `shard_count` shards.
    pub fn new(shard_count: usize, objects: impl IntoIterator<Item = String>) -> Self {
        let objects: BTreeSet<String> = objects.into_iter().collect();
        Self {
            format: PLAN_FORMAT.into(),
            shard_count,
            objects: objects.into_iter().collect(),
        }
    }

    fn bytes(&self) -> Vec<u8> {
        serde_json::to_vec(self).expect("plans serialise")
    }
}

/// Every plan recorded in a dataset, merged: each object with the shard counts it was planned
/// in, and the sharded counts (above 1) used.
#[derive(Clone, Debug, Default)]
pub struct DatasetPlan {
    /// Per planned object, the shard counts of the plans naming it.
    pub objects: BTreeMap<String, BTreeSet<usize>>,
    /// The shard counts above 1 of the recorded plans, each with one plan file naming it.
    pub sharded_counts: BTreeMap<usize, PathBuf>,
}

impl DatasetPlan {
    /// An error when the plans split the objects into more than one shard count (above 1),
    /// naming a plan file of each.
    pub fn check_one_shard_count(&self) -> Result<()> {
        if self.sharded_counts.len() <= 1 {
            return Ok(());
        }
        let counts: Vec<String> = self
            .sharded_counts
            .iter()
            .map(|(n, p)| format!("{n} shards ({})", p.display()))
            .collect();
        Err(Error::Output {
            path: self.sharded_counts.values().next().cloned().unwrap_or_default(),
            message: format!(
                "this dataset was run with mixed shard counts: {}; the objects of one count's shards are not \
                 the other's, so some are never run. Rerun every shard with one count (or once unsharded) \
                 into a fresh --out",
                counts.join(", ")
            ),
        })
    }
}

/// Stable shard of an object id: FNV-1a of the id modulo the count.
pub fn shard_of(object_id: &str, count: usize) -> usize {
    (crate::seed::derive_seed(0, object_id, "shard", 0) % count as u64) as usize
}

impl DatasetPlan {
    /// The shards of the recorded plans that never wrote a manifest, each with the objects of
    /// `missing` it holds: the work nobody started. A shard count known only from manifests
    /// (its plan lost) gives its shards without a manifest, their objects unknown (empty).
    pub fn shards_never_run(&self, missing: &[String], manifests: &[(PathBuf, Manifest)]) -> Vec<(Shard, Vec<String>)> {
        let ran: BTreeSet<(usize, usize)> = manifests
            .iter()
            .filter_map(|(_, m)| m.shard.map(|s| (s.index, s.count)))
            .collect();
        let mut never: BTreeMap<(usize, usize), Vec<String>> = BTreeMap::new();
        for id in missing {
            for &count in self.objects.get(id).into_iter().flatten().filter(|n| **n > 1) {
                let shard = (shard_of(id, count), count);
                if !ran.contains(&shard) {
                    never.entry(shard).or_default().push(id.clone());
                }
            }
        }
        // A plan lost (`_plans/` deleted) still leaves its shards' manifests: each count they
        // name whose other shards wrote none, unless a finished unsharded run covered them all.
        let unsharded = manifests.iter().any(|(_, m)| m.shard.is_none() && m.finished);
        let counts: BTreeSet<usize> = ran.iter().map(|(_, n)| *n).filter(|n| *n > 1).collect();
        for count in counts
            .into_iter()
            .filter(|n| !unsharded && !self.sharded_counts.contains_key(n))
        {
            for index in (0..count).filter(|i| !ran.contains(&(*i, count))) {
                never.entry((index, count)).or_default();
            }
        }
        never
            .into_iter()
            .map(|((index, count), ids)| (Shard { index, count }, ids))
            .collect()
    }
}

impl Dataset {
    fn plans_dir(&self) -> PathBuf {
        self.root.join(PLANS)
    }

    /// Records `plan` (a no-op when the same plan is already recorded), after refusing a
    /// shard count that differs from one the dataset was already sharded with.
    pub fn record_plan(&self, plan: &RunPlan) -> Result<()> {
        let existing = self.plan()?;
        existing.check_one_shard_count()?;
        if plan.shard_count > 1 {
            if let Some((n, path)) = existing.sharded_counts.iter().find(|(n, _)| **n != plan.shard_count) {
                return Err(Error::Output {
                    path: path.clone(),
                    message: format!(
                        "this dataset is being run in {n} shards, and this run asks for {} shards of the same \
                         objects; an object's shard depends on the count, so mixing counts leaves objects \
                         never run. Use --shard i/{n} (or no --shard), or write to another --out",
                        plan.shard_count
                    ),
                });
            }
        }
        let bytes = plan.bytes();
        let target = self.plans_dir().join(format!("{}.json", &sha256_hex(&bytes)[..32]));
        if std::fs::read(&target).is_ok_and(|b| b == bytes) {
            return Ok(());
        }
        self.write_atomic(&target, &bytes, "the run's plan").map(drop)
    }

    /// Every recorded plan, merged; a plan file that is not valid is an error naming it.
    pub fn plan(&self) -> Result<DatasetPlan> {
        let mut merged = DatasetPlan::default();
        let mut paths: Vec<PathBuf> = match std::fs::read_dir(self.plans_dir()) {
            Ok(entries) => entries
                .flatten()
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|e| e == "json"))
                .collect(),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(merged),
            Err(e) => return Err(Error::io(&self.plans_dir(), e)),
        };
        paths.sort();
        for path in paths {
            let text = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
            let plan: RunPlan = serde_json::from_slice(&text)
                .ok()
                .filter(|p: &RunPlan| p.format == PLAN_FORMAT && p.shard_count > 0)
                .ok_or_else(|| Error::Output {
                    path: path.clone(),
                    message: "not a valid bimanus plan record; restore it, or remove it and rerun every shard".into(),
                })?;
            if plan.shard_count > 1 {
                merged.sharded_counts.entry(plan.shard_count).or_insert(path.clone());
            }
            for id in plan.objects {
                merged.objects.entry(id).or_default().insert(plan.shard_count);
            }
        }
        Ok(merged)
    }
}
