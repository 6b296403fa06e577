//! Single-hand grasp sampling as pure functions: C-shape fitting, approach, refinement, contacts.
pub mod approach;
pub mod c_shape;
pub mod closing;
pub mod hand_object;
pub mod local_frame;
pub mod pairing;
pub mod pso;
pub mod refine;
pub mod sampling;
