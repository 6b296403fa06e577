//! The MuJoCo (MJCF) scene of one pair, the model of grip-model.md: the object as a free body
//! with one mesh geom per hull, both hands as URDF trees under driven root bodies with
//! torque-limited position servos and mimic couplings (or, for the kinematic grip, one driven
//! body per touching link), and hand geoms that collide with the object only. With a compliant
//! wrist the driven body is an `arm` from which the tree hangs by six sprung joints.
//!
//! Driven bodies are heavy, gravity-compensated free bodies whose pose and velocity the replay
//! sets every step, not mocap bodies: MuJoCo gives mocap bodies no velocity, so their contacts'
//! friction cannot carry an object along (a box on a mocap plate shaken 2 cm stays put).
//!
//! Pure: it takes hands, poses and hulls and returns the XML text and the replay targets.

use super::xml::{numbers, vec3, Element};
use crate::error::{Error, Result};
use crate::hand::model::{Geometry, JointKind, LinkCollider};
use crate::hand::{Hand, HandPose};
use crate::math::{Pose, Quat, Vec3};
use crate::physics::params::{Grip, ShakeTestParams};
use crate::physics::setup::{servo_force_limit, GripBodies, DEFAULT_LINK_RADIUS_M};
use crate::physics::shake::MULTIBODY_ANGULAR_DAMPING;
use parry3d::mass_properties::MassProperties;
use parry3d::shape::{ConvexPolyhedron, Shape};
use serde::Serialize;

/// MuJoCo's step (s): the replay runs the schedule's durations in steps of this length.
pub const TIMESTEP_S: f32 = 0.002;
/// Friction cone: elliptic, as a real Coulomb cone (rapier's is also round).
pub const CONE: &str = "elliptic";
/// Ratio of frictional to normal constraint impedance; above 1 curbs the soft-contact creep
/// that MuJoCo's default (1) lets a squeezed object slip with.
pub const IMPRATIO: f32 = 10.0;
/// Contact solref (time constant s, damping ratio): stiffer than MuJoCo's default (0.02 1), at
/// its stable limit of two steps, so a grip's bounded squeeze is not lost to soft-contact sink
/// and creep (chosen against rapier's verdicts; docs/mujoco-crosscheck.md).
pub const CONTACT_SOLREF: [f32; 2] = [0.005, 1.0];
/// Contact dimensionality: 3 is sliding friction only, like rapier (no torsional or rolling).
pub const CONDIM: u32 = 3;
/// Integrator: implicit in the servo damping, which is stiff for light finger links.
pub const INTEGRATOR: &str = "implicitfast";
/// The object's free body (and free joint) name.
pub const OBJECT_BODY: &str = "object";
/// Mass and inertia of a driven body: rapier's driven roots' (the replay resets its pose and
/// velocity every step, as rapier does).
pub use crate::physics::shake::{DRIVEN_INERTIA_KG_M2, DRIVEN_MASS_KG};
/// The object's free-joint qpos at t = 0: at the origin, unturned.
const OBJECT_QPOS: [f32; 7] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0];

/// Collision bits: object geoms collide with hand geoms only; hand geoms with object geoms only.
const OBJECT_CONTYPE: u32 = 1;
const HAND_CONAFFINITY: u32 = 1;

/// One hand of a scene.
pub struct SceneHand<'a> {
    /// Prefix of every body, joint, geom and actuator name of the hand (`right`, `left`).
    pub name: &'a str,
    pub hand: &'a Hand,
    pub grasp: &'a HandPose,
    pub squeezed: &'a HandPose,
    /// The colliders (link, collider) the hand gets: [`crate::physics::setup::colliders_near_object`].
    pub colliders: &'a [(usize, usize)],
}

/// The object of a scene: convex hulls in the object frame (origin at the centre of mass).
pub struct SceneObject<'a> {
    pub id: &'a str,
    pub hulls: &'a [Vec<Vec3>],
    pub mass_kg: f32,
}

