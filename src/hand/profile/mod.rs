//! Hand profiles: the few facts about a hand pair that its URDFs do not say (palm frame,
//! fingers and their closing direction, C-shape configurations), read from `profile.toml`.
//!
//! This module holds the runtime types a loaded profile gives; [`read`] holds the TOML schema and
//! its loader, [`surface`] the hand surface points, [`write`] the writer of derived profiles.

pub mod read;
pub mod surface;
pub mod write;

pub use read::{mimic_limit_warnings, MAX_FIXED_JOINT_VALUE, MAX_PALM_ORIGIN_M, MAX_SPACING_M, MIN_SPACING_M};
pub use surface::{HandSurfacePoint, SurfacePointGroup, MAX_HAND_SURFACE_POINTS, SURFACE_GROUP_CELL_M};

use super::kinematics::{base_from_links, resolve_mimic};
use super::model::HandModel;
use crate::math::Pose;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Which hand.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    Right,
    Left,
}

impl Side {
    pub const BOTH: [Side; 2] = [Side::Right, Side::Left];

    /// The name written to the tables.
    pub fn as_str(self) -> &'static str {
        match self {
            Side::Right => "right",
            Side::Left => "left",
        }
    }

    /// The one-letter tag used in grasp ids.
    pub fn letter(self) -> char {
        match self {
            Side::Right => 'R',
            Side::Left => 'L',
        }
    }
}

/// One C-shape configuration: a cylindrical shell about the hand's width axis and the finger
/// preshape it stands for (see [`crate::grasp::c_shape`] for the geometry and frames).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CShapeConfig {
    pub inner_radius: f32,
    pub outer_radius: f32,
    /// Extent along the C's axis (m).
    pub width: f32,
    /// Angle φ of the forward slot: `|y| < inner cos φ` from `z = inner sin φ` (rad).
    #[serde(default)]
    pub phi_rad: f32,
    /// Distance from the palm origin to the sampled surface point along the approach (m); the
    /// C's axis sits `inner_radius` in front of the palm origin. The published code's 0.04.
    #[serde(default = "CShapeConfig::default_palm_offset_m")]
    pub palm_offset_m: f32,
    /// Angular gap of the `sector` model only, centred on the approach direction (degrees).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub opening_deg: Option<f32>,
    /// Value given to every finger joint (times its closing sign, clamped), rad. In the
    /// profile `preshape` may also be a table `{ default = v, joint = v, ... }`: see
    /// [`HandPair::preshape_joints`].
    pub preshape: f32,
}

impl CShapeConfig {
    /// The published code's palm-to-surface-point distance (`inner_radius - 0.04` centre offset).
    pub const PUBLISHED_PALM_OFFSET_M: f32 = 0.04;

    fn default_palm_offset_m() -> f32 {
        Self::PUBLISHED_PALM_OFFSET_M
    }

    /// A configuration of the published geometry with the published palm offset.
    pub fn published(inner_radius: f32, outer_radius: f32, width: f32, phi_rad: f32, preshape: f32) -> Self {
        Self {
            inner_radius,
            outer_radius,
            width,
            phi_rad,
            palm_offset_m: Self::PUBLISHED_PALM_OFFSET_M,
            opening_deg: None,
            preshape,
        }
    }

    /// Checks the ranges; the message names the field.
    pub fn validate(&self) -> std::result::Result<(), String> {
        let c = self;
        if !(c.inner_radius.is_finite()
            && c.inner_radius > 0.0
            && c.outer_radius.is_finite()
            && c.outer_radius > c.inner_radius)
        {
            return Err(format!(
                "need 0 < inner_radius < outer_radius (finite), got {} and {}",
                c.inner_radius, c.outer_radius
            ));
        }
        if !(c.width.is_finite() && c.width > 0.0) {
            return Err(format!("`width` must be positive, got {}", c.width));
        }
        if !(c.phi_rad.is_finite() && (0.0..std::f32::consts::FRAC_PI_2).contains(&c.phi_rad)) {
            return Err(format!("`phi_rad` must lie in [0, pi/2), got {}", c.phi_rad));
        }
        if !(c.palm_offset_m.is_finite() && c.palm_offset_m >= 0.0) {
            return Err(format!(
                "`palm_offset_m` must be zero or positive, got {}",
                c.palm_offset_m
            ));
        }
        if let Some(o) = c.opening_deg {
            if !(0.0..360.0).contains(&o) {
                return Err(format!("`opening_deg` must lie in [0, 360), got {o}"));
            }
        }
        if !c.preshape.is_finite() {
            return Err(format!("`preshape` must be finite, got {}", c.preshape));
        }
        Ok(())
    }
}

