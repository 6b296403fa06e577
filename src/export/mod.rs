//! Scenes of one pair for other simulators: `bimanus export --format mjcf` writes a
//! self-contained MuJoCo scene of the grip model (grip-model.md) and, beside it, the replay
//! protocol with bimanus's own verdict, so MuJoCo can repeat the shake test.

pub mod grip;
pub mod mjcf;
pub mod protocol;
pub mod source;
pub mod xml;

pub use mjcf::{build_scene, MjcfScene, SceneHand, SceneObject, SceneSettings};
pub use protocol::{protocol_path, Protocol};
pub use source::{export_pair_mjcf, ExportSummary, PairSource};

#[cfg(test)]
mod tests;
