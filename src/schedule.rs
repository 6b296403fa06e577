//! The run schedule: every tunable parameter of every stage, read from `schedules/*.toml`.
//!
//! Defaults live here and only here (`Default` impls); `schedules/default.toml` spells them
//! out with comments. Unknown keys and out-of-range values are errors naming the key.

use crate::error::{Error, Result};
use crate::grasp::c_shape::{CShapeModel, FitCandidates};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The whole schedule, one section per stage.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Schedule {
    pub object: ObjectParams,
    pub hands: HandParams,
    pub sample_points: SamplePointsParams,
    pub orient: OrientParams,
    pub fit_c_shape: FitCShapeParams,
    pub approach: ApproachParams,
    pub close_fingers: CloseFingersParams,
    pub contacts: ContactParams,
    pub shape_complementarity: ShapeComplementarityParams,
    pub pair_hands: PairHandsParams,
    pub metrics: MetricsParams,
    pub shake_test: ShakeTestParams,
}

/// Stage 8, pair_hands.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PairHandsParams {
    /// Smallest allowed distance between the two palms (m).
    pub d_min_m: f32,
    /// Largest allowed distance between the two palms (m).
    pub d_max_m: f32,
    /// Keep at most this many pairs per object, a stratified sample over the best, middle and
    /// worst thirds by force closure residual (0: keep all).
    pub max_pairs_per_object: u32,
}

impl Default for PairHandsParams {
    fn default() -> Self {
        Self {
            d_min_m: 0.14,
            d_max_m: 2.0,
            max_pairs_per_object: 200,
        }
    }
}

/// Stage 9, metrics.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct MetricsParams {
    /// Force closure holds when G G^T >= eps I (paper eq. 4a).
    pub eps: f64,
    /// Weight of the normalised force closure in the combined score (DA2 eq. 6).
    pub alpha: f64,
    /// Weight of the normalised dexterity.
    pub beta: f64,
    /// Weight of the torque score.
    pub gamma: f64,
}

impl Default for MetricsParams {
    fn default() -> Self {
        Self {
            eps: 0.01,
            alpha: 0.4,
            beta: 0.3,
            gamma: 0.3,
        }
    }
}

/// Which collision shape the object gets in the physics world.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ObjectShape {
    /// The hulls the object file ships (URDF wrappers), else the convex hull.
    Hulls,
    /// The convex hull of the whole mesh.
    ConvexHull,
}

/// Stage 10, shake_test.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ShakeTestParams {
    /// Run the shake test (false: the pairs table's shake columns are null-valued NaN/false).
    pub enabled: bool,
    /// How far past the grasp the finger joints are driven to squeeze the object (rad).
    pub squeeze_rad: f32,
    /// How far the palms move toward the object to squeeze it (m).
    pub palm_squeeze_m: f32,
    /// Only links whose geometry comes within this distance of the object get colliders (m).
    pub link_margin_m: f32,
    pub object_shape: ObjectShape,
    /// The rapier world and protocol.
    pub physics: crate::physics::ShakeParams,
}

impl Default for ShakeTestParams {
    fn default() -> Self {
        Self {
            enabled: true,
            squeeze_rad: 0.1,
            palm_squeeze_m: 0.003,
            link_margin_m: 0.005,
            object_shape: ObjectShape::Hulls,
            physics: crate::physics::ShakeParams::default(),
        }
    }
}

/// Axis that splits the object into a right (positive) and a left (negative) half.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    X,
    Y,
    Z,
}

impl Axis {
    /// Index of the axis in a vector.
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }
}

/// Stage 1, prepare_object.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ObjectParams {
    /// Uniform scale factor applied to the mesh (ignored when `target_extent_m` is set).
    pub scale: f32,
    /// Scale the object so its longest bounding-box side is this long (m).
    pub target_extent_m: Option<f32>,
    /// Voxel size of the surface point cloud's downsampling (m).
    pub voxel_m: f32,
    /// Area-weighted samples drawn per voxel face area before downsampling.
    pub samples_per_voxel: f32,
    /// Density used for the mass when the object file gives none (kg/m^3).
    pub density_kg_m3: f32,
    /// Turn the object about z so its longer horizontal side lies along y, before the side
    /// split (the published code's alignment).
    pub align_long_axis: bool,
}

