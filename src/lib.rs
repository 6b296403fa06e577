//! bimanus: bimanual grasp datasets for multi-fingered hands.
//!
//! Pure code (math, object, hand, grasp, metrics, physics) sits below the ECS pipeline
//! (`pipeline`), which the edges (`output` tables, the `dataset` directory, the `cli`) drive.
pub mod cli;
pub mod config;
pub mod dataset;
pub mod error;
pub mod export;
pub mod grasp;
pub mod hand;
pub mod inputs;
pub mod job;
pub mod math;
pub mod metrics;
pub mod object;
pub mod output;
pub mod params;
pub mod physics;
pub mod pipeline;
pub mod rejection;
pub mod replay;
pub mod report;
pub mod seed;
pub mod stage;
pub mod stats;
#[doc(hidden)]
pub mod test_support;

pub use error::{Error, Result};
