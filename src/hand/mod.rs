//! Hands: URDF models, forward kinematics, per-hand profiles and hand poses.
pub mod check;
pub mod derive;
pub mod kinematics;
pub mod model;
pub mod pose;
pub mod profile;
pub mod urdf;

pub use model::HandModel;
pub use pose::HandPose;
pub use profile::{CShapeConfig, Hand, HandPair, Side};
