//! The hand pose the grasp stages, physics, export and the dataset share: palm frame and joint values.

use crate::math::Pose;

/// A full hand pose: palm frame in the object frame and one value per joint.
#[derive(Clone, Debug, PartialEq)]
pub struct HandPose {
    pub world_from_palm: Pose,
    pub joints: Vec<f32>,
}

impl HandPose {
    /// True when the palm pose and every joint value are finite numbers.
    pub fn is_finite(&self) -> bool {
        self.world_from_palm.is_finite() && self.joints.iter().all(|v| v.is_finite())
    }
}
