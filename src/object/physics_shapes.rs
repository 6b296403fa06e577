//! An object's physics shapes: the file's collision hulls or the mesh's own (a V-HACD
//! decomposition, refined while it stands off the surface, or the convex hull), chosen by how
//! closely they fit the sampled surface, and the warning when none fits.

use super::cloud::PointCloud;
use super::mesh::TriMesh;
use super::solid::{simplify_hull, surface_fit, ObjectSolid, SurfaceFit};
use crate::math::Vec3;
use crate::object::params::{DecompositionSettings, FileHulls, MeshHulls, ObjectParams};
use std::collections::HashMap;

/// Meshes with more vertices than this get their default physics hull from a voxel-thinned
/// vertex set, so the hull costs time linear in the mesh, not a hull of millions of points.
const HULL_THIN_ABOVE_VERTICES: usize = 100_000;

/// Physics-surface gaps are measured up to this far (m); a larger one is reported as this.
const MAX_GAP_M: f32 = 0.1;

/// How closely `solid` hugs the surface, its boundary sampled at twice the cloud's voxel.
pub(super) fn physics_fit(
    solid: &ObjectSolid,
    mesh: &TriMesh,
    cloud: &PointCloud,
    params: &ObjectParams,
) -> SurfaceFit {
    surface_fit(solid, mesh, cloud, 2.0 * params.voxel_m, MAX_GAP_M)
}

/// Where an object's physics shapes came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShapesSource {
    /// The collision hulls the object file ships.
    File,
    /// A V-HACD decomposition of the closed mesh (`object.mesh_hulls = "decomposition"`).
    Decomposition,
    /// The decomposition of this refinement round (`object.decomposition_refinements`), which
    /// fitted the surface more closely than the configured one.
    Refined(u32),
    /// The mesh's convex hull, for the reason given.
    ConvexHull(WholeHull),
    /// The shape `shake_test.object_shape` asks the shake test to simulate.
    ShakeTest,
}

/// Why an object's physics shape is its mesh's convex hull.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WholeHull {
    /// `object.mesh_hulls = "convex_hull"`.
    Asked,
    /// The mesh is not closed, so it cannot be decomposed.
    OpenMesh,
    /// The mesh has more triangles than `object.decomposition_max_triangles`.
    TooManyTriangles,
    /// The decomposition gave one part.
    OnePart,
}

/// What would bring shapes from `source` closer to the surface.
pub(super) fn gap_advice(source: ShapesSource, params: &ObjectParams) -> String {
    match source {
        ShapesSource::File => match params.file_hulls {
            FileHulls::Always => "ship tighter collision hulls with the object, or set `object.file_hulls = \"when_they_fit\"` to use the mesh's own where those fit more closely".to_string(),
            FileHulls::WhenTheyFit => "ship tighter collision hulls with the object (the mesh's own fit no more closely)".to_string(),
        },
        ShapesSource::Decomposition | ShapesSource::Refined(_) | ShapesSource::ConvexHull(WholeHull::OnePart) => {
            let rounds = match params.decomposition_refinements {
                0 => "`object.decomposition_refinements` tries finer ones and keeps the closest".to_string(),
                n => {
                    let tried = params.refined_decomposition(n);
                    format!(
                        "{n} finer decomposition(s) were tried (`object.decomposition_refinements`), down to concavity {}, resolution {} and {} parts",
                        // Six decimals without trailing zeros: a concavity of 0.9 / 10 prints 0.09.
                        format!("{:.6}", tried.concavity).trim_end_matches('0'),
                        tried.resolution,
                        tried.max_hulls
                    )
                }
            };
            format!(
                "decompose it more finely (lower `object.decomposition_concavity` from {} or raise `object.decomposition_resolution` from {}; `object.decomposition_max_hulls` = {} caps the parts; {rounds}), or ship tight collision hulls with the object",
                params.decomposition_concavity, params.decomposition_resolution, params.decomposition_max_hulls,
            )
        }
        ShapesSource::ConvexHull(WholeHull::Asked) => {
            "set `object.mesh_hulls = \"decomposition\"`, or ship tight collision hulls with the object".to_string()
        }
        ShapesSource::ConvexHull(WholeHull::OpenMesh) => {
            "the mesh is not closed, so it cannot be decomposed and its physics shape is its convex hull: close it (and keep `object.mesh_hulls = \"decomposition\"`), or ship tight collision hulls with the object".to_string()
        }
        ShapesSource::ConvexHull(WholeHull::TooManyTriangles) => format!(
            "raise `object.decomposition_max_triangles` from {} or simplify the mesh, so that it is decomposed, or ship tight collision hulls with the object",
            params.decomposition_max_triangles
        ),
        ShapesSource::ShakeTest => {
            "`shake_test.object_shape = \"convex_hull\"` simulates the whole mesh's hull; set it to \"hulls\"".to_string()
        }
    }
}

