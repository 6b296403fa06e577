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
    pub run: RunLimits,
}

/// Work and memory budgets: a schedule or object that implies more is refused with an error
/// that names the budget, before anything is allocated.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RunLimits {
    /// Most surface cloud points one object may imply (surface area / `object.voxel_m`^2).
    pub max_cloud_points: u64,
    /// Most triangles one object mesh may have.
    pub max_triangles: u64,
    /// Most approach steps per candidate (`approach.max_travel_m / approach.step_m`).
    pub max_approach_steps: u64,
    /// Most objective evaluations per swarm phase (`particles * iterations`).
    pub max_pso_evaluations: u64,
    /// Most physics substeps per shake test (simulated time / `timestep_s` * `substeps`).
    pub max_shake_steps: u64,
}

impl Default for RunLimits {
    fn default() -> Self {
        Self {
            max_cloud_points: 2_000_000,
            max_triangles: 20_000_000,
            max_approach_steps: 10_000,
            max_pso_evaluations: 100_000,
            max_shake_steps: 200_000,
        }
    }
}

/// The length unit of an object file's coordinates.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Units {
    #[default]
    M,
    Cm,
    Mm,
}

impl Units {
    /// Metres per file unit.
    pub fn metres(self) -> f32 {
        match self {
            Units::M => 1.0,
            Units::Cm => 0.01,
            Units::Mm => 0.001,
        }
    }
}

/// Which URDF geometry of an object is sampled for its surface cloud.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum SampleGeometry {
    /// The `<visual>` elements, or the `<collision>` ones when there is no visual.
    #[default]
    Visual,
    /// The `<collision>` elements, or the `<visual>` ones when there is no collision.
    Collision,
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
    /// How the hands hold the object: kinematic links (default, the design card's model) or
    /// motor-driven finger joints (not yet holding pipeline grasps; see README "Shake test").
    pub grip: Grip,
    /// Stiffness of each finger joint's position servo (N m/rad; N/m for prismatic joints).
    pub servo_stiffness: f32,
    /// Damping of each finger joint's position servo (N m s/rad; N s/m for prismatic joints).
    pub servo_damping: f32,
    /// Armature of each finger joint: the servo's reflected rotor inertia on the joint's degree
    /// of freedom (kg m^2, or kg for prismatic joints), as MuJoCo's joint `armature`. It keeps
    /// the implicit servo as stiff as `servo_stiffness` on links of a few grams.
    pub servo_armature_kg_m2: f32,
    /// The servos' torque limit is this times the URDF `<limit effort>`.
    pub effort_scale: f32,
    /// Torque limit (N m, or N) for joints whose URDF effort is 0 or missing.
    pub default_effort: f32,
    /// Mass of a link without a URDF `<inertial>` (kg; inertia of a 1 cm solid sphere).
    pub default_link_mass_kg: f32,
    /// The rapier world and protocol.
    pub physics: crate::physics::ShakeParams,
}

/// How the shake test's hands hold the object.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Grip {
    /// Finger links are dynamic bodies on their URDF joints, each driven toward the squeezed
    /// joint values by a PD servo whose torque is bounded by the joint's effort limit; the hand
    /// roots are kinematic. Grip forces are bounded as a real hand's are.
    Motor,
    /// Every link near the object is a kinematic body driven from the grasp pose to the squeezed
    /// pose: the design card's model; the squeeze's grip force is unbounded.
    Kinematic,
}

