//! Criterion benchmarks of the pipeline's stages, one group per stage, each over the pure
//! functions the stage's systems call (sequentially: the systems spread the same calls over
//! rayon), plus `end_to_end` over `pipeline::run_object`.
//!
//! Inputs are prepared once, outside the timed closures, from the bundled rh8d hands and the
//! bundled cylinder with fixed seeds, following the pipeline's stage order. Each group's
//! throughput is the number of entities (objects, candidates, grasps, pairs) one iteration
//! processes. Short warm-up and measurement times keep a whole run to a few minutes.

use bimanus::grasp::approach::approach;
use bimanus::grasp::c_shape::{self, fit, world_from_candidate, CShape, Fit};
use bimanus::grasp::hand_object::{find_contacts, ContactPoint};
use bimanus::grasp::local_frame::{local_frame, LocalFrame};
use bimanus::grasp::pairing::{bimanual_contacts, hands_collide, palm_distance};
use bimanus::grasp::pso::optimise;
use bimanus::grasp::refine::{HandPose, PsoPhase, Refiner};
use bimanus::grasp::sampling::{on_side, side_indices};
use bimanus::hand::{HandPair, Side};
use bimanus::math::{Pose, Vec3};
use bimanus::metrics::BimanualMetrics;
use bimanus::object::{load_object, prepare_object, LoadedObject, PreparedObject};
use bimanus::physics::setup::{push_shake_bodies, shake_object};
use bimanus::physics::{shake_test, ShakeBody, ShakeObject};
use bimanus::pipeline::run_object;
use bimanus::schedule::Schedule;
use bimanus::seed::derive_seed;
use criterion::measurement::WallTime;
use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkGroup, Criterion, SamplingMode, Throughput};
use rand::{Rng, SeedableRng};
use std::hint::black_box;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

/// Run seed of every benchmark input.
const SEED: u64 = 7;
/// Surface points drawn per side for the per-stage inputs.
const POINTS_PER_SIDE: u32 = 24;
/// Candidates refined by the (expensive) PSO group.
const PSO_CANDIDATES: usize = 2;
/// Pairs shaken by the shake_test group.
const SHAKE_PAIRS: usize = 2;
/// Surface points per side of the end-to-end runs.
const E2E_POINTS_PER_SIDE: u32 = 6;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn load_hands() -> HandPair {
    let dir = root().join("assets/hands/rh8d");
    HandPair::load(&dir, &dir.join("profile.toml"), false).expect("bundled rh8d hands load")
}

fn load(name: &str) -> LoadedObject {
    load_object(&root().join(format!("assets/objects/{name}.obj"))).expect("bundled object loads")
}

fn refiner<'a>(hands: &'a HandPair, side: Side, object: &'a PreparedObject, s: &'a Schedule) -> Refiner<'a> {
    Refiner {
        hand: hands.hand(side),
        cloud: &object.cloud,
        sc: &s.shape_complementarity,
        penetration_tolerance_m: s.close_fingers.penetration_tolerance_m,
    }
}

/// A candidate on its way through stages 2 to 7.
#[derive(Clone)]
struct Candidate {
    side: Side,
    point: Vec3,
    frame: LocalFrame,
    fit: Option<Fit>,
    initial: Option<HandPose>,
}

/// A finished single-hand grasp: final pose, link poses, contacts.
struct Grasp {
    side: Side,
    pose: HandPose,
    links: Vec<Pose>,
    contacts: Vec<ContactPoint>,
}

/// Everything the per-stage groups read, built once in the pipeline's order.
struct Inputs {
    hands: HandPair,
    schedule: Schedule,
    loaded: LoadedObject,
    object: PreparedObject,
    rotations_rad: Vec<f32>,
    shapes: Vec<CShape>,
    /// Sampled and oriented points (input of fit_c_shape).
    sampled: Vec<Candidate>,
    /// Fitted candidates (input of approach).
    fitted: Vec<Candidate>,
    /// Posed candidates, initial hand pose set (input of close_fingers).
    posed: Vec<Candidate>,
    /// Refined grasps by close-until-contact (input of contacts).
    closed: Vec<(Side, HandPose)>,
    /// Grasps with contacts (input of pair_hands).
    grasps: Vec<Grasp>,
    /// Pairs in reach that do not collide (input of metrics), as indices into `grasps`.
    pairs: Vec<(usize, usize)>,
}