/// The warning for physics shapes standing further off the surface than
/// `object.max_physics_gap_m`, if they do, with what would fix it for shapes from `source`.
pub(super) fn gap_warning(fit: &SurfaceFit, source: ShapesSource, params: &ObjectParams) -> Option<String> {
    (fit.gap_m() > params.max_physics_gap_m).then(|| {
        format!(
            "the physics shapes stand off the sampled surface by {:.1} mm at the 95th percentile (surface to shapes {:.1} mm, shapes to surface {:.1} mm), over `object.max_physics_gap_m` = {} m: grasps are held off the surface the metrics see; {}",
            1e3 * fit.gap_m(),
            1e3 * fit.surface_to_physics_p95_m,
            1e3 * fit.physics_to_surface_p95_m,
            params.max_physics_gap_m,
            gap_advice(source, params)
        )
    })
}

/// Physics hulls with their solid and its fit to the surface.
pub(super) struct PhysicsShapes {
    pub(super) hulls: Vec<Vec<Vec3>>,
    pub(super) solid: ObjectSolid,
    pub(super) fit: SurfaceFit,
    pub(super) source: ShapesSource,
}

impl PhysicsShapes {
    fn new(
        (hulls, source): (Vec<Vec<Vec3>>, ShapesSource),
        mesh: &TriMesh,
        cloud: &PointCloud,
        params: &ObjectParams,
    ) -> Self {
        let solid = ObjectSolid::new(&hulls);
        let fit = physics_fit(&solid, mesh, cloud, params);
        Self {
            hulls,
            solid,
            fit,
            source,
        }
    }
}

/// The object's physics shapes: the mesh's own hulls ([`mesh_hulls`], [`refined`] while
/// they stand off the surface) when the file ships none; else the file's, unless
/// `object.file_hulls = "when_they_fit"` and they stand off the sampled surface by more than
/// `object.max_physics_gap_m` while the mesh's own fit it more closely: then those, with a
/// warning. Scans' wrappers often ship a few coarse parts, made at
/// another scale or from another mesh.
pub(super) fn physics_shapes(
    file: Vec<Vec<Vec3>>,
    mesh: &TriMesh,
    watertight: bool,
    cloud: &PointCloud,
    params: &ObjectParams,
    warnings: &mut Vec<String>,
) -> PhysicsShapes {
    let own = |warnings: &mut Vec<String>| {
        let (hulls, source) = mesh_hulls(mesh, watertight, params, warnings);
        let shapes = PhysicsShapes::new((simplified(hulls, params), source), mesh, cloud, params);
        refined(shapes, mesh, cloud, params)
    };
    if file.is_empty() {
        return own(warnings);
    }
    let file = PhysicsShapes::new((simplified(file, params), ShapesSource::File), mesh, cloud, params);
    if params.file_hulls == FileHulls::Always || file.fit.gap_m() <= params.max_physics_gap_m {
        return file;
    }
    let mut own_warnings = Vec::new();
    let own = own(&mut own_warnings);
    if own.fit.gap_m() >= file.fit.gap_m() {
        return file;
    }
    warnings.extend(own_warnings);
    warnings.push(format!(
        "the file's {} collision hulls stand {:.1} mm off the sampled surface (95th percentile), over `object.max_physics_gap_m` = {} m; the mesh's own {} hull(s) fit within {:.1} mm and are used instead (`object.file_hulls = \"always\"` keeps the file's)",
        file.hulls.len(),
        1e3 * file.fit.gap_m(),
        params.max_physics_gap_m,
        own.hulls.len(),
        1e3 * own.fit.gap_m()
    ));
    own
}

/// Every hull cut to at most `object.max_hull_vertices` vertices.
fn simplified(hulls: Vec<Vec<Vec3>>, params: &ObjectParams) -> Vec<Vec<Vec3>> {
    let max = params.max_hull_vertices as usize;
    hulls
        .into_iter()
        .map(|h| if h.len() > max { simplify_hull(&h, max) } else { h })
        .collect()
}

