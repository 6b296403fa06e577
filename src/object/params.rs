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

/// Where the object frame's origin is (`object.origin`): every stored position, the side split
/// and the exports are in that frame. Physics always simulates about the true centre of mass.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ObjectOrigin {
    /// The centre of mass (DESIGN.md: volume centroid when watertight, else area centroid).
    #[default]
    CentreOfMass,
    /// The mesh file's origin (after scaling): the frame of the published code's dataset and
    /// metrics.
    FileOrigin,
    /// The mesh file's origin lifted so the object's lowest point is at z = 0: the published
    /// sampler's frame (the object stands on the plane z = 0).
    FileOriginLifted,
}

/// How the object is turned about z before the side split (`object.align_long_axis`): `false`,
/// `true` (a continuous yaw) or `"quarter_turn"` (the published code's 0 or 90 degrees).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LongAxisAlignment {
    /// Not turned (`false`).
    #[default]
    Off,
    /// Turned by the yaw that brings the major axis of the surface's horizontal spread onto y
    /// (`true`).
    Continuous,
    /// Turned by 90 degrees when the bounding box is longer along x than along y, else not at
    /// all (`"quarter_turn"`): the published code's `if size[0] > size[1]: rot_z(pi / 2)`.
    QuarterTurn,
}

impl Serialize for LongAxisAlignment {
    /// As written in a schedule: `false`, `true` or `"quarter_turn"`, so settings recorded
    /// before the quarter turn existed read the same.
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            LongAxisAlignment::Off => s.serialize_bool(false),
            LongAxisAlignment::Continuous => s.serialize_bool(true),
            LongAxisAlignment::QuarterTurn => s.serialize_str("quarter_turn"),
        }
    }
}

impl<'de> Deserialize<'de> for LongAxisAlignment {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Written {
            Flag(bool),
            Name(String),
        }
        match Written::deserialize(d)? {
            Written::Flag(false) => Ok(LongAxisAlignment::Off),
            Written::Flag(true) => Ok(LongAxisAlignment::Continuous),
            Written::Name(n) if n == "quarter_turn" => Ok(LongAxisAlignment::QuarterTurn),
            Written::Name(n) => Err(serde::de::Error::custom(format!(
                "`object.align_long_axis` must be false, true or \"quarter_turn\", got \"{n}\""
            ))),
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
    /// Where the object frame's origin is.
    pub origin: ObjectOrigin,
    /// Turn the object about z so its longer horizontal side lies along y, before the side
    /// split: `true` by a continuous yaw, `"quarter_turn"` by 0 or 90 degrees as the published
    /// code does.
    pub align_long_axis: LongAxisAlignment,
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
    /// Decomposition: while the parts stand off the sampled surface by more than
    /// `max_physics_gap_m`, decompose again up to this many times, each finer
    /// ([`ObjectParams::refined_decomposition`]), and keep the closest fit. V-HACD's fit does
    /// not improve steadily with finer settings, so the fit of every try is measured.
    pub decomposition_refinements: u32,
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
            origin: ObjectOrigin::CentreOfMass,
            align_long_axis: LongAxisAlignment::Off,
            sample_geometry: SampleGeometry::Visual,
            mesh_hulls: MeshHulls::Decomposition,
            decomposition_concavity: 0.05,
            decomposition_resolution: 64,
            decomposition_max_hulls: 16,
            decomposition_max_triangles: 200_000,
            decomposition_refinements: 0,
            file_hulls: FileHulls::WhenTheyFit,
            max_hull_vertices: 256,
            max_physics_gap_m: 0.005,
        }
    }
}

/// One V-HACD decomposition's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DecompositionSettings {
    pub concavity: f32,
    pub resolution: u32,
    pub max_hulls: u32,
}

impl ObjectParams {
    /// The decomposition of refinement `round` (0: the configured one): each round cuts the
    /// concavity by 10, raises the resolution by half and doubles the parts, within the keys'
    /// ranges. Round 1 of the defaults is resolution 96, 32 parts, concavity 0.005.
    pub fn refined_decomposition(&self, round: u32) -> DecompositionSettings {
        let k = round as i32;
        DecompositionSettings {
            concavity: (self.decomposition_concavity / 10f32.powi(k)).max(1e-4),
            resolution: ((self.decomposition_resolution as f32 * 1.5f32.powi(k)).round() as u32).min(256),
            max_hulls: self.decomposition_max_hulls.saturating_mul(1 << round.min(8)).min(256),
        }
    }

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
        in_range_int("object.decomposition_refinements", self.decomposition_refinements, 0, 4)?;
        in_range_int("object.max_hull_vertices", self.max_hull_vertices, 4, 1_000_000)?;
        in_range_int(
            "object.decomposition_max_triangles",
            self.decomposition_max_triangles,
            0,
            100_000_000,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Result<ObjectParams, toml::de::Error> {
        toml::from_str(text)
    }

    /// Each refinement round cuts the concavity by 10, raises the resolution by half and
    /// doubles the parts, within the keys' ranges.
    #[test]
    fn refinement_rounds_decompose_more_finely_within_the_ranges() {
        let p = ObjectParams::default();
        let round = |k| p.refined_decomposition(k);
        assert_eq!(
            round(0),
            DecompositionSettings {
                concavity: 0.05,
                resolution: 64,
                max_hulls: 16
            }
        );
        let one = round(1);
        assert!((one.concavity - 0.005).abs() < 1e-7, "{one:?}");
        assert_eq!((one.resolution, one.max_hulls), (96, 32));
        let far = round(4);
        assert!((far.concavity - 1e-4).abs() < 1e-9, "{far:?}");
        assert_eq!((far.resolution, far.max_hulls), (256, 256));
        let far = ObjectParams {
            decomposition_refinements: 4,
            ..p.clone()
        };
        assert!(far.validate().is_ok());
        let too_many = ObjectParams {
            decomposition_refinements: 5,
            ..p
        };
        assert!(too_many
            .validate()
            .unwrap_err()
            .to_string()
            .contains("object.decomposition_refinements"));
    }

    /// The two values a schedule could write before the quarter turn still read, and read back
    /// as written.
    #[test]
    fn align_long_axis_reads_booleans_and_the_quarter_turn() {
        for (text, want) in [
            ("false", LongAxisAlignment::Off),
            ("true", LongAxisAlignment::Continuous),
            ("\"quarter_turn\"", LongAxisAlignment::QuarterTurn),
        ] {
            let p = read(&format!("align_long_axis = {text}")).unwrap();
            assert_eq!(p.align_long_axis, want, "{text}");
            assert_eq!(
                toml::to_string(&p)
                    .unwrap()
                    .contains(&format!("align_long_axis = {text}")),
                true
            );
        }
        let err = read("align_long_axis = \"half_turn\"").unwrap_err().to_string();
        assert!(
            err.contains("object.align_long_axis") && err.contains("half_turn"),
            "{err}"
        );
    }

    #[test]
    fn origin_reads_its_three_names() {
        for (name, want) in [
            ("centre_of_mass", ObjectOrigin::CentreOfMass),
            ("file_origin", ObjectOrigin::FileOrigin),
            ("file_origin_lifted", ObjectOrigin::FileOriginLifted),
        ] {
            assert_eq!(read(&format!("origin = \"{name}\"")).unwrap().origin, want, "{name}");
        }
        assert!(read("origin = \"centroid\"").is_err());
    }
}
