//! One bimanual pair as a glTF 2.0 binary scene: the object mesh (object frame), both
//! hands' link collision geometry at the pair's final pose, the contact points with their
//! normals, and the torque eigenvector's force part as an arrow at the centre of mass.
//!
//! Every part is one node with one mesh of one indexed triangle primitive (POSITION, NORMAL,
//! u32 indices) and its own material colour; vertices are baked in the object frame, so
//! nodes carry no transforms.

use crate::dataset::read::{data_err, Table};
use crate::dataset::recorded::{object_of_pair, recorded_hand_pose};
use crate::dataset::Manifest;
use crate::error::{Error, Result};
use crate::hand::model::collider_trimesh;
use crate::hand::{HandPair, Side};
use crate::math::{any_perpendicular, Vec3};
use crate::object::TriMesh;
use crate::replay::{recorded_hands, RecordedRun};
use ::gltf::json;
use json::validation::Checked::Valid;
use json::validation::USize64;
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// Colours (linear RGBA) of the parts.
pub const OBJECT_COLOUR: [f32; 4] = [0.6, 0.6, 0.6, 1.0];
pub const RIGHT_HAND_COLOUR: [f32; 4] = [0.15, 0.35, 0.9, 1.0];
pub const LEFT_HAND_COLOUR: [f32; 4] = [0.95, 0.5, 0.1, 1.0];
pub const CONTACT_COLOUR: [f32; 4] = [0.9, 0.05, 0.05, 1.0];
pub const NORMAL_COLOUR: [f32; 4] = [0.55, 0.0, 0.0, 1.0];
pub const TORQUE_COLOUR: [f32; 4] = [0.1, 0.75, 0.2, 1.0];

/// Node names, in scene order.
pub const PART_NAMES: [&str; 6] = [
    "object",
    "right_hand",
    "left_hand",
    "contacts",
    "contact_normals",
    "torque_force_arrow",
];

/// Half edge of a contact marker cube (m).
const MARKER_HALF_M: f32 = 0.003;
/// Length and thickness of a contact normal line (m).
const NORMAL_LENGTH_M: f32 = 0.025;
const NORMAL_THICKNESS_M: f32 = 0.0012;

/// One coloured part of a scene.
#[derive(Clone, Debug)]
pub struct Part {
    pub name: String,
    pub colour: [f32; 4],
    pub mesh: TriMesh,
}

/// Everything a pair's scene is built from, loaded once for many pairs: the recorded run
/// (its hands), and each object's tables and prepared mesh (read on first use).
pub struct SceneSource {
    run: RecordedRun,
    objects: HashMap<String, ObjectData>,
}

struct ObjectData {
    mesh: TriMesh,
    extent: f32,
    grasps: Table,
    pairs: Table,
}

/// The hand pair a dataset's manifest names (its profile and URDFs, as the run loaded them),
/// refused when a URDF changed since the run; `dir` is the dataset.
pub fn manifest_hands(dir: &Path, manifest: &Manifest) -> Result<HandPair> {
    let allow_missing = manifest.schedule["hands"]["allow_missing_meshes"]
        .as_bool()
        .unwrap_or(false);
    recorded_hands(manifest, &dir.join(Manifest::file_name(manifest.shard)), allow_missing)
}

impl SceneSource {
    /// Reads the manifest of the dataset at `out` and loads the hands it names.
    pub fn open(out: &Path) -> Result<Self> {
        Ok(Self {
            run: RecordedRun::open(out)?,
            objects: HashMap::new(),
        })
    }

    /// Object `object_id` (of pair `pair_id`) as the run prepared it, loaded on first use.
    fn object(&mut self, object_id: &str, pair_id: &str) -> Result<&ObjectData> {
        if !self.objects.contains_key(object_id) {
            let recorded = self.run.object(object_id, pair_id)?;
            let data = ObjectData {
                extent: recorded.object.extent_m.max_element(),
                mesh: recorded.object.mesh,
                grasps: recorded.grasps,
                pairs: recorded.pairs,
            };
            self.objects.insert(object_id.to_string(), data);
        }
        Ok(&self.objects[object_id])
    }

    /// The hand's collision geometry in the object frame, for one row of the grasps table.
    fn hand_mesh(&self, side: Side, grasps: &Table, row: usize) -> Result<TriMesh> {
        let hand = self.run.hands.hand(side);
        let pose = recorded_hand_pose(grasps, row, hand, &self.run.hand_record(side).joint_order)?;
        let mut poses = Vec::new();
        hand.world_from_links(&pose.world_from_palm, &pose.joints, &mut poses);
        let mut mesh = TriMesh::default();
        for (link, pose) in hand.model.links.iter().zip(&poses) {
            for c in &link.colliders {
                let mut m = collider_trimesh(c);
                m.map_vertices(|v| *pose * v);
                mesh.append(&m);
            }
        }
        Ok(mesh)
    }

