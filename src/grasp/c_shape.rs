//! The C-shape hand proxy of the reference method: a cylindrical shell about the hand's width
//! axis, placed at a surface point, and the object points it collides with or encloses.
//!
//! Candidate frame (the published code's hand frame): x along the C's cylinder axis (the hand's
//! width), z the approach direction into the object, y = z × x; its origin is the candidate's
//! origin, the sampled surface point before the approach.
//!
//! The published model ([`CShapeModel::Published`]) centres the cylinder
//! `inner_radius - palm_offset_m` along z from the origin, so the palm (the back of the inner
//! surface) sits `palm_offset_m` behind the origin whatever the configuration. A point collides
//! when it lies between the end faces, between the radii, and outside the forward slot
//! `|y| < inner cos φ`, `inner sin φ < z < outer` (z from the centre). The arms in front of the
//! centre close on the object: a wide face collides in every rotation, a handle or rim fits.

use crate::grasp::local_frame::LocalFrame;
use crate::hand::CShapeConfig;
use crate::math::{rotation_from_axes, Pose, Quat, Vec3};
use crate::object::PointCloud;
use crate::params::{in_range, InvalidParam, ParamResult};
use serde::{Deserialize, Serialize};

/// Which C-shape geometry stages 4 and 5 use.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum CShapeModel {
    /// The published code's `CShapeHand`: shell with a forward slot, centre offset behind the
    /// surface point by `palm_offset_m - inner_radius`.
    #[default]
    Published,
    /// An earlier bimanus model: the shell minus an angular sector of `opening_deg` centred on
    /// the approach direction, centred on the surface point. Any point in front of the centre
    /// lies in the gap, so on convex surfaces the most closed configuration always fits.
    Sector,
}

/// Which candidates one sample point yields.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum FitCandidates {
    /// The first rotation (in schedule order) with a collision-free configuration (the paper).
    #[default]
    First,
    /// One candidate for every rotation with a collision-free configuration (published code).
    EveryRotation,
}

/// One C-shape configuration ready for point tests, in the candidate frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CShape {
    pub model: CShapeModel,
    pub inner_radius: f32,
    pub outer_radius: f32,
    pub half_width: f32,
    /// z of the cylinder's axis (candidate frame).
    pub centre_z: f32,
    /// z of the palm origin (candidate frame): the back of the inner surface.
    pub palm_z: f32,
    /// Published model: half-width of the forward slot, `inner cos φ`.
    slot_half_y: f32,
    /// Published model: where the slot starts in front of the centre, `inner sin φ`.
    slot_z_min: f32,
    /// Sector model: half the angular gap (rad).
    half_opening_rad: f32,
}

impl CShape {
    /// The shape of `config` under `model`.
    pub fn new(config: &CShapeConfig, model: CShapeModel) -> Self {
        let inner = config.inner_radius;
        let centre_z = match model {
            CShapeModel::Published => inner - config.palm_offset_m,
            CShapeModel::Sector => 0.0,
        };
        Self {
            model,
            inner_radius: inner,
            outer_radius: config.outer_radius,
            half_width: 0.5 * config.width,
            centre_z,
            palm_z: centre_z - inner,
            slot_half_y: inner * config.phi_rad.cos(),
            slot_z_min: inner * config.phi_rad.sin(),
            half_opening_rad: 0.5 * config.opening_deg.unwrap_or(180.0).to_radians(),
        }
    }

    /// Every configuration of a profile under `model`, in profile order.
    pub fn all(configs: &[CShapeConfig], model: CShapeModel) -> Vec<CShape> {
        configs.iter().map(|c| CShape::new(c, model)).collect()
    }

    /// True when `q` (candidate frame) lies inside the C's solid part.
    #[inline]
    pub fn collides_point(&self, q: Vec3) -> bool {
        let c = Vec3::new(q.x, q.y, q.z - self.centre_z);
        if c.x.abs() > self.half_width {
            return false;
        }
        let r_sq = c.y * c.y + c.z * c.z;
        if r_sq <= self.inner_radius * self.inner_radius || r_sq >= self.outer_radius * self.outer_radius {
            return false;
        }
        match self.model {
            CShapeModel::Published => {
                let in_slot = c.y.abs() < self.slot_half_y && c.z > self.slot_z_min && c.z < self.outer_radius;
                !in_slot
            }
            CShapeModel::Sector => c.y.abs().atan2(c.z) > self.half_opening_rad,
        }
    }

