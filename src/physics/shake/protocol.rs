//! The shake test's protocol: seat, squeeze and settle, then the shake phases or the six
//! gravity directions, each tracking the object's slip relative to the hands against the
//! verdict's thresholds.

use super::model::{PhaseResult, ShakeBody, ShakeError, ShakeObject, ShakeResult, StepTrace};
use super::sim::Sim;
use crate::math::{Pose, Vec3};
use crate::physics::params::{ShakeMode, ShakeParams};
use std::f32::consts::TAU;

/// Running maxima of one phase, measured as `reference^-1 * hands_from_object`.
struct Tracker {
    name: String,
    reference: Pose,
    max_translation_m: f32,
    max_rotation_rad: f32,
}

impl Tracker {
    fn new(name: String, reference: Pose) -> Self {
        Tracker {
            name,
            reference,
            max_translation_m: 0.0,
            max_rotation_rad: 0.0,
        }
    }

    /// Records the current slip and returns it (translation, rotation angle).
    fn record(&mut self, world_from_hands: Pose, world_from_object: Pose) -> (f32, f32) {
        let hands_from_object = world_from_hands.inverse() * world_from_object;
        let delta = self.reference.inverse() * hands_from_object;
        let (translation, rotation) = if delta.is_finite() {
            let q = delta.rotation;
            let angle = 2.0 * q.xyz().length().atan2(q.w.abs());
            (delta.translation.length(), angle)
        } else {
            (f32::INFINITY, f32::INFINITY)
        };
        self.max_translation_m = self.max_translation_m.max(translation);
        self.max_rotation_rad = self.max_rotation_rad.max(rotation);
        (translation, rotation)
    }

    fn finish(self) -> PhaseResult {
        PhaseResult {
            name: self.name,
            max_translation_m: self.max_translation_m,
            max_rotation_rad: self.max_rotation_rad,
        }
    }
}

/// When a test stops early, failed: a translation or rotation above these.
#[derive(Clone, Copy, Debug)]
struct StopRule {
    translation_m: f32,
    rotation_rad: f32,
}

impl StopRule {
    fn of(params: &ShakeParams) -> Self {
        if params.stop_at_verdict {
            StopRule {
                translation_m: params.max_translation_m,
                rotation_rad: params.max_rotation_rad,
            }
        } else {
            StopRule {
                translation_m: params.abort_factor * params.max_translation_m,
                rotation_rad: f32::INFINITY,
            }
        }
    }

    fn stops(&self, (translation, rotation): (f32, f32)) -> bool {
        translation > self.translation_m || rotation > self.rotation_rad
    }
}

/// Runs the shake test with the hands' `bodies` and reports the object's slip relative to the
/// hands per phase; deterministic for equal inputs. `params` must be valid
/// ([`ShakeParams::validate`], which loading a schedule runs once for every pair).
pub fn shake_test(object: &ShakeObject, bodies: &[ShakeBody], params: &ShakeParams) -> Result<ShakeResult, ShakeError> {
    run_shake_test(object, bodies, params, false).map(|(result, _)| result)
}

/// [`shake_test`] with a record of every simulated step (the same result: tracing only reads
/// the world).
pub fn shake_test_traced(
    object: &ShakeObject,
    bodies: &[ShakeBody],
    params: &ShakeParams,
) -> Result<(ShakeResult, Vec<StepTrace>), ShakeError> {
    run_shake_test(object, bodies, params, true)
}

fn run_shake_test(
    object: &ShakeObject,
    bodies: &[ShakeBody],
    params: &ShakeParams,
    traced: bool,
) -> Result<(ShakeResult, Vec<StepTrace>), ShakeError> {
    debug_assert!(params.validate().is_ok(), "shake parameters are validated at load");
    let mut sim = Sim::build(object, bodies, params)?;
    sim.trace = traced.then(Vec::new);
    let stop = StopRule::of(params);
    hold_object_still(&mut sim, bodies, params.steps_in(params.seat_s), |_| 0.0);
    let squeeze_steps = params.steps_in(params.squeeze_s);
    let settle_steps = params.steps_in(params.settle_s);
    // The squeeze fraction at step k of squeeze and settle: a linear ramp, then held at 1.
    let squeeze_at = |k: usize| (k as f32 / squeeze_steps.max(1) as f32).min(1.0);
    let held_steps = if params.hold_through_squeeze {
        hold_object_still(&mut sim, bodies, squeeze_steps, squeeze_at);
        squeeze_steps
    } else {
        0
    };
    let mut settle = Tracker::new("settle".to_string(), Pose::IDENTITY);
    let mut aborted = false;
    for k in held_steps + 1..=squeeze_steps + settle_steps {
        let s = squeeze_at(k);
        sim.step(bodies, Pose::IDENTITY, s);
        let slip = settle.record(Pose::IDENTITY, sim.world_from_object());
        sim.record_step(bodies, 0, s, slip);
        if stop.stops(slip) {
            aborted = true;
            break;
        }
    }
    let mut phases = vec![settle.finish()];
    if !aborted {
        let after_settle = AfterSettle {
            bodies,
            params,
            reference: sim.world_from_object(),
            stop,
        };
        aborted = match params.mode {
            ShakeMode::Shake => shake_phases(&mut sim, &after_settle, &mut phases),
            ShakeMode::GravitySixDirections => gravity_phases(&mut sim, &after_settle, &mut phases),
        };
    }
    let max_translation_m = phases.iter().map(|p| p.max_translation_m).fold(0.0, f32::max);
    let max_rotation_rad = phases.iter().map(|p| p.max_rotation_rad).fold(0.0, f32::max);
    let passed =
        !aborted && max_translation_m <= params.max_translation_m && max_rotation_rad <= params.max_rotation_rad;
    let result = ShakeResult {
        phases,
        max_translation_m,
        max_rotation_rad,
        aborted,
        passed,
        headroom: match headroom(max_translation_m, max_rotation_rad, params) {
            h if aborted => h.min(0.0),
            h => h,
        },
    };
    Ok((result, sim.trace.unwrap_or_default()))
}