    /// The parts of pair `pair_id`'s scene, in [`PART_NAMES`] order.
    pub fn pair_parts(&mut self, pair_id: &str) -> Result<Vec<Part>> {
        let object_id = object_of_pair(pair_id).to_string();
        self.object(&object_id, pair_id)?;
        let o = &self.objects[&object_id];
        let row = o
            .pairs
            .find("pair_id", pair_id)?
            .ok_or_else(|| data_err(&o.pairs.path, format!("no pair `{pair_id}`")))?;
        let mut hands = Vec::new();
        for (side, col) in [(Side::Right, "right_grasp_id"), (Side::Left, "left_grasp_id")] {
            let gid = &o.pairs.strings(col)?[row];
            let g = o
                .grasps
                .find("grasp_id", gid)?
                .ok_or_else(|| data_err(&o.grasps.path, format!("no grasp `{gid}`")))?;
            hands.push(self.hand_mesh(side, &o.grasps, g)?);
        }
        let positions = o.pairs.vector("contact_positions_m", row)?;
        let normals = o.pairs.vector("contact_normals_inward", row)?;
        let eigen = o.pairs.vector("torque_eigenvector", row)?;
        let (mut markers, mut lines) = (TriMesh::default(), TriMesh::default());
        for (p, n) in positions.chunks_exact(3).zip(normals.chunks_exact(3)) {
            let p = Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32);
            let n = Vec3::new(n[0] as f32, n[1] as f32, n[2] as f32).normalize_or_zero();
            markers.append(&cube(p, MARKER_HALF_M));
            if n != Vec3::ZERO {
                // The line runs outward from the contact: the force pushes in along it.
                lines.append(&bar(p - n * NORMAL_LENGTH_M, p, NORMAL_THICKNESS_M));
            }
        }
        let force = if eigen.len() >= 3 {
            Vec3::new(eigen[0] as f32, eigen[1] as f32, eigen[2] as f32)
        } else {
            Vec3::ZERO
        };
        // Long enough to leave the object: direction matters, the force part's norm (<= 1)
        // only lengthens it.
        let length = o.extent.max(0.05) * (0.5 + 0.5 * force.length());
        let arrow_mesh = arrow(Vec3::ZERO, force.normalize_or_zero() * length, 0.004);
        let right = hands.remove(0);
        let left = hands.remove(0);
        let meshes = [o.mesh.clone(), right, left, markers, lines, arrow_mesh];
        let colours = [
            OBJECT_COLOUR,
            RIGHT_HAND_COLOUR,
            LEFT_HAND_COLOUR,
            CONTACT_COLOUR,
            NORMAL_COLOUR,
            TORQUE_COLOUR,
        ];
        Ok(meshes
            .into_iter()
            .zip(colours)
            .zip(PART_NAMES)
            .map(|((mesh, colour), name)| Part {
                name: name.to_string(),
                colour,
                mesh,
            })
            .collect())
    }

    /// Pair `pair_id`'s scene as GLB bytes.
    pub fn pair_glb(&mut self, pair_id: &str) -> Result<Vec<u8>> {
        let parts = self.pair_parts(pair_id)?;
        scene_glb(&parts).map_err(|m| data_err(self.run.dataset.root.as_path(), format!("pair `{pair_id}`: {m}")))
    }
}

/// Writes pair `pair_id` of the dataset at `out` as a GLB file at `path`.
pub fn export_pair(out: &Path, pair_id: &str, path: &Path) -> Result<()> {
    let bytes = SceneSource::open(out)?.pair_glb(pair_id)?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    std::fs::write(path, bytes).map_err(|e| Error::io(path, e))
}

/// An axis-aligned cube.
pub fn cube(centre: Vec3, half: f32) -> TriMesh {
    oriented_box(centre, [Vec3::X * half, Vec3::Y * half, Vec3::Z * half])
}

/// A box at `centre` with half-axes `h` (right-handed), outward winding.
fn oriented_box(centre: Vec3, h: [Vec3; 3]) -> TriMesh {
    let vertices = (0..8)
        .map(|i| {
            let s = |b: usize| if i >> b & 1 == 1 { 1.0 } else { -1.0 };
            centre + h[0] * s(0) + h[1] * s(1) + h[2] * s(2)
        })
        .collect();
    // Faces as corner bit patterns, counter-clockwise seen from outside.
    let faces: [[u32; 4]; 6] = [
        [0, 2, 6, 4], // -x
        [1, 5, 7, 3], // +x
        [0, 4, 5, 1], // -y
        [2, 3, 7, 6], // +y
        [0, 1, 3, 2], // -z
        [4, 6, 7, 5], // +z
    ];
    let triangles = faces
        .iter()
        .flat_map(|f| [[f[0], f[1], f[2]], [f[0], f[2], f[3]]])
        .collect();
    TriMesh { vertices, triangles }
}

