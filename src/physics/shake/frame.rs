//! The shake test in the hands' frame: how a body's velocity changes when the frame it is
//! simulated in moves as the hands do. Pure functions of poses and velocities, beside the
//! rapier world that applies them ([`super::sim::Sim::step`]).
//!
//! In the hands' frame the palms stand still, so the finger chains hang from fixed roots. What
//! the hands' motion did to the object, pushing it through the fingers, it now gets from the
//! frame: a change of the frame's velocity from one step to the next changes the object's
//! velocity the opposite way, a turning frame adds the centrifugal and Coriolis accelerations,
//! and gravity turns against the hands.

use crate::math::{Pose, Vec3};
use glam::Mat3;

/// The hands' velocity over one step, in hand coordinates: a point `q` fixed in the hands moves
/// at `linear + angular x q`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Twist {
    pub linear: Vec3,
    pub angular: Vec3,
}

/// The twist that takes the hands from `from` to `to` (world poses) in `dt`, in hand
/// coordinates at the step's middle. It is exact for a turn about a fixed axis or a
/// translation, as every shake motion is (the middle's rotation leaves the axis unchanged), and
/// first order in the step for a motion that does both.
pub fn frame_twist(from: &Pose, to: &Pose, dt: f32) -> Twist {
    let turn = to.rotation * from.rotation.inverse();
    let (axis, angle) = turn.to_axis_angle();
    let angle = if angle > std::f32::consts::PI {
        angle - std::f32::consts::TAU
    } else {
        angle
    };
    let hands_from_world = from.rotation.slerp(to.rotation, 0.5).inverse();
    Twist {
        linear: hands_from_world * ((to.translation - from.translation) / dt),
        angular: hands_from_world * (axis * (angle / dt)),
    }
}

/// A free body's state in hand coordinates: its centre of mass, its velocity and angular
/// velocity, and its inertia tensor about its centre (in the same coordinates).
#[derive(Clone, Copy, Debug)]
pub struct BodyMotion {
    pub centre: Vec3,
    pub linvel: Vec3,
    pub angvel: Vec3,
    pub inertia: Mat3,
}

/// The body's velocities for a step in which the hands move with `next` after a step with
/// `previous`: the change of the frame's velocity at the body's centre, taken off at once (the
/// world does not see the hands change pace), then one step `dt` of the centrifugal, Coriolis
/// and turning-frame terms, explicit (the hands turn at most a few hundredths of a radian in a
/// step). rapier integrates the body's own gyroscopic term; the torque here is what the turning
/// frame adds to it.
pub fn velocities_in_moving_frame(body: &BodyMotion, previous: &Twist, next: &Twist, dt: f32) -> (Vec3, Vec3) {
    let (c, w) = (body.centre, next.angular);
    let linvel = body.linvel - (next.linear - previous.linear) - (next.angular - previous.angular).cross(c);
    let angvel = body.angvel - (next.angular - previous.angular);
    // A point fixed in the hands accelerates by w x (v + w x c) at c in a frame that turns at w.
    let frame_acceleration = w.cross(next.linear + w.cross(c));
    let linvel = linvel - dt * (frame_acceleration + 2.0 * w.cross(linvel));
    let i = body.inertia;
    let torque = -w.cross(i * w) - w.cross(i * angvel) - angvel.cross(i * w) + i * angvel.cross(w);
    let angvel = angvel + dt * (i.inverse() * torque);
    (linvel, angvel)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;

    fn close(a: Vec3, b: Vec3, tolerance: f32) -> bool {
        (a - b).length() <= tolerance
    }

    #[test]
    fn a_translating_frame_moves_points_at_its_velocity() {
        let from = Pose::from_translation(Vec3::new(0.01, 0.0, 0.0));
        let to = Pose::from_translation(Vec3::new(0.01, 0.002, 0.0));
        let twist = frame_twist(&from, &to, 0.01);
        assert!(close(twist.linear, Vec3::new(0.0, 0.2, 0.0), 1e-5), "{twist:?}");
        assert!(close(twist.angular, Vec3::ZERO, 1e-6), "{twist:?}");
    }

    #[test]
    fn a_turning_frame_keeps_its_axis_in_hand_coordinates() {
        let from = Pose::from_rotation(Quat::from_rotation_z(0.1));
        let to = Pose::from_rotation(Quat::from_rotation_z(0.12));
        let twist = frame_twist(&from, &to, 0.01);
        assert!(close(twist.angular, Vec3::new(0.0, 0.0, 2.0), 1e-4), "{twist:?}");
        assert!(close(twist.linear, Vec3::ZERO, 1e-6), "{twist:?}");
    }

    /// A body at rest in the world, seen from hands that start moving at 0.3 m/s, moves back at
    /// 0.3 m/s; when the hands keep their pace nothing changes.
    #[test]
    fn a_change_of_the_frames_pace_is_taken_off_the_body() {
        let body = BodyMotion {
            centre: Vec3::new(0.0, 0.0, 0.05),
            linvel: Vec3::ZERO,
            angvel: Vec3::ZERO,
            inertia: Mat3::from_diagonal(Vec3::splat(1e-3)),
        };
        let moving = Twist {
            linear: Vec3::new(0.3, 0.0, 0.0),
            angular: Vec3::ZERO,
        };
        let (v, w) = velocities_in_moving_frame(&body, &Twist::default(), &moving, 0.01);
        assert!(close(v, Vec3::new(-0.3, 0.0, 0.0), 1e-6), "{v}");
        assert!(close(w, Vec3::ZERO, 1e-7), "{w}");
        let still = BodyMotion { linvel: v, ..body };
        let (v2, _) = velocities_in_moving_frame(&still, &moving, &moving, 0.01);
        assert_eq!(v2, v);
    }

    /// Independent check: a body at rest in the world, followed for 0.1 s from hands turning
    /// about z at 2 rad/s, ends where the world says it is (its world position turned back by
    /// the hands' angle), within the explicit step's error.
    #[test]
    fn a_body_at_rest_in_the_world_circles_in_turning_hands() {
        let dt = 1e-3;
        let omega = 2.0;
        let spin = Twist {
            linear: Vec3::ZERO,
            angular: Vec3::new(0.0, 0.0, omega),
        };
        let start = Vec3::new(0.1, 0.0, 0.0);
        let mut body = BodyMotion {
            centre: start,
            linvel: Vec3::ZERO,
            angvel: Vec3::ZERO,
            inertia: Mat3::from_diagonal(Vec3::new(1e-3, 2e-3, 3e-3)),
        };
        let mut previous = Twist::default();
        for _ in 0..100 {
            let (v, w) = velocities_in_moving_frame(&body, &previous, &spin, dt);
            body.linvel = v;
            body.angvel = w;
            body.centre += v * dt;
            previous = spin;
        }
        let expected = Quat::from_rotation_z(-omega * 0.1) * start;
        assert!(close(body.centre, expected, 2e-4), "{} against {expected}", body.centre);
        assert!(close(body.angvel, Vec3::new(0.0, 0.0, -omega), 1e-3), "{}", body.angvel);
    }
}
