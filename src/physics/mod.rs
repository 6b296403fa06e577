//! Physics checks on finished grasps: the shake test simulates the object held by both hands
//! in rapier and reports how far it slips relative to the hands.

pub mod params;
pub mod setup;
pub mod shake;

pub use shake::{
    shake_test, BodyDrive, Coupling, FrictionModelName, Motion, PhaseResult, ShakeBody, ShakeError, ShakeJoint,
    ShakeMode, ShakeObject, ShakeParams, ShakePhase, ShakeResult, Wrist, WristBody,
};