/// A square bar from `a` to `b`, `thickness` wide.
pub fn bar(a: Vec3, b: Vec3, thickness: f32) -> TriMesh {
    let d = b - a;
    if d.length() < 1e-9 {
        return TriMesh::default();
    }
    // any_perpendicular's axis choice assumes a unit vector.
    let u = any_perpendicular(d.normalize());
    let v = d.normalize().cross(u);
    oriented_box((a + b) / 2.0, [u * thickness / 2.0, v * thickness / 2.0, d / 2.0])
}

/// An arrow from `tail` to `tip`: a bar shaft and an eight-sided cone head.
pub fn arrow(tail: Vec3, tip: Vec3, thickness: f32) -> TriMesh {
    let d = tip - tail;
    let len = d.length();
    if len < 1e-9 {
        return TriMesh::default();
    }
    let dir = d / len;
    let head = (len * 0.25).max(thickness * 3.0).min(len);
    let base = tip - dir * head;
    let mut mesh = bar(tail, base, thickness);
    let (u, v) = (any_perpendicular(dir), dir.cross(any_perpendicular(dir)));
    let start = mesh.vertices.len() as u32;
    let k = 8u32;
    let radius = thickness * 2.0;
    for i in 0..k {
        let a = i as f32 / k as f32 * std::f32::consts::TAU;
        mesh.vertices.push(base + (u * a.cos() + v * a.sin()) * radius);
    }
    mesh.vertices.push(tip);
    mesh.vertices.push(base);
    let (apex, centre) = (start + k, start + k + 1);
    for i in 0..k {
        let (a, b) = (start + i, start + (i + 1) % k);
        mesh.triangles.push([a, b, apex]);
        mesh.triangles.push([b, a, centre]);
    }
    mesh
}

/// Per-vertex normals: the area-weighted average of the adjacent faces' normals.
fn vertex_normals(mesh: &TriMesh) -> Vec<Vec3> {
    let mut n = vec![Vec3::ZERO; mesh.vertices.len()];
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let s = mesh.scaled_normal(t);
        for &i in tri {
            n[i as usize] += s;
        }
    }
    n.into_iter().map(|v| v.try_normalize().unwrap_or(Vec3::Z)).collect()
}

fn push_bytes(bin: &mut Vec<u8>, bytes: impl IntoIterator<Item = u8>) -> (usize, usize) {
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let start = bin.len();
    bin.extend(bytes);
    (start, bin.len() - start)
}

/// The parts as a GLB: one node, mesh and material per part (empty parts are left out).
pub fn scene_glb(parts: &[Part]) -> std::result::Result<Vec<u8>, String> {
    let mut root = json::Root::default();
    let mut bin = Vec::new();
    let mut pending = Vec::new();
    for part in parts.iter().filter(|p| !p.mesh.triangles.is_empty()) {
        pending.push(push_part_bytes(&mut bin, part)?);
    }
    let buffer = root.push(json::Buffer {
        byte_length: USize64::from(bin.len()),
        extensions: Default::default(),
        extras: Default::default(),
        name: None,
        uri: None,
    });
    let nodes = pending.iter().map(|p| push_part_node(&mut root, buffer, p)).collect();
    let scene = root.push(json::Scene {
        extensions: Default::default(),
        extras: Default::default(),
        name: Some("bimanus pair".into()),
        nodes,
    });
    root.scene = Some(scene);
    root.asset.generator = Some(format!("bimanus {}", env!("CARGO_PKG_VERSION")));
    let text = json::serialize::to_string(&root).map_err(|e| e.to_string())?;
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let glb = ::gltf::binary::Glb {
        header: ::gltf::binary::Header {
            magic: *b"glTF",
            version: 2,
            length: 0, // to_vec computes the real length
        },
        json: std::borrow::Cow::Owned(text.into_bytes()),
        bin: (!bin.is_empty()).then_some(std::borrow::Cow::Owned(bin)),
    };
    glb.to_vec().map_err(|e| e.to_string())
}

/// A part's vertex data in the binary buffer: its bounds and the (offset, length) of its
/// positions, normals and indices.
struct PartBytes<'a> {
    part: &'a Part,
    lo: crate::math::Vec3,
    hi: crate::math::Vec3,
    positions: (usize, usize),
    normals: (usize, usize),
    indices: (usize, usize),
}

