//! One World and Schedule per object: build them, run the stages, and read the surviving
//! grasps back out as plain records.

use super::components::*;
use super::resources::*;
use super::sets::Stage;
use super::systems::{
    approach, close_fingers, contacts, fit_c_shape, metrics, orient, pair_hands, prepare_object, sample_points,
    shake_test,
};
use crate::config::RunConfig;
use crate::grasp::hand_object::ContactPoint;
use crate::grasp::local_frame::LocalFrame;
use crate::hand::{HandPair, HandPose, Side};
use crate::math::Vec3;
use crate::object::{LoadedObject, PreparedObject};
use crate::Result;
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{ScheduleLabel, SingleThreadedExecutor};
use std::sync::Arc;

/// The per-object pipeline schedule.
#[derive(ScheduleLabel, Clone, Debug, PartialEq, Eq, Hash)]
pub struct GraspPipeline;

/// Everything known about one surviving single-hand grasp.
#[derive(Clone, Debug)]
pub struct GraspRecord {
    pub grasp_id: String,
    pub side: Side,
    pub key: SampleIndex,
    pub surface_point_index: u32,
    pub surface_point_object_frame: Vec3,
    pub surface_frame: LocalFrame,
    pub c_shape_config: usize,
    pub c_shape_rotation_index: usize,
    pub c_shape_rotation_rad: f32,
    pub approach_travel_m: f32,
    pub enclosed_points: Vec<u32>,
    pub initial_pose: HandPose,
    pub final_pose: HandPose,
    pub refinement: Refinement,
    pub contacts: Vec<ContactPoint>,
}

/// One kept bimanual pair: indices into the object's grasps, distance, metrics, shake result.
#[derive(Clone, Debug)]
pub struct PairRecord {
    pub pair_id: String,
    pub right: usize,
    pub left: usize,
    pub palm_distance_m: f32,
    pub metrics: crate::metrics::BimanualMetrics,
    pub shake: Option<crate::physics::ShakeResult>,
}

/// One object's outcome: the prepared object, its grasps (by side, then sample index), its
/// pairs (by right, then left sample index), and the per-stage figures.
pub struct ObjectResult {
    pub object: PreparedObject,
    /// The object-frame point the pairs' metrics took their moment arms about
    /// (`metrics.moment_origin`); the pairs table's contact positions are relative to it.
    pub moment_origin: crate::math::Vec3,
    pub grasps: Vec<GraspRecord>,
    pub pairs: Vec<PairRecord>,
    pub stats: StageStats,
}

/// The stable id of a pair: object and both candidates' keys (`box/R0004-L0028`).
pub fn pair_id(object_id: &str, right: SampleIndex, left: SampleIndex) -> String {
    format!("{object_id}/R{}-L{}", right.label(), left.label())
}

/// The stable id of a grasp: object, side and candidate key (never ECS entity bits), such as
/// `box/R0004`, or `box/R0004r2` for the rotation-2 candidate of sample 4.
pub fn grasp_id(object_id: &str, side: Side, key: SampleIndex) -> String {
    format!("{object_id}/{}{}", side.letter(), key.label())
}

/// The stage schedule: one system set per stage, chained in the pipeline's order, with the
/// stages' sub-schedules added to `world`. The executor is single-threaded because systems
/// parallelise over entities with rayon themselves, and objects run in parallel on the same
/// rayon pool: one pool, no nested pools.
pub fn build_schedule(world: &mut World) -> Schedule {
    stage_schedule(world, &Stage::ALL)
}

/// A schedule of only `stages` (in the pipeline's order), as [`build_schedule`] sets them
/// up: for benches and tests that run one stage on a World built by [`object_world`] and the
/// stages before it. Every stage after prepare_object runs only once the object is prepared.
pub fn stage_schedule(world: &mut World, stages: &[Stage]) -> Schedule {
    let mut s = Schedule::new(GraspPipeline);
    s.set_executor(SingleThreadedExecutor::new());
    for pair in Stage::ALL.windows(2) {
        s.configure_sets(pair[1].after(pair[0]));
    }
    for &stage in &Stage::ALL[1..] {
        s.configure_sets(stage.run_if(resource_exists::<ObjectModel>));
    }
    for &stage in stages {
        register(stage)(&mut s, world);
    }
    s
}

/// The function by which `stage`'s module adds its systems and sub-schedules, stage by stage.
fn register(stage: Stage) -> fn(&mut Schedule, &mut World) {
    match stage {
        Stage::PrepareObject => prepare_object::register,
        Stage::SamplePoints => sample_points::register,
        Stage::Orient => orient::register,
        Stage::FitCShape => fit_c_shape::register,
        Stage::Approach => approach::register,
        Stage::CloseFingers => close_fingers::register,
        Stage::Contacts => contacts::register,
        Stage::PairHands => pair_hands::register,
        Stage::Metrics => metrics::register,
        Stage::ShakeTest => shake_test::register,
    }
}