    /// True when `q` (candidate frame) is enclosed: between the end faces and within the outer
    /// radius of the axis (the published `get_points_in_closing_region`).
    #[inline]
    pub fn encloses_point(&self, q: Vec3) -> bool {
        let (y, z) = (q.y, q.z - self.centre_z);
        q.x.abs() <= self.half_width && y * y + z * z <= self.outer_radius * self.outer_radius
    }

    /// The centre and radius of a sphere (world frame) holding the whole shape.
    fn bounding_sphere(&self, world_from_candidate: &Pose) -> (Vec3, f32) {
        let centre = world_from_candidate.transform_point(Vec3::new(0.0, 0.0, self.centre_z));
        (centre, (self.outer_radius.powi(2) + self.half_width.powi(2)).sqrt())
    }

    /// True when a cloud point that `keep` accepts lies in the shape at `world_from_candidate`.
    pub fn collides(&self, world_from_candidate: &Pose, cloud: &PointCloud, keep: impl Fn(usize) -> bool) -> bool {
        let (centre, radius) = self.bounding_sphere(world_from_candidate);
        cloud.any_within(centre, radius, |i| {
            keep(i) && self.collides_point(world_from_candidate.inverse_transform_point(cloud.points[i]))
        })
    }

    /// Indices (ascending) of the cloud points that `keep` accepts and the shape encloses.
    pub fn enclosed_points(
        &self,
        world_from_candidate: &Pose,
        cloud: &PointCloud,
        keep: impl Fn(usize) -> bool,
    ) -> Vec<u32> {
        let (centre, radius) = self.bounding_sphere(world_from_candidate);
        let mut out = Vec::new();
        cloud.for_each_within(centre, radius, |i| {
            if keep(i) && self.encloses_point(world_from_candidate.inverse_transform_point(cloud.points[i])) {
                out.push(i as u32);
            }
        });
        out.sort_unstable();
        out
    }
}

/// The candidate frame at `point` for a rotation of `rotation_rad` about the normal: the local
/// frame (x binormal, y curvature axis, z outward normal) rotated about its z, then turned
/// half a turn about x so that z points into the object (the published `hand_frame`).
/// Rotation 0 puts the C's axis along the binormal.
pub fn world_from_candidate(point: Vec3, frame: &LocalFrame, rotation_rad: f32) -> Pose {
    let turn = Quat::from_axis_angle(frame.normal, rotation_rad);
    let x = turn * frame.binormal;
    let y = -(turn * frame.curvature_axis);
    let z = -frame.normal;
    Pose::from_parts(point, rotation_from_axes(x, y, z))
}

/// How the hand sits on the C-shape: both put the knuckle line along the C's axis and the palm
/// `palm_z` along the approach; they differ by half a turn about the approach axis.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum HandPlacement {
    /// Palm y (toward the fingers) along candidate −y, palm z along candidate x (bimanus).
    #[default]
    Profile,
    /// Palm y along candidate +y, palm z along candidate −x: the published RH8D reference frame
    /// read through the published URDF (fingers toward +y, thumb toward +x for the right hand).
    Published,
}

/// The palm frame (x approach, y toward the fingers, z across the knuckles) that the candidate
/// at `world_from_candidate` stands for: `palm_z` along the approach, palm x = candidate z, the
/// C's axis the hand's width, turned as `placement` says.
pub fn world_from_palm(world_from_candidate: &Pose, shape: &CShape, placement: HandPlacement) -> Pose {
    let (fingers, width) = match placement {
        HandPlacement::Profile => (-Vec3::Y, Vec3::X),
        HandPlacement::Published => (Vec3::Y, -Vec3::X),
    };
    let candidate_from_palm = Pose::from_parts(
        Vec3::new(0.0, 0.0, shape.palm_z),
        rotation_from_axes(Vec3::Z, fingers, width),
    );
    *world_from_candidate * candidate_from_palm
}

