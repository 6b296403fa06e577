//! Stage 9: the four bimanual metrics per pair, then the optional per-object cap.

use super::StageCtx;
use crate::grasp::pairing::stratified_sample;
use crate::pipeline::components::*;
use crate::pipeline::sets::Stage;
use crate::rejection::RejectionReason;
use bevy_ecs::prelude::*;

/// Adds the stage's systems (metrics, then the cap), in its set, to `schedule`.
pub fn register(schedule: &mut Schedule, _world: &mut World) {
    schedule.add_systems((compute_metrics, cap_pairs).chain().in_set(Stage::Metrics));
}

/// Computes the raw metrics of every pair from the union of both hands' contacts.
pub fn compute_metrics(
    mut commands: Commands,
    pairs: Query<(Entity, &GraspPairOf), Without<PairMetrics>>,
    contacts: Query<&Contacts>,
    mut ctx: StageCtx,
) {
    let items: Vec<_> = pairs
        .iter()
        .filter_map(|(e, of)| Some((e, &contacts.get(of.right).ok()?.0, &contacts.get(of.left).ok()?.0)))
        .collect();
    let metrics = ctx.par_map(Stage::Metrics, &items, |s, (_, r, l)| s.metrics(r, l));
    for ((e, ..), m) in items.iter().zip(metrics) {
        commands.entity(*e).insert(PairMetrics(m));
    }
    ctx.count(Stage::Metrics, items.len(), items.len());
}

/// Keeps a stratified sample (by force closure residual) when the schedule caps pairs.
pub fn cap_pairs(mut commands: Commands, pairs: Query<(Entity, &PairKey, &PairMetrics)>, mut ctx: StageCtx) {
    let cap = ctx.data.params.0.pair_hands.max_pairs_per_object as usize;
    if cap == 0 {
        return;
    }
    let mut items: Vec<_> = pairs.iter().collect();
    items.sort_by_key(|(_, k, _)| **k);
    let keys: Vec<f64> = items.iter().map(|(.., m)| m.0.fc_residual).collect();
    let mut keep_flags = vec![false; items.len()];
    for i in stratified_sample(&keys, cap) {
        keep_flags[i] = true;
    }
    for ((e, ..), keep) in items.iter().zip(keep_flags) {
        if !keep {
            commands.entity(*e).insert(CappedOut);
            *ctx.stats.rejected.entry(RejectionReason::PairCap).or_default() += 1;
        }
    }
}
