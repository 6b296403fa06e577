//! Stage 6: from C-shape to hand pose, then refinement by particle swarm (palm phase, then
//! joint phase, particles as entities) or by close-until-contact, as the schedule says.

use super::record;
use crate::grasp::c_shape::{self, CShape};
use crate::grasp::hand_object::deepest_penetrating_link;
use crate::grasp::pso::{self, SwarmBest};
use crate::grasp::refine::{HandPose, PsoPhase, Refiner};
use crate::hand::Side;
use crate::pipeline::components::*;
use crate::pipeline::resources::{Hands, ObjectModel, RunParams, RunSeed, StageStats};
use crate::pipeline::sets::Stage;
use crate::schedule::CloseMethod;
use crate::seed::derive_seed;
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::ScheduleLabel;
use rayon::prelude::*;
use std::collections::HashMap;
use std::time::Instant;

/// One iteration of every running swarm: evaluate, update bests, move.
#[derive(ScheduleLabel, Clone, Debug, PartialEq, Eq, Hash)]
pub struct PsoIteration;

/// How many refinement phases a candidate has finished.
#[derive(Component, Clone, Copy, Debug, Default)]
pub struct PsoProgress {
    pub phases_done: u8,
    pub iterations: u32,
}

fn refiner<'a>(hands: &'a Hands, side: Side, object: &'a ObjectModel, params: &'a RunParams) -> Refiner<'a> {
    Refiner {
        hand: hands.0.hand(side),
        cloud: &object.0.cloud,
        sc: &params.0.shape_complementarity,
        penetration_tolerance_m: params.0.close_fingers.penetration_tolerance_m,
    }
}

/// True when the schedule refines with PSO.
pub fn method_is_pso(params: Res<RunParams>) -> bool {
    params.0.close_fingers.method == CloseMethod::Pso
}

/// True when the schedule refines by closing until contact.
pub fn method_is_closing(params: Res<RunParams>) -> bool {
    params.0.close_fingers.method == CloseMethod::CloseUntilContact
}

/// The hand pose each approached C-shape stands for: palm at the back of the inner surface,
/// fingers at the configuration's preshape, opened where a finger would start inside the object,
/// and the palm backed off until nothing penetrates (at most `close_fingers.max_retreat_m`).
pub fn pose_hands(
    mut commands: Commands,
    q: Query<(Entity, &HandSide, &CShapeFit, &WorldFromCandidate), (Without<InitialHandPose>, Without<Rejected>)>,
    object: Option<Res<ObjectModel>>,
    hands: Res<Hands>,
    params: Res<RunParams>,
) {
    let Some(object) = object else { return };
    let step = params.0.close_fingers.closing_step_rad;
    let items: Vec<_> = q.iter().map(|(e, s, f, c)| (e, s.0, *f, c.0)).collect();
    let poses: Vec<HandPose> = items
        .par_iter()
        .map(|(_, side, fit, c)| {
            let config = &hands.0.c_shapes[fit.config];
            let shape = CShape::new(config, params.0.fit_c_shape.model);
            let preshaped = HandPose {
                world_from_palm: c_shape::world_from_palm(c, &shape),
                joints: hands.0.preshape_joints(*side, fit.config),
            };
            let r = refiner(&hands, *side, &object, &params);
            let opened = r.open_until_free(&preshaped, step);
            r.retreat_until_free(&opened, params.0.approach.step_m, params.0.close_fingers.max_retreat_m)
        })
        .collect();
    for ((e, ..), pose) in items.iter().zip(poses) {
        let mut entity = commands.entity(*e);
        // A NaN in the profile or URDF (a closing sign, a mimic factor) shows up here first.
        if !pose.is_finite() {
            entity.insert(Rejected::NonFinitePose);
        }
        entity.insert((
            InitialHandPose(pose.clone()),
            CurrentHandPose(pose),
            PsoProgress::default(),
        ));
    }
}

fn phase_of(joints: bool) -> PsoPhase {
    if joints {
        PsoPhase::Joints
    } else {
        PsoPhase::Palm
    }
}