/// Appends a part's positions, vertex normals and triangle indices to `bin`.
fn push_part_bytes<'a>(bin: &mut Vec<u8>, part: &'a Part) -> std::result::Result<PartBytes<'a>, String> {
    let m = &part.mesh;
    if m.vertices.iter().any(|v| !v.is_finite()) {
        return Err(format!("part `{}` has non-finite vertices", part.name));
    }
    let (lo, hi) = m.bounds().expect("a mesh with triangles has vertices");
    let positions = push_bytes(
        bin,
        m.vertices.iter().flat_map(|v| v.to_array()).flat_map(f32::to_le_bytes),
    );
    let normals = push_bytes(
        bin,
        vertex_normals(m)
            .iter()
            .flat_map(|v| v.to_array())
            .flat_map(f32::to_le_bytes),
    );
    let indices = push_bytes(bin, m.triangles.iter().flatten().flat_map(|i| i.to_le_bytes()));
    Ok(PartBytes {
        part,
        lo,
        hi,
        positions,
        normals,
        indices,
    })
}

/// A buffer view of `buffer`'s bytes `(offset, length)`.
fn push_view(
    root: &mut json::Root,
    buffer: json::Index<json::Buffer>,
    (offset, length): (usize, usize),
    target: json::buffer::Target,
) -> json::Index<json::buffer::View> {
    root.push(json::buffer::View {
        buffer,
        byte_length: USize64::from(length),
        byte_offset: Some(USize64::from(offset)),
        byte_stride: None,
        extensions: Default::default(),
        extras: Default::default(),
        name: None,
        target: Some(Valid(target)),
    })
}

/// An accessor of `count` elements of type `ty` (components `ct`) over `view`.
fn accessor(
    view: json::Index<json::buffer::View>,
    count: usize,
    ct: json::accessor::ComponentType,
    ty: json::accessor::Type,
    bounds: Option<(json::Value, json::Value)>,
) -> json::Accessor {
    let (min, max) = bounds.unzip();
    json::Accessor {
        buffer_view: Some(view),
        byte_offset: None,
        count: USize64::from(count),
        component_type: Valid(json::accessor::GenericComponentType(ct)),
        extensions: Default::default(),
        extras: Default::default(),
        type_: Valid(ty),
        min,
        max,
        name: None,
        normalized: false,
        sparse: None,
    }
}

/// The part's views, accessors, material, mesh and node; returns the node.
fn push_part_node(root: &mut json::Root, buffer: json::Index<json::Buffer>, p: &PartBytes) -> json::Index<json::Node> {
    use json::accessor::{ComponentType as C, Type as T};
    use json::buffer::Target;
    let (m, name) = (&p.part.mesh, &p.part.name);
    let pos_view = push_view(root, buffer, p.positions, Target::ArrayBuffer);
    let nrm_view = push_view(root, buffer, p.normals, Target::ArrayBuffer);
    let idx_view = push_view(root, buffer, p.indices, Target::ElementArrayBuffer);
    let bounds = (
        json::Value::from(p.lo.to_array().to_vec()),
        json::Value::from(p.hi.to_array().to_vec()),
    );
    let positions = root.push(accessor(pos_view, m.vertices.len(), C::F32, T::Vec3, Some(bounds)));
    let normals = root.push(accessor(nrm_view, m.vertices.len(), C::F32, T::Vec3, None));
    let indices = root.push(accessor(idx_view, m.triangles.len() * 3, C::U32, T::Scalar, None));
    let material = root.push(json::Material {
        name: Some(name.clone()),
        double_sided: true,
        pbr_metallic_roughness: json::material::PbrMetallicRoughness {
            base_color_factor: json::material::PbrBaseColorFactor(p.part.colour),
            metallic_factor: json::material::StrengthFactor(0.0),
            roughness_factor: json::material::StrengthFactor(0.8),
            ..Default::default()
        },
        ..Default::default()
    });
    let mesh = root.push(json::Mesh {
        extensions: Default::default(),
        extras: Default::default(),
        name: Some(name.clone()),
        primitives: vec![json::mesh::Primitive {
            attributes: BTreeMap::from([
                (Valid(json::mesh::Semantic::Positions), positions),
                (Valid(json::mesh::Semantic::Normals), normals),
            ]),
            extensions: Default::default(),
            extras: Default::default(),
            indices: Some(indices),
            material: Some(material),
            mode: Valid(json::mesh::Mode::Triangles),
            targets: None,
        }],
        weights: None,
    });
    root.push(json::Node {
        mesh: Some(mesh),
        name: Some(name.clone()),
        ..Default::default()
    })
}
