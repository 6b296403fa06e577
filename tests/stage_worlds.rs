//! Per-stage World tests, as bevy's own tests do: a World with the bundled cylinder prepared
//! (stage 1), a constructed input or the stages before, then only the stage under test; the
//! checks read the components it wrote.

mod common;

use bevy_ecs::prelude::*;
use bimanus::config::RunConfig;
use bimanus::grasp::refine::CloseMethod;
use bimanus::grasp::sampling::on_side;
use bimanus::hand::{HandPair, Side};
use bimanus::pipeline::components::*;
use bimanus::pipeline::resources::{Hands, ObjectModel, RunParams};
use bimanus::pipeline::sets::Stage;
use bimanus::pipeline::systems::close_fingers::PsoProgress;
use bimanus::pipeline::{object_world, stage_schedule};
use bimanus::rejection::RejectionReason;
use bimanus::stage::StageInputs;
use common::{rh8d, root};
use std::sync::Arc;

const SEED: u64 = 11;

fn hands() -> Arc<HandPair> {
    Arc::new(rh8d())
}

/// The cylinder's World after the stages before `stage`.
fn world_before(stage: Stage, params: RunConfig) -> World {
    let loaded = bimanus::object::load_object(&root().join("assets/objects/cylinder.obj")).unwrap();
    let mut world = object_world(loaded, hands(), Arc::new(params), SEED);
    stage_schedule(&mut world, &Stage::ALL[..stage.order()]).run(&mut world);
    assert!(world.contains_resource::<ObjectModel>(), "the cylinder prepares");
    world
}

fn run_stage(world: &mut World, stage: Stage) {
    stage_schedule(world, &[stage]).run(world);
}

/// Calls `f` with the World's stage inputs.
fn with_inputs<R>(world: &World, f: impl FnOnce(StageInputs) -> R) -> R {
    f(StageInputs {
        hands: &world.resource::<Hands>().0,
        link_boxes: &world.resource::<Hands>().1,
        object: &world.resource::<ObjectModel>().0,
        params: &world.resource::<RunParams>().0,
    })
}

fn small() -> RunConfig {
    let mut p = RunConfig::default();
    p.sample_points.points_per_side = 4;
    p.shake_test.enabled = false;
    p
}

#[test]
fn orient_gives_each_constructed_point_a_unit_frame_facing_out() {
    let mut world = world_before(Stage::SamplePoints, small());
    let points: Vec<(u32, bimanus::math::Vec3)> = {
        let cloud = &world.resource::<ObjectModel>().0.cloud;
        [0usize, cloud.len() / 2, cloud.len() - 1]
            .iter()
            .map(|&i| (i as u32, cloud.points[i]))
            .collect()
    };
    let entities: Vec<Entity> = points
        .iter()
        .map(|&(point_index, position_object_frame)| {
            world
                .spawn(SurfacePoint {
                    point_index,
                    position_object_frame,
                })
                .id()
        })
        .collect();
    run_stage(&mut world, Stage::Orient);
    let normals = world.resource::<ObjectModel>().0.cloud.normals.clone();
    for (e, (i, _)) in entities.iter().zip(&points) {
        let f = world
            .get::<SurfaceFrame>(*e)
            .unwrap_or_else(|| panic!("point {i}: no frame"))
            .0;
        for (name, v) in [
            ("normal", f.normal),
            ("axis", f.curvature_axis),
            ("binormal", f.binormal),
        ] {
            assert!((v.length() - 1.0).abs() < 1e-4, "point {i}: {name} {v:?} is not unit");
        }
        assert!(
            f.normal.dot(f.curvature_axis).abs() < 1e-4,
            "point {i}: frame not orthogonal"
        );
        assert!(
            f.normal.dot(normals[*i as usize]) > 0.5,
            "point {i}: normal {:?} turned away from the mesh normal",
            f.normal
        );
    }
    let stats = world.resource::<bimanus::pipeline::resources::StageStats>();
    assert_eq!(stats.stages["orient"].entities_in, 3);
}

#[test]
fn fit_c_shape_fits_collision_free_or_rejects_for_c_shape_collision() {
    let mut world = world_before(Stage::FitCShape, small());
    run_stage(&mut world, Stage::FitCShape);
    let mut q = world.query::<(
        &HandSide,
        &SurfacePoint,
        &SurfaceFrame,
        Option<&CShapeFit>,
        Option<&Rejected>,
    )>();
    let rows: Vec<_> = q
        .iter(&world)
        .map(|(s, p, f, fit, r)| (s.0, *p, *f, fit.copied(), r.copied()))
        .collect();
    assert!(rows.iter().any(|r| r.3.is_some()), "some point fits");
    with_inputs(&world, |s| {
        let shapes = s.c_shapes();
        for (side, p, f, fit, rejected) in &rows {
            match (fit, rejected) {
                (Some(fit), None) => {
                    let pose =
                        bimanus::grasp::c_shape::world_from_candidate(p.position_object_frame, &f.0, fit.rotation_rad);
                    let axis = s.params.sample_points.split_axis.index();
                    let keep = |i: usize| on_side(s.object.cloud.points[i], axis, *side);
                    assert!(
                        !shapes[fit.config].collides(&pose, &s.object.cloud, keep),
                        "point {}: fitted C-shape collides",
                        p.point_index
                    );
                }
                (None, Some(r)) => assert_eq!(r.0, RejectionReason::CShapeCollision, "point {}", p.point_index),
                other => panic!("point {}: fit and rejection {other:?}", p.point_index),
            }
        }
    });
}