/// Gives each candidate a swarm for the phase (`JOINTS` false: palm, true: joints) and spawns
/// its particles as entities; particle 0 sits at the current pose.
pub fn spawn_swarms<const JOINTS: bool>(
    mut commands: Commands,
    q: Query<(Entity, &HandSide, &SampleIndex, &CurrentHandPose, &PsoProgress), (Without<Swarm>, Without<Rejected>)>,
    object: Option<Res<ObjectModel>>,
    hands: Res<Hands>,
    params: Res<RunParams>,
    seed: Res<RunSeed>,
) {
    let Some(object) = object else { return };
    let phase = phase_of(JOINTS);
    let pso_params = &params.0.close_fingers.pso;
    let stage = if JOINTS { "pso_joints" } else { "pso_palm" };
    let items: Vec<_> = q
        .iter()
        .filter(|(.., p)| p.phases_done == JOINTS as u8)
        .map(|(e, s, i, pose, _)| (e, s.0, *i, pose.0.clone()))
        .collect();
    let starts: Vec<f32> = items
        .par_iter()
        .map(|(_, side, _, pose)| {
            let r = refiner(&hands, *side, &object, &params);
            r.fitness(r.quality(pose))
        })
        .collect();
    for ((e, side, index, pose), start) in items.into_iter().zip(starts) {
        let r = refiner(&hands, side, &object, &params);
        let search = r.search_box(phase, &pose, pso_params);
        for k in 0..pso_params.particles {
            let key = (side as u64) << 60 | index.seed_key() << 16 | k as u64;
            let particle =
                pso::spawn_particle(&search, k as usize, derive_seed(seed.seed, &seed.object_id, stage, key));
            commands.spawn((ParticleOf { grasp: e, index: k }, ParticleState(particle)));
        }
        let best = SwarmBest {
            position: search.centre.clone(),
            fitness: start,
            start_fitness: start,
            iterations: 0,
            stalled: 0,
        };
        commands.entity(e).insert(Swarm {
            phase,
            search,
            base: pose,
            best,
            running: true,
        });
    }
}

/// Runs PSO iterations until every swarm has stopped (budget or no improvement).
pub fn run_swarms(world: &mut World) {
    let started = Instant::now();
    let mut swarms = world.query::<&Swarm>();
    let mut guard = 0u32;
    let budget = world.resource::<RunParams>().0.close_fingers.pso.iterations + 2;
    while swarms.iter(world).any(|s| s.running) && guard <= budget {
        world.run_schedule(PsoIteration);
        guard += 1;
    }
    let mut stats = world.resource_mut::<StageStats>();
    record(&mut stats, Stage::CloseFingers, started, 0, 0);
}

/// Evaluates every particle of a running swarm at its position (in parallel).
pub fn evaluate_particles(
    mut particles: Query<(&ParticleOf, &mut ParticleState)>,
    swarms: Query<(&Swarm, &HandSide)>,
    object: Option<Res<ObjectModel>>,
    hands: Res<Hands>,
    params: Res<RunParams>,
) {
    let Some(object) = object else { return };
    let mut items: Vec<_> = particles
        .iter_mut()
        .filter_map(|(of, state)| {
            let (swarm, side) = swarms.get(of.grasp).ok()?;
            swarm.running.then_some((swarm, side.0, state))
        })
        .collect();
    items.par_iter_mut().for_each(|(swarm, side, state)| {
        let r = refiner(&hands, *side, &object, &params);
        let pose = r.decode(swarm.phase, &swarm.base, &state.0.position);
        let f = r.fitness(r.quality(&pose));
        pso::record_fitness(&mut state.0, f);
    });
}

/// Folds each swarm's particle bests into the swarm best and decides whether it goes on.
pub fn update_swarms(
    particles: Query<(&ParticleOf, &ParticleState)>,
    mut swarms: Query<&mut Swarm>,
    params: Res<RunParams>,
) {
    let mut by_swarm: HashMap<Entity, Vec<(u32, &ParticleState)>> = HashMap::new();
    for (of, state) in &particles {
        by_swarm.entry(of.grasp).or_default().push((of.index, state));
    }
    for (grasp, mut members) in by_swarm {
        let Ok(mut swarm) = swarms.get_mut(grasp) else {
            continue;
        };
        if !swarm.running {
            continue;
        }
        members.sort_by_key(|(i, _)| *i);
        let go_on = swarm.best.update(
            members
                .iter()
                .map(|(_, s)| (s.0.best_position.as_slice(), s.0.best_fitness)),
            &params.0.close_fingers.pso,
        );
        swarm.running = go_on;
    }
}

