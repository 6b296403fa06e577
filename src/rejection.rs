//! Why the pipeline dropped a candidate or a pair: one enum, written to the tables, markers
//! and manifests as its snake_case name.

use serde::{Deserialize, Serialize};

/// A rejection reason, per candidate (stages 4 to 7) or per pair (stages 8 and 9). The
/// variants are in the alphabetical order of their names, so maps keyed by reason list them
/// as the names sort.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RejectionReason {
    /// Every C-shape configuration collides with the side's points at every rotation.
    CShapeCollision,
    /// The refined hand touches no object point.
    NoContacts,
    /// The refined pose or its quality holds NaN or infinity (a bad profile or URDF value).
    NonFinitePose,
    /// Dropped by the per-object cap (`pair_hands.max_pairs_per_object`).
    PairCap,
    /// The two palms are closer than `pair_hands.d_min_m` or farther than `d_max_m`.
    PairDistance,
    /// The two hands collide with each other.
    PairHandCollision,
    /// The refined hand penetrates the object beyond the tolerance.
    Penetration,
    /// The approached C-shape encloses fewer than `approach.min_enclosed` points.
    TooFewEnclosed,
}

impl RejectionReason {
    /// Every reason, in the order the summaries list them.
    pub const ALL: [RejectionReason; 8] = [
        RejectionReason::PairDistance,
        RejectionReason::PairHandCollision,
        RejectionReason::PairCap,
        RejectionReason::CShapeCollision,
        RejectionReason::TooFewEnclosed,
        RejectionReason::Penetration,
        RejectionReason::NoContacts,
        RejectionReason::NonFinitePose,
    ];

    /// The reason's snake_case name in tables, markers and manifests.
    pub fn as_str(self) -> &'static str {
        match self {
            RejectionReason::CShapeCollision => "c_shape_collision",
            RejectionReason::TooFewEnclosed => "too_few_enclosed",
            RejectionReason::Penetration => "penetration",
            RejectionReason::NoContacts => "no_contacts",
            RejectionReason::NonFinitePose => "non_finite_pose",
            RejectionReason::PairDistance => "pair_distance",
            RejectionReason::PairHandCollision => "pair_hand_collision",
            RejectionReason::PairCap => "pair_cap",
        }
    }

    /// The stage that rejects for this reason (its name in the stage tables).
    pub fn stage(self) -> &'static str {
        match self {
            RejectionReason::CShapeCollision => "fit_c_shape",
            RejectionReason::TooFewEnclosed => "approach",
            RejectionReason::Penetration | RejectionReason::NonFinitePose => "close_fingers",
            RejectionReason::NoContacts => "contacts",
            RejectionReason::PairDistance | RejectionReason::PairHandCollision => "pair_hands",
            RejectionReason::PairCap => "metrics",
        }
    }
}

impl std::fmt::Display for RejectionReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_the_serde_snake_case_names_and_unique() {
        let mut seen = std::collections::BTreeSet::new();
        for r in RejectionReason::ALL {
            let json = serde_json::to_string(&r).unwrap();
            assert_eq!(json, format!("\"{}\"", r.as_str()), "{r:?}");
            let back: RejectionReason = serde_json::from_str(&json).unwrap();
            assert_eq!(back, r);
            assert!(seen.insert(r.as_str()), "{r:?} repeats a name");
        }
        let mut sorted = RejectionReason::ALL;
        sorted.sort();
        let names: Vec<_> = sorted.iter().map(|r| r.as_str()).collect();
        assert!(
            names.windows(2).all(|w| w[0] < w[1]),
            "enum order is the names' order: {names:?}"
        );
    }
}