fn inputs() -> Inputs {
    let hands = load_hands();
    let schedule = Schedule::default();
    let s = &schedule;
    let loaded = load("cylinder");
    let object_id = loaded.id.clone();
    let object = prepare_object(
        loaded.clone(),
        &s.object,
        derive_seed(SEED, &object_id, "prepare_object", 0),
    )
    .expect("cylinder prepares");
    let cloud = &object.cloud;

    // Stages 2 and 3: draw points per side, their local frames (as sample_points, orient).
    let mut sampled = Vec::new();
    for side in Side::BOTH {
        let candidates = side_indices(&cloud.points, s.sample_points.split_axis.index(), side);
        for k in 0..POINTS_PER_SIDE {
            let key = (side as u64) << 32 | k as u64;
            let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(derive_seed(SEED, &object_id, "sample_points", key));
            let i = candidates[rng.random_range(0..candidates.len())] as usize;
            let point = cloud.points[i];
            let o = &s.orient;
            let frame = local_frame(
                cloud,
                point,
                o.normal_radius_m,
                o.max_neighbours as usize,
                cloud.normals[i],
            );
            sampled.push(Candidate {
                side,
                point,
                frame,
                fit: None,
                initial: None,
            });
        }
    }

    // Stage 4.
    let rotations_rad: Vec<f32> = s.fit_c_shape.rotations_deg.iter().map(|d| d.to_radians()).collect();
    let shapes = CShape::all(&hands.c_shapes, s.fit_c_shape.model);
    let axis = s.sample_points.split_axis.index();
    let fitted: Vec<Candidate> = sampled
        .iter()
        .flat_map(|c| {
            let keep = |i: usize| on_side(cloud.points[i], axis, c.side);
            let fits = fit(
                &shapes,
                &rotations_rad,
                c.point,
                &c.frame,
                cloud,
                keep,
                s.fit_c_shape.candidates,
            );
            fits.into_iter().map(|f| Candidate {
                fit: Some(f),
                ..c.clone()
            })
        })
        .collect();

    // Stage 5, then the initial hand pose (close_fingers::pose_hands).
    let a = &s.approach;
    let step = s.close_fingers.closing_step_rad;
    let posed: Vec<Candidate> = fitted
        .iter()
        .filter_map(|c| {
            let f = c.fit.unwrap();
            let shape = &shapes[f.config];
            let start = world_from_candidate(c.point, &c.frame, rotations_rad[f.rotation_index]);
            let ap = approach(shape, &start, cloud, a.step_m, a.max_travel_m, s.run.max_approach_steps);
            let keep = |i: usize| on_side(cloud.points[i], axis, c.side);
            if shape.enclosed_points(&ap.world_from_candidate, cloud, keep).len() < a.min_enclosed as usize {
                return None;
            }
            let preshaped = HandPose {
                world_from_palm: c_shape::world_from_palm(&ap.world_from_candidate, shape),
                joints: hands.preshape_joints(c.side, f.config),
            };
            let rf = refiner(&hands, c.side, &object, s);
            let opened = rf.open_until_free(&preshaped, step);
            let initial = rf.retreat_until_free(&opened, a.step_m, s.close_fingers.max_retreat_m);
            Some(Candidate {
                initial: Some(initial),
                ..c.clone()
            })
        })
        .collect();

    // Stage 6 by close-until-contact, keeping the grasps within the penetration tolerance.
    let tolerance = s.close_fingers.penetration_tolerance_m;
    let closed: Vec<(Side, HandPose)> = posed
        .iter()
        .filter_map(|c| {
            let rf = refiner(&hands, c.side, &object, s);
            let pose = rf.close_until_contact(c.initial.as_ref().unwrap(), step);
            (rf.quality(&pose).penetration_m <= tolerance).then_some((c.side, pose))
        })
        .collect();

    // Stage 7.
    let grasps: Vec<Grasp> = closed
        .iter()
        .filter_map(|(side, pose)| {
            let hand = hands.hand(*side);
            let mut links = Vec::new();
            hand.world_from_links(&pose.world_from_palm, &pose.joints, &mut links);
            let contacts = find_contacts(hand, &links, cloud, s.contacts.tolerance_m);
            (!contacts.is_empty()).then(|| Grasp {
                side: *side,
                pose: pose.clone(),
                links,
                contacts,
            })
        })
        .collect();

    // Stage 8.
    let (rights, lefts) = split_sides(&grasps);
    let mut pairs = Vec::new();
    for &r in &rights {
        for &l in &lefts {
            if pair_ok(&hands, s, &grasps[r], &grasps[l]) {
                pairs.push((r, l));
            }
        }
    }

    Inputs {
        hands,
        schedule,
        loaded,
        object,
        rotations_rad,
        shapes,
        sampled,
        fitted,
        posed,
        closed,
        grasps,
        pairs,
    }
}

