//! What a written dataset recorded, read back for the report and the scene export: the object
//! of a pair id, the directory of the recorded hand files, and a grasps row's hand pose.

use super::read::{data_err, Table};
use crate::error::Result;
use crate::hand::{Hand, HandPose};
use crate::math::{Pose, Quat, Vec3};
use std::path::{Path, PathBuf};

/// The object id of a pair id (`<object>/R....-L....`).
pub fn object_of_pair(pair_id: &str) -> &str {
    pair_id.rsplit_once('/').map_or(pair_id, |(o, _)| o)
}

/// The directory the recorded profile's hand paths are relative to: the right URDF's path
/// less the profile's relative `right.urdf`, else the profile's own directory.
pub fn resolve_hands_dir(profile: &Path, right_urdf: &Path) -> PathBuf {
    let rel = crate::error::read_text_bounded(profile, "the profile", crate::error::MAX_TEXT_BYTES)
        .ok()
        .and_then(|t| toml::from_str::<toml::Value>(&t).ok())
        .and_then(|v| v.get("right")?.get("urdf")?.as_str().map(PathBuf::from));
    if let Some(rel) = rel {
        if right_urdf.ends_with(&rel) {
            let mut dir = right_urdf.to_path_buf();
            for _ in rel.components() {
                dir.pop();
            }
            return dir;
        }
    }
    profile.parent().unwrap_or(Path::new(".")).to_path_buf()
}

/// The palm pose and full joint vector of one grasps row, from its `palm_position_m`,
/// `palm_orientation_xyzw` and `joint_values_rad` (ordered as `joint_order`).
pub fn recorded_hand_pose(grasps: &Table, row: usize, hand: &Hand, joint_order: &[String]) -> Result<HandPose> {
    let t = grasps.vector("palm_position_m", row)?;
    let r = grasps.vector("palm_orientation_xyzw", row)?;
    let joints = grasps.vector("joint_values_rad", row)?;
    if t.len() != 3 || r.len() != 4 {
        return Err(data_err(&grasps.path, "palm pose columns have the wrong width"));
    }
    let stored = Quat::from_xyzw(r[0] as f32, r[1] as f32, r[2] as f32, r[3] as f32);
    // The run wrote a unit quaternion: keep its bits, since a re-run's contact dynamics amplify
    // the last one (a hand-edited table is normalised).
    let rotation = if (stored.length() - 1.0).abs() < 1e-5 {
        stored
    } else {
        stored.normalize()
    };
    Ok(HandPose {
        world_from_palm: Pose::from_parts(Vec3::new(t[0] as f32, t[1] as f32, t[2] as f32), rotation),
        joints: hand.joints_from_actuated(joint_order, &joints),
    })
}