/// Moves the particles of every running swarm toward their own and the swarm's best.
pub fn move_particles(
    mut particles: Query<(&ParticleOf, &mut ParticleState)>,
    swarms: Query<&Swarm>,
    params: Res<RunParams>,
) {
    for (of, mut state) in &mut particles {
        if let Ok(swarm) = swarms.get(of.grasp) {
            if swarm.running {
                pso::move_particle(
                    &mut state.0,
                    &swarm.best.position,
                    &swarm.search,
                    &params.0.close_fingers.pso,
                );
            }
        }
    }
}

/// Moves each candidate to its swarm's best pose and despawns the swarm's particles.
pub fn adopt_swarm_best(
    mut commands: Commands,
    mut q: Query<(Entity, &HandSide, &Swarm, &mut CurrentHandPose, &mut PsoProgress)>,
    particles: Query<(Entity, &ParticleOf)>,
    object: Option<Res<ObjectModel>>,
    hands: Res<Hands>,
    params: Res<RunParams>,
) {
    let Some(object) = object else { return };
    for (e, side, swarm, mut pose, mut progress) in &mut q {
        let r = refiner(&hands, side.0, &object, &params);
        pose.0 = r.decode(swarm.phase, &swarm.base, &swarm.best.position);
        progress.phases_done += 1;
        progress.iterations += swarm.best.iterations;
        commands.entity(e).remove::<Swarm>();
    }
    for (p, _) in &particles {
        commands.entity(p).despawn();
    }
}

/// Closes every finger until contact (the published code's refinement).
pub fn close_until_contact(
    mut q: Query<(&HandSide, &mut CurrentHandPose), (Without<Refinement>, Without<Rejected>)>,
    object: Option<Res<ObjectModel>>,
    hands: Res<Hands>,
    params: Res<RunParams>,
) {
    let Some(object) = object else { return };
    let step = params.0.close_fingers.closing_step_rad;
    let mut items: Vec<_> = q.iter_mut().collect();
    items.par_iter_mut().for_each(|(side, pose)| {
        let r = refiner(&hands, side.0, &object, &params);
        pose.0 = r.close_until_contact(&pose.0, step);
    });
}

/// Scores the refined pose against the initial one and rejects penetrating grasps.
pub fn finish_refinement(
    mut commands: Commands,
    q: Query<
        (
            Entity,
            &HandSide,
            &InitialHandPose,
            &CurrentHandPose,
            Option<&PsoProgress>,
        ),
        (Without<Refinement>, Without<Rejected>),
    >,
    object: Option<Res<ObjectModel>>,
    hands: Res<Hands>,
    params: Res<RunParams>,
    mut stats: ResMut<StageStats>,
) {
    let Some(object) = object else { return };
    let started = Instant::now();
    let method = params.0.close_fingers.method;
    let items: Vec<_> = q.iter().collect();
    let scored: Vec<_> = items
        .par_iter()
        .map(|(_, side, initial, current, _)| {
            let r = refiner(&hands, side.0, &object, &params);
            (r.quality(&initial.0), r.quality(&current.0))
        })
        .collect();
    let tolerance = params.0.close_fingers.penetration_tolerance_m;
    let blamed: Vec<Option<usize>> = items
        .par_iter()
        .zip(&scored)
        .map(|((_, side, _, current, _), (_, last))| {
            (last.penetration_m > tolerance).then(|| {
                let hand = hands.0.hand(side.0);
                let mut links = Vec::new();
                hand.world_from_links(&current.0.world_from_palm, &current.0.joints, &mut links);
                deepest_penetrating_link(hand, &links, &object.0.cloud).map(|(l, _)| l)
            })?
        })
        .collect();
    let mut kept = 0;
    for (((e, _, _, current, progress), (initial, last)), blame) in items.iter().zip(scored).zip(blamed) {
        let mut entity = commands.entity(*e);
        entity.insert(Refinement {
            method,
            shape_complementarity_initial: initial.shape_complementarity,
            shape_complementarity: last.shape_complementarity,
            penetration_m: last.penetration_m,
            pso_iterations: progress.map_or(0, |p| p.iterations),
        });
        if !(current.0.is_finite() && last.shape_complementarity.is_finite() && last.penetration_m.is_finite()) {
            entity.insert(Rejected::NonFinitePose);
        } else if last.penetration_m > tolerance {
            entity.insert(Rejected::Penetration);
            if let Some(link) = blame {
                entity.insert(PenetratingLink(link));
            }
        } else {
            kept += 1;
        }
    }
    record(&mut stats, Stage::CloseFingers, started, items.len(), kept);
}
