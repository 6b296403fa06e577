//! Stage 1's parameters (`[object]`): units, scale and the surface cloud's sampling.

use crate::params::{in_range, in_range_int, ParamResult};
use serde::{Deserialize, Serialize};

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

/// How an object whose file ships no collision hulls (a plain mesh) gets its physics hulls.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum MeshHulls {
    /// An approximate convex decomposition (parry's V-HACD): a concave object keeps its
    /// openings, and a convex one stays one hull.
    #[default]
    Decomposition,
    /// One convex hull of the whole mesh, which fills every opening (a bowl becomes a dome).
    ConvexHull,
}

/// Whether an object file's own collision hulls are used as they are.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum FileHulls {
    /// The file's hulls while they fit the sampled surface within `object.max_physics_gap_m`,
    /// else the mesh's own hulls (`object.mesh_hulls`) where those fit more closely.
    #[default]
    WhenTheyFit,
    /// The file's hulls however far they stand off the surface.
    Always,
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
    /// Physics hulls of an object file without collision hulls (a plain mesh).
    pub mesh_hulls: MeshHulls,
    /// Decomposition: largest concavity a part may keep, relative to the object's size.
    pub decomposition_concavity: f32,
    /// Decomposition: voxels along the object's longest side.
    pub decomposition_resolution: u32,
    /// Decomposition: V-HACD's target number of parts, which it may pass by a few (each part
    /// costs the shake test a collider).
    pub decomposition_max_hulls: u32,
    /// Decomposition: a mesh with more triangles keeps its convex hull, with a warning.
    pub decomposition_max_triangles: u32,
    /// Whether an object file's collision hulls are used as they are.
    pub file_hulls: FileHulls,
    /// Physics hulls with more vertices keep this many ([`crate::object::solid::simplify_hull`]).
    pub max_hull_vertices: u32,
    /// Warn when the physics shapes stand further than this from the sampled surface, or it
    /// from them, at the 95th percentile either way (m; the objects table's `physics_gap_m`).
    pub max_physics_gap_m: f32,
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
            mesh_hulls: MeshHulls::Decomposition,
            decomposition_concavity: 0.05,
            decomposition_resolution: 64,
            decomposition_max_hulls: 16,
            decomposition_max_triangles: 200_000,
            file_hulls: FileHulls::WhenTheyFit,
            max_hull_vertices: 256,
            max_physics_gap_m: 0.005,
        }
    }
}

impl ObjectParams {
    /// Checks every value's range; the message names the key (`object.*`).
    pub fn validate(&self) -> ParamResult {
        in_range("object.scale", self.scale, 1e-6, 1e3)?;
        if let Some(e) = self.target_extent_m {
            in_range("object.target_extent_m", e, 1e-3, 10.0)?;
        }
        in_range("object.voxel_m", self.voxel_m, 1e-4, 0.1)?;
        in_range("object.samples_per_voxel", self.samples_per_voxel, 0.1, 100.0)?;
        in_range("object.density_kg_m3", self.density_kg_m3, 1.0, 1e5)?;
        in_range(
            "object.decomposition_concavity",
            self.decomposition_concavity,
            1e-4,
            1.0,
        )?;
        in_range_int("object.decomposition_resolution", self.decomposition_resolution, 8, 256)?;
        in_range_int("object.decomposition_max_hulls", self.decomposition_max_hulls, 1, 256)?;
        in_range("object.max_physics_gap_m", self.max_physics_gap_m, 0.0, 10.0)?;
        in_range_int("object.max_hull_vertices", self.max_hull_vertices, 4, 1_000_000)?;
        in_range_int(
            "object.decomposition_max_triangles",
            self.decomposition_max_triangles,
            0,
            100_000_000,
        )
    }
}