/// A fitted candidate: which configuration and which rotation (index into the schedule's list).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Fit {
    pub config: usize,
    pub rotation_index: usize,
}

/// In which order stage 4 tries (configuration, rotation) pairs when one fit per sample is
/// kept (`candidates = "first"`); with `every_rotation` each rotation keeps its most closed
/// fitting configuration whatever the order.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum FitOrder {
    /// The most closed configuration in every rotation before a more open one (the paper: "if
    /// collisions are detected for all four orientations ... a more open hand position").
    #[default]
    ConfigurationMajor,
    /// Every configuration of the first rotation before the next rotation: the first rotation
    /// with any free configuration wins, even an open one (bimanus before 2026-12-24).
    RotationMajor,
}

/// When a collision-free configuration counts as a fit.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum FittedWhen {
    /// As soon as it collides with no point; stage 5 then rejects it for too few enclosed
    /// points (the paper).
    #[default]
    CollisionFree,
    /// Only once its approach encloses `approach.min_enclosed` points; otherwise the next
    /// configuration is tried, and the sample is drawn again until one passes (the published
    /// sampler's `continue` and its draw loop).
    EnoughEnclosed,
}

/// Where stage 4 looks: the configurations (most closed first), the rotations and the rule.
#[derive(Clone, Copy, Debug)]
pub struct FitSearch<'a> {
    pub shapes: &'a [CShape],
    pub rotations_rad: &'a [f32],
    pub candidates: FitCandidates,
    pub order: FitOrder,
}

impl FitSearch<'_> {
    /// The fits at `point`: configurations whose C-shape collides with no point `keep` accepts
    /// and that `accept` (given the configuration and the candidate pose) takes, each with what
    /// `accept` returned for it, so that work done to decide (an approach) is not done again.
    /// `First` keeps the first fit in [`FitOrder`]; `EveryRotation` the most closed fit of
    /// every rotation.
    pub fn run<T>(
        &self,
        point: Vec3,
        frame: &LocalFrame,
        cloud: &PointCloud,
        keep: impl Fn(usize) -> bool + Copy,
        mut accept: impl FnMut(usize, &Pose) -> Option<T>,
    ) -> Vec<(Fit, T)> {
        let poses: Vec<Pose> = self
            .rotations_rad
            .iter()
            .map(|&r| world_from_candidate(point, frame, r))
            .collect();
        let mut fits = |config: usize, rotation_index: usize| {
            let pose = &poses[rotation_index];
            if self.shapes[config].collides(pose, cloud, keep) {
                None
            } else {
                accept(config, pose)
            }
        };
        let mut out = Vec::new();
        if self.candidates == FitCandidates::First && self.order == FitOrder::ConfigurationMajor {
            for config in 0..self.shapes.len() {
                if let Some((rotation_index, t)) = (0..poses.len()).find_map(|r| fits(config, r).map(|t| (r, t))) {
                    out.push((Fit { config, rotation_index }, t));
                    break;
                }
            }
            return out;
        }
        for rotation_index in 0..poses.len() {
            if let Some((config, t)) = (0..self.shapes.len()).find_map(|c| fits(c, rotation_index).map(|t| (c, t))) {
                out.push((Fit { config, rotation_index }, t));
                if self.candidates == FitCandidates::First {
                    break;
                }
            }
        }
        out
    }
}

/// Stage 4, fit_c_shape.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct FitCShapeParams {
    /// Rotations about the normal tried, in order; 0 puts the C's axis on the binormal (degrees).
    pub rotations_deg: Vec<f32>,
    /// The C-shape geometry: the published code's (`published`) or the earlier `sector`.
    pub model: CShapeModel,
    /// `first` fitting rotation per sample (the paper) or `every_rotation` (the published code).
    pub candidates: FitCandidates,
    /// Under `first`: `configuration_major` (the paper) or `rotation_major`.
    pub order: FitOrder,
    /// `collision_free` (the paper) or `enough_enclosed` (the published code).
    pub fitted_when: FittedWhen,
    /// How the hand sits on the C-shape: `profile` or `published`.
    pub hand_placement: HandPlacement,
}

