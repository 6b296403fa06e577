//! Stage 6: from C-shape to hand pose, then refinement by particle swarm (palm phase, then
//! joint phase, particles as entities) or by close-until-contact, as the schedule says.

use super::{StageCtx, StageData};
use crate::grasp::hand_object::LinkTerms;
use crate::grasp::pso::{self, SwarmBest};
use crate::grasp::refine::CloseMethod;
use crate::grasp::refine::PsoPhase;
use crate::pipeline::clock::{charged, current_stage, StageClock};
use crate::pipeline::components::*;
use crate::pipeline::resources::{RunParams, StageStats};
use crate::pipeline::sets::Stage;
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{ScheduleLabel, SingleThreadedExecutor};
use rayon::prelude::*;

/// One iteration of every running swarm: evaluate, update bests, move.
#[derive(ScheduleLabel, Clone, Debug, PartialEq, Eq, Hash)]
pub struct PsoIteration;

/// Adds the stage's systems (pose the hands, refine by PSO, palm then joints, or close until
/// contact, judge), in its set, to `schedule`, and the [`PsoIteration`] sub-schedule to `world`.
pub fn register(schedule: &mut Schedule, world: &mut World) {
    let pso = (
        spawn_swarms::<false>,
        run_swarms,
        adopt_swarm_best,
        spawn_swarms::<true>,
        run_swarms,
        adopt_swarm_best,
    )
        .chain()
        .run_if(method_is_pso);
    let closing = close_until_contact.run_if(method_is_closing);
    schedule.add_systems(
        (pose_hands, pso, closing, finish_refinement)
            .chain()
            .in_set(Stage::CloseFingers),
    );
    world.add_schedule(pso_iteration_schedule());
}

/// The [`PsoIteration`] sub-schedule that [`run_swarms`] runs: evaluate, update bests, move.
fn pso_iteration_schedule() -> Schedule {
    let mut s = Schedule::new(PsoIteration);
    s.set_executor(SingleThreadedExecutor::new());
    s.add_systems((evaluate_particles, update_swarms, move_particles).chain());
    s
}

/// How many refinement phases a candidate has finished.
#[derive(Component, Clone, Copy, Debug, Default)]
pub struct PsoProgress {
    pub phases_done: u8,
    pub iterations: u32,
}

/// True when the schedule refines with PSO.
pub fn method_is_pso(params: Res<RunParams>) -> bool {
    params.0.close_fingers.method == CloseMethod::Pso
}

/// True when the schedule closes the fingers until contact: as its refinement, or after PSO.
pub fn method_is_closing(params: Res<RunParams>) -> bool {
    let p = &params.0.close_fingers;
    p.method == CloseMethod::CloseUntilContact || p.close_after_pso
}

/// The hand pose each approached C-shape stands for ([`crate::stage::StageInputs::initial_pose`]).
pub fn pose_hands(
    mut commands: Commands,
    q: Query<(Entity, &HandSide, &CShapeFit, &WorldFromCandidate), (Without<InitialHandPose>, Without<Rejected>)>,
    mut ctx: StageCtx,
) {
    let items: Vec<_> = q.iter().map(|(e, s, f, c)| (e, s.0, f.config, c.0)).collect();
    let poses = ctx.par_map(Stage::CloseFingers, &items, |s, (_, side, config, c)| {
        s.initial_pose(*side, *config, c)
    });
    for ((e, ..), pose) in items.iter().zip(poses) {
        let mut entity = commands.entity(*e);
        // A NaN in the profile or URDF (a closing sign, a mimic factor) shows up here first.
        if !pose.is_finite() {
            entity.insert(Rejected(crate::rejection::RejectionReason::NonFinitePose));
        }
        entity.insert((
            InitialHandPose(pose.clone()),
            CurrentHandPose(pose),
            PsoProgress::default(),
        ));
    }
}

/// Gives each candidate a swarm for the phase (`JOINTS` false: palm, true: joints) and spawns
/// its particles as entities, each seeded from (run seed, object, phase, side, candidate,
/// particle); particle 0 sits at the current pose.
pub fn spawn_swarms<const JOINTS: bool>(
    mut commands: Commands,
    q: Query<(Entity, &HandSide, &SampleIndex, &CurrentHandPose, &PsoProgress), (Without<Swarm>, Without<Rejected>)>,
    mut ctx: StageCtx,
) {
    let clock = StageClock::start();
    let phase = if JOINTS { PsoPhase::Joints } else { PsoPhase::Palm };
    let stage = if JOINTS { "pso_joints" } else { "pso_palm" };
    let items: Vec<_> = q
        .iter()
        .filter(|(.., p)| p.phases_done == JOINTS as u8)
        .map(|(e, s, i, pose, _)| (e, s.0, *i, pose.0.clone()))
        .collect();
    let data = &ctx.data;
    let s = data.inputs();
    let pso_params = &s.params.close_fingers.pso;
    let starts: Vec<(f32, LinkTerms)> = items
        .par_iter()
        .map(|(_, side, _, pose)| {
            clock.item(|| {
                let r = s.refiner(*side);
                let mut terms = LinkTerms::default();
                let quality = r.quality_reusing(pose, &LinkTerms::default(), Some(&mut terms));
                (r.fitness(quality), terms)
            })
        })
        .collect();
    for ((e, side, index, pose), (start, base_terms)) in items.into_iter().zip(starts) {
        let search = s.refiner(side).search_box(phase, &pose, pso_params);
        let particles = (0..pso_params.particles)
            .map(|k| {
                let key = (side as u64) << 60 | index.seed_key() << 16 | k as u64;
                let particle = pso::spawn_particle(&search, k as usize, data.seed_of(stage, key));
                commands
                    .spawn((ParticleOf { grasp: e, index: k }, ParticleState(particle)))
                    .id()
            })
            .collect();
        let best = SwarmBest::at_start(search.centre.clone(), start);
        commands.entity(e).insert(Swarm {
            phase,
            search,
            base: pose,
            base_terms,
            best,
            running: true,
            particles,
        });
    }
    ctx.record_since(Stage::CloseFingers, clock, 0, 0);
}

