//! ECS resources: the shared read-only data of one object's run, its statistics and why it failed.

use crate::config::RunConfig;
use crate::grasp::closing::PairLinkBoxes;
use crate::grasp::sampling::SamplePointsParams;
use crate::hand::{HandPair, Side};
use crate::object::{LoadedObject, PreparedObject};
use crate::rejection::RejectionReason;
use bevy_ecs::prelude::*;
use std::collections::BTreeMap;
use std::sync::Arc;

/// The object as loaded from its file, consumed by prepare_object.
#[derive(Resource)]
pub struct ObjectSource(pub Option<LoadedObject>);

/// The prepared object: mesh, cloud and index, in the object frame.
#[derive(Resource)]
pub struct ObjectModel(pub PreparedObject);

/// Why an object's run failed (preparation, or a stage that cannot go on), for the caller.
#[derive(Resource, Debug)]
pub struct ObjectFailure(pub crate::Error);

/// The hand pair, shared by every object's world, and its link boxes, which depend on the
/// hands alone and so are computed once here rather than for every grasp.
#[derive(Resource, Clone)]
pub struct Hands(pub Arc<HandPair>, pub Arc<PairLinkBoxes>);

impl Hands {
    /// `pair` with its link boxes.
    pub fn new(pair: Arc<HandPair>) -> Self {
        let boxes = Arc::new(PairLinkBoxes::new(&pair));
        Self(pair, boxes)
    }
}

/// The run's schedule parameters.
#[derive(Resource, Clone)]
pub struct RunParams(pub Arc<RunConfig>);

/// The run seed and the object id every derived seed starts from.
#[derive(Resource, Clone)]
pub struct RunSeed {
    pub seed: u64,
    pub object_id: String,
}

/// Stage 2's draw counts per side (indexed by `Side as usize`): the next draw index and how
/// many drawn samples fitted a C-shape so far.
#[derive(Resource, Default, Clone, Debug)]
pub struct Draws {
    pub next: [u32; 2],
    pub fitted: [u32; 2],
}

impl Draws {
    /// The draw indices a side still needs, or `None` when it has enough fitted samples or has
    /// spent its budget of `points_per_side * max_draws_per_point` draws.
    pub fn next_range(&self, side: Side, p: &SamplePointsParams) -> Option<std::ops::Range<u32>> {
        let s = side as usize;
        let budget = p.points_per_side.saturating_mul(p.max_draws_per_point.max(1));
        let wanted = p.points_per_side.saturating_sub(self.fitted[s]);
        let n = wanted.min(budget.saturating_sub(self.next[s]));
        (n > 0).then(|| self.next[s]..self.next[s] + n)
    }

    /// Records that `range` was drawn for `side`.
    pub fn drawn(&mut self, side: Side, range: &std::ops::Range<u32>) {
        self.next[side as usize] = range.end;
    }
}

/// Per-stage figures of one object: entities in and out, wall time.
#[derive(Resource, Default, Clone, Debug)]
pub struct StageStats {
    pub stages: BTreeMap<&'static str, StageFigures>,
    pub rejected: BTreeMap<RejectionReason, u64>,
    /// Rejections by side, stage, reason and link (empty where no link is to blame).
    pub rejections: BTreeMap<RejectionKey, u64>,
}

/// Where a rejection happened: side (`right`, `left`, or `pair`), stage, reason, and the link
/// at fault (for penetration: the deepest link; for a hand-hand collision: `right+left` links).
/// The stage is the reason's. Keys sort by side, stage, reason, link.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RejectionKey {
    pub side: &'static str,
    pub reason: RejectionReason,
    pub link: String,
}

impl RejectionKey {
    fn sort_key(&self) -> (&str, &str, RejectionReason, &str) {
        (self.side, self.reason.stage(), self.reason, &self.link)
    }
}

impl Ord for RejectionKey {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.sort_key().cmp(&other.sort_key())
    }
}

impl PartialOrd for RejectionKey {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

/// One stage's figures.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageFigures {
    pub order: usize,
    pub entities_in: u64,
    pub entities_out: u64,
    /// Wall time on the objects' threads, summed over objects (objects run in parallel).
    pub seconds: f64,
    /// CPU time of every thread that worked on the stage (NaN without a thread clock).
    pub cpu_seconds: f64,
}

impl StageStats {
    /// Adds a stage's figures (summed when a stage reports several times).
    pub fn record(
        &mut self,
        stage: &'static str,
        order: usize,
        (entities_in, entities_out): (usize, usize),
        (seconds, cpu_seconds): (f64, f64),
    ) {
        let f = self.stages.entry(stage).or_default();
        f.order = order;
        f.entities_in += entities_in as u64;
        f.entities_out += entities_out as u64;
        f.seconds += seconds;
        f.cpu_seconds += cpu_seconds;
    }
}