/// World settings of a scene.
#[derive(Clone, Copy, Debug)]
pub struct SceneSettings<'a> {
    /// The grip: its kind, servo gains and limits, and default link mass.
    pub grip: &'a ShakeTestParams,
    /// Coulomb friction of every geom (MuJoCo takes the larger of two, so this is the pair's).
    pub friction: f32,
    pub gravity_m_s2: f32,
}

/// A pose as the replay sets it: position and MuJoCo-order quaternion.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PoseRecord {
    pub pos: [f32; 3],
    pub quat_wxyz: [f32; 4],
}

impl From<Pose> for PoseRecord {
    fn from(p: Pose) -> Self {
        let q = p.rotation;
        Self {
            pos: p.translation.to_array(),
            quat_wxyz: [q.w, q.x, q.y, q.z],
        }
    }
}

/// A position servo and its targets at the grasp and squeezed.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ActuatorTargets {
    pub name: String,
    pub joint: String,
    pub grasp: f32,
    pub squeezed: f32,
    pub force_limit: f32,
}

/// A driven body (free joint of the same name) and its poses at the grasp and squeezed.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DrivenBody {
    pub body: String,
    pub joint: String,
    pub grasp: PoseRecord,
    pub squeezed: PoseRecord,
}

/// A hinge or slide joint's value at the grasp and squeezed (mimic joints resolved).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct JointValues {
    pub name: String,
    pub grasp: f32,
    pub squeezed: f32,
}

/// The scene text and what a replay drives, each list in MuJoCo's order (ctrl, bodies, joints).
#[derive(Clone, Debug)]
pub struct MjcfScene {
    pub xml: String,
    pub actuators: Vec<ActuatorTargets>,
    pub driven: Vec<DrivenBody>,
    pub joints: Vec<JointValues>,
}

/// Builds the scene of `object` held by `hands`.
pub fn build_scene(object: &SceneObject, hands: &[SceneHand], settings: &SceneSettings) -> Result<MjcfScene> {
    let mut b = Builder {
        settings,
        assets: Vec::new(),
        world: Vec::new(),
        actuators: Vec::new(),
        equalities: Vec::new(),
        targets: Vec::new(),
        driven: Vec::new(),
        joints: Vec::new(),
        qpos: [OBJECT_QPOS.to_vec(), OBJECT_QPOS.to_vec()],
    };
    b.add_object(object)?;
    for h in hands {
        match settings.grip.grip {
            Grip::Motor => b.add_motor_hand(h),
            Grip::Kinematic => b.add_kinematic_hand(h),
        }
    }
    Ok(b.finish())
}

/// The mass properties of the hulls with `mass_kg` shared by volume, as rapier gives the
/// object's colliders (a collider per part with its share, or a compound of that mass).
pub fn hulls_mass_properties(id: &str, hulls: &[Vec<Vec3>], mass_kg: f32) -> Result<MassProperties> {
    let fail = |message: String| Error::Object {
        object: id.to_string(),
        message,
    };
    if !(mass_kg.is_finite() && mass_kg > 0.0) {
        return Err(fail(format!("mass {mass_kg} kg is not positive")));
    }
    let mut parts = Vec::with_capacity(hulls.len());
    for (index, points) in hulls.iter().enumerate() {
        let props = ConvexPolyhedron::from_convex_hull(points)
            .map(|h| h.mass_properties(1.0))
            .filter(|p| p.mass() > 0.0)
            .ok_or_else(|| {
                fail(format!(
                    "physics hull {index} has no volume; the scene needs solid hulls"
                ))
            })?;
        parts.push(props);
    }
    if parts.is_empty() {
        return Err(fail("the object has no physics hulls".into()));
    }
    let mut total: MassProperties = parts.into_iter().sum();
    total.set_mass(mass_kg, true);
    Ok(total)
}

