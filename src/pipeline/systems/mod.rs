//! One file per stage; each system queries, calls a pure function (in parallel over entities
//! with rayon), and writes a component.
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

use super::resources::StageStats;
use super::sets::Stage;
use std::time::Instant;

/// Records a stage's figures since `started`.
pub(crate) fn record(stats: &mut StageStats, stage: Stage, started: Instant, entities_in: usize, entities_out: usize) {
    stats.record(
        stage.name(),
        stage.order(),
        entities_in,
        entities_out,
        started.elapsed().as_secs_f64(),
    );
}
