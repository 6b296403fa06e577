//! One file per stage; each system queries its entities, maps them through the stage's pure
//! operation ([`crate::stage`]) in parallel with [`StageCtx::par_map`], and writes
//! components. Each file's `register` adds its stage's systems and sub-schedules, which
//! `run.rs` calls stage by stage; the sets run only once the object is prepared (`run_if` there).
pub mod approach;
pub mod close_fingers;
pub mod contacts;
pub mod fit_c_shape;
pub mod metrics;
pub mod orient;
pub mod pair_hands;
pub mod prepare_object;
pub mod sample_points;
pub mod shake_test;

use super::clock::StageClock;
use super::resources::{Hands, ObjectModel, RunParams, RunSeed, StageStats};
use super::sets::Stage;
use crate::seed::derive_seed;
use crate::stage::StageInputs;
use bevy_ecs::prelude::*;
use bevy_ecs::system::SystemParam;
use rayon::prelude::*;

/// Stops `clock` and adds its times and the entities to `stage`'s figures.
pub(crate) fn record(stats: &mut StageStats, stage: Stage, clock: StageClock, entities_in: usize, entities_out: usize) {
    stats.record(stage.name(), stage.order(), (entities_in, entities_out), clock.finish());
}

/// The read-only resources every stage reads (present once the object is prepared).
#[derive(SystemParam)]
pub struct StageData<'w> {
    pub hands: Res<'w, Hands>,
    pub object: Res<'w, ObjectModel>,
    pub params: Res<'w, RunParams>,
    pub seed: Res<'w, RunSeed>,
}

impl StageData<'_> {
    /// The stage's pure inputs.
    pub fn inputs(&self) -> StageInputs<'_> {
        StageInputs {
            hands: &self.hands.0,
            link_boxes: &self.hands.1,
            object: &self.object.0,
            params: &self.params.0,
        }
    }

    /// The seed of entity `key`'s draws in `stage`.
    pub fn seed_of(&self, stage: &str, key: u64) -> u64 {
        derive_seed(self.seed.seed, &self.seed.object_id, stage, key)
    }
}

/// A stage system's context: the shared inputs and the stage figures it records.
#[derive(SystemParam)]
pub struct StageCtx<'w> {
    pub data: StageData<'w>,
    pub stats: ResMut<'w, StageStats>,
}

impl StageCtx<'_> {
    /// Maps `items` through `f` in parallel (rayon, order kept) and adds the time it took to
    /// `stage`'s figures.
    pub fn par_map<T: Sync, R: Send>(
        &mut self,
        stage: Stage,
        items: &[T],
        f: impl Fn(&StageInputs, &T) -> R + Sync + Send,
    ) -> Vec<R> {
        let clock = StageClock::start();
        let inputs = self.data.inputs();
        let out = items.par_iter().map(|item| clock.item(|| f(&inputs, item))).collect();
        record(&mut self.stats, stage, clock, 0, 0);
        out
    }

    /// Adds `entities_in` and `entities_out` to `stage`'s figures.
    pub fn count(&mut self, stage: Stage, entities_in: usize, entities_out: usize) {
        self.stats
            .record(stage.name(), stage.order(), (entities_in, entities_out), (0.0, 0.0));
    }

    /// Stops `clock` and adds its times and the entities to `stage`'s figures.
    pub fn record_since(&mut self, stage: Stage, clock: StageClock, entities_in: usize, entities_out: usize) {
        record(&mut self.stats, stage, clock, entities_in, entities_out);
    }
}
