//! The stages of DESIGN.md section 2, as system sets in their order.

use bevy_ecs::prelude::*;

/// One system set per stage.
#[derive(SystemSet, Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Stage {
    PrepareObject,
    SamplePoints,
    Orient,
    FitCShape,
    Approach,
    CloseFingers,
    Contacts,
}

impl Stage {
    /// Every stage, in order.
    pub const ALL: [Stage; 7] = [
        Stage::PrepareObject,
        Stage::SamplePoints,
        Stage::Orient,
        Stage::FitCShape,
        Stage::Approach,
        Stage::CloseFingers,
        Stage::Contacts,
    ];

    /// The stage's name in tables and reports.
    pub fn name(self) -> &'static str {
        match self {
            Stage::PrepareObject => "prepare_object",
            Stage::SamplePoints => "sample_points",
            Stage::Orient => "orient",
            Stage::FitCShape => "fit_c_shape",
            Stage::Approach => "approach",
            Stage::CloseFingers => "close_fingers",
            Stage::Contacts => "contacts",
        }
    }

    /// Position in the pipeline.
    pub fn order(self) -> usize {
        Stage::ALL.iter().position(|s| *s == self).unwrap_or(0)
    }
}
