//! Forward kinematics: every link's pose from joint values, in one pass over the joints.

use super::model::HandModel;
use crate::math::Pose;

/// Sets every mimic joint from its master: `q = multiplier * q_master + offset`, clamped.
pub fn resolve_mimic(model: &HandModel, q: &mut [f32]) {
    for (i, j) in model.joints.iter().enumerate() {
        if let Some(m) = j.mimic {
            q[i] = j.clamp(m.multiplier * q[m.master] + m.offset);
        }
    }
}

/// Writes the pose of every link relative to the root link into `base_from_link`
/// (indexed like `model.links`). `q` holds one value per joint, mimic joints already resolved.
pub fn base_from_links(model: &HandModel, q: &[f32], base_from_link: &mut Vec<Pose>) {
    base_from_link.clear();
    base_from_link.resize(model.links.len(), Pose::IDENTITY);
    for (j, value) in model.joints.iter().zip(q) {
        base_from_link[j.child] = base_from_link[j.parent] * j.parent_from_joint * j.motion(*value);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hand::model::tests::TWO_LINK;
    use crate::math::Vec3;
    use std::path::Path;

    fn finger() -> HandModel {
        HandModel::from_urdf_str(TWO_LINK, Path::new("finger.urdf"), false).unwrap()
    }

    #[test]
    fn straight_finger_at_zero() {
        let h = finger();
        let mut poses = Vec::new();
        base_from_links(&h, &[0.0, 0.0], &mut poses);
        assert!((poses[2].translation - Vec3::new(0.2, 0.0, 0.0)).length() < 1e-6);
    }

    #[test]
    fn bent_finger_matches_hand_computation() {
        // j1 = 30 deg, j2 mimics 2x = 60 deg. l1 origin at (0.1, 0); l2 origin at
        // (0.1 + 0.1 cos 30, 0.1 sin 30); l2 orientation 90 deg about z.
        let h = finger();
        let mut q = vec![30f32.to_radians(), 0.0];
        resolve_mimic(&h, &mut q);
        assert!((q[1] - 60f32.to_radians()).abs() < 1e-6);
        let mut poses = Vec::new();
        base_from_links(&h, &q, &mut poses);
        let expected = Vec3::new(
            0.1 + 0.1 * 30f32.to_radians().cos(),
            0.1 * 30f32.to_radians().sin(),
            0.0,
        );
        assert!(
            (poses[2].translation - expected).length() < 1e-6,
            "{:?}",
            poses[2].translation
        );
        assert!((poses[2].rotation * Vec3::X - Vec3::Y).length() < 1e-5);
    }

    #[test]
    fn mimic_is_clamped_to_the_mimic_joints_limits() {
        let h = finger();
        let mut q = vec![1.5, 0.0];
        resolve_mimic(&h, &mut q);
        assert_eq!(q[1], 3.0);
    }
}