/// With `fitted_when = "enough_enclosed"` stage 4 runs each fit's approach to accept it; it
/// carries that approach, stage 5 takes it instead of running the same approach again, and
/// what stage 5 writes is the approach run afresh.
#[test]
fn an_enough_enclosed_fit_carries_the_approach_that_stage_5_writes() {
    let mut params = small();
    params.fit_c_shape.fitted_when = bimanus::grasp::c_shape::FittedWhen::EnoughEnclosed;
    let mut world = world_before(Stage::FitCShape, params);
    run_stage(&mut world, Stage::FitCShape);
    let mut q = world.query_filtered::<(
        Entity,
        &HandSide,
        &SurfacePoint,
        &SurfaceFrame,
        &CShapeFit,
        Option<&FitApproach>,
    ), Without<Rejected>>();
    let fitted: Vec<_> = q
        .iter(&world)
        .map(|(e, side, p, f, fit, carried)| (e, side.0, *p, *f, *fit, carried.cloned()))
        .collect();
    assert!(!fitted.is_empty(), "some point fits");
    let afresh: Vec<_> = with_inputs(&world, |s| {
        let shapes = s.c_shapes();
        fitted
            .iter()
            .map(|(_, side, p, f, fit, carried)| {
                let a = s.approach(
                    &shapes[fit.config],
                    *side,
                    p.position_object_frame,
                    &f.0,
                    fit.rotation_rad,
                );
                let carried = carried
                    .as_ref()
                    .unwrap_or_else(|| panic!("point {}: no approach carried", p.point_index));
                assert_eq!(carried.0, a, "point {}: the carried approach differs", p.point_index);
                assert_eq!(
                    s.approach_rejection(&a),
                    None,
                    "point {}: fitted, too few enclosed",
                    p.point_index
                );
                a
            })
            .collect()
    });
    run_stage(&mut world, Stage::Approach);
    for ((e, _, p, ..), a) in fitted.iter().zip(&afresh) {
        let entity = world.entity(*e);
        assert!(
            !entity.contains::<FitApproach>(),
            "point {}: the carried approach stays",
            p.point_index
        );
        let written = (
            entity.get::<WorldFromCandidate>().map(|w| w.0),
            entity.get::<ApproachTravel>().map(|t| t.0),
            entity.get::<EnclosedPoints>().map(|p| &p.0),
            entity.get::<Rejected>(),
        );
        assert_eq!(
            written,
            (
                Some(a.approach.world_from_candidate),
                Some(a.approach.travel_m),
                Some(&a.enclosed),
                None
            ),
            "point {}: stage 5 wrote another approach",
            p.point_index
        );
    }

    let mut world = world_before(Stage::FitCShape, small());
    run_stage(&mut world, Stage::FitCShape);
    assert_eq!(
        world.query::<&FitApproach>().iter(&world).count(),
        0,
        "collision_free runs no approach to carry"
    );
}

/// The refined poses of the close_fingers stage, by (side, candidate key).
fn refined(world: &mut World) -> Vec<(Side, SampleIndex, InitialHandPose, CurrentHandPose, Refinement)> {
    let mut q = world.query::<(&HandSide, &SampleIndex, &InitialHandPose, &CurrentHandPose, &Refinement)>();
    let mut out: Vec<_> = q
        .iter(world)
        .map(|(s, k, i, c, r)| (s.0, *k, i.clone(), c.clone(), *r))
        .collect();
    out.sort_by_key(|r| (r.0, r.1));
    out
}