impl Default for ObjectParams {
    fn default() -> Self {
        Self {
            scale: 1.0,
            target_extent_m: None,
            voxel_m: 0.005,
            samples_per_voxel: 4.0,
            density_kg_m3: 500.0,
            align_long_axis: false,
        }
    }
}

/// How hands are loaded.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct HandParams {
    /// Go on with a link's primitive collisions when a mesh it references is missing.
    pub allow_missing_meshes: bool,
}

/// Stage 2, sample_points.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SamplePointsParams {
    /// Samples per side whose C-shape fits (stage 4): points are drawn until this many fit.
    pub points_per_side: u32,
    /// Draw budget per wanted sample: at most `points_per_side * max_draws_per_point` points
    /// are drawn per side (1: one draw per sample, no redraw; the published code allows 500).
    pub max_draws_per_point: u32,
    /// Axis splitting right (positive side) from left.
    pub split_axis: Axis,
}

impl Default for SamplePointsParams {
    fn default() -> Self {
        Self {
            points_per_side: 64,
            max_draws_per_point: 20,
            split_axis: Axis::Y,
        }
    }
}

/// Stage 3, orient.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct OrientParams {
    /// Radius of the neighbourhood whose normals give the local frame (m).
    pub normal_radius_m: f32,
    /// At most this many nearest neighbours within the radius are used (the published 1000).
    pub max_neighbours: u32,
}

impl Default for OrientParams {
    fn default() -> Self {
        Self {
            normal_radius_m: 0.02,
            max_neighbours: 1000,
        }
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
}

impl Default for FitCShapeParams {
    fn default() -> Self {
        Self {
            rotations_deg: vec![0.0, 45.0, 90.0, 135.0],
            model: CShapeModel::Published,
            candidates: FitCandidates::First,
        }
    }
}

/// Stage 5, approach.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ApproachParams {
    /// Distance moved per approach step (m).
    pub step_m: f32,
    /// Longest approach travel (m); unset: no limit, the approach ends once the C-shape has
    /// passed the whole object (the published code).
    pub max_travel_m: Option<f32>,
    /// Candidates enclosing fewer object points are rejected (paper 1000, published code 200).
    pub min_enclosed: u32,
}

impl Default for ApproachParams {
    fn default() -> Self {
        Self {
            step_m: 0.005,
            max_travel_m: None,
            min_enclosed: 200,
        }
    }
}

/// The finger refinement method of stage 6.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum CloseMethod {
    /// Particle swarm optimisation of shape complementarity (the paper).
    Pso,
    /// Close each finger in joint steps until it touches (the published code).
    CloseUntilContact,
}

impl CloseMethod {
    /// The name written to the tables.
    pub fn as_str(self) -> &'static str {
        match self {
            CloseMethod::Pso => "pso",
            CloseMethod::CloseUntilContact => "close_until_contact",
        }
    }
}

/// Stage 6, close_fingers.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct CloseFingersParams {
    pub method: CloseMethod,
    /// Deepest allowed penetration of an object point into any hand link (m).
    pub penetration_tolerance_m: f32,
    pub pso: PsoParams,
    /// Joint step of `close_until_contact` (rad).
    pub closing_step_rad: f32,
    /// Longest palm retreat along the approach axis when the initial hand pose penetrates (m).
    pub max_retreat_m: f32,
}

impl Default for CloseFingersParams {
    fn default() -> Self {
        Self {
            method: CloseMethod::Pso,
            penetration_tolerance_m: 0.002,
            pso: PsoParams::default(),
            closing_step_rad: 0.05,
            max_retreat_m: 0.03,
        }
    }
}