/// Runs PSO iterations until every swarm has stopped (budget or no improvement).
pub fn run_swarms(world: &mut World) {
    let clock = StageClock::start();
    let mut swarms = world.query::<&Swarm>();
    let mut guard = 0u32;
    let budget = world.resource::<RunParams>().0.close_fingers.pso.iterations + 2;
    while swarms.iter(world).any(|s| s.running) && guard <= budget {
        world.run_schedule(PsoIteration);
        guard += 1;
    }
    let mut stats = world.resource_mut::<StageStats>();
    super::record(&mut stats, Stage::CloseFingers, clock, 0, 0);
}

/// Evaluates every particle of a running swarm at its position (in parallel).
pub fn evaluate_particles(
    mut particles: Query<(&ParticleOf, &mut ParticleState)>,
    swarms: Query<(&Swarm, &HandSide)>,
    data: StageData,
) {
    let s = data.inputs();
    let mut items: Vec<_> = particles
        .iter_mut()
        .filter_map(|(of, state)| {
            let (swarm, side) = swarms.get(of.grasp).ok()?;
            swarm.running.then_some((swarm, side.0, state))
        })
        .collect();
    let stage = current_stage();
    items.par_iter_mut().for_each(|(swarm, side, state)| {
        charged(&stage, || {
            let r = s.refiner(*side);
            let pose = r.decode(swarm.phase, &swarm.base, &state.0.position);
            let f = r.fitness_reusing(&pose, &swarm.base_terms);
            pso::record_fitness(&mut state.0, f);
        })
    });
}

/// Folds each running swarm's particle bests (in particle order) into the swarm best and
/// decides whether it goes on.
pub fn update_swarms(particles: Query<&ParticleState>, mut swarms: Query<&mut Swarm>, params: Res<RunParams>) {
    for mut swarm in &mut swarms {
        if !swarm.running {
            continue;
        }
        let members: Vec<&ParticleState> = swarm.particles.iter().filter_map(|p| particles.get(*p).ok()).collect();
        let bests = members.iter().map(|s| (s.0.best_position.as_slice(), s.0.best_fitness));
        swarm.running = swarm.best.update(bests, &params.0.close_fingers.pso);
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
    mut ctx: StageCtx,
) {
    let clock = StageClock::start();
    let s = ctx.data.inputs();
    for (e, side, swarm, mut pose, mut progress) in &mut q {
        pose.0 = s.refiner(side.0).decode(swarm.phase, &swarm.base, &swarm.best.position);
        progress.phases_done += 1;
        progress.iterations += swarm.best.iterations;
        commands.entity(e).remove::<Swarm>();
        for p in &swarm.particles {
            commands.entity(*p).despawn();
        }
    }
    ctx.record_since(Stage::CloseFingers, clock, 0, 0);
}

/// Closes every finger until contact (the published code's refinement, and the paper's step
/// after PSO).
pub fn close_until_contact(
    mut commands: Commands,
    mut q: Query<(Entity, &HandSide, &mut CurrentHandPose), (Without<Refinement>, Without<Rejected>)>,
    mut ctx: StageCtx,
) {
    let items: Vec<_> = q.iter().map(|(e, side, pose)| (e, side.0, pose.0.clone())).collect();
    let closed = ctx.par_map(Stage::CloseFingers, &items, |s, (_, side, pose)| {
        s.close_until_contact(*side, pose)
    });
    for ((e, ..), (pose, touching)) in items.iter().zip(closed) {
        if let Ok((.., mut current)) = q.get_mut(*e) {
            current.0 = pose;
        }
        if let Some(touching) = touching {
            commands.entity(*e).insert(TouchingHandPose(touching));
        }
    }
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
    mut ctx: StageCtx,
) {
    let method = ctx.data.params.0.close_fingers.method;
    let items: Vec<_> = q.iter().collect();
    let verdicts = ctx.par_map(Stage::CloseFingers, &items, |s, (_, side, initial, current, _)| {
        s.judge_refinement(side.0, &initial.0, &current.0)
    });
    let mut kept = 0;
    for ((e, .., progress), v) in items.iter().zip(verdicts) {
        let mut entity = commands.entity(*e);
        entity.insert(Refinement {
            method,
            shape_complementarity_initial: v.initial.shape_complementarity,
            shape_complementarity: v.last.shape_complementarity,
            penetration_m: v.physics_penetration_m,
            surface_penetration_m: v.surface_penetration_m,
            pso_iterations: progress.map_or(0, |p| p.iterations),
        });
        match v.rejected {
            Some(reason) => {
                entity.insert(Rejected(reason));
            }
            None => kept += 1,
        }
        if let Some(link) = v.penetrating_link {
            entity.insert(PenetratingLink(link));
        }
    }
    ctx.count(Stage::CloseFingers, items.len(), kept);
}
