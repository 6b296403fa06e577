//! The pipeline's ten stages, as system sets in their order.

use bevy_ecs::prelude::*;
use bevy_ecs::schedule::ScheduleLabel;

/// One redraw round of stages 2 to 4 (sample_points, orient, fit_c_shape), run by
/// `redraw_until_fitted` until each side has enough fitted samples.
#[derive(ScheduleLabel, Clone, Debug, PartialEq, Eq, Hash)]
pub struct DrawRound;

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
    PairHands,
    Metrics,
    ShakeTest,
}

impl Stage {
    /// Every stage, in order.
    pub const ALL: [Stage; 10] = [
        Stage::PrepareObject,
        Stage::SamplePoints,
        Stage::Orient,
        Stage::FitCShape,
        Stage::Approach,
        Stage::CloseFingers,
        Stage::Contacts,
        Stage::PairHands,
        Stage::Metrics,
        Stage::ShakeTest,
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
            Stage::PairHands => "pair_hands",
            Stage::Metrics => "metrics",
            Stage::ShakeTest => "shake_test",
        }
    }

    /// Position in the pipeline.
    pub fn order(self) -> usize {
        Stage::ALL.iter().position(|s| *s == self).unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stage_names_are_unique_and_in_pipeline_order() {
        let names: Vec<_> = Stage::ALL.iter().map(|s| s.name()).collect();
        assert_eq!(names.first(), Some(&"prepare_object"));
        assert_eq!(names.last(), Some(&"shake_test"));
        let mut seen = std::collections::HashSet::new();
        for name in &names {
            assert!(seen.insert(name), "stage name `{name}` is used twice: {names:?}");
        }
        for (i, s) in Stage::ALL.iter().enumerate() {
            assert_eq!(s.order(), i, "{names:?}");
        }
    }
}
