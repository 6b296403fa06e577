//! Criterion benchmarks of the pipeline's stages, one group per stage, each over the stage's
//! production operation ([`bimanus::stage::StageInputs`], called sequentially: the
//! systems spread the same calls over rayon), plus `close_fingers_pso` over the stage's own
//! systems on a World (and `close_fingers_pso_mesh_hand`, the same with the Allegro pair's
//! mesh colliders from `../shared`, skipped when it is absent), and `end_to_end` over
//! `pipeline::run_object`.
//!
//! Every input comes from the production pipeline: one World of the bundled cylinder and rh8d
//! hands, run once with a fixed seed (close-until-contact refinement, no shake test), whose
//! entities hold each stage's inputs and outputs. Each group's throughput is the number of
//! entities (objects, candidates, grasps, pairs) one iteration processes. Short warm-up and
//! measurement times keep a whole run to a few minutes.

use bevy_ecs::prelude::*;
use bimanus::config::RunConfig;
use bimanus::grasp::hand_object::ContactPoint;
use bimanus::grasp::refine::CloseMethod;
use bimanus::hand::{HandPair, HandPose, Side};
use bimanus::math::Pose;
use bimanus::object::{load_object, prepare_object, LoadedObject};
use bimanus::physics::params::SimFrame;
use bimanus::physics::setup::{pair_shake_bodies, shake_object};
use bimanus::physics::{shake_test, ShakeBody, ShakeObject};
use bimanus::pipeline::components::*;
use bimanus::pipeline::resources::{Hands, ObjectModel, RunParams};
use bimanus::pipeline::sets::Stage;
use bimanus::pipeline::{object_world, run_object, stage_schedule};
use bimanus::seed::derive_seed;
use bimanus::stage::{PairSide, StageInputs};
use bimanus::test_support::rh8d;
use criterion::measurement::WallTime;
use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkGroup, Criterion, SamplingMode, Throughput};
use std::hint::black_box;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

/// Run seed of every benchmark input.
const SEED: u64 = 7;
/// Surface points drawn per side for the per-stage inputs.
const POINTS_PER_SIDE: u32 = 24;
/// Surface points per side of the (expensive) PSO group's World.
const PSO_POINTS_PER_SIDE: u32 = 1;
/// Pairs shaken by the shake_test group.
const SHAKE_PAIRS: usize = 2;
/// Surface points per side of the end-to-end runs.
const E2E_POINTS_PER_SIDE: u32 = 6;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn load(name: &str) -> LoadedObject {
    load_object(&root().join(format!("assets/objects/{name}.obj"))).expect("bundled object loads")
}

/// The Allegro pair (convex mesh colliders) from the shared test data with its bundled
/// profile, or `None` (with a message) where the test data is absent.
fn load_mesh_collider_hands() -> Option<HandPair> {
    let dir = root().join("../shared/hands/allegro");
    if !dir.is_dir() {
        eprintln!("close_fingers_pso_mesh_hand: skipped, {} is absent", dir.display());
        return None;
    }
    let profile = root().join("assets/hands/allegro/profile.toml");
    Some(HandPair::load(&dir, &profile, false).expect("shared allegro hands load"))
}

/// The cylinder's World after the production stages `stages`, with `points_per_side`.
fn cylinder_world(method: CloseMethod, points_per_side: u32, stages: &[Stage]) -> World {
    cylinder_world_with(Arc::new(rh8d()), method, points_per_side, stages)
}

/// [`cylinder_world`] with another hand pair.
fn cylinder_world_with(hands: Arc<HandPair>, method: CloseMethod, points_per_side: u32, stages: &[Stage]) -> World {
    let mut params = RunConfig::default();
    params.sample_points.points_per_side = points_per_side;
    params.close_fingers.method = method;
    params.shake_test.enabled = false;
    let mut world = object_world(load("cylinder"), hands, Arc::new(params), SEED);
    stage_schedule(&mut world, stages).run(&mut world);
    world
}