/// Particle swarm settings, shared by the palm and the joint phase.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PsoParams {
    /// Particles per swarm (one swarm per grasp candidate and phase).
    pub particles: u32,
    /// Iteration budget per phase.
    pub iterations: u32,
    /// A phase stops early after this many iterations without improvement of the best.
    pub patience: u32,
    pub inertia: f32,
    pub cognitive: f32,
    pub social: f32,
    /// Half-range of the palm translation search (m).
    pub palm_translation_m: f32,
    /// Half-range of the palm rotation search (rad, axis-angle components).
    pub palm_rotation_rad: f32,
    /// Half-range of the finger joint search around the preshape (rad).
    pub joint_range_rad: f32,
}

impl Default for PsoParams {
    fn default() -> Self {
        Self {
            particles: 12,
            iterations: 12,
            patience: 4,
            inertia: 0.6,
            cognitive: 1.5,
            social: 1.5,
            palm_translation_m: 0.01,
            palm_rotation_rad: 0.15,
            joint_range_rad: 0.4,
        }
    }
}

/// Stage 7, contacts.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ContactParams {
    /// How contact points are found: on the links' geometry, or matched surface points.
    pub method: ContactMethod,
    /// `link_geometry`: object points within this distance of a link's surface (or inside it)
    /// are contacts (m).
    pub tolerance_m: f32,
    /// `matched_surface_points`: a hand surface point matches the nearest unmatched object
    /// point within this distance (m); the published code's 1 cm.
    pub match_radius_m: f32,
}

impl Default for ContactParams {
    fn default() -> Self {
        Self {
            method: ContactMethod::LinkGeometry,
            tolerance_m: 0.003,
            match_radius_m: 0.01,
        }
    }
}

/// How stage 7 finds contact points.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ContactMethod {
    /// Object points inside or within `tolerance_m` of any link's collision geometry, with the
    /// object's normal there (DESIGN section 2.7).
    #[default]
    LinkGeometry,
    /// Hand surface points matched one to one to object points within `match_radius_m`, at the
    /// object point with the negated hand normal (the published dataset's contacts).
    MatchedSurfacePoints,
}

/// Shape complementarity (Kiatos), used by PSO and stored per grasp.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ShapeComplementarityParams {
    /// Matching radius r between a hand point and its nearest object point (m).
    pub radius_m: f32,
    /// Weight w of the normal term.
    pub normal_weight: f32,
    /// The position term e_p of a matched hand point at distance d: `radius_minus_distance`
    /// (r - d, Kiatos; closer is better) or `distance` (d, the published code's variant).
    pub position_term: PositionTerm,
}

/// The position term of shape complementarity.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum PositionTerm {
    /// `e_p = r - d`.
    #[default]
    RadiusMinusDistance,
    /// `e_p = d`, as the published code computed it.
    Distance,
}

impl Default for ShapeComplementarityParams {
    fn default() -> Self {
        Self {
            radius_m: 0.01,
            normal_weight: 0.5,
            position_term: PositionTerm::RadiusMinusDistance,
        }
    }
}

impl Schedule {
    /// Parses a schedule from TOML text; `path` names the source in errors.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self> {
        let schedule: Schedule = toml::from_str(text).map_err(|e| Error::Schedule {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        schedule.validate().map_err(|message| Error::Schedule {
            path: path.to_path_buf(),
            message,
        })?;
        Ok(schedule)
    }

    /// Reads and validates a schedule file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::from_toml(&text, path)
    }