struct Builder<'a> {
    settings: &'a SceneSettings<'a>,
    assets: Vec<Element>,
    world: Vec<Element>,
    actuators: Vec<Element>,
    equalities: Vec<Element>,
    targets: Vec<ActuatorTargets>,
    driven: Vec<DrivenBody>,
    joints: Vec<JointValues>,
    /// qpos at the grasp and squeezed, in MuJoCo's order.
    qpos: [Vec<f32>; 2],
}

/// A hand's tree as the rapier motor grip sees it ([`GripBodies`]), with each link's child
/// joints and, per body, whether some link of it has an `<inertial>`.
struct HandTree {
    /// The joints whose parent is each link.
    children_of: Vec<Vec<usize>>,
    bodies: GripBodies,
    /// Per body-starting link: some link of the body has an `<inertial>`.
    has_inertial: Vec<bool>,
}

impl HandTree {
    fn of(h: &SceneHand) -> Self {
        let model = &h.hand.model;
        let mut children_of = vec![Vec::new(); model.links.len()];
        for (j, joint) in model.joints.iter().enumerate() {
            children_of[joint.parent].push(j);
        }
        let bodies = GripBodies::of(h.hand, h.colliders);
        let mut has_inertial = vec![false; model.links.len()];
        for (l, link) in model.links.iter().enumerate() {
            has_inertial[bodies.body_of[l]] |= link.inertial.is_some();
        }
        Self {
            children_of,
            bodies,
            has_inertial,
        }
    }

    fn kept(&self, link: usize) -> bool {
        self.bodies.kept(link)
    }

    /// A moving joint the grip holds at its grasp value (the palm and above): no MuJoCo joint.
    fn held(&self, h: &SceneHand, j: usize) -> bool {
        self.bodies.held(&h.hand.model.joints[j])
    }
}

/// A hand's link poses at the grasp and squeezed.
struct HandFrames {
    grasp: Vec<Pose>,
    squeezed: Vec<Pose>,
}

impl HandFrames {
    fn of(h: &SceneHand) -> Self {
        let (mut grasp, mut squeezed) = (Vec::new(), Vec::new());
        h.hand
            .world_from_links(&h.grasp.world_from_palm, &h.grasp.joints, &mut grasp);
        h.hand
            .world_from_links(&h.squeezed.world_from_palm, &h.squeezed.joints, &mut squeezed);
        Self { grasp, squeezed }
    }
}

