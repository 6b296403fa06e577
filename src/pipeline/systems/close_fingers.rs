//! Stage 6: from C-shape to hand pose, then refinement by particle swarm (palm phase, then
//! joint phase, or the two alternating; swarms and particles as entities) or by
//! close-until-contact, as the schedule says.

use super::{StageCtx, StageData};
use crate::grasp::hand_object::LinkTerms;
use crate::grasp::pso::{self, PsoPhases, SwarmBest};
use crate::grasp::refine::CloseMethod;
use crate::grasp::refine::PsoPhase;
use crate::hand::{HandPose, Side};
use crate::pipeline::clock::{charged, current_stage, StageClock};
use crate::pipeline::components::*;
use crate::pipeline::resources::{RunParams, StageStats};
use crate::pipeline::sets::Stage;
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{ScheduleLabel, SingleThreadedExecutor};
use rayon::prelude::*;

/// One iteration of every running swarm: the palm swarms evaluate, update their bests and
/// move, then the joint swarms do, each swarm that follows the other taking its base from the
/// other's best first.
#[derive(ScheduleLabel, Clone, Debug, PartialEq, Eq, Hash)]
pub struct PsoIteration;

/// Adds the stage's systems (pose the hands, refine by PSO, palm then joints or alternating, or
/// close until contact, judge), in its set, to `schedule`, and the [`PsoIteration`]
/// sub-schedule to `world`.
pub fn register(schedule: &mut Schedule, world: &mut World) {
    let sequential = (
        spawn_swarms::<false>,
        run_swarms,
        adopt_swarm_best,
        spawn_swarms::<true>,
        run_swarms,
        adopt_swarm_best,
    )
        .chain()
        .run_if(pso_phases_are::<false>);
    let alternating = (spawn_alternating_swarms, run_swarms, adopt_swarm_best)
        .chain()
        .run_if(pso_phases_are::<true>);
    let closing = close_until_contact.run_if(method_is_closing);
    schedule.add_systems(
        (pose_hands, sequential, alternating, closing, finish_refinement)
            .chain()
            .in_set(Stage::CloseFingers),
    );
    world.add_schedule(pso_iteration_schedule());
}

/// The [`PsoIteration`] sub-schedule that [`run_swarms`] runs.
fn pso_iteration_schedule() -> Schedule {
    let mut s = Schedule::new(PsoIteration);
    s.set_executor(SingleThreadedExecutor::new());
    s.add_systems(
        (
            evaluate_particles::<false>,
            update_swarms::<false>,
            move_particles::<false>,
            follow_other_swarm::<true>,
            evaluate_particles::<true>,
            update_swarms::<true>,
            move_particles::<true>,
            follow_other_swarm::<false>,
        )
            .chain(),
    );
    s
}

