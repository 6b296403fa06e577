//! bimanus: bimanual grasp datasets for multi-fingered hands.
pub mod math;
pub mod metrics;