impl Default for FitCShapeParams {
    fn default() -> Self {
        Self {
            rotations_deg: vec![0.0, 45.0, 90.0, 135.0],
            model: CShapeModel::Published,
            candidates: FitCandidates::First,
            order: FitOrder::ConfigurationMajor,
            fitted_when: FittedWhen::CollisionFree,
            hand_placement: HandPlacement::Profile,
        }
    }
}

impl FitCShapeParams {
    /// Checks the rotation list; the message names the key (`fit_c_shape.rotations_deg`).
    pub fn validate(&self) -> ParamResult {
        let rotations = &self.rotations_deg;
        if rotations.is_empty() || rotations.len() > 360 {
            return Err(InvalidParam(format!(
                "`fit_c_shape.rotations_deg` must list 1 to 360 rotations, got {}",
                rotations.len()
            )));
        }
        for r in rotations {
            in_range("fit_c_shape.rotations_deg", *r, -360.0, 360.0)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::FRAC_PI_2;

    /// The published RH8D configurations (params.yml): most closed first.
    fn rh8d_configs() -> Vec<CShapeConfig> {
        [
            (0.025, 0.067, 0.4),
            (0.035, 0.077, 0.245),
            (0.038, 0.084, 0.16),
            (0.05, 0.095, 0.0),
        ]
        .iter()
        .map(|&(inner, outer, pre)| CShapeConfig::published(inner, outer, 0.09, 0.0, pre))
        .collect()
    }

    fn shapes() -> Vec<CShape> {
        CShape::all(&rh8d_configs(), CShapeModel::Published)
    }

    /// A frame on a surface whose outward normal is +z, binormal +x, curvature axis +y.
    fn up_frame() -> LocalFrame {
        LocalFrame {
            normal: Vec3::Z,
            curvature_axis: Vec3::Y,
            binormal: Vec3::X,
        }
    }

    /// A solid box sampled on its surface every 4 mm: x in ±hx, y in ±hy, z in [-depth, 0].
    fn box_cloud(hx: f32, hy: f32, depth: f32) -> PointCloud {
        let step = 0.004;
        let n = |h: f32| (2.0 * h / step).round() as i32;
        let mut points = Vec::new();
        let mut normals = Vec::new();
        for i in 0..=n(hx) {
            for j in 0..=n(hy) {
                let (x, y) = (-hx + i as f32 * step, -hy + j as f32 * step);
                points.push(Vec3::new(x, y, 0.0));
                normals.push(Vec3::Z);
            }
        }
        for k in 1..=(depth / step) as i32 {
            let z = -(k as f32) * step;
            for i in 0..=n(hx) {
                let x = -hx + i as f32 * step;
                for (y, ny) in [(-hy, -1.0), (hy, 1.0)] {
                    points.push(Vec3::new(x, y, z));
                    normals.push(Vec3::new(0.0, ny, 0.0));
                }
            }
            for j in 0..=n(hy) {
                let y = -hy + j as f32 * step;
                for (x, nx) in [(-hx, -1.0), (hx, 1.0)] {
                    points.push(Vec3::new(x, y, z));
                    normals.push(Vec3::new(nx, 0.0, 0.0));
                }
            }
        }
        PointCloud::new(points, normals)
    }

    fn all(_: usize) -> bool {
        true
    }

    /// `fit` at the origin of `up_frame`, as (configuration, rotation index) pairs.
    fn fit_at(cloud: &PointCloud, rotations: &[f32], candidates: FitCandidates) -> Vec<(usize, usize)> {
        fit_in_order(cloud, rotations, candidates, FitOrder::ConfigurationMajor)
    }

    fn fit_in_order(
        cloud: &PointCloud,
        rotations: &[f32],
        candidates: FitCandidates,
        order: FitOrder,
    ) -> Vec<(usize, usize)> {
        let shapes = shapes();
        let search = FitSearch {
            shapes: &shapes,
            rotations_rad: rotations,
            candidates,
            order,
        };
        search
            .run(Vec3::ZERO, &up_frame(), cloud, all, |_, _| Some(()))
            .into_iter()
            .map(|(f, ())| (f.config, f.rotation_index))
            .collect()
    }

    /// Every (configuration, rotation) pair that is collision-free at the origin of `up_frame`.
    fn free_set(cloud: &PointCloud, rotations: &[f32]) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for (ri, &r) in rotations.iter().enumerate() {
            let pose = world_from_candidate(Vec3::ZERO, &up_frame(), r);
            for (k, s) in shapes().iter().enumerate() {
                if !s.collides(&pose, cloud, all) {
                    out.push((k, ri));
                }
            }
        }
        out
    }

    #[test]
    fn published_containment_on_constructed_points() {
        // Config 0: inner 0.025, outer 0.067, width 0.09, phi 0, palm offset 0.04, so the
        // centre sits at z = -0.015 and the palm at z = -0.04 (candidate frame).
        let s = shapes()[0];
        assert!((s.centre_z + 0.015).abs() < 1e-6 && (s.palm_z + 0.04).abs() < 1e-6);
        let cases = [
            (Vec3::new(0.0, 0.0, -0.06), true, "back of the shell behind the centre"),
            (
                Vec3::new(0.0, 0.04, 0.0),
                true,
                "arm: |y| > inner in front of the centre",
            ),
            (Vec3::new(0.0, -0.04, 0.0), true, "other arm"),
            (Vec3::new(0.0, 0.02, 0.02), false, "in the slot: |y| < inner, in front"),
            (Vec3::new(0.0, 0.0, 0.04), false, "slot, deep in front"),
            (Vec3::new(0.0, 0.0, -0.02), false, "inside the inner radius"),
            (Vec3::new(0.0, 0.07, 0.0), false, "beyond the outer radius"),
            (Vec3::new(0.046, 0.04, 0.0), false, "beyond an end face"),
        ];
        for (p, inside, case) in cases {
            assert_eq!(s.collides_point(p), inside, "{case}: {p:?}");
        }
        let tilted = CShape::new(
            &CShapeConfig::published(0.025, 0.067, 0.09, std::f32::consts::FRAC_PI_6, 0.4),
            CShapeModel::Published,
        );
        // phi = 30 deg: the slot narrows to |y| < 0.0217 and starts 0.0125 in front of the centre.
        let just_in_front = Vec3::new(0.0, 0.023, -0.015 + 0.011);
        assert!(
            tilted.collides_point(just_in_front),
            "phi narrows and shortens the slot"
        );
        assert!(!s.collides_point(just_in_front), "phi 0: same point is in the slot");
    }

    #[test]
    fn enclosure_is_the_outer_cylinder_between_end_faces() {
        let s = shapes()[0];
        assert!(s.encloses_point(Vec3::new(0.04, 0.0, 0.03)));
        assert!(s.encloses_point(Vec3::new(0.0, 0.0, -0.015)));
        assert!(!s.encloses_point(Vec3::new(0.0, 0.0, 0.06)), "0.075 from the axis");
        assert!(!s.encloses_point(Vec3::new(0.05, 0.0, 0.0)), "beyond the end face");
    }

    #[test]
    fn frame_is_right_handed_with_z_into_the_object_and_axis_on_the_binormal() {
        let frame = up_frame();
        for r in [0.0f32, 0.7, 2.0] {
            let f = world_from_candidate(Vec3::ONE, &frame, r);
            let (x, y, z) = (f.rotation * Vec3::X, f.rotation * Vec3::Y, f.rotation * Vec3::Z);
            assert!((z + Vec3::Z).length() < 1e-6, "rotation {r}: z against the normal");
            assert!((x.cross(y) - z).length() < 1e-5, "rotation {r}: right-handed");
        }
        let a = world_from_candidate(Vec3::ZERO, &frame, 0.0).rotation * Vec3::X;
        assert!((a - Vec3::X).length() < 1e-6, "rotation 0: C axis along the binormal");
        let b = world_from_candidate(Vec3::ZERO, &frame, FRAC_PI_2).rotation * Vec3::X;
        assert!(
            (b - Vec3::Y).length() < 1e-6,
            "90 deg turns the axis onto the curvature axis"
        );
    }

    #[test]
    fn palm_sits_palm_offset_behind_the_surface_point_in_every_configuration() {
        let pose = world_from_candidate(Vec3::ZERO, &up_frame(), 0.0);
        for s in shapes() {
            let palm = world_from_palm(&pose, &s, HandPlacement::Profile);
            assert!((palm.translation - Vec3::new(0.0, 0.0, 0.04)).length() < 1e-6, "{s:?}");
            assert!(
                (palm.rotation * Vec3::X + Vec3::Z).length() < 1e-6,
                "palm x is the approach"
            );
            assert!(
                (palm.rotation * Vec3::Z - Vec3::X).length() < 1e-6,
                "palm z is the C axis"
            );
        }
    }

    #[test]
    fn the_published_placement_turns_the_hand_half_a_turn_about_the_approach() {
        // Forward kinematics of the bundled RH8D right hand on a candidate at the origin: the
        // published frame puts the fingers toward +y and the thumb toward +x of the C; the
        // profile placement the opposite, with the knuckle line along the C's axis in both.
        let pair = crate::test_support::rh8d();
        let hand = &pair.right;
        let q = hand.preshape_joints(0.3);
        let shape = shapes()[0];
        let mean_of = |links: &[Pose], f: usize| {
            let on: Vec<Vec3> = (0..links.len())
                .filter(|&l| hand.finger_of_link[l] == Some(f))
                .map(|l| links[l].translation)
                .collect();
            on.iter().sum::<Vec3>() / on.len() as f32
        };
        let thumb = hand.fingers.iter().position(|f| f.name == "thumb").expect("thumb");
        let index = hand.fingers.iter().position(|f| f.name == "index").expect("index");
        let ring = hand.fingers.iter().position(|f| f.name == "ring").expect("ring");
        for (placement, sign) in [(HandPlacement::Profile, -1.0f32), (HandPlacement::Published, 1.0)] {
            let palm = world_from_palm(&Pose::IDENTITY, &shape, placement);
            let mut links = Vec::new();
            hand.world_from_links(&palm, &q, &mut links);
            let fingers = mean_of(&links, index);
            assert!(sign * fingers.y > 0.03, "{placement:?}: fingers at {fingers}");
            let t = mean_of(&links, thumb);
            assert!(sign * (t.x - palm.translation.x) > 0.01, "{placement:?}: thumb at {t}");
            let knuckles = mean_of(&links, ring) - fingers;
            assert!(
                knuckles.x.abs() > 2.0 * knuckles.y.abs(),
                "{placement:?}: knuckle line {knuckles}"
            );
            assert!(
                (palm.rotation * Vec3::X - Vec3::Z).length() < 1e-6,
                "{placement:?}: approach is candidate z"
            );
        }
    }

    #[test]
    fn flat_wall_collides_in_every_configuration_and_rotation() {
        let wall = box_cloud(0.15, 0.15, 0.02);
        let rotations = [0.0, 0.25 * std::f32::consts::PI, FRAC_PI_2, 0.75 * std::f32::consts::PI];
        assert_eq!(
            free_set(&wall, &rotations),
            vec![],
            "a wide face must collide everywhere"
        );
    }

    #[test]
    fn bar_narrower_than_the_slot_fits_at_rotation_zero() {
        // A 3 cm bar along x: rotation 0 puts the C's axis along the bar and its arms across
        // it (|y| > 0.015 is free of points), so the most closed configuration fits.
        let bar = box_cloud(0.15, 0.015, 0.03);
        assert_eq!(fit_at(&bar, &[0.0], FitCandidates::First), vec![(0, 0)]);
    }

    #[test]
    fn bar_along_the_other_axis_fits_only_at_ninety_degrees() {
        // The same bar along y: at rotation 0 the arms lie along the bar and hit it.
        let bar = box_cloud(0.015, 0.15, 0.03);
        let rotations = [0.0, 0.25 * std::f32::consts::PI, FRAC_PI_2, 0.75 * std::f32::consts::PI];
        let free = free_set(&bar, &rotations);
        assert!(!free.is_empty(), "some configuration fits at 90 deg");
        assert!(
            free.iter().all(|&(_, r)| r == 2),
            "only the 90 deg rotation fits: {free:?}"
        );
        assert_eq!(fit_at(&bar, &rotations, FitCandidates::EveryRotation), vec![(0, 2)]);
    }

    #[test]
    fn bar_wider_than_the_closed_slot_fits_only_an_opened_configuration() {
        // A 6 cm bar: config 0's slot is 5 cm wide, config 1's 7 cm.
        let bar = box_cloud(0.15, 0.03, 0.03);
        assert_eq!(fit_at(&bar, &[0.0], FitCandidates::First), vec![(1, 0)]);
    }

    #[test]
    fn the_most_closed_configuration_is_tried_in_every_rotation_before_an_open_one() {
        // 3 cm along x, 6 cm along y: at rotation 0 the arms reach across the 6 cm side, wider
        // than config 0's 5 cm slot, so only config 1 fits; at 90 deg they reach across the 3 cm
        // side and config 0 fits.
        let block = box_cloud(0.015, 0.03, 0.03);
        let rotations = [0.0, FRAC_PI_2];
        let free = free_set(&block, &rotations);
        assert!(
            free.contains(&(1, 0)) && !free.contains(&(0, 0)) && free.contains(&(0, 1)),
            "{free:?}"
        );
        assert_eq!(
            fit_in_order(&block, &rotations, FitCandidates::First, FitOrder::ConfigurationMajor),
            vec![(0, 1)],
            "the paper: 90 deg closed"
        );
        assert_eq!(
            fit_in_order(&block, &rotations, FitCandidates::First, FitOrder::RotationMajor),
            vec![(1, 0)],
            "rotation-major: rotation 0 opened"
        );
        for order in [FitOrder::ConfigurationMajor, FitOrder::RotationMajor] {
            assert_eq!(
                fit_in_order(&block, &rotations, FitCandidates::EveryRotation, order),
                vec![(1, 0), (0, 1)],
                "{order:?}: every rotation keeps its most closed fit"
            );
        }
    }

    #[test]
    fn a_configuration_the_acceptance_refuses_gives_way_to_the_next() {
        // The published sampler: too few enclosed points sends it on to the next configuration.
        let bar = box_cloud(0.15, 0.015, 0.03);
        let shapes = shapes();
        let search = FitSearch {
            shapes: &shapes,
            rotations_rad: &[0.0],
            candidates: FitCandidates::EveryRotation,
            order: FitOrder::RotationMajor,
        };
        let mut asked = Vec::new();
        let fits = search.run(Vec3::ZERO, &up_frame(), &bar, all, |config, pose| {
            asked.push(config);
            (config >= 2).then_some((config, *pose))
        });
        assert_eq!(
            asked,
            vec![0, 1, 2],
            "only collision-free configurations are asked, in order"
        );
        let fit = Fit {
            config: 2,
            rotation_index: 0,
        };
        let pose = world_from_candidate(Vec3::ZERO, &up_frame(), 0.0);
        assert_eq!(
            fits,
            vec![(fit, (2, pose))],
            "the fit carries what the acceptance returned for its configuration and pose"
        );
        let none = search.run(Vec3::ZERO, &up_frame(), &bar, all, |_, _| None::<()>);
        assert!(none.is_empty(), "refused everywhere: no fit");
    }

    #[test]
    fn keep_filter_limits_the_points_tested() {
        let wall = box_cloud(0.15, 0.15, 0.02);
        let pose = world_from_candidate(Vec3::ZERO, &up_frame(), 0.0);
        assert!(shapes()[0].collides(&pose, &wall, all));
        assert!(
            !shapes()[0].collides(&pose, &wall, |_| false),
            "no point kept, no collision"
        );
    }

    #[test]
    fn sector_model_keeps_the_earlier_geometry() {
        // Centred on the point, the whole front half is the gap: a wall at z >= 0 fits.
        let mut c = rh8d_configs()[0].clone();
        c.opening_deg = Some(180.0);
        let s = CShape::new(&c, CShapeModel::Sector);
        assert_eq!(s.centre_z, 0.0);
        assert!(!s.collides_point(Vec3::new(0.0, 0.04, 0.001)), "front half is open");
        assert!(s.collides_point(Vec3::new(0.0, 0.04, -0.001)), "back half is solid");
        let wall = box_cloud(0.15, 0.15, 0.02);
        let pose = world_from_candidate(Vec3::new(0.0, 0.0, 0.001), &up_frame(), 0.0);
        assert!(!s.collides(&pose, &wall, all), "the sector fits any convex face");
    }
}