/// Stage 6 by PSO on a World run through stage 5 with `hands` (building it is not timed).
fn bench_pso(c: &mut Criterion, name: &str, hands: Arc<HandPair>) {
    let before = &Stage::ALL[..Stage::CloseFingers.order()];
    let setup = || cylinder_world_with(hands.clone(), CloseMethod::Pso, PSO_POINTS_PER_SIDE, before);
    let mut probe = setup();
    let candidates = probe
        .query_filtered::<(), (With<WorldFromCandidate>, Without<Rejected>)>()
        .iter(&probe)
        .count();
    let mut g = slow_group(c, name, candidates);
    // A schedule belongs to the World it first ran on: one per World.
    let world_and_stage = || {
        let mut world = setup();
        let stage = stage_schedule(&mut world, &[Stage::CloseFingers]);
        (world, stage)
    };
    g.bench_function("cylinder", |b| {
        b.iter_batched(
            world_and_stage,
            |(mut w, mut stage)| stage.run(&mut w),
            BatchSize::PerIteration,
        )
    });
    g.finish();
}

/// Every stage's input, read from the entities of one production run.
struct Inputs {
    /// Sampled points with their local frame (input of orient and fit_c_shape).
    sampled: Vec<(Side, SurfacePoint, SurfaceFrame)>,
    /// Fitted candidates (input of approach).
    fitted: Vec<(Side, SurfacePoint, SurfaceFrame, CShapeFit)>,
    /// Approached candidates: configuration and C-shape pose (input of pose_hands).
    approached: Vec<(Side, usize, Pose)>,
    /// Initial hand poses (input of close_until_contact).
    posed: Vec<(Side, HandPose)>,
    /// Refined grasps within the penetration tolerance (input of contacts).
    closed: Vec<(Side, HandPose)>,
    /// Grasps with contacts: side, final palm pose, link poses, contacts (input of pair_hands).
    grasps: Vec<(Side, Pose, Vec<Pose>, Vec<ContactPoint>)>,
    /// Kept pairs, as indices into `grasps` (input of metrics).
    pairs: Vec<(usize, usize)>,
}

fn collect<Q: bevy_ecs::query::QueryData, F: bevy_ecs::query::QueryFilter, R>(
    world: &mut World,
    f: impl FnMut(bevy_ecs::query::QueryItem<'_, '_, Q::ReadOnly>) -> R,
) -> Vec<R> {
    let mut q = world.query_filtered::<Q, F>();
    q.iter(world).map(f).collect()
}

fn inputs(world: &mut World) -> Inputs {
    let sampled = collect::<(&HandSide, &SurfacePoint, &SurfaceFrame), (), _>(world, |(h, p, f)| (h.0, *p, *f));
    let fitted = collect::<(&HandSide, &SurfacePoint, &SurfaceFrame, &CShapeFit), (), _>(world, |(h, p, f, c)| {
        (h.0, *p, *f, *c)
    });
    let approached =
        collect::<(&HandSide, &CShapeFit, &WorldFromCandidate), With<InitialHandPose>, _>(world, |(h, c, w)| {
            (h.0, c.config, w.0)
        });
    let posed = collect::<(&HandSide, &InitialHandPose), (), _>(world, |(h, p)| (h.0, p.0.clone()));
    let closed =
        collect::<(&HandSide, &CurrentHandPose, Option<&Rejected>), With<Refinement>, _>(world, |(h, p, r)| {
            let refined = r.is_none_or(|r| r.0.stage() == "contacts");
            refined.then(|| (h.0, p.0.clone()))
        });
    let closed = closed.into_iter().flatten().collect();
    let with_contacts = collect::<(Entity, &HandSide, &CurrentHandPose, &FinalLinkPoses, &Contacts), (), _>(
        world,
        |(e, h, p, l, c)| (e, (h.0, p.0.world_from_palm, l.0.clone(), c.0.clone())),
    );
    let index = |e: Entity| with_contacts.iter().position(|(g, _)| *g == e);
    let pairs = collect::<&GraspPairOf, (), _>(world, |p| (p.right, p.left));
    let pairs = pairs
        .into_iter()
        .filter_map(|(r, l)| Some((index(r)?, index(l)?)))
        .collect();
    Inputs {
        sampled,
        fitted,
        approached,
        posed,
        closed,
        grasps: with_contacts.into_iter().map(|(_, g)| g).collect(),
        pairs,
    }
}