/// A finger: actuated joints that close it, with the sign of closing per joint (+1 or -1).
#[derive(Clone, Debug)]
pub struct Finger {
    pub name: String,
    pub joints: Vec<usize>,
    pub closing_sign: Vec<f32>,
}

/// One hand, ready for grasping: model, palm frame, fingers, contact links, surface points.
#[derive(Clone, Debug)]
pub struct Hand {
    pub side: Side,
    pub model: HandModel,
    pub palm_link: usize,
    /// The palm frame (x: approach, y: fingers, z: x cross y) in the palm link's frame.
    pub palm_link_from_palm: Pose,
    pub fixed_joints: Vec<(usize, f32)>,
    pub fingers: Vec<Finger>,
    pub contact_links: Vec<usize>,
    /// For each link, the finger it belongs to (by the joints above it), if any.
    pub finger_of_link: Vec<Option<usize>>,
    pub surface_points: Vec<HandSurfacePoint>,
    /// Runs of `surface_points` that share a link and a link-frame cell, with a bounding sphere
    /// in the link frame, so a patch far from the object is skipped with one query.
    pub surface_point_groups: Vec<SurfacePointGroup>,
    /// Per C-shape configuration, the joints whose preshape value the profile sets apart from
    /// the configuration's `preshape` (joint index, value before the closing sign).
    pub preshape_overrides: Vec<Vec<(usize, f32)>>,
    /// Findings worth a warning that do not stop a run (mimic joints clamped at their limits).
    pub warnings: Vec<String>,
}

/// The left and right hands with their shared C-shape configurations.
#[derive(Clone, Debug)]
pub struct HandPair {
    pub name: String,
    pub profile_path: PathBuf,
    pub right: Hand,
    pub left: Hand,
    pub c_shapes: Vec<CShapeConfig>,
    /// Right and left read the same URDF (one file, or two with the same bytes).
    pub same_urdf: bool,
    /// The profile's `allow_same_urdf`: one URDF for both sides is meant (a symmetric hand).
    pub allow_same_urdf: bool,
}

impl HandPair {
    /// Joint values of `side` at C-shape configuration `config`'s preshape, with the
    /// profile's per-joint preshape values where it gives them.
    pub fn preshape_joints(&self, side: Side, config: usize) -> Vec<f32> {
        let hand = self.hand(side);
        hand.preshape_joints_with(self.c_shapes[config].preshape, &hand.preshape_overrides[config])
    }

    /// The pair with the surface points `params` asks for: unchanged for `all_surfaces`, each
    /// hand's pads at `pad_spacing_m` for `pads`. A hand left without any pad point is an error
    /// naming the schedule (`schedule`) and the key.
    pub fn with_surface_points(
        mut self,
        params: &crate::hand::urdf::HandParams,
        schedule: &std::path::Path,
    ) -> crate::error::Result<Self> {
        if params.surface_points == crate::hand::urdf::HandSurfacePoints::Pads {
            for hand in [&mut self.right, &mut self.left] {
                let (points, groups) = surface::pad_surface_points(hand, params.pad_spacing_m);
                if points.is_empty() {
                    return Err(crate::error::Error::Schedule {
                        path: schedule.to_path_buf(),
                        message: format!(
                            "`hands.surface_points = \"pads\"`: the {:?} hand has no contact-link surface facing its fingers' closing motion or the approach; use \"all_surfaces\"",
                            hand.side
                        ),
                    });
                }
                hand.surface_points = points;
                hand.surface_point_groups = groups;
            }
        }
        Ok(self)
    }