impl Builder<'_> {
    fn add_object(&mut self, object: &SceneObject) -> Result<()> {
        let props = hulls_mass_properties(object.id, object.hulls, object.mass_kg)?;
        let mut body = Element::new("body")
            .attr("name", OBJECT_BODY)
            .attr("pos", "0 0 0")
            .child(Element::new("freejoint").attr("name", OBJECT_BODY))
            .child(inertial_element(props.local_com, props.mass(), &inertia_matrix(&props)));
        for (i, hull) in object.hulls.iter().enumerate() {
            let mesh = format!("{OBJECT_BODY}/hull{i}");
            self.assets.push(mesh_asset(&mesh, hull));
            body = body.child(
                self.geom(&mesh)
                    .attr("type", "mesh")
                    .attr("mesh", &mesh)
                    .attr("contype", OBJECT_CONTYPE)
                    .attr("conaffinity", 0),
            );
        }
        self.world.push(body);
        Ok(())
    }

    /// A geom with the scene's friction and contact dimension.
    fn geom(&self, name: &str) -> Element {
        Element::new("geom")
            .attr("name", name)
            .attr("friction", numbers([self.settings.friction, 0.0, 0.0]))
            .attr("condim", CONDIM)
            .attr("solref", numbers(CONTACT_SOLREF))
    }

    /// The hand's geoms on `link`, in the link frame.
    fn link_geoms(&mut self, h: &SceneHand, link: usize) -> Vec<Element> {
        let l = &h.hand.model.links[link];
        let mut geoms = Vec::new();
        for &(_, c) in h.colliders.iter().filter(|(cl, _)| *cl == link) {
            let name = format!("{}/{}/{c}", h.name, l.name);
            let shaped = self.shape_geom(&name, &l.colliders[c]);
            geoms.push(shaped.attr("contype", 0).attr("conaffinity", HAND_CONAFFINITY));
        }
        geoms
    }

    /// A URDF collision as an MJCF geom (cylinders and capsules run along z in both).
    fn shape_geom(&mut self, name: &str, collider: &LinkCollider) -> Element {
        let geom = self.geom(name);
        match &collider.geometry {
            Geometry::Box { half_extents } => geom
                .attr("type", "box")
                .attr("size", vec3(*half_extents))
                .pose(&collider.link_from_shape),
            Geometry::Sphere { radius } => geom
                .attr("type", "sphere")
                .attr("size", radius)
                .pose(&collider.link_from_shape),
            Geometry::Cylinder { radius, half_length } => {
                // LinkCollider turned the URDF frame's z onto parry's y; undo it.
                let y_to_z = Pose::from_rotation(Quat::from_rotation_x(std::f32::consts::FRAC_PI_2));
                geom.attr("type", "cylinder")
                    .attr("size", numbers([*radius, *half_length]))
                    .pose(&(collider.link_from_shape * y_to_z.inverse()))
            }
            Geometry::Capsule { radius, half_length } => geom
                .attr("type", "capsule")
                .attr("size", numbers([*radius, *half_length]))
                .pose(&collider.link_from_shape),
            Geometry::Convex { vertices } => {
                self.assets.push(mesh_asset(name, vertices));
                geom.attr("type", "mesh")
                    .attr("mesh", name)
                    .pose(&collider.link_from_shape)
            }
        }
    }

    /// A heavy, gravity-compensated free body the replay moves along its path.
    fn add_driven(&mut self, body: String, grasp: Pose, squeezed: Pose) -> Element {
        for (qpos, pose) in self.qpos.iter_mut().zip([grasp, squeezed]) {
            let q = pose.rotation;
            qpos.extend(pose.translation.to_array().into_iter().chain([q.w, q.x, q.y, q.z]));
        }
        self.driven.push(DrivenBody {
            body: body.clone(),
            joint: body.clone(),
            grasp: grasp.into(),
            squeezed: squeezed.into(),
        });
        let inertia = glam::Mat3::from_diagonal(Vec3::splat(DRIVEN_INERTIA_KG_M2));
        Element::new("body")
            .attr("name", &body)
            .pose(&grasp)
            .attr("gravcomp", 1)
            .child(Element::new("freejoint").attr("name", &body))
            .child(inertial_element(Vec3::ZERO, DRIVEN_MASS_KG, &inertia))
    }

    /// The hand's URDF tree under a driven root body, with servos and mimic couplings; with a
    /// compliant wrist, the tree hangs from the driven body by the wrist's six sprung joints.
    fn add_motor_hand(&mut self, h: &SceneHand) {
        let frames = HandFrames::of(h);
        let tree = HandTree::of(h);
        let root = h.hand.model.root;
        let name = format!("{}/{}", h.name, h.hand.model.links[root].name);
        let wrist = self.settings.grip.wrist;
        let (arm, mut body) = if wrist.compliant {
            let arm_name = format!("{}/{}", h.name, unused_name(h.hand, "arm"));
            let arm = self.add_driven(arm_name, frames.grasp[root], frames.squeezed[root]);
            let root_from_palm = frames.grasp[root].inverse() * frames.grasp[h.hand.palm_link];
            let default_mass = tree.bodies.starts_body(root) && !tree.has_inertial[root];
            let body = Element::new("body")
                .attr("name", &name)
                .attr("pos", "0 0 0")
                .attr("gravcomp", 1)
                .children(self.wrist_joints(h, &root_from_palm))
                .children(self.link_inertial(h, root, default_mass));
            (Some(arm), body)
        } else {
            (None, self.add_driven(name, frames.grasp[root], frames.squeezed[root]))
        };
        body = body.children(self.link_geoms(h, root));
        for &j in &tree.children_of[root] {
            if let Some(child) = self.joint_body(h, j, &tree) {
                body = body.child(child);
            }
        }
        self.world.push(match arm {
            Some(arm) => arm.child(body),
            None => body,
        });
    }

    /// The compliant wrist's joints: slides along, then hinges about, the palm frame's axes
    /// through its origin (`root_from_palm` in the hand root's frame), each with a position
    /// actuator at 0 bounded by the wrist's force or torque limit, as rapier's wrist joint.
    fn wrist_joints(&mut self, h: &SceneHand, root_from_palm: &Pose) -> Vec<Element> {
        let wrist = self.settings.grip.wrist;
        let mut joints = Vec::with_capacity(6);
        for a in 0..6 {
            let axis = root_from_palm.rotation * [Vec3::X, Vec3::Y, Vec3::Z][a % 3];
            let kind = if a < 3 { "slide" } else { "hinge" };
            let name = format!(
                "{}/{}",
                h.name,
                unused_name(h.hand, &format!("wrist/{kind}_{}", ["x", "y", "z"][a % 3]))
            );
            let (stiffness, damping, limit) = wrist.axis(a);
            joints.push(dof_joint(&name, kind, axis).attr("pos", vec3(root_from_palm.translation)));
            self.push_joint_values(&name, 0.0, 0.0);
            self.add_position_actuator(&name, [stiffness, damping, limit], 0.0, 0.0);
        }
        joints
    }

    /// The body of joint `j`'s child link, with the joint, the link's inertial and geoms, and
    /// the bodies below it (pre-order, as MuJoCo numbers bodies and joints); `None` for a link
    /// the rapier motor grip leaves out.
    fn joint_body(&mut self, h: &SceneHand, j: usize, tree: &HandTree) -> Option<Element> {
        let model = &h.hand.model;
        let joint = &model.joints[j];
        if !tree.kept(joint.child) {
            return None;
        }
        let link = &model.links[joint.child];
        // A held joint is welded at its grasp value, as rapier holds the links above the palm.
        let parent_from_child = if tree.held(h, j) {
            joint.parent_from_joint * joint.motion(h.grasp.joints[j])
        } else {
            joint.parent_from_joint
        };
        let mut body = Element::new("body")
            .attr("name", format!("{}/{}", h.name, link.name))
            .pose(&parent_from_child);
        // A link of the hand root's body rides on the wrist, whose arm carries its weight.
        if self.settings.grip.wrist.compliant && tree.bodies.body_of[joint.child] == h.hand.palm_link {
            body = body.attr("gravcomp", 1);
        }
        if !tree.held(h, j) {
            if let Some(element) = self.joint_element(h, j, tree) {
                body = body.child(element);
            }
        }
        let default_mass = tree.bodies.starts_body(joint.child) && !tree.has_inertial[joint.child];
        body = body.children(self.link_inertial(h, joint.child, default_mass));
        body = body.children(self.link_geoms(h, joint.child));
        for &c in &tree.children_of[joint.child] {
            if let Some(child) = self.joint_body(h, c, tree) {
                body = body.child(child);
            }
        }
        Some(body)
    }

    /// The hinge or slide of joint `j` (none for a fixed joint), registering its servo or its
    /// mimic coupling and its values.
    fn joint_element(&mut self, h: &SceneHand, j: usize, tree: &HandTree) -> Option<Element> {
        let model = &h.hand.model;
        let joint = &model.joints[j];
        let kind = match joint.kind {
            JointKind::Fixed => return None,
            JointKind::Prismatic => "slide",
            JointKind::Revolute | JointKind::Continuous => "hinge",
        };
        let name = format!("{}/{}", h.name, joint.name);
        let mut element = dof_joint(&name, kind, joint.axis).attr("armature", self.settings.grip.servo_armature_kg_m2);
        if joint.kind != JointKind::Continuous {
            element = element
                .attr("range", numbers([joint.lower, joint.upper]))
                .attr("limited", "true");
        }
        let (grasp, squeezed) = (h.grasp.joints[j], h.squeezed.joints[j]);
        self.push_joint_values(&name, grasp, squeezed);
        // Rapier couples a mimic joint only to a master it keeps; otherwise it is a servo.
        match joint.mimic.filter(|m| tree.kept(model.joints[m.master].child)) {
            Some(m) => self.equalities.push(
                Element::new("joint")
                    .attr("name", format!("{name}/mimic"))
                    .attr("joint1", &name)
                    .attr("joint2", format!("{}/{}", h.name, model.joints[m.master].name))
                    .attr("polycoef", numbers([m.offset, m.multiplier, 0.0, 0.0, 0.0])),
            ),
            None => self.add_servo(&name, joint.effort, grasp, squeezed),
        }
        Some(element)
    }

    fn add_servo(&mut self, joint: &str, urdf_effort: f32, grasp: f32, squeezed: f32) {
        let g = &self.settings.grip;
        let limit = servo_force_limit(urdf_effort, g.effort_scale, g.default_effort);
        let (kp, kv) = (g.servo_stiffness, g.servo_damping);
        self.add_position_actuator(joint, [kp, kv, limit], grasp, squeezed);
    }

    /// A force-limited `<position>` actuator on `joint` with `[kp, kv, force limit]`, and its
    /// targets at the grasp and squeezed.
    fn add_position_actuator(&mut self, joint: &str, [kp, kv, limit]: [f32; 3], grasp: f32, squeezed: f32) {
        self.actuators.push(
            Element::new("position")
                .attr("name", joint)
                .attr("joint", joint)
                .attr("kp", kp)
                .attr("kv", kv)
                .attr("forcerange", numbers([-limit, limit]))
                .attr("forcelimited", "true"),
        );
        self.targets.push(ActuatorTargets {
            name: joint.to_string(),
            joint: joint.to_string(),
            grasp,
            squeezed,
            force_limit: limit,
        });
    }

    /// Records a hinge or slide's values at the grasp and squeezed, in MuJoCo's qpos order.
    fn push_joint_values(&mut self, name: &str, grasp: f32, squeezed: f32) {
        self.joints.push(JointValues {
            name: name.to_string(),
            grasp,
            squeezed,
        });
        self.qpos[0].push(grasp);
        self.qpos[1].push(squeezed);
    }

    /// The link's URDF `<inertial>` in the link frame; else, when `default` (a body of links
    /// none of which has one), the default link mass as a 1 cm sphere at the link origin.
    fn link_inertial(&self, h: &SceneHand, link: usize, default: bool) -> Option<Element> {
        match &h.hand.model.links[link].inertial {
            Some(i) => {
                let [ixx, iyy, izz, ixy, ixz, iyz] = i.inertia_kg_m2;
                let m = glam::Mat3::from_cols_array(&[ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz]);
                let r = glam::Mat3::from_quat(i.link_from_inertial.rotation);
                Some(inertial_element(
                    i.link_from_inertial.translation,
                    i.mass_kg,
                    &(r * m * r.transpose()),
                ))
            }
            None if default => {
                let mass = self.settings.grip.default_link_mass_kg;
                let moment = 0.4 * mass * DEFAULT_LINK_RADIUS_M * DEFAULT_LINK_RADIUS_M;
                let inertia = glam::Mat3::from_diagonal(Vec3::splat(moment));
                Some(inertial_element(Vec3::ZERO, mass, &inertia))
            }
            None => None,
        }
    }

    /// One driven body per link with colliders, moved from its grasp to its squeezed pose.
    fn add_kinematic_hand(&mut self, h: &SceneHand) {
        let frames = HandFrames::of(h);
        let mut links: Vec<usize> = h.colliders.iter().map(|(l, _)| *l).collect();
        links.dedup();
        for l in links {
            let name = format!("{}/{}", h.name, h.hand.model.links[l].name);
            let body = self.add_driven(name, frames.grasp[l], frames.squeezed[l]);
            let body = body.children(self.link_geoms(h, l));
            self.world.push(body);
        }
    }

    fn finish(self) -> MjcfScene {
        let s = self.settings;
        let mut root = Element::new("mujoco")
            .attr("model", "bimanus pair")
            .child(
                Element::new("compiler")
                    .attr("angle", "radian")
                    .attr("autolimits", "true"),
            )
            .child(
                Element::new("option")
                    .attr("timestep", TIMESTEP_S)
                    .attr("gravity", numbers([0.0, 0.0, -s.gravity_m_s2]))
                    .attr("cone", CONE)
                    .attr("impratio", IMPRATIO)
                    .attr("integrator", INTEGRATOR),
            )
            .child(Element::new("asset").children(self.assets))
            .child(Element::new("worldbody").children(self.world));
        for (tag, list) in [("equality", self.equalities), ("actuator", self.actuators)] {
            if !list.is_empty() {
                root = root.child(Element::new(tag).children(list));
            }
        }
        let ctrl = |squeezed: bool| numbers(self.targets.iter().map(|t| if squeezed { t.squeezed } else { t.grasp }));
        let keys = [("grasp", false), ("squeezed", true)].map(|(name, squeezed)| {
            let key = Element::new("key")
                .attr("name", name)
                .attr("qpos", numbers(self.qpos[squeezed as usize].iter().copied()));
            match self.targets.is_empty() {
                true => key,
                false => key.attr("ctrl", ctrl(squeezed)),
            }
        });
        root = root.child(Element::new("keyframe").children(keys));
        MjcfScene {
            xml: root.to_document(),
            actuators: self.targets,
            driven: self.driven,
            joints: self.joints,
        }
    }
}