/// A group with the settings every stage shares.
fn group<'a>(c: &'a mut Criterion, name: &str, elements: usize) -> BenchmarkGroup<'a, WallTime> {
    let mut g = c.benchmark_group(name);
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .throughput(Throughput::Elements(elements as u64));
    g
}

/// A group for iterations of a second or more: flat sampling (10 iterations in all).
fn slow_group<'a>(c: &'a mut Criterion, name: &str, elements: usize) -> BenchmarkGroup<'a, WallTime> {
    let mut g = group(c, name, elements);
    g.sampling_mode(SamplingMode::Flat)
        .warm_up_time(Duration::from_millis(1))
        .measurement_time(Duration::from_secs(1));
    g
}

/// Benchmarks `op` over every item of `items` as group `name`.
fn bench_each<T, R>(c: &mut Criterion, name: &str, items: &[T], op: impl Fn(&T) -> R) {
    let mut g = group(c, name, items.len());
    g.bench_function("cylinder", |b| b.iter(|| items.iter().map(&op).collect::<Vec<R>>()));
    g.finish();
}

/// Stages 2 to 9 over the production run's entities.
fn per_entity_stages(c: &mut Criterion, world: &mut World) {
    let inp = inputs(world);
    let s = StageInputs {
        hands: &world.resource::<Hands>().0,
        link_boxes: &world.resource::<Hands>().1,
        object: &world.resource::<ObjectModel>().0,
        params: &world.resource::<RunParams>().0,
    };
    eprintln!(
        "inputs: {} cloud points, {} sampled, {} fitted, {} posed, {} closed, {} grasps, {} pairs",
        s.object.cloud.len(),
        inp.sampled.len(),
        inp.fitted.len(),
        inp.posed.len(),
        inp.closed.len(),
        inp.grasps.len(),
        inp.pairs.len()
    );
    let (shapes, rotations) = (s.c_shapes(), s.rotations_rad());
    bench_each(c, "orient", &inp.sampled, |(_, p, _)| {
        s.orient(p.point_index, p.position_object_frame)
    });
    bench_each(c, "fit_c_shape", &inp.sampled, |(side, p, f)| {
        s.fit(&shapes, &rotations, *side, p.position_object_frame, &f.0)
    });
    bench_each(c, "approach", &inp.fitted, |(side, p, f, fit)| {
        s.approach(
            &shapes[fit.config],
            *side,
            p.position_object_frame,
            &f.0,
            fit.rotation_rad,
        )
    });
    bench_each(c, "close_fingers_pose_hands", &inp.approached, |(side, config, c)| {
        s.initial_pose(*side, *config, c)
    });
    bench_each(c, "close_fingers_close_until_contact", &inp.posed, |(side, pose)| {
        s.close_until_contact(*side, pose)
    });
    bench_each(c, "contacts", &inp.closed, |(side, pose)| {
        s.contacts(*side, pose, None).0.len()
    });
    let (rights, lefts): (Vec<_>, Vec<_>) = inp.grasps.iter().partition(|g| g.0 == Side::Right);
    let all_pairs: Vec<_> = rights
        .iter()
        .flat_map(|r| lefts.iter().map(move |l| (*r, *l)))
        .collect();
    bench_each(c, "pair_hands", &all_pairs, |(r, l)| s.pair(side(r), side(l)).is_ok());
    bench_each(c, "metrics", &inp.pairs, |&(r, l)| {
        s.metrics(&inp.grasps[r].3, &inp.grasps[l].3)
    });
}

