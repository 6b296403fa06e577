//! The ECS pipeline: components, resources, stage sets, systems, and the per-object run.
pub mod clock;
pub mod components;
pub mod resources;
pub mod run;
pub mod sets;
pub mod systems;

pub use run::{object_world, run_object, stage_schedule, GraspRecord, ObjectResult};