/// The phase a `JOINTS` flag stands for.
fn phase_of(joints: bool) -> PsoPhase {
    if joints {
        PsoPhase::Joints
    } else {
        PsoPhase::Palm
    }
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

/// True when the schedule refines with PSO whose phases alternate (`ALTERNATING`) or run one
/// after the other.
pub fn pso_phases_are<const ALTERNATING: bool>(params: Res<RunParams>) -> bool {
    let p = &params.0.close_fingers;
    let phases = if ALTERNATING {
        PsoPhases::Alternating
    } else {
        PsoPhases::Sequential
    };
    p.method == CloseMethod::Pso && p.pso.phases == phases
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

/// A grasp candidate about to get its swarms: its entity, side, sample and current pose.
type SwarmStart = (Entity, Side, SampleIndex, HandPose);

/// The swarm fitness of `pose` and its quality shares per link, for particles to reuse.
fn fitness_and_terms(r: &crate::grasp::refine::Refiner, pose: &HandPose) -> (f32, LinkTerms) {
    let mut terms = LinkTerms::default();
    let quality = r.quality_reusing(pose, &LinkTerms::default(), Some(&mut terms));
    (r.fitness(quality), terms)
}

/// The fitness of each start pose and its quality shares per link, in parallel.
fn start_qualities(clock: &StageClock, s: &crate::stage::StageInputs, items: &[SwarmStart]) -> Vec<(f32, LinkTerms)> {
    items
        .par_iter()
        .map(|(_, side, _, pose)| clock.item(|| fitness_and_terms(&s.refiner(*side), pose)))
        .collect()
}

/// Spawns the swarm entity of `phase` around `base` and its particles,
/// each seeded from (run seed, object, phase, side, candidate, particle); particle 0 sits at
/// `base`, whose fitness is `start`.
fn spawn_swarm(
    commands: &mut Commands,
    data: &StageData,
    (_, side, index, base): SwarmStart,
    phase: PsoPhase,
    (start, base_terms): (f32, LinkTerms),
    follows_other: bool,
) -> Entity {
    let s = data.inputs();
    let pso_params = &s.params.close_fingers.pso;
    let stage = match phase {
        PsoPhase::Palm => "pso_palm",
        PsoPhase::Joints => "pso_joints",
    };
    let search = s.refiner(side).search_box(phase, &base, pso_params);
    let swarm = commands.spawn_empty().id();
    let particles = (0..pso_params.particles)
        .map(|k| {
            let key = (side as u64) << 60 | index.seed_key() << 16 | k as u64;
            let particle = pso::spawn_particle(&search, k as usize, data.seed_of(stage, key));
            commands
                .spawn((ParticleOf { swarm, index: k }, ParticleState(particle)))
                .id()
        })
        .collect();
    let best = SwarmBest::at_start(search.centre.clone(), start);
    commands.entity(swarm).insert(Swarm {
        side,
        phase,
        search,
        base,
        base_terms,
        best,
        running: true,
        follows_other,
        particles,
    });
    swarm
}

/// The candidates without swarms, with what a swarm starts from.
type UnswarmedCandidates<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        &'static HandSide,
        &'static SampleIndex,
        &'static CurrentHandPose,
        &'static PsoProgress,
    ),
    (Without<CandidateSwarms>, Without<Rejected>),
>;

/// The candidates that have finished `phases_done` phases and hold no swarm.
fn swarm_starts(q: &UnswarmedCandidates, phases_done: u8) -> Vec<SwarmStart> {
    q.iter()
        .filter(|(.., p)| p.phases_done == phases_done)
        .map(|(e, s, i, pose, _)| (e, s.0, *i, pose.0.clone()))
        .collect()
}

/// Gives each candidate a swarm for the phase (`JOINTS` false: palm, true: joints) around its
/// current pose.
pub fn spawn_swarms<const JOINTS: bool>(mut commands: Commands, q: UnswarmedCandidates, mut ctx: StageCtx) {
    let clock = StageClock::start();
    let phase = phase_of(JOINTS);
    let items = swarm_starts(&q, JOINTS as u8);
    let starts = start_qualities(&clock, &ctx.data.inputs(), &items);
    for (item, start) in items.into_iter().zip(starts) {
        let grasp = item.0;
        let swarm = spawn_swarm(&mut commands, &ctx.data, item, phase, start, false);
        let swarms = match phase {
            PsoPhase::Palm => CandidateSwarms {
                palm: Some(swarm),
                joints: None,
            },
            PsoPhase::Joints => CandidateSwarms {
                palm: None,
                joints: Some(swarm),
            },
        };
        commands.entity(grasp).insert(swarms);
    }
    ctx.record_since(Stage::CloseFingers, clock, 0, 0);
}

/// Gives each candidate a palm and a joint swarm at once, both around its current pose; each
/// follows the other's best (`close_fingers.pso.phases = "alternating"`).
pub fn spawn_alternating_swarms(mut commands: Commands, q: UnswarmedCandidates, mut ctx: StageCtx) {
    let clock = StageClock::start();
    let items = swarm_starts(&q, 0);
    let starts = start_qualities(&clock, &ctx.data.inputs(), &items);
    for (item, start) in items.into_iter().zip(starts) {
        let grasp = item.0;
        let palm = spawn_swarm(
            &mut commands,
            &ctx.data,
            item.clone(),
            PsoPhase::Palm,
            start.clone(),
            true,
        );
        let joints = spawn_swarm(&mut commands, &ctx.data, item, PsoPhase::Joints, start, true);
        commands.entity(grasp).insert(CandidateSwarms {
            palm: Some(palm),
            joints: Some(joints),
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

/// Evaluates every particle of a running swarm of the phase at its position (in parallel).
pub fn evaluate_particles<const JOINTS: bool>(
    mut particles: Query<(&ParticleOf, &mut ParticleState)>,
    swarms: Query<&Swarm>,
    data: StageData,
) {
    let s = data.inputs();
    let phase = phase_of(JOINTS);
    let mut items: Vec<_> = particles
        .iter_mut()
        .filter_map(|(of, state)| {
            let swarm = swarms.get(of.swarm).ok()?;
            (swarm.running && swarm.phase == phase).then_some((swarm, state))
        })
        .collect();
    let stage = current_stage();
    items.par_iter_mut().for_each(|(swarm, state)| {
        charged(&stage, || {
            let r = s.refiner(swarm.side);
            let pose = r.decode(swarm.phase, &swarm.base, &state.0.position);
            let f = r.fitness_reusing(&pose, &swarm.base_terms);
            pso::record_fitness(&mut state.0, f);
        })
    });
}

/// Folds each running swarm's particles (in particle order) into the swarm best and decides
/// whether it goes on: their own bests, or, for a swarm following the other, this iteration's
/// evaluations.
pub fn update_swarms<const JOINTS: bool>(
    particles: Query<&ParticleState>,
    mut swarms: Query<&mut Swarm>,
    params: Res<RunParams>,
) {
    let phase = phase_of(JOINTS);
    for mut swarm in &mut swarms {
        if !swarm.running || swarm.phase != phase {
            continue;
        }
        let members: Vec<&ParticleState> = swarm.particles.iter().filter_map(|p| particles.get(*p).ok()).collect();
        let pso = &params.0.close_fingers.pso;
        swarm.running = if swarm.follows_other {
            let current = members.iter().map(|s| (s.0.position.as_slice(), s.0.fitness));
            swarm.best.update(current, pso)
        } else {
            let bests = members.iter().map(|s| (s.0.best_position.as_slice(), s.0.best_fitness));
            swarm.best.update(bests, pso)
        };
    }
}

/// Moves the particles of every running swarm of the phase toward their own and the swarm's
/// best.
pub fn move_particles<const JOINTS: bool>(
    mut particles: Query<(&ParticleOf, &mut ParticleState)>,
    swarms: Query<&Swarm>,
    params: Res<RunParams>,
) {
    let phase = phase_of(JOINTS);
    for (of, mut state) in &mut particles {
        if let Ok(swarm) = swarms.get(of.swarm) {
            if swarm.running && swarm.phase == phase {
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

/// The pose a candidate's swarms stand for together: the palm at the palm swarm's best, the
/// joints at the joint swarm's best; a missing swarm leaves its part at the other's base.
fn combined_pose(r: &crate::grasp::refine::Refiner, palm: Option<&Swarm>, joints: Option<&Swarm>) -> Option<HandPose> {
    let at_best = |w: &Swarm| r.decode(w.phase, &w.base, &w.best.position);
    match (palm, joints) {
        (Some(p), Some(j)) => Some(r.decode(PsoPhase::Joints, &at_best(p), &j.best.position)),
        (Some(w), None) | (None, Some(w)) => Some(at_best(w)),
        (None, None) => None,
    }
}

/// Moves the base of each swarm of the phase that follows the other to the two swarms' best
/// pose, and scores that pose as its best, so that it improves only on what the pair has.
pub fn follow_other_swarm<const JOINTS: bool>(
    grasps: Query<&CandidateSwarms>,
    mut swarms: Query<&mut Swarm>,
    data: StageData,
) {
    let s = data.inputs();
    let followers: Vec<(Entity, Side, HandPose)> = grasps
        .iter()
        .filter_map(|c| {
            let (palm, joints) = (c.palm?, c.joints?);
            let mine = if JOINTS { joints } else { palm };
            let w = swarms.get(mine).ok()?;
            if !w.follows_other || !w.running {
                return None;
            }
            let r = s.refiner(w.side);
            let pose = combined_pose(&r, swarms.get(palm).ok(), swarms.get(joints).ok())?;
            Some((mine, w.side, pose))
        })
        .collect();
    let rebased: Vec<(f32, LinkTerms)> = followers
        .par_iter()
        .map(|(_, side, pose)| fitness_and_terms(&s.refiner(*side), pose))
        .collect();
    for ((e, _, pose), (fitness, terms)) in followers.into_iter().zip(rebased) {
        let Ok(mut w) = swarms.get_mut(e) else { continue };
        match w.phase {
            // The palm swarm's offsets stay about its own starting palm; only the joints move.
            PsoPhase::Palm => w.base.joints = pose.joints,
            PsoPhase::Joints => w.base.world_from_palm = pose.world_from_palm,
        }
        w.base_terms = terms;
        w.best.fitness = fitness;
    }
}

/// Moves each candidate to its swarms' best pose and despawns the swarms and their particles.
pub fn adopt_swarm_best(
    mut commands: Commands,
    mut q: Query<(
        Entity,
        &HandSide,
        &CandidateSwarms,
        &mut CurrentHandPose,
        &mut PsoProgress,
    )>,
    swarms: Query<&Swarm>,
    mut ctx: StageCtx,
) {
    let clock = StageClock::start();
    let s = ctx.data.inputs();
    for (e, side, candidate, mut pose, mut progress) in &mut q {
        let (palm, joints) = (
            candidate.palm.and_then(|w| swarms.get(w).ok()),
            candidate.joints.and_then(|w| swarms.get(w).ok()),
        );
        if let Some(best) = combined_pose(&s.refiner(side.0), palm, joints) {
            pose.0 = best;
        }
        for w in [palm, joints].into_iter().flatten() {
            progress.phases_done += 1;
            progress.iterations += w.best.iterations;
            for p in &w.particles {
                commands.entity(*p).despawn();
            }
        }
        for w in [candidate.palm, candidate.joints].into_iter().flatten() {
            commands.entity(w).despawn();
        }
        commands.entity(e).remove::<CandidateSwarms>();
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