/// A grasp of [`Inputs::grasps`] as pair_hands reads it.
fn side(g: &(Side, Pose, Vec<Pose>, Vec<ContactPoint>)) -> PairSide<'_> {
    PairSide {
        world_from_palm: &g.1,
        world_from_links: &g.2,
    }
}

fn stages(c: &mut Criterion) {
    // Stage 1: scale, centre and sample one object (the loaded object's clone is not timed).
    let loaded = load("cylinder");
    let params = RunConfig::default();
    let mut g = group(c, "prepare_object", 1);
    let seed = derive_seed(SEED, &loaded.id, "prepare_object", 0);
    g.bench_function("cylinder", |b| {
        b.iter_batched(
            || loaded.clone(),
            |loaded| prepare_object(black_box(loaded), &params.object, seed).unwrap(),
            BatchSize::SmallInput,
        )
    });
    g.finish();

    let mut world = cylinder_world(CloseMethod::CloseUntilContact, POINTS_PER_SIDE, &Stage::ALL);
    per_entity_stages(c, &mut world);

    // Stage 6 by PSO: the stage's own systems (palm phase, then joint phase, particles as
    // entities), with the bundled RH8D (primitive colliders) and with Allegro (mesh colliders).
    bench_pso(c, "close_fingers_pso", Arc::new(rh8d()));
    if let Some(hands) = load_mesh_collider_hands() {
        bench_pso(c, "close_fingers_pso_mesh_hand", Arc::new(hands));
    }
    let hands = &rh8d();

    // Stage 10: shake a few pairs the pipeline kept (its run with the shake test disabled).
    let mut no_shake = RunConfig::default();
    no_shake.sample_points.points_per_side = 12;
    no_shake.shake_test.enabled = false;
    let result =
        run_object(load("cylinder"), Arc::new(rh8d()), Arc::new(no_shake.clone()), SEED).expect("cylinder runs");
    let st = &no_shake.shake_test;
    let body: ShakeObject = shake_object(&result.object, st.object_shape).expect("bundled object hulls");
    let shaken: Vec<Vec<ShakeBody>> = result
        .pairs
        .iter()
        .take(SHAKE_PAIRS)
        .map(|p| {
            let (right, left) = (&result.grasps[p.right].final_pose, &result.grasps[p.left].final_pose);
            pair_shake_bodies(hands, right, left, &result.object, st)
        })
        .collect();
    eprintln!("shake_test: {} of {} pipeline pairs", shaken.len(), result.pairs.len());
    let mut g = slow_group(c, "shake_test", shaken.len());
    // The default simulates in the hands' frame; the world frame (driven roots) for comparison.
    let mut in_world = st.physics.clone();
    in_world.frame = SimFrame::World;
    for (name, physics) in [("cylinder", &st.physics), ("cylinder_world_frame", &in_world)] {
        g.bench_function(name, |b| {
            b.iter(|| {
                shaken
                    .iter()
                    .map(|links| shake_test(&body, links, physics).unwrap().passed)
                    .collect::<Vec<_>>()
            })
        });
    }
    g.finish();

    // The whole per-object pipeline (shake test on) on two objects.
    let hands = Arc::new(rh8d());
    let mut e2e = RunConfig::default();
    e2e.sample_points.points_per_side = E2E_POINTS_PER_SIDE;
    let e2e = Arc::new(e2e);
    let objects: Vec<LoadedObject> = ["cylinder", "box"].into_iter().map(load).collect();
    let run_all = || -> usize {
        objects
            .iter()
            .map(|o| {
                let r = run_object(o.clone(), hands.clone(), e2e.clone(), SEED).expect("object runs");
                r.pairs
                    .iter()
                    .filter(|p| p.shake.as_ref().is_some_and(|s| s.passed))
                    .count()
            })
            .sum()
    };
    let validated = run_all();
    eprintln!("end_to_end: {validated} validated pairs per iteration");
    let mut g = slow_group(c, "end_to_end", validated);
    g.bench_function("cylinder+box", |b| b.iter(run_all));
    g.finish();
}

criterion_group!(benches, stages);
criterion_main!(benches);