/// The share of the slip thresholds a test left unused: 1 minus the larger of the maximum
/// translation and rotation, each over its threshold. Positive for a pass (near 0 on the
/// borderline, where a finer solver or another engine may flip the verdict), at most 0 for a
/// fail; a test stopped at its verdict stops at about 0.
pub fn headroom(max_translation_m: f32, max_rotation_rad: f32, params: &ShakeParams) -> f32 {
    1.0 - (max_translation_m / params.max_translation_m).max(max_rotation_rad / params.max_rotation_rad)
}

/// Runs `steps` steps (k = 1..=steps) with the servos at squeeze fraction `squeeze_at(k)` while
/// the object is put back at its start pose, at rest and with gravity off for it, before every
/// step; then releases it at rest. The seat ([`ShakeParams::seat_s`]) holds it with the servos
/// at the grasp, giving way to its contacts; [`ShakeParams::hold_through_squeeze`] through the
/// squeeze. MuJoCo's replay holds it the same way.
fn hold_object_still(sim: &mut Sim, bodies: &[ShakeBody], steps: usize, squeeze_at: impl Fn(usize) -> f32) {
    if steps == 0 {
        return;
    }
    let start = sim.world_from_object();
    sim.world.bodies[sim.object].set_gravity_scale(0.0, true);
    for k in 1..=steps {
        let squeeze = squeeze_at(k);
        sim.hold_object(start);
        sim.step(bodies, Pose::IDENTITY, squeeze);
        sim.record_step(bodies, 0, squeeze, (0.0, 0.0));
    }
    sim.world.bodies[sim.object].set_gravity_scale(1.0, true);
    sim.hold_object(start);
}

/// What the phases after settling share: the bodies, the parameters, the object's pose in the
/// hands after settling (slip is measured from it) and when to stop.
struct AfterSettle<'a> {
    bodies: &'a [ShakeBody],
    params: &'a ShakeParams,
    reference: Pose,
    stop: StopRule,
}

/// Runs the shake phases in order, moving both hands together, and appends one result per
/// phase; returns whether a phase aborted (the later ones are not run).
fn shake_phases(sim: &mut Sim, plan: &AfterSettle, phases: &mut Vec<PhaseResult>) -> bool {
    for phase in &plan.params.phases {
        let n = plan.params.steps_in(phase.duration_s).max(1);
        let tracker = Tracker::new(phase.name.clone(), plan.reference);
        let index = phases.len();
        let (result, aborted) = track_phase(sim, plan.bodies, (index, tracker), n, plan.stop, |k| {
            let t = phase.duration_s * k as f32 / n as f32;
            phase
                .motion
                .world_from_hands(phase.amplitude * plan.params.motion_profile.at(TAU * phase.frequency_hz * t))
        });
        phases.push(result);
        if aborted {
            return true;
        }
    }
    false
}

/// Steps `n` times with the hands at `world_from_hands(k)` (k = 1..=n, fully squeezed),
/// recording the slip; returns the phase's result and whether it passed the abort distance.
fn track_phase(
    sim: &mut Sim,
    bodies: &[ShakeBody],
    (index, mut tracker): (usize, Tracker),
    n: usize,
    stop: StopRule,
    world_from_hands: impl Fn(usize) -> Pose,
) -> (PhaseResult, bool) {
    for k in 1..=n {
        let hands = world_from_hands(k);
        sim.step(bodies, hands, 1.0);
        let slip = tracker.record(hands, sim.world_from_object());
        sim.record_step(bodies, index, 1.0, slip);
        if stop.stops(slip) {
            return (tracker.finish(), true);
        }
    }
    (tracker.finish(), false)
}

/// Turns gravity along +x, -x, +y, -y, +z, -z in turn, each from the post-settle state, and
/// appends one result per direction; returns whether one aborted (the later ones are not run).
fn gravity_phases(sim: &mut Sim, plan: &AfterSettle, phases: &mut Vec<PhaseResult>) -> bool {
    let n = plan.params.steps_in(plan.params.gravity_direction_s).max(1);
    let directions = [
        ("gravity_+x", Vec3::X),
        ("gravity_-x", -Vec3::X),
        ("gravity_+y", Vec3::Y),
        ("gravity_-y", -Vec3::Y),
        ("gravity_+z", Vec3::Z),
        ("gravity_-z", -Vec3::Z),
    ];
    for (name, direction) in directions {
        let mut run = sim.snapshot();
        run.gravity_world = direction * plan.params.gravity_m_s2;
        let tracker = (phases.len(), Tracker::new(name.to_string(), plan.reference));
        let (result, aborted) = track_phase(&mut run, plan.bodies, tracker, n, plan.stop, |_| Pose::IDENTITY);
        if let (Some(all), Some(steps)) = (sim.trace.as_mut(), run.trace) {
            all.extend(steps);
        }
        phases.push(result);
        if aborted {
            return true;
        }
    }
    false
}
