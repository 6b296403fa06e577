//! ECS resources: the shared read-only data of one object's run, and its statistics.

use crate::hand::HandPair;
use crate::object::{LoadedObject, PreparedObject};
use crate::schedule::Schedule;
use bevy_ecs::prelude::*;
use std::collections::BTreeMap;
use std::sync::Arc;

/// The object as loaded from its file, consumed by prepare_object.
#[derive(Resource)]
pub struct ObjectSource(pub Option<LoadedObject>);

/// The prepared object: mesh, cloud and index, in the object frame.
#[derive(Resource)]
pub struct ObjectModel(pub PreparedObject);

/// The hand pair, shared by every object's world.
#[derive(Resource, Clone)]
pub struct Hands(pub Arc<HandPair>);

/// The run's schedule parameters.
#[derive(Resource, Clone)]
pub struct RunParams(pub Arc<Schedule>);

/// The run seed and the object id every derived seed starts from.
#[derive(Resource, Clone)]
pub struct RunSeed {
    pub seed: u64,
    pub object_id: String,
}

/// Per-stage figures of one object: entities in and out, wall time.
#[derive(Resource, Default, Clone, Debug)]
pub struct StageStats {
    pub stages: BTreeMap<&'static str, StageFigures>,
    pub rejected: BTreeMap<&'static str, u64>,
    /// Rejections by side, stage, reason and link (empty where no link is to blame).
    pub rejections: BTreeMap<RejectionKey, u64>,
}

/// Where a rejection happened: side (`right`, `left`, or `pair`), stage, reason, and the link
/// at fault (for penetration: the deepest link; for a hand-hand collision: `right+left` links).
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct RejectionKey {
    pub side: &'static str,
    pub stage: &'static str,
    pub reason: &'static str,
    pub link: String,
}

/// Rejection counts as JSON rows (`side`, `stage`, `reason`, `link`, `count`), for the
/// completion markers and the manifest.
pub fn rejections_json(rejections: &BTreeMap<RejectionKey, u64>) -> Vec<serde_json::Value> {
    rejections
        .iter()
        .map(|(k, n)| serde_json::json!({"side": k.side, "stage": k.stage, "reason": k.reason, "link": k.link, "count": n}))
        .collect()
}

/// One stage's figures.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageFigures {
    pub order: usize,
    pub entities_in: u64,
    pub entities_out: u64,
    pub seconds: f64,
}

impl StageStats {
    /// Adds a stage's figures (summed when a stage reports several times).
    pub fn record(&mut self, stage: &'static str, order: usize, entities_in: usize, entities_out: usize, seconds: f64) {
        let f = self.stages.entry(stage).or_default();
        f.order = order;
        f.entities_in += entities_in as u64;
        f.entities_out += entities_out as u64;
        f.seconds += seconds;
    }
}
