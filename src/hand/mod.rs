//! Hands: URDF models, forward kinematics and per-hand profiles.
pub mod kinematics;
pub mod model;
pub mod profile;

pub use model::HandModel;
pub use profile::{CShapeConfig, Hand, HandPair, Side};