fn split_sides(grasps: &[Grasp]) -> (Vec<usize>, Vec<usize>) {
    let of = |side: Side| {
        (0..grasps.len())
            .filter(|&i| grasps[i].side == side)
            .collect::<Vec<_>>()
    };
    (of(Side::Right), of(Side::Left))
}

/// The pair_hands verdict: palms in reach, then no hand-hand collision.
fn pair_ok(hands: &HandPair, s: &Schedule, r: &Grasp, l: &Grasp) -> bool {
    let d = palm_distance(&r.pose.world_from_palm, &l.pose.world_from_palm);
    (s.pair_hands.d_min_m..=s.pair_hands.d_max_m).contains(&d)
        && !hands_collide(&hands.right, &r.links, &hands.left, &l.links)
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

fn stages(c: &mut Criterion) {
    let inp = inputs();
    let s = &inp.schedule;
    let hands = &inp.hands;
    let object = &inp.object;
    let cloud = &object.cloud;
    eprintln!(
        "inputs: {} cloud points, {} sampled, {} fitted, {} posed, {} closed, {} grasps, {} pairs",
        cloud.len(),
        inp.sampled.len(),
        inp.fitted.len(),
        inp.posed.len(),
        inp.closed.len(),
        inp.grasps.len(),
        inp.pairs.len()
    );

    // Stage 1: scale, centre and sample one object (the loaded object's clone is not timed).
    let mut g = group(c, "prepare_object", 1);
    let seed = derive_seed(SEED, &inp.loaded.id, "prepare_object", 0);
    g.bench_function("cylinder", |b| {
        b.iter_batched(
            || inp.loaded.clone(),
            |loaded| prepare_object(black_box(loaded), &s.object, seed).unwrap(),
            BatchSize::SmallInput,
        )
    });
    g.finish();

    // Stage 4: per rotation, the most closed collision-free configuration per sampled point.
    let axis = s.sample_points.split_axis.index();
    let mut g = group(c, "fit_c_shape", inp.sampled.len());
    g.bench_function("cylinder", |b| {
        b.iter(|| {
            inp.sampled
                .iter()
                .map(|c| {
                    let keep = |i: usize| on_side(cloud.points[i], axis, c.side);
                    fit(
                        &inp.shapes,
                        &inp.rotations_rad,
                        c.point,
                        &c.frame,
                        cloud,
                        keep,
                        s.fit_c_shape.candidates,
                    )
                })
                .collect::<Vec<_>>()
        })
    });
    g.finish();

    // Stage 5: slide in until contact, then count the enclosed points.
    let a = &s.approach;
    let mut g = group(c, "approach", inp.fitted.len());
    g.bench_function("cylinder", |b| {
        b.iter(|| {
            inp.fitted
                .iter()
                .map(|c| {
                    let f = c.fit.unwrap();
                    let shape = &inp.shapes[f.config];
                    let start = world_from_candidate(c.point, &c.frame, inp.rotations_rad[f.rotation_index]);
                    let ap = approach(shape, &start, cloud, a.step_m, a.max_travel_m, s.run.max_approach_steps);
                    let keep = |i: usize| on_side(cloud.points[i], axis, c.side);
                    shape.enclosed_points(&ap.world_from_candidate, cloud, keep).len()
                })
                .sum::<usize>()
        })
    });
    g.finish();

    // Stage 6 by PSO: palm phase, then joint phase, from each candidate's initial pose.
    let pso = &s.close_fingers.pso;
    let few: Vec<&Candidate> = inp.posed.iter().take(PSO_CANDIDATES).collect();
    let mut g = slow_group(c, "close_fingers_pso", few.len());
    g.bench_function("cylinder", |b| {
        b.iter(|| {
            few.iter()
                .enumerate()
                .map(|(i, c)| {
                    let rf = refiner(hands, c.side, object, s);
                    let mut pose = c.initial.clone().unwrap();
                    for (phase, stage) in [(PsoPhase::Palm, "pso_palm"), (PsoPhase::Joints, "pso_joints")] {
                        let search = rf.search_box(phase, &pose, pso);
                        let out = optimise(
                            |x| rf.fitness(rf.quality(&rf.decode(phase, &pose, x))),
                            &search,
                            pso,
                            derive_seed(SEED, &object.id, stage, i as u64),
                        );
                        pose = rf.decode(phase, &pose, &out.best_position);
                    }
                    rf.quality(&pose)
                })
                .collect::<Vec<_>>()
        })
    });
    g.finish();

    // Stage 6 by close-until-contact.
    let step = s.close_fingers.closing_step_rad;
    let mut g = group(c, "close_fingers_close_until_contact", inp.posed.len());
    g.bench_function("cylinder", |b| {
        b.iter(|| {
            inp.posed
                .iter()
                .map(|c| refiner(hands, c.side, object, s).close_until_contact(c.initial.as_ref().unwrap(), step))
                .collect::<Vec<_>>()
        })
    });
    g.finish();

    // Stage 7: link poses and contacts of every refined grasp.
    let mut g = group(c, "contacts", inp.closed.len());
    g.bench_function("cylinder", |b| {
        let mut links = Vec::new();
        b.iter(|| {
            inp.closed
                .iter()
                .map(|(side, pose)| {
                    let hand = hands.hand(*side);
                    hand.world_from_links(&pose.world_from_palm, &pose.joints, &mut links);
                    find_contacts(hand, &links, cloud, s.contacts.tolerance_m).len()
                })
                .sum::<usize>()
        })
    });
    g.finish();

    // Stage 8: every right grasp with every left grasp.
    let (rights, lefts) = split_sides(&inp.grasps);
    let mut g = group(c, "pair_hands", rights.len() * lefts.len());
    g.bench_function("cylinder", |b| {
        b.iter(|| {
            let mut kept = 0usize;
            for &r in &rights {
                for &l in &lefts {
                    kept += pair_ok(hands, s, &inp.grasps[r], &inp.grasps[l]) as usize;
                }
            }
            kept
        })
    });
    g.finish();

    // Stage 9: the bimanual metrics of every kept pair.
    let mut g = group(c, "metrics", inp.pairs.len());
    g.bench_function("cylinder", |b| {
        b.iter(|| {
            inp.pairs
                .iter()
                .map(|&(r, l)| {
                    let contacts = bimanual_contacts(&inp.grasps[r].contacts, &inp.grasps[l].contacts);
                    BimanualMetrics::compute(&contacts, s.metrics.eps)
                })
                .collect::<Vec<_>>()
        })
    });
    g.finish();

    // Stage 10: shake a few pairs the pipeline kept (its run with the shake test disabled).
    let mut no_shake = Schedule::default();
    no_shake.sample_points.points_per_side = 12;
    no_shake.shake_test.enabled = false;
    let result = run_object(
        load("cylinder"),
        Arc::new(load_hands()),
        Arc::new(no_shake.clone()),
        SEED,
    )
    .expect("cylinder runs");
    let st = &no_shake.shake_test;
    let body: ShakeObject = shake_object(&result.object, st.object_shape).expect("bundled object hulls");
    let shaken: Vec<Vec<ShakeBody>> = result
        .pairs
        .iter()
        .take(SHAKE_PAIRS)
        .map(|p| {
            let mut bodies = Vec::new();
            push_shake_bodies(
                &hands.right,
                &result.grasps[p.right].final_pose,
                &result.object,
                st,
                &mut bodies,
            );
            push_shake_bodies(
                &hands.left,
                &result.grasps[p.left].final_pose,
                &result.object,
                st,
                &mut bodies,
            );
            bodies
        })
        .collect();
    eprintln!("shake_test: {} of {} pipeline pairs", shaken.len(), result.pairs.len());
    let mut g = slow_group(c, "shake_test", shaken.len());
    g.bench_function("cylinder", |b| {
        b.iter(|| {
            shaken
                .iter()
                .map(|links| shake_test(&body, links, &st.physics).unwrap().passed)
                .collect::<Vec<_>>()
        })
    });
    g.finish();

    // The whole per-object pipeline (shake test on) on two objects.
    let hands = Arc::new(load_hands());
    let mut e2e = Schedule::default();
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
