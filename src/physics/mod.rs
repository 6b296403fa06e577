//! Physics checks on finished grasps: the shake test simulates the object held by both hands
//! in rapier and reports how far it slips relative to the hands.

pub mod params;
pub mod setup;
pub mod shake;

pub use params::{FrictionModelName, Motion, ShakeMode, ShakeParams, ShakePhase, Wrist};
pub use shake::{
    shake_test, BodyDrive, Coupling, PhaseResult, ShakeBody, ShakeError, ShakeJoint, ShakeObject, ShakeResult,
    WristBody,
};