/// One object's World before any stage ran: the loaded object (for prepare_object), the
/// shared hands, schedule and seed, and empty figures; the stage schedule adds the rest.
pub fn object_world(loaded: LoadedObject, hands: Arc<HandPair>, params: Arc<RunConfig>, seed: u64) -> World {
    let mut world = World::new();
    world.insert_resource(RunSeed {
        seed,
        object_id: loaded.id.clone(),
    });
    world.insert_resource(ObjectSource(Some(loaded)));
    world.insert_resource(Hands::new(hands));
    world.insert_resource(RunParams(params));
    world.insert_resource(StageStats::default());
    world.insert_resource(Draws::default());
    world
}

/// Runs every stage on one object.
pub fn run_object(
    loaded: LoadedObject,
    hands: Arc<HandPair>,
    params: Arc<RunConfig>,
    seed: u64,
) -> Result<ObjectResult> {
    let object_id = loaded.id.clone();
    let moment_origin = params.metrics.moment_origin;
    let mut world = object_world(loaded, hands, params, seed);
    build_schedule(&mut world).run(&mut world);
    if let Some(failure) = world.remove_resource::<ObjectFailure>() {
        return Err(failure.0);
    }
    let mut stats = world.remove_resource::<StageStats>().unwrap_or_default();
    count_rejections(&mut world, &mut stats);
    let grasps = grasp_records(&mut world, &object_id);
    let pairs = pair_records(&mut world, &object_id, &grasps);
    let object = world
        .remove_resource::<ObjectModel>()
        .map(|m| m.0)
        .ok_or_else(|| crate::Error::Object {
            object: object_id,
            message: "object was not prepared".into(),
        })?;
    Ok(ObjectResult {
        moment_origin: moment_origin.point(object.centre_of_mass),
        object,
        grasps,
        pairs,
        stats,
    })
}

/// Adds every rejected candidate to the figures, by reason and by (side, reason, link).
fn count_rejections(world: &mut World, stats: &mut StageStats) {
    let hands = world.resource::<Hands>().0.clone();
    let mut rejected = world.query::<(&Rejected, Option<&HandSide>, Option<&PenetratingLink>)>();
    for (r, side, link) in rejected.iter(world) {
        *stats.rejected.entry(r.0).or_default() += 1;
        let key = RejectionKey {
            side: side.map_or("", |s| s.0.as_str()),
            reason: r.0,
            link: match (side, link) {
                (Some(s), Some(l)) => hands.hand(s.0).model.links[l.0].name.clone(),
                _ => String::new(),
            },
        };
        *stats.rejections.entry(key).or_default() += 1;
    }
}

/// The surviving single-hand grasps, by side, then candidate key.
fn grasp_records(world: &mut World, object_id: &str) -> Vec<GraspRecord> {
    let mut q = world.query_filtered::<(
        &HandSide,
        &SampleIndex,
        &SurfacePoint,
        &SurfaceFrame,
        &CShapeFit,
        &ApproachTravel,
        &EnclosedPoints,
        &InitialHandPose,
        &CurrentHandPose,
        &Refinement,
        &Contacts,
    ), Without<Rejected>>();
    let mut grasps: Vec<GraspRecord> = q
        .iter(world)
        .map(
            |(side, key, point, frame, fit, travel, enclosed, initial, current, refinement, contacts)| GraspRecord {
                grasp_id: grasp_id(object_id, side.0, *key),
                side: side.0,
                key: *key,
                surface_point_index: point.point_index,
                surface_point_object_frame: point.position_object_frame,
                surface_frame: frame.0,
                c_shape_config: fit.config,
                c_shape_rotation_index: fit.rotation_index,
                c_shape_rotation_rad: fit.rotation_rad,
                approach_travel_m: travel.0,
                enclosed_points: enclosed.0.clone(),
                initial_pose: initial.0.clone(),
                final_pose: current.0.clone(),
                refinement: *refinement,
                contacts: contacts.0.clone(),
            },
        )
        .collect();
    grasps.sort_by_key(|g| (g.side, g.key));
    grasps
}

