//! bimanus: bimanual grasp datasets for multi-fingered hands.
pub mod error;
pub mod grasp;
pub mod hand;
pub mod math;
pub mod object;
pub mod physics;
pub mod schedule;

pub use error::{Error, Result};