/// A `<joint>` of `kind` (`hinge` or `slide`) about or along `axis`; a hinge carries the damping
/// rapier's multibodies give every free angular degree of freedom, so both engines damp it alike.
fn dof_joint(name: &str, kind: &str, axis: Vec3) -> Element {
    let joint = Element::new("joint")
        .attr("name", name)
        .attr("type", kind)
        .attr("axis", vec3(axis));
    match kind {
        "hinge" => joint.attr("damping", MULTIBODY_ANGULAR_DAMPING),
        _ => joint,
    }
}

/// `base`, or `base` with underscores appended, so that it is no link's or joint's name of
/// `hand`: the scene's own bodies and joints share the hand's `<hand>/` name prefix.
pub(super) fn unused_name(hand: &Hand, base: &str) -> String {
    let model = &hand.model;
    let mut name = base.to_string();
    while model.links.iter().any(|l| l.name == name) || model.joints.iter().any(|j| j.name == name) {
        name.push('_');
    }
    name
}

fn mesh_asset(name: &str, vertices: &[Vec3]) -> Element {
    Element::new("mesh")
        .attr("name", name)
        .attr("vertex", numbers(vertices.iter().flat_map(|v| v.to_array())))
        .attr("inertia", "convex")
}

/// `<inertial>` at `com` with the inertia matrix `m` (about the centre of mass, axes of the
/// body frame).
fn inertial_element(com: Vec3, mass: f32, m: &glam::Mat3) -> Element {
    let c = m.to_cols_array_2d();
    Element::new("inertial").attr("pos", vec3(com)).attr("mass", mass).attr(
        "fullinertia",
        numbers([c[0][0], c[1][1], c[2][2], c[1][0], c[2][0], c[2][1]]),
    )
}

/// The inertia matrix of `props` about its centre of mass, in the body frame.
fn inertia_matrix(props: &MassProperties) -> glam::Mat3 {
    let r = glam::Mat3::from_quat(props.principal_inertia_local_frame);
    r * glam::Mat3::from_diagonal(props.principal_inertia()) * r.transpose()
}
