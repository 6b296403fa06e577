//! Hands: URDF models, forward kinematics and per-hand profiles.
pub mod check;
pub mod derive;
pub mod kinematics;
pub mod model;
pub mod profile;
pub mod profile_file;
pub mod urdf;

pub use model::HandModel;
pub use profile::{CShapeConfig, Hand, HandPair, Side};