/// The kept pairs (not capped out), as indices into `grasps`, by right, then left key.
fn pair_records(world: &mut World, object_id: &str, grasps: &[GraspRecord]) -> Vec<PairRecord> {
    let position = |side: Side, key: SampleIndex| grasps.iter().position(|g| g.side == side && g.key == key);
    let mut pq =
        world.query_filtered::<(&PairKey, &PalmDistance, &PairMetrics, Option<&ShakeOutcome>), Without<CappedOut>>();
    let mut pairs: Vec<PairRecord> = pq
        .iter(world)
        .filter_map(|(key, d, m, shake)| {
            Some(PairRecord {
                pair_id: pair_id(object_id, key.right, key.left),
                right: position(Side::Right, key.right)?,
                left: position(Side::Left, key.left)?,
                palm_distance_m: d.0,
                metrics: m.0.clone(),
                shake: shake.map(|s| s.0.clone()),
            })
        })
        .collect();
    pairs.sort_by_key(|p| (grasps[p.right].key, grasps[p.left].key));
    pairs
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rejection::RejectionReason;
    use crate::test_support::rh8d;
    use std::path::Path;
    use std::sync::mpsc;
    use std::time::Duration;

    #[test]
    fn bundled_cylinder_yields_grasps_on_both_sides() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let hands = rh8d();
        let loaded = crate::object::load_object(&root.join("assets/objects/cylinder.obj")).unwrap();
        let mut params = RunConfig::default();
        params.sample_points.points_per_side = 12;
        let r = run_object(loaded, Arc::new(hands), Arc::new(params), 7).unwrap();
        for side in Side::BOTH {
            assert!(
                r.grasps.iter().any(|g| g.side == side),
                "no {side:?} grasp; {:?}",
                r.stats
            );
        }
    }

    /// How long the redraw-loop regression may run before it counts as spinning forever.
    const REDRAW_TIMEOUT: Duration = Duration::from_secs(if cfg!(debug_assertions) { 300 } else { 60 });

    /// Regression: an object refused by prepare_object (here a 0.1 mm voxel over the cloud
    /// budget) left no ObjectModel, so the redraw loop drew nothing and spun forever. The run
    /// goes on its own thread so that a regression fails here instead of hanging the suite.
    #[test]
    fn redraw_loop_ends_when_the_object_is_refused() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let loaded = crate::object::load_object(&root.join("assets/objects/cylinder.obj")).unwrap();
        let mut params = RunConfig::default();
        params.object.voxel_m = 1e-4;
        let (done, finished) = mpsc::channel();
        std::thread::spawn(move || {
            let refused = run_object(loaded, Arc::new(rh8d()), Arc::new(params), 7).is_err();
            let _ = done.send(refused);
        });
        match finished.recv_timeout(REDRAW_TIMEOUT) {
            Ok(refused) => assert!(refused, "the object must be refused"),
            Err(mpsc::RecvTimeoutError::Timeout) => {
                panic!("the refused object's run did not end within {REDRAW_TIMEOUT:?}: the redraw loop spins")
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => panic!("the refused object's run panicked"),
        }
    }

    #[test]
    fn redraws_until_each_side_has_its_fitted_samples() {
        // The box's wide faces never fit the published C-shape, so one draw per sample leaves
        // few candidates; with redraws each side reaches points_per_side fitted samples.
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let hands = Arc::new(rh8d());
        let loaded = crate::object::load_object(&root.join("assets/objects/box.obj")).unwrap();
        let fitted = |draws_per_point: u32| {
            let mut params = RunConfig::default();
            params.sample_points.points_per_side = 8;
            params.sample_points.max_draws_per_point = draws_per_point;
            params.close_fingers.method = crate::grasp::refine::CloseMethod::CloseUntilContact;
            params.shake_test.enabled = false;
            let r = run_object(loaded.clone(), hands.clone(), Arc::new(params), 3).unwrap();
            r.stats.stages["fit_c_shape"].entities_out
        };
        let (once, redrawn) = (fitted(1), fitted(200));
        assert_eq!(redrawn, 16, "8 fitted samples per side with redraws");
        assert!(once < redrawn, "one draw per sample fits fewer: {once}");
    }

    #[test]
    fn rejection_rows_add_up_to_the_reason_counts_and_name_side_and_link() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let hands = rh8d();
        let loaded = crate::object::load_object(&root.join("assets/objects/box.obj")).unwrap();
        let mut params = RunConfig::default();
        params.sample_points.points_per_side = 12;
        params.shake_test.enabled = false;
        let r = run_object(loaded, Arc::new(hands), Arc::new(params), 5).unwrap();
        let mut by_reason = std::collections::BTreeMap::new();
        for (k, n) in &r.stats.rejections {
            *by_reason.entry(k.reason).or_default() += n;
            let per_candidate = k.reason.stage() != "pair_hands";
            assert!(!per_candidate || k.side == "right" || k.side == "left", "{k:?}");
            assert!(
                k.reason != RejectionReason::Penetration || !k.link.is_empty(),
                "{k:?} names no link"
            );
            assert!(
                k.reason != RejectionReason::PairHandCollision || k.link.contains('+'),
                "{k:?}"
            );
        }
        assert!(!by_reason.is_empty(), "some candidate is rejected: {:?}", r.stats);
        for (reason, n) in by_reason {
            assert_eq!(r.stats.rejected.get(&reason), Some(&n), "reason {reason}");
        }
    }
}