    /// The hand of `side`.
    pub fn hand(&self, side: Side) -> &Hand {
        match side {
            Side::Right => &self.right,
            Side::Left => &self.left,
        }
    }
}

impl Hand {
    /// The largest radius of a surface-point group (m; 0 without surface points).
    pub fn max_surface_group_radius(&self) -> f32 {
        self.surface_point_groups.iter().map(|g| g.radius).fold(0.0, f32::max)
    }

    /// Joint values (one per joint) for the preshape value `preshape`: fixed joints at their
    /// values, finger joints at `sign * preshape` clamped, everything else at 0 clamped.
    pub fn preshape_joints(&self, preshape: f32) -> Vec<f32> {
        self.preshape_joints_with(preshape, &[])
    }

    /// As [`Hand::preshape_joints`], with the finger joints of `overrides` (joint, value) at
    /// `sign * value` instead.
    pub fn preshape_joints_with(&self, preshape: f32, overrides: &[(usize, f32)]) -> Vec<f32> {
        let mut q: Vec<f32> = self.model.joints.iter().map(|j| j.clamp(0.0)).collect();
        for &(j, v) in &self.fixed_joints {
            q[j] = v;
        }
        for f in &self.fingers {
            for (&j, &s) in f.joints.iter().zip(&f.closing_sign) {
                let v = overrides.iter().find(|o| o.0 == j).map_or(preshape, |o| o.1);
                q[j] = self.model.joints[j].clamp(s * v);
            }
        }
        resolve_mimic(&self.model, &mut q);
        q
    }

    /// Every link's world pose for the palm frame at `world_from_palm` and joint values `q`
    /// (mimic joints resolved). `scratch` avoids an allocation per call.
    pub fn world_from_links(&self, world_from_palm: &Pose, q: &[f32], out: &mut Vec<Pose>) {
        base_from_links(&self.model, q, out);
        let base_from_palm = out[self.palm_link] * self.palm_link_from_palm;
        let world_from_base = *world_from_palm * base_from_palm.inverse();
        for p in out.iter_mut() {
            *p = world_from_base * *p;
        }
    }

    /// The meshes this hand's URDF names but that were missing, as JSON for the manifest.
    pub fn skipped_meshes_json(&self) -> Vec<serde_json::Value> {
        self.model
            .skipped_meshes
            .iter()
            .map(|(link, path)| serde_json::json!({"link": link, "path": path.display().to_string()}))
            .collect()
    }

    /// Names of the actuated joints, in model order: the column order of `joint_values`.
    pub fn actuated_joint_names(&self) -> Vec<String> {
        self.model
            .joints
            .iter()
            .filter(|j| j.is_actuated())
            .map(|j| j.name.clone())
            .collect()
    }

    /// A full joint vector from actuated joints' values by name (a grasps row's
    /// `joint_values_rad` with the manifest's `joint_order`): unnamed joints at 0 clamped,
    /// mimic joints resolved. Names this hand lacks are skipped.
    pub fn joints_from_actuated(&self, names: &[String], values: &[f64]) -> Vec<f32> {
        let mut q: Vec<f32> = self.model.joints.iter().map(|j| j.clamp(0.0)).collect();
        for (name, v) in names.iter().zip(values) {
            if let Some(j) = self.model.joint_index(name) {
                q[j] = *v as f32;
            }
        }
        resolve_mimic(&self.model, &mut q);
        q
    }

    /// The actuated joints' values out of a full joint vector.
    pub fn actuated_values(&self, q: &[f32]) -> Vec<f32> {
        self.model
            .joints
            .iter()
            .zip(q)
            .filter(|(j, _)| j.is_actuated())
            .map(|(_, v)| *v)
            .collect()
    }
}

#[cfg(test)]
mod tests;
