//! Shake test: the object is a dynamic rapier body held by the hands' bodies. A hand body is
//! either kinematic (driven from its grasp pose to a pose squeezed a little past contact, the
//! design card's model) or a finger link on a motor-driven joint whose torque is bounded by the
//! joint's effort limit (a physical grip). The hands then shake together (or gravity is turned
//! in six directions) and the object's slip relative to the hands decides pass or fail.
//!
//! `model` holds what a test takes and gives, `sim` the rapier world, `culling` its narrow
//! phase's shortcut, `frame` the hands' frame it may simulate in, `joints` the servos and the
//! wrist, and `protocol` the phases and the verdict; the settings live in
//! [`crate::physics::params`].

mod culling;
pub mod frame;
mod joints;
pub mod model;
mod protocol;
mod sim;
#[cfg(test)]
mod tests;

pub use model::{
    BodyDrive, Coupling, PhaseResult, ShakeBody, ShakeError, ShakeJoint, ShakeObject, ShakeResult, StepTrace, WristBody,
};
pub use protocol::{headroom, shake_test, shake_test_traced};
pub use sim::{DRIVEN_INERTIA_KG_M2, DRIVEN_MASS_KG, MULTIBODY_ANGULAR_DAMPING};