/// The mesh's own physics hulls (for a file that ships none, or whose hulls stand off the
/// surface), as `object.mesh_hulls` asks: the parts
/// of parry's V-HACD decomposition (each the exact hull of its part's mesh vertices), or the
/// mesh's convex hull, which a convex mesh (one part) keeps. An open mesh has no inside to
/// decompose and keeps its convex hull; so does one over `object.decomposition_max_triangles`,
/// whose decomposition would take seconds, with a warning. The caller cuts them to
/// `object.max_hull_vertices` ([`simplified`]).
fn mesh_hulls(
    mesh: &TriMesh,
    watertight: bool,
    params: &ObjectParams,
    warnings: &mut Vec<String>,
) -> (Vec<Vec<Vec3>>, ShapesSource) {
    let convex_hull = |why| {
        (
            vec![hull_points(&mesh.vertices, params.voxel_m)],
            ShapesSource::ConvexHull(why),
        )
    };
    // An open mesh cannot be decomposed, whatever `mesh_hulls` asks: its warning says so.
    if !watertight {
        return convex_hull(WholeHull::OpenMesh);
    }
    if params.mesh_hulls == MeshHulls::ConvexHull {
        return convex_hull(WholeHull::Asked);
    }
    if mesh.triangles.len() > params.decomposition_max_triangles as usize {
        warnings.push(format!(
            "the mesh has {} triangles, over `object.decomposition_max_triangles` = {}, so its physics shape is its convex hull; raise the budget, simplify the mesh or ship collision hulls",
            mesh.triangles.len(),
            params.decomposition_max_triangles
        ));
        return convex_hull(WholeHull::TooManyTriangles);
    }
    let parts = decompose(mesh, params.refined_decomposition(0));
    // One part is the whole mesh: keep its own convex hull, as the convex_hull option gives.
    if parts.len() < 2 {
        return convex_hull(WholeHull::OnePart);
    }
    (parts, ShapesSource::Decomposition)
}

/// The parts of parry's V-HACD decomposition of a closed `mesh`, each the exact hull of its
/// part's mesh vertices.
fn decompose(mesh: &TriMesh, settings: DecompositionSettings) -> Vec<Vec<Vec3>> {
    use parry3d::transformation::vhacd::{VHACDParameters, VHACD};
    let vhacd = VHACDParameters {
        concavity: settings.concavity,
        resolution: settings.resolution,
        max_convex_hulls: settings.max_hulls,
        ..VHACDParameters::default()
    };
    VHACD::decompose(&vhacd, &mesh.vertices, &mesh.triangles, true)
        .compute_exact_convex_hulls(&mesh.vertices, &mesh.triangles)
        .into_iter()
        .map(|(vertices, _)| vertices)
        .filter(|vertices| vertices.len() >= 4)
        .collect()
}

/// `shapes`, or a finer decomposition of the closed `mesh` that fits the sampled surface more
/// closely: while the closest fit so far stands off by more than `object.max_physics_gap_m`,
/// decompose again at each of `object.decomposition_refinements` finer settings. Shapes that
/// are not the mesh's own decomposition (or its one part) are kept as they are.
fn refined(mut shapes: PhysicsShapes, mesh: &TriMesh, cloud: &PointCloud, params: &ObjectParams) -> PhysicsShapes {
    if !matches!(
        shapes.source,
        ShapesSource::Decomposition | ShapesSource::ConvexHull(WholeHull::OnePart)
    ) {
        return shapes;
    }
    let mut previous = params.refined_decomposition(0);
    for round in 1..=params.decomposition_refinements {
        let settings = params.refined_decomposition(round);
        // Past the keys' ranges a round repeats the last one's settings.
        if shapes.fit.gap_m() <= params.max_physics_gap_m || settings == previous {
            break;
        }
        previous = settings;
        // One part is the mesh's convex hull, or a fragment of it: round 0 tried the hull.
        let parts = decompose(mesh, settings);
        if parts.len() < 2 {
            continue;
        }
        let source = ShapesSource::Refined(round);
        let finer = PhysicsShapes::new((simplified(parts, params), source), mesh, cloud, params);
        if finer.fit.gap_m() < shapes.fit.gap_m() {
            shapes = finer;
        }
    }
    shapes
}

/// The vertices to build a default physics hull from: all of them for an ordinary mesh; for a
/// huge one, the vertex farthest from the centre in each `voxel` cell (one pass, linear), which
/// moves the hull by at most a cell.
fn hull_points(vertices: &[Vec3], voxel: f32) -> Vec<Vec3> {
    if vertices.len() <= HULL_THIN_ABOVE_VERTICES {
        return vertices.to_vec();
    }
    let mut kept: HashMap<[i32; 3], Vec3> = HashMap::new();
    for &v in vertices {
        let key = (v / voxel).floor().as_ivec3().to_array();
        let best = kept.entry(key).or_insert(v);
        if v.length_squared() > best.length_squared() {
            *best = v;
        }
    }
    let mut points: Vec<(_, Vec3)> = kept.into_iter().collect();
    points.sort_unstable_by_key(|(k, _)| *k);
    points.into_iter().map(|(_, v)| v).collect()
}