impl Default for ShakeTestParams {
    fn default() -> Self {
        Self {
            enabled: true,
            squeeze_rad: 0.1,
            palm_squeeze_m: 0.003,
            link_margin_m: 0.005,
            object_shape: ObjectShape::Hulls,
            grip: Grip::Kinematic,
            servo_stiffness: 5.0,
            servo_damping: 0.2,
            servo_armature_kg_m2: 1e-3,
            effort_scale: 1.0,
            default_effort: 1.0,
            default_link_mass_kg: 0.02,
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
    /// Unit of the object files' coordinates; applied before `scale`.
    pub units: Units,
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
    /// URDF objects: which geometry is sampled for the surface cloud.
    pub sample_geometry: SampleGeometry,
}

impl Default for ObjectParams {
    fn default() -> Self {
        Self {
            units: Units::M,
            scale: 1.0,
            target_extent_m: None,
            voxel_m: 0.005,
            samples_per_voxel: 4.0,
            density_kg_m3: 500.0,
            align_long_axis: false,
            sample_geometry: SampleGeometry::Visual,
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
    /// object's normal there.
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

    /// Checks every value's range (see the table in README.md) and the work budgets of
    /// `[run]`; the message names the offending key and its range.
    pub fn validate(&self) -> Result<(), String> {
        self.validate_object_and_sampling()?;
        self.validate_refinement()?;
        self.validate_pairs_and_metrics()?;
        self.validate_shake()?;
        self.validate_budgets()
    }

    fn validate_object_and_sampling(&self) -> Result<(), String> {
        let o = &self.object;
        in_range("object.scale", o.scale, 1e-6, 1e3)?;
        if let Some(e) = o.target_extent_m {
            in_range("object.target_extent_m", e, 1e-3, 10.0)?;
        }
        in_range("object.voxel_m", o.voxel_m, 1e-4, 0.1)?;
        in_range("object.samples_per_voxel", o.samples_per_voxel, 0.1, 100.0)?;
        in_range("object.density_kg_m3", o.density_kg_m3, 1.0, 1e5)?;
        in_range_int(
            "sample_points.points_per_side",
            self.sample_points.points_per_side,
            1,
            100_000,
        )?;
        in_range("orient.normal_radius_m", self.orient.normal_radius_m, 1e-4, 0.5)?;
        let rotations = &self.fit_c_shape.rotations_deg;
        if rotations.is_empty() || rotations.len() > 360 {
            return Err(format!(
                "`fit_c_shape.rotations_deg` must list 1 to 360 rotations, got {}",
                rotations.len()
            ));
        }
        for r in rotations {
            in_range("fit_c_shape.rotations_deg", *r, -360.0, 360.0)?;
        }
        in_range("approach.step_m", self.approach.step_m, 1e-5, 0.1)?;
        if let Some(t) = self.approach.max_travel_m {
            in_range("approach.max_travel_m", t, 1e-3, 100.0)?;
        }
        in_range_int(
            "sample_points.max_draws_per_point",
            self.sample_points.max_draws_per_point,
            1,
            100_000,
        )?;
        in_range_int("orient.max_neighbours", self.orient.max_neighbours, 1, 1_000_000)?;
        in_range_int("approach.min_enclosed", self.approach.min_enclosed, 0, 10_000_000)
    }

    fn validate_refinement(&self) -> Result<(), String> {
        let cf = &self.close_fingers;
        in_range(
            "close_fingers.penetration_tolerance_m",
            cf.penetration_tolerance_m,
            0.0,
            0.05,
        )?;
        in_range("close_fingers.closing_step_rad", cf.closing_step_rad, 1e-4, 1.0)?;
        in_range("close_fingers.max_retreat_m", cf.max_retreat_m, 0.0, 0.5)?;
        let pso = &cf.pso;
        in_range_int("close_fingers.pso.particles", pso.particles, 1, 10_000)?;
        in_range_int("close_fingers.pso.iterations", pso.iterations, 0, 10_000)?;
        in_range_int("close_fingers.pso.patience", pso.patience, 0, 10_000)?;
        in_range("close_fingers.pso.inertia", pso.inertia, 0.0, 2.0)?;
        in_range("close_fingers.pso.cognitive", pso.cognitive, 0.0, 10.0)?;
        in_range("close_fingers.pso.social", pso.social, 0.0, 10.0)?;
        in_range("close_fingers.pso.palm_translation_m", pso.palm_translation_m, 0.0, 0.5)?;
        in_range("close_fingers.pso.palm_rotation_rad", pso.palm_rotation_rad, 0.0, 3.2)?;
        in_range("close_fingers.pso.joint_range_rad", pso.joint_range_rad, 0.0, 6.3)?;
        in_range("contacts.tolerance_m", self.contacts.tolerance_m, 0.0, 0.05)?;
        in_range("contacts.match_radius_m", self.contacts.match_radius_m, 1e-4, 0.5)?;
        let sc = &self.shape_complementarity;
        in_range("shape_complementarity.radius_m", sc.radius_m, 1e-4, 0.5)?;
        in_range("shape_complementarity.normal_weight", sc.normal_weight, 0.0, 100.0)
    }

    fn validate_pairs_and_metrics(&self) -> Result<(), String> {
        let ph = &self.pair_hands;
        in_range("pair_hands.d_min_m", ph.d_min_m, 0.0, 10.0)?;
        in_range("pair_hands.d_max_m", ph.d_max_m, 1e-3, 10.0)?;
        in_range_int("pair_hands.max_pairs_per_object", ph.max_pairs_per_object, 0, 1_000_000)?;
        if ph.d_min_m > ph.d_max_m {
            return Err(format!(
                "`pair_hands.d_min_m` ({}) exceeds `pair_hands.d_max_m` ({})",
                ph.d_min_m, ph.d_max_m
            ));
        }
        let m = &self.metrics;
        in_range("metrics.eps", m.eps, 0.0, 1e3)?;
        crate::metrics::Weights::new(m.alpha, m.beta, m.gamma)
            .map_err(|e| format!("`metrics.alpha/beta/gamma`: {e}"))?;
        Ok(())
    }

    fn validate_shake(&self) -> Result<(), String> {
        let st = &self.shake_test;
        in_range("shake_test.squeeze_rad", st.squeeze_rad, 0.0, 1.0)?;
        in_range("shake_test.palm_squeeze_m", st.palm_squeeze_m, 0.0, 0.05)?;
        in_range("shake_test.link_margin_m", st.link_margin_m, 0.0, 0.5)?;
        in_range("shake_test.servo_stiffness", st.servo_stiffness, 0.0, 1e6)?;
        in_range("shake_test.servo_damping", st.servo_damping, 0.0, 1e6)?;
        in_range("shake_test.servo_armature_kg_m2", st.servo_armature_kg_m2, 0.0, 10.0)?;
        in_range("shake_test.effort_scale", st.effort_scale, 0.0, 1e3)?;
        in_range("shake_test.default_effort", st.default_effort, 0.0, 1e4)?;
        in_range("shake_test.default_link_mass_kg", st.default_link_mass_kg, 1e-6, 100.0)?;
        st.physics
            .validate()
            .map_err(|e| format!("`shake_test.physics`: {e}"))?;
        let p = &st.physics;
        in_range("shake_test.physics.friction", p.friction, 0.0, 10.0)?;
        in_range("shake_test.physics.timestep_s", p.timestep_s, 1e-4, 0.1)?;
        in_range_int("shake_test.physics.substeps", p.substeps, 1, 64)?;
        in_range_int("shake_test.physics.solver_iterations", p.solver_iterations, 1, 64)?;
        in_range(
            "shake_test.physics.contact_frequency_hz",
            p.contact_frequency_hz,
            1.0,
            1e4,
        )?;
        in_range(
            "shake_test.physics.contact_damping_ratio",
            p.contact_damping_ratio,
            0.0,
            100.0,
        )?;
        in_range("shake_test.physics.gravity_m_s2", p.gravity_m_s2, 0.0, 100.0)?;
        in_range("shake_test.physics.squeeze_s", p.squeeze_s, 0.0, 10.0)?;
        in_range("shake_test.physics.settle_s", p.settle_s, 0.0, 10.0)?;
        in_range(
            "shake_test.physics.gravity_direction_s",
            p.gravity_direction_s,
            1e-3,
            10.0,
        )?;
        in_range("shake_test.physics.max_translation_m", p.max_translation_m, 1e-4, 1.0)?;
        in_range("shake_test.physics.max_rotation_rad", p.max_rotation_rad, 1e-4, 3.2)?;
        in_range("shake_test.physics.abort_factor", p.abort_factor, 1.0, 1000.0)?;
        in_range_int("shake_test.physics.phases (count)", p.phases.len(), 0, 64)?;
        for (i, phase) in p.phases.iter().enumerate() {
            let key = |k: &str| format!("shake_test.physics.phases[{i}].{k}");
            in_range(&key("amplitude"), phase.amplitude, -1.0, 1.0)?;
            in_range(&key("frequency_hz"), phase.frequency_hz, 0.01, 100.0)?;
            in_range(&key("duration_s"), phase.duration_s, 1e-3, 10.0)?;
        }
        Ok(())
    }

    /// The work a schedule implies per entity, against the `[run]` budgets.
    fn validate_budgets(&self) -> Result<(), String> {
        let r = &self.run;
        in_range_int("run.max_cloud_points", r.max_cloud_points, 1, 100_000_000)?;
        in_range_int("run.max_triangles", r.max_triangles, 1, 200_000_000)?;
        in_range_int("run.max_approach_steps", r.max_approach_steps, 1, 10_000_000)?;
        in_range_int("run.max_pso_evaluations", r.max_pso_evaluations, 1, 100_000_000)?;
        in_range_int("run.max_shake_steps", r.max_shake_steps, 1, 100_000_000)?;
        let a = &self.approach;
        // Without a travel limit the approach stops past the object, and in any case after
        // `run.max_approach_steps` steps (grasp::approach).
        if let Some(travel) = a.max_travel_m {
            over_budget(
                "approach.max_travel_m / approach.step_m",
                (travel / a.step_m).ceil() as u64,
                "run.max_approach_steps",
                r.max_approach_steps,
            )?;
        }
        let pso = &self.close_fingers.pso;
        let evaluations = pso.particles as u64 * pso.iterations.max(1) as u64;
        over_budget(
            "close_fingers.pso.particles * iterations",
            evaluations,
            "run.max_pso_evaluations",
            r.max_pso_evaluations,
        )?;
        if self.shake_test.enabled {
            over_budget(
                "shake test simulated time / timestep_s * substeps",
                shake_substeps(&self.shake_test.physics),
                "run.max_shake_steps",
                r.max_shake_steps,
            )?;
        }
        Ok(())
    }
}

/// Physics substeps one shake test runs: squeeze, settle and every phase (or gravity direction).
pub fn shake_substeps(p: &crate::physics::ShakeParams) -> u64 {
    let moving: f32 = match p.mode {
        crate::physics::ShakeMode::Shake => p.phases.iter().map(|ph| ph.duration_s).sum(),
        crate::physics::ShakeMode::GravitySixDirections => 6.0 * p.gravity_direction_s,
    };
    let seconds = (p.squeeze_s + p.settle_s + moving) as f64;
    (seconds / p.timestep_s as f64).ceil() as u64 * p.substeps as u64
}

/// Checks that `v` is finite and within `[lo, hi]`; the message names the key and the range.
fn in_range<T: Into<f64> + Copy + std::fmt::Display>(key: &str, v: T, lo: f64, hi: f64) -> Result<(), String> {
    let x: f64 = v.into();
    // Relative slack of 1e-6 so an f32 written as the bound itself (1e-5) is inside.
    let slack = |b: f64| b.abs() * 1e-6;
    if x.is_finite() && x >= lo - slack(lo) && x <= hi + slack(hi) {
        Ok(())
    } else {
        Err(format!("`{key}` must be in [{lo}, {hi}], got {v}"))
    }
}

/// Checks that the integer `v` lies within `[lo, hi]`; the message names the key and the range.
fn in_range_int<T: TryInto<u64> + Copy + std::fmt::Display>(key: &str, v: T, lo: u64, hi: u64) -> Result<(), String> {
    match v.try_into() {
        Ok(x) if (lo..=hi).contains(&x) => Ok(()),
        _ => Err(format!("`{key}` must be in [{lo}, {hi}], got {v}")),
    }
}

/// An error when `work` exceeds the budget `limit` of the key `budget`.
fn over_budget(what: &str, work: u64, budget: &str, limit: u64) -> Result<(), String> {
    if work <= limit {
        Ok(())
    } else {
        Err(format!(
            "{what} = {work} exceeds `{budget}` = {limit}; lower the stage's settings or raise `{budget}`"
        ))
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

    /// Issue 12: each of these values hung, aborted on allocation or was taken silently; each
    /// must now be an error naming its key.
    #[test]
    fn absurd_values_from_issue_12_are_errors_naming_the_key() {
        let cases = [
            ("[object]\nscale = 1e9\n", "object.scale"),
            ("[object]\nvoxel_m = 1e-9\n", "object.voxel_m"),
            ("[object]\nsamples_per_voxel = 1e9\n", "object.samples_per_voxel"),
            ("[object]\ndensity_kg_m3 = 1e30\n", "object.density_kg_m3"),
            ("[approach]\nstep_m = 1e-9\n", "approach.step_m"),
            (
                "[sample_points]\npoints_per_side = 4294967295\n",
                "sample_points.points_per_side",
            ),
            (
                "[close_fingers.pso]\nparticles = 4294967295\n",
                "close_fingers.pso.particles",
            ),
            (
                "[shake_test.physics]\nsubsteps = 100000000\n",
                "shake_test.physics.substeps",
            ),
            (
                "[shake_test.physics]\nsolver_iterations = 100000000\n",
                "shake_test.physics.solver_iterations",
            ),
            (
                "[shake_test.physics]\ntimestep_s = 1e-9\n",
                "shake_test.physics.timestep_s",
            ),
            ("[shake_test.physics]\nsettle_s = 1e9\n", "shake_test.physics.settle_s"),
            (
                "[shake_test.physics]\nsqueeze_s = 1e9\n",
                "shake_test.physics.squeeze_s",
            ),
            (
                "[shape_complementarity]\nradius_m = inf\n",
                "shape_complementarity.radius_m",
            ),
            ("[pair_hands]\nd_max_m = nan\n", "pair_hands.d_max_m"),
            ("[fit_c_shape]\nrotations_deg = [1e30]\n", "fit_c_shape.rotations_deg"),
        ];
        for (text, key) in cases {
            let err = Schedule::from_toml(text, Path::new("s.toml"))
                .err()
                .unwrap_or_else(|| panic!("{key}: `{text}` was accepted"))
                .to_string();
            assert!(err.contains(key) && err.contains('['), "{key}: {err}");
        }
    }

    /// Issue 12: `approach.step_m` small but in range still implied a million steps.
    #[test]
    fn work_beyond_a_run_budget_is_an_error_naming_the_budget() {
        let cases = [
            (
                "[approach]\nstep_m = 1e-5\nmax_travel_m = 1.0\n",
                "run.max_approach_steps",
            ),
            (
                "[close_fingers.pso]\nparticles = 10000\niterations = 10000\n",
                "run.max_pso_evaluations",
            ),
            (
                "[shake_test.physics]\ntimestep_s = 1e-4\nsubsteps = 64\nsettle_s = 10.0\n",
                "run.max_shake_steps",
            ),
        ];
        for (text, budget) in cases {
            let err = Schedule::from_toml(text, Path::new("s.toml")).unwrap_err().to_string();
            assert!(err.contains(budget), "{budget}: {err}");
        }
        let raised = "[approach]\nstep_m = 1e-5\nmax_travel_m = 1.0\n[run]\nmax_approach_steps = 100001\n";
        assert!(Schedule::from_toml(raised, Path::new("s.toml")).is_ok());
    }

    #[test]
    fn units_and_sample_geometry_parse() {
        let s = Schedule::from_toml(
            "[object]\nunits = \"mm\"\nsample_geometry = \"collision\"\n",
            Path::new("s"),
        )
        .unwrap();
        assert_eq!(s.object.units.metres(), 0.001);
        assert_eq!(s.object.sample_geometry, SampleGeometry::Collision);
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