#[test]
fn close_fingers_by_pso_never_ends_worse_than_it_starts_and_clears_its_particles() {
    let mut params = small();
    params.close_fingers.pso.particles = 8;
    params.close_fingers.pso.iterations = 6;
    let mut world = world_before(Stage::CloseFingers, params.clone());
    run_stage(&mut world, Stage::CloseFingers);
    let rows = refined(&mut world);
    assert!(!rows.is_empty(), "some candidate reaches close_fingers");
    let improved = with_inputs(&world, |s| {
        let mut improved = 0;
        for (side, key, initial, current, refinement) in &rows {
            let r = s.refiner(*side);
            let (start, end) = (r.fitness(r.quality(&initial.0)), r.fitness(r.quality(&current.0)));
            assert!(end >= start - 1e-6, "{side:?} {key:?}: fitness {start} -> {end}");
            assert_eq!(refinement.method, CloseMethod::Pso);
            assert!(refinement.pso_iterations >= 2, "{side:?} {key:?}: two phases ran");
            improved += (end > start) as usize;
        }
        improved
    });
    assert!(
        improved > 0,
        "no candidate of {} improved: the swarms' best is not adopted",
        rows.len()
    );
    let particles = world.query::<&ParticleOf>().iter(&world).count();
    let swarms = world.query::<&Swarm>().iter(&world).count();
    assert_eq!((particles, swarms), (0, 0), "particles and swarms are despawned");
    let phases: Vec<u8> = world
        .query::<&PsoProgress>()
        .iter(&world)
        .map(|p| p.phases_done)
        .collect();
    assert!(phases.iter().all(|&p| p == 2 || p == 0), "phases done: {phases:?}");

    let mut again = world_before(Stage::CloseFingers, params);
    run_stage(&mut again, Stage::CloseFingers);
    let same = refined(&mut again);
    for (a, b) in rows.iter().zip(&same) {
        assert_eq!((a.0, a.1, &a.3 .0), (b.0, b.1, &b.3 .0), "same seed, same refined pose");
    }
    assert_eq!(rows.len(), same.len());
}

#[test]
fn contacts_are_on_the_hand_at_its_final_pose_or_the_grasp_is_rejected() {
    let mut params = small();
    params.close_fingers.method = CloseMethod::CloseUntilContact;
    let mut world = world_before(Stage::Contacts, params);
    run_stage(&mut world, Stage::Contacts);
    let links = world.resource::<Hands>().0.right.model.links.len();
    let mut q = world.query_filtered::<(
        &SampleIndex,
        Option<&Contacts>,
        Option<&FinalLinkPoses>,
        Option<&Rejected>,
    ), With<Refinement>>();
    let mut found = 0;
    for (key, contacts, poses, rejected) in q.iter(&world) {
        match (contacts, poses, rejected.map(|r| r.0)) {
            (Some(c), Some(p), None) => {
                found += 1;
                assert!(!c.0.is_empty(), "{key:?}: empty contacts kept");
                assert_eq!(p.0.len(), links, "{key:?}: one pose per link");
            }
            (None, None, Some(_)) => {}
            other => panic!(
                "{key:?}: contacts, poses and rejection {:?}",
                (other.0.is_some(), other.1.is_some(), other.2)
            ),
        }
    }
    assert!(found > 0, "some grasp touches the cylinder");
}

#[test]
fn pair_hands_keeps_only_pairs_within_reach_and_counts_the_others() {
    let mut params = small();
    params.sample_points.points_per_side = 8;
    params.close_fingers.method = CloseMethod::CloseUntilContact;
    let mut world = world_before(Stage::PairHands, params.clone());
    run_stage(&mut world, Stage::PairHands);
    let p = &params.pair_hands;
    let mut q = world.query::<(&PairKey, &PalmDistance)>();
    let kept: Vec<_> = q.iter(&world).map(|(k, d)| (*k, d.0)).collect();
    for (key, d) in &kept {
        assert!((p.d_min_m..=p.d_max_m).contains(d), "{key:?}: palm distance {d}");
    }
    let stats = world.resource::<bimanus::pipeline::resources::StageStats>();
    let fig = stats.stages["pair_hands"];
    let rejected: u64 = [RejectionReason::PairDistance, RejectionReason::PairHandCollision]
        .iter()
        .map(|r| stats.rejected.get(r).copied().unwrap_or(0))
        .sum();
    assert_eq!(fig.entities_out as usize, kept.len());
    assert_eq!(fig.entities_in, fig.entities_out + rejected, "{stats:?}");
}

/// Regression: a hand buried whole in the object holds no object point (the cloud samples only
/// the surface), so stage 6's penetration measure gave 0 and kept such grasps; a thumb link
/// started 18 mm inside the bundled cylinder in `cylinder/R0241-L0306`.
#[test]
fn judge_refinement_rejects_a_hand_buried_in_the_object() {
    let loaded = bimanus::object::load_object(&root().join("assets/objects/box.obj")).unwrap();
    let mut params = small();
    params.object.scale = 3.0; // 90 x 48 x 36 cm: the whole hand fits inside
    let mut world = object_world(loaded, hands(), Arc::new(params), SEED);
    stage_schedule(&mut world, &Stage::ALL[..Stage::SamplePoints.order()]).run(&mut world);
    with_inputs(&world, |s| {
        let buried = bimanus::hand::HandPose {
            world_from_palm: bimanus::math::Pose::IDENTITY,
            joints: s.hands.preshape_joints(Side::Right, 0),
        };
        let verdict = s.judge_refinement(Side::Right, &buried, &buried);
        assert_eq!(
            verdict.surface_penetration_m, 0.0,
            "no object point lies inside a buried link"
        );
        assert!(
            verdict.physics_penetration_m > 0.01,
            "the physics solid sees the buried hand: {verdict:?}"
        );
        assert_eq!(verdict.rejected, Some(RejectionReason::Penetration));
        assert!(verdict.penetrating_link.is_some(), "the verdict names a buried link");
    });
}