    /// Checks every value's range; the message names the offending key.
    pub fn validate(&self) -> Result<(), String> {
        fn positive(key: &str, v: f32) -> Result<(), String> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("`{key}` must be a positive number, got {v}"))
            }
        }
        fn non_negative(key: &str, v: f32) -> Result<(), String> {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(format!("`{key}` must be zero or positive, got {v}"))
            }
        }
        positive("object.scale", self.object.scale)?;
        if let Some(e) = self.object.target_extent_m {
            positive("object.target_extent_m", e)?;
        }
        positive("object.voxel_m", self.object.voxel_m)?;
        positive("object.samples_per_voxel", self.object.samples_per_voxel)?;
        positive("object.density_kg_m3", self.object.density_kg_m3)?;
        positive("orient.normal_radius_m", self.orient.normal_radius_m)?;
        if self.fit_c_shape.rotations_deg.is_empty() {
            return Err("`fit_c_shape.rotations_deg` must list at least one rotation".into());
        }
        for r in &self.fit_c_shape.rotations_deg {
            if !r.is_finite() {
                return Err(format!("`fit_c_shape.rotations_deg` holds a non-finite value {r}"));
            }
        }
        positive("approach.step_m", self.approach.step_m)?;
        if let Some(t) = self.approach.max_travel_m {
            positive("approach.max_travel_m", t)?;
        }
        if self.sample_points.max_draws_per_point == 0 {
            return Err("`sample_points.max_draws_per_point` must be at least 1".into());
        }
        if self.orient.max_neighbours == 0 {
            return Err("`orient.max_neighbours` must be at least 1".into());
        }
        positive("contacts.match_radius_m", self.contacts.match_radius_m)?;
        non_negative(
            "close_fingers.penetration_tolerance_m",
            self.close_fingers.penetration_tolerance_m,
        )?;
        positive("close_fingers.closing_step_rad", self.close_fingers.closing_step_rad)?;
        non_negative("close_fingers.max_retreat_m", self.close_fingers.max_retreat_m)?;
        let pso = &self.close_fingers.pso;
        if pso.particles == 0 {
            return Err("`close_fingers.pso.particles` must be at least 1".into());
        }
        non_negative("close_fingers.pso.inertia", pso.inertia)?;
        non_negative("close_fingers.pso.cognitive", pso.cognitive)?;
        non_negative("close_fingers.pso.social", pso.social)?;
        non_negative("close_fingers.pso.palm_translation_m", pso.palm_translation_m)?;
        non_negative("close_fingers.pso.palm_rotation_rad", pso.palm_rotation_rad)?;
        non_negative("close_fingers.pso.joint_range_rad", pso.joint_range_rad)?;
        non_negative("contacts.tolerance_m", self.contacts.tolerance_m)?;
        positive("shape_complementarity.radius_m", self.shape_complementarity.radius_m)?;
        non_negative(
            "shape_complementarity.normal_weight",
            self.shape_complementarity.normal_weight,
        )?;
        let ph = &self.pair_hands;
        non_negative("pair_hands.d_min_m", ph.d_min_m)?;
        positive("pair_hands.d_max_m", ph.d_max_m)?;
        if ph.d_min_m > ph.d_max_m {
            return Err(format!(
                "`pair_hands.d_min_m` ({}) exceeds `pair_hands.d_max_m` ({})",
                ph.d_min_m, ph.d_max_m
            ));
        }
        let m = &self.metrics;
        if !(m.eps.is_finite() && m.eps >= 0.0) {
            return Err(format!("`metrics.eps` must be zero or positive, got {}", m.eps));
        }
        crate::metrics::Weights::new(m.alpha, m.beta, m.gamma)
            .map_err(|e| format!("`metrics.alpha/beta/gamma`: {e}"))?;
        let st = &self.shake_test;
        non_negative("shake_test.squeeze_rad", st.squeeze_rad)?;
        non_negative("shake_test.palm_squeeze_m", st.palm_squeeze_m)?;
        non_negative("shake_test.link_margin_m", st.link_margin_m)?;
        st.physics
            .validate()
            .map_err(|e| format!("`shake_test.physics`: {e}"))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_text_gives_defaults() {
        let s = Schedule::from_toml("", Path::new("x.toml")).unwrap();
        assert_eq!(s, Schedule::default());
    }

    #[test]
    fn unknown_key_is_named_in_the_error() {
        let err = Schedule::from_toml("[approach]\nstep = 0.1\n", Path::new("bad.toml"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("bad.toml") && err.contains("step"), "{err}");
    }

    #[test]
    fn unknown_section_is_an_error() {
        let err = Schedule::from_toml("[aproach]\n", Path::new("s.toml"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("aproach"), "{err}");
    }

    #[test]
    fn bad_value_is_named_in_the_error() {
        let err = Schedule::from_toml("[object]\nvoxel_m = -1.0\n", Path::new("s.toml"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("object.voxel_m"), "{err}");
    }

    #[test]
    fn weights_must_sum_to_one() {
        let err = Schedule::from_toml("[metrics]\nalpha = 0.5\nbeta = 0.5\ngamma = 0.5\n", Path::new("s.toml"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("metrics.alpha"), "{err}");
    }

    #[test]
    fn method_parses_snake_case() {
        let s = Schedule::from_toml("[close_fingers]\nmethod = \"close_until_contact\"\n", Path::new("s")).unwrap();
        assert_eq!(s.close_fingers.method, CloseMethod::CloseUntilContact);
    }
}

#[cfg(test)]
mod file_tests {
    use super::*;

    fn schedules_dir() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("schedules")
    }

    /// Collects every key path of a TOML table (array-of-table entries by index).
    fn keys(v: &toml::Value, prefix: &str, out: &mut Vec<String>) {
        match v {
            toml::Value::Table(t) => {
                for (k, x) in t {
                    let p = format!("{prefix}.{k}");
                    out.push(p.clone());
                    keys(x, &p, out);
                }
            }
            toml::Value::Array(a) if a.iter().all(|x| x.is_table()) => {
                for (i, x) in a.iter().enumerate() {
                    keys(x, &format!("{prefix}[{i}]"), out);
                }
            }
            _ => {}
        }
    }

    #[test]
    fn default_toml_spells_out_exactly_the_defaults() {
        let path = schedules_dir().join("default.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(Schedule::from_toml(&text, &path).unwrap(), Schedule::default());
        let mut in_file = Vec::new();
        keys(&toml::from_str::<toml::Value>(&text).unwrap(), "", &mut in_file);
        let mut in_code = Vec::new();
        keys(&toml::Value::try_from(Schedule::default()).unwrap(), "", &mut in_code);
        in_file.push(".object.target_extent_m".into()); // unset by default: a comment in the file
        let missing: Vec<_> = in_code.iter().filter(|k| !in_file.contains(k)).collect();
        assert!(missing.is_empty(), "default.toml lacks {missing:?}");
    }

    #[test]
    fn every_bundled_schedule_parses() {
        for entry in std::fs::read_dir(schedules_dir()).unwrap() {
            let path = entry.unwrap().path();
            Schedule::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        }
    }

    #[test]
    fn paper_schedule_states_the_papers_settings() {
        let s = Schedule::load(&schedules_dir().join("paper.toml")).unwrap();
        assert_eq!(s.fit_c_shape.rotations_deg, vec![0.0, 45.0, 90.0, 135.0]);
        assert_eq!(s.fit_c_shape.candidates, FitCandidates::First);
        assert_eq!(s.fit_c_shape.model, CShapeModel::Published);
        assert_eq!(s.approach.min_enclosed, 1000);
        assert_eq!(s.object.voxel_m, 0.005);
        assert_eq!(s.object.target_extent_m, None, "the paper used the objects at scale 1");
        assert_eq!(s.pair_hands.max_pairs_per_object, 0, "240 was a count, not a cap");
        assert_eq!(s.close_fingers.method, CloseMethod::Pso);
    }

    #[test]
    fn published_code_schedule_uses_the_codes_conventions() {
        let s = Schedule::load(&schedules_dir().join("published_code.toml")).unwrap();
        assert_eq!(s.fit_c_shape.candidates, FitCandidates::EveryRotation);
        assert_eq!(s.approach.min_enclosed, 200);
        assert_eq!((s.approach.step_m, s.approach.max_travel_m), (0.005, None));
        assert_eq!(s.close_fingers.method, CloseMethod::CloseUntilContact);
        assert_eq!(s.contacts.method, ContactMethod::MatchedSurfacePoints);
        assert_eq!(s.shape_complementarity.position_term, PositionTerm::Distance);
        assert!(s.object.align_long_axis);
    }
}
