//! Stage 9: the four bimanual metrics per pair, then the optional per-object cap.

use super::record;
use crate::grasp::pairing::{bimanual_contacts, stratified_sample};
use crate::metrics::BimanualMetrics;
use crate::pipeline::components::*;
use crate::pipeline::resources::{RunParams, StageStats};
use crate::pipeline::sets::Stage;
use bevy_ecs::prelude::*;
use rayon::prelude::*;
use std::time::Instant;

/// Computes the raw metrics of every pair from the union of both hands' contacts.
pub fn compute_metrics(
    mut commands: Commands,
    pairs: Query<(Entity, &GraspPairOf), Without<PairMetrics>>,
    contacts: Query<&Contacts>,
    params: Res<RunParams>,
    mut stats: ResMut<StageStats>,
) {
    let started = Instant::now();
    let eps = params.0.metrics.eps;
    let items: Vec<_> = pairs
        .iter()
        .filter_map(|(e, of)| Some((e, &contacts.get(of.right).ok()?.0, &contacts.get(of.left).ok()?.0)))
        .collect();
    let metrics: Vec<BimanualMetrics> = items
        .par_iter()
        .map(|(_, r, l)| BimanualMetrics::compute(&bimanual_contacts(r, l), eps))
        .collect();
    for ((e, ..), m) in items.iter().zip(metrics) {
        commands.entity(*e).insert(PairMetrics(m));
    }
    record(&mut stats, Stage::Metrics, started, items.len(), items.len());
}

/// Keeps a stratified sample (by force closure residual) when the schedule caps pairs.
pub fn cap_pairs(
    mut commands: Commands,
    pairs: Query<(Entity, &PairKey, &PairMetrics)>,
    params: Res<RunParams>,
    mut stats: ResMut<StageStats>,
) {
    let cap = params.0.pair_hands.max_pairs_per_object as usize;
    if cap == 0 {
        return;
    }
    let mut items: Vec<_> = pairs.iter().collect();
    items.sort_by_key(|(_, k, _)| **k);
    let keys: Vec<f64> = items.iter().map(|(.., m)| m.0.fc_residual).collect();
    let keep = stratified_sample(&keys, cap);
    let mut keep_flags = vec![false; items.len()];
    for i in keep {
        keep_flags[i] = true;
    }
    for ((e, ..), keep) in items.iter().zip(keep_flags) {
        if !keep {
            commands.entity(*e).insert(CappedOut);
            *stats.rejected.entry("pair_cap").or_default() += 1;
        }
    }
}
