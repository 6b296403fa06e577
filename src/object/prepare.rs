//! Stage 1 as pure functions: scale, move the origin (the centre of mass, or the file's
//! origin as the published code keeps it), turn, sample the surface.

use super::cloud::PointCloud;
use super::load::LoadedObject;
use super::mesh::TriMesh;
use super::physics_shapes::{gap_warning, physics_fit, physics_shapes, PhysicsShapes};
pub use super::physics_shapes::{ShapesSource, WholeHull};
use super::solid::{ObjectSolid, SurfaceFit};
use crate::error::{Error, Result};
use crate::math::Vec3;
use crate::object::params::{LongAxisAlignment, ObjectOrigin, ObjectParams};
use crate::params::RunLimits;
use rand::{Rng, SeedableRng};
use std::collections::HashMap;

/// An object ready for grasping, in the object frame: origin where `object.origin` puts it
/// (by default the centre of mass), turned by `aligned_yaw_rad` about z.
#[derive(Debug)]
pub struct PreparedObject {
    pub id: String,
    pub mesh: TriMesh,
    pub cloud: PointCloud,
    /// Convex hulls for physics, object frame: the file's, or the mesh's own (its V-HACD parts
    /// or its convex hull) where the file ships none or the file's stand off the surface
    /// ([`ShapesSource`] says which).
    pub hulls: Vec<Vec<Vec3>>,
    /// The physics shapes as convex solids, for exact penetration depths: `hulls` unless the
    /// shake test simulates another shape ([`PreparedObject::set_physics_shapes`]).
    pub solid: ObjectSolid,
    /// How closely `solid` hugs the sampled surface.
    pub physics_fit: SurfaceFit,
    /// Where the physics shapes came from (what a gap warning advises changing).
    pub physics_source: ShapesSource,
    pub mass_kg: f32,
    /// Scale factor applied to the file's coordinates.
    pub scale: f32,
    pub watertight: bool,
    /// Where the centre of mass lies in the scaled file frame.
    pub centre_of_mass_file_frame: Vec3,
    /// Where the centre of mass lies in the object frame: zero when `object.origin` is the
    /// centre of mass. Physics simulates about it, and the metrics take their moment arms about
    /// it unless `metrics.moment_origin = "frame_origin"`.
    pub centre_of_mass: Vec3,
    /// Turn about z applied about the origin (`object.align_long_axis`), rad; 0 when not aligned.
    pub aligned_yaw_rad: f32,
    pub extent_m: Vec3,
    pub volume_m3: f32,
    /// What looks wrong but does not stop the run (a size that suggests millimetres, no volume).
    pub warnings: Vec<String>,
}

impl PreparedObject {
    /// Measures penetration, and the fit to the surface, against these convex pieces (object
    /// frame) instead of `hulls`: the shapes the shake test simulates when they differ.
    /// The gap warning of the shapes they replace, which the shake test no longer simulates,
    /// is dropped.
    pub fn set_physics_shapes(&mut self, hulls_object_frame: &[Vec<Vec3>], params: &ObjectParams) {
        let replaced = gap_warning(&self.physics_fit, self.physics_source, params);
        self.warnings.retain(|w| Some(w) != replaced.as_ref());
        self.solid = ObjectSolid::new(hulls_object_frame);
        self.physics_fit = physics_fit(&self.solid, &self.mesh, &self.cloud, params);
        self.physics_source = ShapesSource::ShakeTest;
        self.warnings
            .extend(gap_warning(&self.physics_fit, self.physics_source, params));
    }
}

/// Longest side beyond which an object is taken for a unit mistake and warned about (m).
pub const WARN_EXTENT_ABOVE_M: f32 = 5.0;
/// Longest side below which an object is warned about as too small to grasp (m).
pub const WARN_EXTENT_BELOW_M: f32 = 0.01;

/// Scales, centres and samples `loaded` within the default budgets; `seed` drives sampling.
pub fn prepare_object(loaded: LoadedObject, params: &ObjectParams, seed: u64) -> Result<PreparedObject> {
    prepare_object_within(loaded, params, &RunLimits::default(), seed)
}

/// Scales, centres and samples `loaded`, refusing an object whose mesh or cloud would exceed
/// `limits` before anything is allocated for it; `seed` drives the surface sampling.
pub fn prepare_object_within(
    loaded: LoadedObject,
    params: &ObjectParams,
    limits: &RunLimits,
    seed: u64,
) -> Result<PreparedObject> {
    let LoadedObject {
        id,
        mut mesh,
        mut hulls,
        mass_kg,
        ..
    } = loaded;
    let fail = |message: String| Error::Object {
        object: id.clone(),
        message,
    };
    let (scale, extent) = object_scale(&mesh, params, limits).map_err(&fail)?;
    let mut warnings: Vec<String> = extent_warning(extent).into_iter().collect();
    move_object(&mut mesh, &mut hulls, |v| v * scale);
    let watertight = mesh.is_watertight();
    if watertight && mesh.signed_volume() < 0.0 {
        for t in &mut mesh.triangles {
            t.swap(1, 2);
        }
    }
    let centre = if watertight { mesh.volume_centroid() } else { None }
        .or_else(|| mesh.area_centroid())
        .filter(|c| c.is_finite())
        .ok_or_else(|| fail("mesh has zero area".into()))?;
    let origin = match params.origin {
        ObjectOrigin::CentreOfMass => centre,
        ObjectOrigin::FileOrigin | ObjectOrigin::FileOriginLifted => Vec3::ZERO,
    };
    if origin != Vec3::ZERO {
        move_object(&mut mesh, &mut hulls, |v| v - origin);
    }
    let aligned_yaw_rad = match params.align_long_axis {
        LongAxisAlignment::Off => 0.0,
        LongAxisAlignment::Continuous => long_axis_yaw(&mesh),
        LongAxisAlignment::QuarterTurn => quarter_turn_yaw(&mesh),
    };
    let turn = crate::math::Quat::from_rotation_z(aligned_yaw_rad);
    if aligned_yaw_rad != 0.0 {
        move_object(&mut mesh, &mut hulls, |v| turn * v);
    }
    let lift = match params.origin {
        ObjectOrigin::FileOriginLifted => Vec3::new(0.0, 0.0, -mesh.bounds().expect("non-empty").0.z),
        ObjectOrigin::CentreOfMass | ObjectOrigin::FileOrigin => Vec3::ZERO,
    };
    if lift != Vec3::ZERO {
        move_object(&mut mesh, &mut hulls, |v| v + lift);
    }
    let centre_of_mass = turn * (centre - origin) + lift;
    let (points, normals) = sample_surface(&mesh, params.voxel_m, params.samples_per_voxel, seed);
    if points.is_empty() {
        return Err(fail(format!(
            "surface sampling produced no points ({:.3} m^2 of surface at `object.voxel_m` = {}); check `object.units`, `object.scale` and `object.voxel_m`",
            mesh.area(),
            params.voxel_m
        )));
    }
    let cloud = PointCloud::new(points, normals);
    let PhysicsShapes {
        hulls,
        solid,
        fit,
        source,
    } = physics_shapes(hulls, &mesh, watertight, &cloud, params, &mut warnings);
    warnings.extend(gap_warning(&fit, source, params));
    let volume_m3 = if watertight {
        mesh.signed_volume() as f32
    } else {
        hulls_volume(&hulls)
    };
    if volume_m3 < 1e-12 {
        warnings.push("the object encloses no volume (a flat sheet or a single triangle); no grasp can hold it".into());
    }
    let mass_kg = mass_kg.unwrap_or(params.density_kg_m3 * volume_m3.max(1e-9));
    let (lo, hi) = mesh.bounds().expect("non-empty");
    Ok(PreparedObject {
        id,
        cloud,
        solid,
        physics_fit: fit,
        physics_source: source,
        mesh,
        hulls,
        mass_kg,
        scale,
        watertight,
        centre_of_mass_file_frame: centre,
        centre_of_mass,
        aligned_yaw_rad,
        extent_m: hi - lo,
        volume_m3,
        warnings,
    })
}

/// The scale factor from the file's coordinates to metres and the longest side it gives (m),
/// after checking the mesh against the triangle and cloud budgets.
fn object_scale(mesh: &TriMesh, params: &ObjectParams, limits: &RunLimits) -> std::result::Result<(f32, f32), String> {
    if mesh.triangles.len() as u64 > limits.max_triangles {
        return Err(format!(
            "{} triangles exceed `run.max_triangles` = {}; simplify the mesh or raise the budget",
            mesh.triangles.len(),
            limits.max_triangles
        ));
    }
    let (lo, hi) = mesh.bounds().ok_or_else(|| "mesh has no vertices".to_string())?;
    let longest = (hi - lo).max_element();
    if !(longest.is_finite() && longest > 0.0) {
        return Err(format!("mesh has zero or non-finite extent ({longest})"));
    }
    let scale = params
        .target_extent_m
        .map_or(params.units.metres() * params.scale, |t| t / longest);
    let extent = longest * scale;
    if !(scale.is_finite() && scale > 0.0 && extent.is_finite()) {
        return Err(format!("scale {scale} gives an extent of {extent} m"));
    }
    check_cloud_budget(mesh, scale, extent, params, limits)?;
    Ok((scale, extent))
}

/// A warning when the longest side `extent` (m) suggests a unit mistake or is too small to grasp.
fn extent_warning(extent: f32) -> Option<String> {
    if extent > WARN_EXTENT_ABOVE_M {
        Some(format!(
            "longest side is {extent:.1} m; if the file is in millimetres set `object.units = \"mm\"`"
        ))
    } else if extent < WARN_EXTENT_BELOW_M {
        Some(format!(
            "longest side is {:.1} mm, smaller than any hand can enclose; check `object.units` and `object.scale`",
            extent * 1000.0
        ))
    } else {
        None
    }
}

/// Applies `f` to every vertex of the mesh and of the physics hulls.
fn move_object(mesh: &mut TriMesh, hulls: &mut [Vec<Vec3>], f: impl Fn(Vec3) -> Vec3) {
    mesh.map_vertices(&f);
    for v in hulls.iter_mut().flatten() {
        *v = f(*v);
    }
}

/// The turn about z that brings the mesh's longer horizontal direction onto y: the major axis
/// of the area-weighted covariance of the triangle centroids' x and y.
pub fn long_axis_yaw(mesh: &TriMesh) -> f32 {
    // Exact area moments: over a triangle, the integral of x x^T is (A / 12) (sum v v^T + s s^T)
    // with s the sum of the vertices, and the integral of x is A s / 3.
    let (mut area, mut first, mut second) = (0.0f64, glam::DVec2::ZERO, [0.0f64; 3]);
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| mesh.vertices[i as usize].as_dvec3());
        let w = 0.5 * (b - a).cross(c - a).length();
        let (v, sum) = ([a.truncate(), b.truncate(), c.truncate()], (a + b + c).truncate());
        area += w;
        first += w * sum / 3.0;
        let moment = |f: fn(glam::DVec2) -> f64| w / 12.0 * (v.iter().map(|&p| f(p)).sum::<f64>() + f(sum));
        second[0] += moment(|p| p.x * p.x);
        second[1] += moment(|p| p.y * p.y);
        second[2] += moment(|p| p.x * p.y);
    }
    if area <= 0.0 {
        return 0.0;
    }
    let m = first / area;
    let (cxx, cyy, cxy) = (
        second[0] / area - m.x * m.x,
        second[1] / area - m.y * m.y,
        second[2] / area - m.x * m.y,
    );
    let major = 0.5 * (2.0 * cxy).atan2(cxx - cyy);
    let mut yaw = std::f64::consts::FRAC_PI_2 - major;
    if yaw > std::f64::consts::FRAC_PI_2 {
        yaw -= std::f64::consts::PI;
    }
    yaw as f32
}

/// The published code's alignment: a quarter turn (+90 degrees about z) when the bounding box
/// is longer along x than along y, else none, so the longer horizontal side lies along y.
pub fn quarter_turn_yaw(mesh: &TriMesh) -> f32 {
    match mesh.bounds() {
        Some((lo, hi)) if hi.x - lo.x > hi.y - lo.y => std::f32::consts::FRAC_PI_2,
        _ => 0.0,
    }
}

/// Refuses an object whose surface at `scale` implies more cloud points (area / voxel^2) than
/// `run.max_cloud_points`; runs in one pass over the triangles and allocates nothing.
fn check_cloud_budget(
    mesh: &TriMesh,
    scale: f32,
    extent: f32,
    params: &ObjectParams,
    limits: &RunLimits,
) -> Result<(), String> {
    let area = mesh.area() as f64 * (scale as f64).powi(2);
    if !area.is_finite() {
        return Err(format!("surface area at scale {scale} is not finite"));
    }
    let voxel = params.voxel_m as f64;
    let points = area / (voxel * voxel);
    if points <= limits.max_cloud_points as f64 {
        return Ok(());
    }
    let hint = if extent > WARN_EXTENT_ABOVE_M {
        "; if the file is in millimetres set `object.units = \"mm\"`"
    } else {
        ""
    };
    Err(format!(
        "{extent:.3} m across with {area:.3} m^2 of surface: at `object.voxel_m` = {voxel} that is about {points:.0} cloud points, \
         over `run.max_cloud_points` = {}{hint}; otherwise raise `object.voxel_m` or the budget",
        limits.max_cloud_points
    ))
}

/// Total volume of the convex hulls (their overlap counted twice).
fn hulls_volume(hulls: &[Vec<Vec3>]) -> f32 {
    hulls
        .iter()
        .filter_map(|h| parry3d::shape::ConvexPolyhedron::from_convex_hull(h))
        .map(|c| {
            use parry3d::shape::Shape;
            c.mass_properties(1.0).mass()
        })
        .sum()
}

/// Area-weighted random surface samples with outward normals, then one sample kept per voxel
/// (the first drawn), so the cloud's density is uniform and independent of the tessellation.
pub fn sample_surface(mesh: &TriMesh, voxel: f32, samples_per_voxel: f32, seed: u64) -> (Vec<Vec3>, Vec<Vec3>) {
    let mut cumulative = Vec::with_capacity(mesh.triangles.len());
    let mut total = 0.0f64;
    for t in 0..mesh.triangles.len() {
        total += 0.5 * mesh.scaled_normal(t).length() as f64;
        cumulative.push(total);
    }
    if total <= 0.0 {
        return (Vec::new(), Vec::new());
    }
    let count = ((total / (voxel as f64 * voxel as f64)) * samples_per_voxel as f64).ceil() as usize;
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let mut seen: HashMap<[i32; 3], ()> = HashMap::with_capacity((count / 2).min(1 << 20));
    let (mut points, mut normals) = (Vec::new(), Vec::new());
    for _ in 0..count {
        let u = rng.random::<f64>() * total;
        let t = cumulative.partition_point(|&c| c < u).min(cumulative.len() - 1);
        let [a, b, c] = mesh.corners(t);
        let (mut r1, mut r2) = (rng.random::<f32>(), rng.random::<f32>());
        if r1 + r2 > 1.0 {
            r1 = 1.0 - r1;
            r2 = 1.0 - r2;
        }
        let p = a + r1 * (b - a) + r2 * (c - a);
        let n = mesh.scaled_normal(t);
        if n.length_squared() == 0.0 {
            continue;
        }
        let key = (p / voxel).floor().as_ivec3().to_array();
        if seen.insert(key, ()).is_none() {
            points.push(p);
            normals.push(n.normalize());
        }
    }
    (points, normals)
}

#[cfg(test)]
mod tests {

    #[test]
    fn long_axis_yaw_turns_the_longer_horizontal_side_onto_y() {
        // A flat 0.4 x 0.1 rectangle turned 30 deg about z: its long side must end on y.
        for angle in [0.0f32, 0.5236, -1.2, 1.5708] {
            let turn = crate::math::Quat::from_rotation_z(angle);
            let corners = [(-0.2, -0.05), (0.2, -0.05), (0.2, 0.05), (-0.2, 0.05)];
            let mesh = TriMesh {
                vertices: corners.iter().map(|&(x, y)| turn * Vec3::new(x, y, 0.0)).collect(),
                triangles: vec![[0, 1, 2], [0, 2, 3]],
            };
            let yaw = long_axis_yaw(&mesh);
            let long_side = crate::math::Quat::from_rotation_z(yaw) * (turn * Vec3::X);
            assert!(
                long_side.y.abs() > 0.999,
                "angle {angle}: long side {long_side:?} after yaw {yaw}"
            );
            assert!(
                yaw.abs() <= std::f32::consts::FRAC_PI_2 + 1e-6,
                "angle {angle}: yaw {yaw}"
            );
        }
    }

    use super::*;
    use crate::object::mesh::tests::unit_cube;
    use crate::object::params::{FileHulls, MeshHulls};
    use crate::object::physics_shapes::gap_advice;

    /// A box longer along x turns a quarter; one longer along y, or square, does not.
    #[test]
    fn quarter_turn_turns_only_a_box_longer_along_x() {
        let turn = |size: Vec3| quarter_turn_yaw(&box_mesh(Vec3::ZERO, size));
        assert_eq!(
            turn(Vec3::new(0.2, 0.1, 0.1)),
            std::f32::consts::FRAC_PI_2,
            "longer along x"
        );
        assert_eq!(turn(Vec3::new(0.1, 0.2, 0.1)), 0.0, "longer along y");
        assert_eq!(turn(Vec3::new(0.1, 0.1, 0.3)), 0.0, "square footprint");
    }

    /// A 0.2 x 0.1 x 0.1 box whose centre is at (0.3, 0, 0.1) in its file. The centre of mass
    /// origin puts the centre at 0; the file origin keeps it at (0.3, 0, 0.1), a quarter turn
    /// carries it to (0, 0.3, 0.1) and the long side onto y; lifted, the bottom face (z = 0.05
    /// in the file) goes to z = 0, so the centre sits at z = 0.05.
    #[test]
    fn origins_and_quarter_turn_place_the_centre_of_mass_where_the_frame_says() {
        let file = || loaded(box_mesh(Vec3::new(0.3, 0.0, 0.1), Vec3::new(0.2, 0.1, 0.1)));
        let cases = [
            (ObjectOrigin::CentreOfMass, LongAxisAlignment::Off, Vec3::ZERO),
            (
                ObjectOrigin::FileOrigin,
                LongAxisAlignment::Off,
                Vec3::new(0.3, 0.0, 0.1),
            ),
            (
                ObjectOrigin::FileOrigin,
                LongAxisAlignment::QuarterTurn,
                Vec3::new(0.0, 0.3, 0.1),
            ),
            (
                ObjectOrigin::FileOriginLifted,
                LongAxisAlignment::QuarterTurn,
                Vec3::new(0.0, 0.3, 0.05),
            ),
        ];
        for (origin, align, com) in cases {
            let params = ObjectParams {
                origin,
                align_long_axis: align,
                ..ObjectParams::default()
            };
            let o = prepare_object(file(), &params, 1).unwrap();
            assert!(
                (o.centre_of_mass - com).length() < 1e-5,
                "{origin:?} {align:?}: {:?}",
                o.centre_of_mass
            );
            let (lo, hi) = o.mesh.bounds().unwrap();
            let mid = 0.5 * (lo + hi);
            assert!((mid - com).length() < 1e-5, "{origin:?} {align:?}: box centre {mid:?}");
            let long_on_y = align == LongAxisAlignment::QuarterTurn;
            assert_eq!(
                hi.y - lo.y > hi.x - lo.x,
                long_on_y,
                "{origin:?} {align:?}: extent {:?}",
                hi - lo
            );
            assert!(
                o.cloud.points.iter().all(|p| p.z >= lo.z - 1e-6),
                "cloud in the same frame"
            );
        }
    }

    fn loaded(mesh: TriMesh) -> LoadedObject {
        LoadedObject {
            id: "cube".into(),
            path: "cube.obj".into(),
            mesh,
            hulls: vec![],
            mass_kg: None,
        }
    }

    /// A closed box mesh of `size` centred at `centre`.
    fn box_mesh(centre: Vec3, size: Vec3) -> TriMesh {
        let mut mesh = unit_cube(Vec3::ZERO);
        mesh.vertices.iter_mut().for_each(|v| *v = centre + *v * size);
        mesh
    }

    /// A U: a 10 x 2 x 2 cm base and two 2 x 2 x 8 cm pillars, three closed boxes in one mesh.
    fn u_mesh() -> TriMesh {
        let mut mesh = box_mesh(Vec3::new(0.0, 0.0, 0.01), Vec3::new(0.10, 0.02, 0.02));
        for x in [-0.04, 0.04] {
            let pillar = box_mesh(Vec3::new(x, 0.0, 0.05), Vec3::new(0.02, 0.02, 0.08));
            let offset = mesh.vertices.len() as u32;
            mesh.vertices.extend(pillar.vertices);
            mesh.triangles
                .extend(pillar.triangles.iter().map(|t| t.map(|i| i + offset)));
        }
        mesh
    }

    /// Whether `point` lies inside any of `hulls`.
    fn inside_any(hulls: &[Vec<Vec3>], point: Vec3) -> bool {
        use parry3d::query::PointQuery;
        hulls.iter().any(|h| {
            parry3d::shape::ConvexPolyhedron::from_convex_hull(h).is_some_and(|c| c.contains_local_point(point))
        })
    }

    #[test]
    fn a_plain_concave_mesh_keeps_its_opening_in_the_physics_hulls() {
        // The gap between the pillars lies inside the U's convex hull but in no part of it.
        let mesh = u_mesh();
        let gap_file_frame = Vec3::new(0.0, 0.0, 0.06);
        let decomposed = prepare_object(loaded(mesh.clone()), &ObjectParams::default(), 1).unwrap();
        let gap = gap_file_frame - decomposed.centre_of_mass_file_frame;
        assert!(decomposed.hulls.len() >= 3, "{} hulls", decomposed.hulls.len());
        assert!(!inside_any(&decomposed.hulls, gap), "the gap is filled by a part");
        let pillar_inside = Vec3::new(0.04, 0.0, 0.07) - decomposed.centre_of_mass_file_frame;
        assert!(inside_any(&decomposed.hulls, pillar_inside), "a pillar is missing");
        let hull_params = ObjectParams {
            mesh_hulls: MeshHulls::ConvexHull,
            ..ObjectParams::default()
        };
        let one_hull = prepare_object(loaded(mesh.clone()), &hull_params, 1).unwrap();
        assert_eq!(one_hull.hulls.len(), 1);
        assert!(inside_any(&one_hull.hulls, gap), "the convex hull fills the gap");
        // Over the triangle budget: the convex hull, and a warning that names the budget.
        let small_budget = ObjectParams {
            decomposition_max_triangles: 10,
            ..ObjectParams::default()
        };
        let over_budget = prepare_object(loaded(mesh), &small_budget, 1).unwrap();
        assert_eq!(over_budget.hulls.len(), 1);
        assert!(
            over_budget
                .warnings
                .iter()
                .any(|w| w.contains("object.decomposition_max_triangles")),
            "{:?}",
            over_budget.warnings
        );
    }

    /// A coarse decomposition that fills the U's opening is refined until it fits (or the
    /// rounds run out), keeping the closest fit; without rounds it stays as configured.
    #[test]
    fn a_decomposition_that_stands_off_the_surface_is_refined() {
        let coarse = ObjectParams {
            decomposition_concavity: 0.9,
            decomposition_resolution: 16,
            decomposition_max_hulls: 1,
            decomposition_refinements: 0,
            ..ObjectParams::default()
        };
        let bound = coarse.max_physics_gap_m;
        let unrefined = prepare_object(loaded(u_mesh()), &coarse, 1).unwrap();
        assert_eq!(unrefined.physics_source, ShapesSource::ConvexHull(WholeHull::OnePart));
        assert!(unrefined.physics_fit.gap_m() > bound, "{:?}", unrefined.physics_fit);
        let with_rounds = |rounds| {
            let params = ObjectParams {
                decomposition_refinements: rounds,
                ..coarse.clone()
            };
            prepare_object(loaded(u_mesh()), &params, 1).unwrap()
        };
        let (one, two, three) = (with_rounds(1), with_rounds(2), with_rounds(3));
        assert_eq!(one.physics_source, ShapesSource::Refined(1));
        assert!(one.physics_fit.gap_m() < unrefined.physics_fit.gap_m());
        assert_eq!(two.physics_source, ShapesSource::Refined(2));
        assert!(two.physics_fit.gap_m() <= bound, "{:?}", two.physics_fit);
        let opening = Vec3::new(0.0, 0.0, 0.06) - two.centre_of_mass_file_frame;
        assert!(!inside_any(&two.hulls, opening), "the opening is filled by a part");
        // Once a fit is within the bound no further round runs.
        assert_eq!(three.physics_source, ShapesSource::Refined(2));
        assert_eq!(three.hulls, two.hulls);
        // The warning of a fit still over the bound says how far the rounds went.
        let strict = ObjectParams {
            max_physics_gap_m: 1e-4,
            ..coarse.clone()
        };
        let advice = gap_advice(
            ShapesSource::Refined(1),
            &ObjectParams {
                decomposition_refinements: 1,
                ..strict
            },
        );
        assert!(advice.contains("1 finer decomposition(s) were tried (`object.decomposition_refinements`), down to concavity 0.09, resolution 24 and 2 parts"), "{advice}");
    }

    /// A file's hulls that stand off the surface give way to the mesh's own where those fit,
    /// with a warning naming the option; hulls that fit, or `"always"`, are kept.
    #[test]
    fn a_files_hulls_are_used_only_while_they_fit_the_surface() {
        let mesh = box_mesh(Vec3::ZERO, Vec3::new(0.2, 0.1, 0.1));
        let with_hulls = |hulls: Vec<Vec<Vec3>>| LoadedObject {
            hulls,
            ..loaded(mesh.clone())
        };
        let fitting = mesh.vertices.clone();
        let fat: Vec<Vec3> = mesh.vertices.iter().map(|v| *v * 1.5).collect();
        let params = ObjectParams::default();
        let kept = prepare_object(with_hulls(vec![fitting.clone()]), &params, 1).unwrap();
        assert!(kept.warnings.is_empty(), "{:?}", kept.warnings);
        assert_eq!(kept.hulls.len(), 1);
        let replaced = prepare_object(with_hulls(vec![fat.clone()]), &params, 1).unwrap();
        assert!(
            replaced.warnings.iter().any(|w| w.contains("object.file_hulls")),
            "{:?}",
            replaced.warnings
        );
        let extent = |hulls: &[Vec<Vec3>]| hulls.iter().flatten().map(|v| v.x.abs()).fold(0.0f32, f32::max);
        assert!(
            (extent(&replaced.hulls) - 0.1).abs() < 1e-4,
            "the mesh's own hull: {}",
            extent(&replaced.hulls)
        );
        let always = ObjectParams {
            file_hulls: FileHulls::Always,
            ..ObjectParams::default()
        };
        let forced = prepare_object(with_hulls(vec![fat]), &always, 1).unwrap();
        assert!(
            (extent(&forced.hulls) - 0.15).abs() < 1e-4,
            "the file's hull: {}",
            extent(&forced.hulls)
        );
        assert!(
            !forced.warnings.iter().any(|w| w.contains("are used instead")),
            "{:?}",
            forced.warnings
        );
    }

    /// Physics shapes set after preparing (the shake test's `object_shape = "convex_hull"`)
    /// replace the prepared hulls' gap warning with their own: one warning, about the shapes
    /// simulated (regression: both were reported).
    #[test]
    fn new_physics_shapes_replace_the_gap_warning_of_the_old_ones() {
        let mesh = box_mesh(Vec3::ZERO, Vec3::new(0.2, 0.1, 0.1));
        let fat = |k: f32| -> Vec<Vec3> { mesh.vertices.iter().map(|v| *v * k).collect() };
        let params = ObjectParams {
            file_hulls: FileHulls::Always,
            ..ObjectParams::default()
        };
        let object = LoadedObject {
            hulls: vec![fat(1.5)],
            ..loaded(mesh.clone())
        };
        let mut prepared = prepare_object(object, &params, 1).unwrap();
        let gap_warnings = |o: &PreparedObject| -> Vec<String> {
            o.warnings
                .iter()
                .filter(|w| w.contains("stand off the sampled surface"))
                .cloned()
                .collect()
        };
        assert_eq!(gap_warnings(&prepared).len(), 1, "{:?}", prepared.warnings);
        prepared.set_physics_shapes(&[fat(1.2)], &params);
        let after = gap_warnings(&prepared);
        assert_eq!(after.len(), 1, "{after:?}");
        assert_eq!(
            Some(&after[0]),
            gap_warning(&prepared.physics_fit, prepared.physics_source, &params).as_ref()
        );
        prepared.set_physics_shapes(&[mesh.vertices.clone()], &params);
        assert!(gap_warnings(&prepared).is_empty(), "{:?}", prepared.warnings);
    }

    /// A U's convex hull fills the gap between its pillars; the gap warning names the fix that
    /// applies to where the shapes came from: decompose the mesh when the hull was asked for,
    /// close it when it is open, ship hulls when the file's are coarse.
    #[test]
    fn the_gap_warning_names_the_fix_for_where_the_shapes_came_from() {
        let mesh = u_mesh();
        let warned = |object: LoadedObject, params: &ObjectParams| -> (ShapesSource, String) {
            let prepared = prepare_object(object, params, 1).unwrap();
            let warning = prepared
                .warnings
                .iter()
                .find(|w| w.contains("stand off the sampled surface"))
                .cloned()
                .unwrap_or_else(|| panic!("no gap warning: {:?}", prepared.warnings));
            (prepared.physics_source, warning)
        };
        let asked = ObjectParams {
            mesh_hulls: MeshHulls::ConvexHull,
            ..ObjectParams::default()
        };
        let (source, warning) = warned(loaded(mesh.clone()), &asked);
        assert_eq!(source, ShapesSource::ConvexHull(WholeHull::Asked));
        assert!(warning.contains("`object.mesh_hulls = \"decomposition\"`"), "{warning}");
        let mut open = mesh.clone();
        open.triangles.truncate(open.triangles.len() - 2);
        let (source, warning) = warned(loaded(open.clone()), &ObjectParams::default());
        assert_eq!(source, ShapesSource::ConvexHull(WholeHull::OpenMesh));
        assert!(warning.contains("the mesh is not closed"), "{warning}");
        // Asking for the convex hull of an open mesh: decomposing would not help, closing would.
        let (source, _) = warned(loaded(open), &asked);
        assert_eq!(source, ShapesSource::ConvexHull(WholeHull::OpenMesh));
        let always = ObjectParams {
            file_hulls: FileHulls::Always,
            ..ObjectParams::default()
        };
        let fat_box: Vec<Vec3> = box_mesh(Vec3::new(0.0, 0.0, 0.05), Vec3::new(0.15, 0.03, 0.12)).vertices;
        let file = LoadedObject {
            hulls: vec![fat_box],
            ..loaded(mesh.clone())
        };
        let (source, warning) = warned(file, &always);
        assert_eq!(source, ShapesSource::File);
        assert!(warning.contains("ship tighter collision hulls"), "{warning}");
        let decomposed = prepare_object(loaded(mesh), &ObjectParams::default(), 1).unwrap();
        assert_eq!(decomposed.physics_source, ShapesSource::Decomposition);
        let advice = gap_advice(ShapesSource::Decomposition, &ObjectParams::default());
        assert!(
            advice.contains("`object.decomposition_concavity` from 0.05"),
            "{advice}"
        );
    }

    #[test]
    fn a_plain_convex_mesh_stays_one_hull_of_its_own_vertices() {
        let o = prepare_object(
            loaded(box_mesh(Vec3::ZERO, Vec3::new(0.2, 0.1, 0.05))),
            &ObjectParams::default(),
            1,
        )
        .unwrap();
        assert_eq!(o.hulls.len(), 1, "a box is one part");
        let mut corners: Vec<[i32; 3]> = o.hulls[0]
            .iter()
            .map(|v| (*v * Vec3::new(10.0, 20.0, 40.0)).round().as_ivec3().to_array())
            .collect();
        corners.sort_unstable();
        corners.dedup();
        assert_eq!(corners.len(), 8, "the hull holds the box's 8 corners: {:?}", o.hulls[0]);
    }

    #[test]
    fn target_extent_scales_and_centres() {
        let params = ObjectParams {
            target_extent_m: Some(0.4),
            voxel_m: 0.02,
            ..Default::default()
        };
        let o = prepare_object(loaded(unit_cube(Vec3::new(5.0, 0.0, 0.0))), &params, 1).unwrap();
        assert!((o.scale - 0.4).abs() < 1e-6);
        assert!(o.watertight);
        assert!(o.centre_of_mass_file_frame.distance(Vec3::new(2.0, 0.0, 0.0)) < 1e-4);
        let (lo, hi) = o.mesh.bounds().unwrap();
        assert!((lo + Vec3::splat(0.2)).length() < 1e-4 && (hi - Vec3::splat(0.2)).length() < 1e-4);
        assert!((o.volume_m3 - 0.064).abs() < 1e-5);
        assert!((o.mass_kg - 0.064 * 500.0).abs() < 1e-3);
    }

    #[test]
    fn samples_lie_on_the_surface_with_outward_normals_one_per_voxel() {
        let params = ObjectParams {
            voxel_m: 0.05,
            ..Default::default()
        };
        let o = prepare_object(loaded(unit_cube(Vec3::ZERO)), &params, 3).unwrap();
        let mut voxels = std::collections::HashSet::new();
        for (p, n) in o.cloud.points.iter().zip(&o.cloud.normals) {
            assert!((p.abs().max_element() - 0.5).abs() < 1e-5, "{p:?} off the surface");
            assert!(n.dot(*p) > 0.0, "normal {n:?} at {p:?} points inward");
            assert!(
                voxels.insert((*p / 0.05).floor().as_ivec3().to_array()),
                "two samples in one voxel"
            );
        }
        // 6 faces of 20 x 20 voxels: nearly all voxel cells touched.
        assert!(o.cloud.len() > 2000, "{} points", o.cloud.len());
    }

    #[test]
    fn inverted_winding_is_fixed_on_closed_meshes() {
        let mut cube = unit_cube(Vec3::ZERO);
        for t in &mut cube.triangles {
            t.swap(1, 2);
        }
        let o = prepare_object(loaded(cube), &ObjectParams::default(), 1).unwrap();
        assert!(o
            .cloud
            .points
            .iter()
            .zip(&o.cloud.normals)
            .all(|(p, n)| n.dot(*p) > 0.0));
    }

    #[test]
    fn open_scan_uses_area_centroid() {
        let mut cube = unit_cube(Vec3::ZERO);
        cube.triangles.truncate(10); // drop the +x face
        let o = prepare_object(loaded(cube), &ObjectParams::default(), 1).unwrap();
        assert!(!o.watertight);
        // Area centroid of five unit faces of the cube: shifted by -1/5 * 0.5 along x.
        assert!(
            (o.centre_of_mass_file_frame.x + 0.1).abs() < 1e-4,
            "{:?}",
            o.centre_of_mass_file_frame
        );
    }

    #[test]
    fn sampling_is_deterministic_per_seed() {
        let m = unit_cube(Vec3::ZERO);
        assert_eq!(sample_surface(&m, 0.05, 4.0, 9), sample_surface(&m, 0.05, 4.0, 9));
        assert_ne!(sample_surface(&m, 0.05, 4.0, 9).0, sample_surface(&m, 0.05, 4.0, 10).0);
    }

    fn assert_warns(o: &PreparedObject, text: &str) {
        assert!(
            o.warnings.iter().any(|w| w.contains(text)),
            "no `{text}` in {:?}",
            o.warnings
        );
    }

    fn cube_of_side(side: f32) -> TriMesh {
        let mut m = unit_cube(Vec3::ZERO);
        m.map_vertices(|v| v * side);
        m
    }

    /// Issue 12: a 100 mm box read as metres, a 1 km box and a 10 m box aborted on allocation
    /// or took a minute; each is refused before sampling, naming the budget.
    #[test]
    fn huge_objects_are_refused_before_allocation_naming_the_budget() {
        for (side, units_hint) in [(100.0, true), (1000.0, true), (10.0, true), (3.0, false)] {
            let params = ObjectParams {
                voxel_m: 0.001,
                ..Default::default()
            };
            let err = prepare_object(loaded(cube_of_side(side)), &params, 1)
                .err()
                .unwrap_or_else(|| panic!("{side} m box accepted"))
                .to_string();
            assert!(err.contains("run.max_cloud_points"), "{side} m: {err}");
            assert_eq!(err.contains("object.units = \"mm\""), units_hint, "{side} m: {err}");
        }
    }

    /// Issue 12: `object.scale = 1e9` panicked in hashbrown.
    #[test]
    fn huge_scale_is_refused_before_allocation() {
        let params = ObjectParams {
            scale: 1e9,
            ..Default::default()
        };
        let err = prepare_object(loaded(unit_cube(Vec3::ZERO)), &params, 1)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("run.max_cloud_points") || err.contains("not finite"),
            "{err}"
        );
    }

    #[test]
    fn millimetre_units_make_a_millimetre_mesh_the_right_size() {
        let params = ObjectParams {
            units: crate::object::params::Units::Mm,
            ..Default::default()
        };
        let o = prepare_object(loaded(cube_of_side(100.0)), &params, 1).unwrap();
        assert!((o.extent_m.max_element() - 0.1).abs() < 1e-5, "{:?}", o.extent_m);
        assert!(o.warnings.is_empty(), "{:?}", o.warnings);
    }

    /// Issue 12: objects whose size suggests millimetres ran silently.
    #[test]
    fn extent_over_five_metres_warns_about_millimetres() {
        let params = ObjectParams {
            voxel_m: 0.05,
            ..Default::default()
        };
        let o = prepare_object(loaded(cube_of_side(6.0)), &params, 1).unwrap();
        assert_warns(&o, "object.units");
    }

    /// Issue 12: a single triangle or a 1 mm object gave 0 pairs, exit 0 and no warning.
    #[test]
    fn single_triangle_and_millimetre_object_warn() {
        let params = ObjectParams {
            voxel_m: 0.0001,
            ..Default::default()
        };
        let tiny = prepare_object(loaded(cube_of_side(0.001)), &params, 1).unwrap();
        assert_warns(&tiny, "1.0 mm");
        let triangle = TriMesh {
            vertices: vec![Vec3::ZERO, Vec3::new(0.1, 0.0, 0.0), Vec3::new(0.0, 0.1, 0.0)],
            triangles: vec![[0, 1, 2]],
        };
        let flat = prepare_object(loaded(triangle), &ObjectParams::default(), 1).unwrap();
        assert_warns(&flat, "no volume");
    }

    /// Issue 12: a 2.2M-triangle non-watertight STL sat in parry's convex hull for over 14
    /// minutes; preparation must take time linear in the mesh.
    #[test]
    fn two_million_triangle_open_mesh_prepares_in_linear_time() {
        let n = 1000; // n x n quads on a sphere minus a cap: 2 n^2 triangles, open
        let mut mesh = TriMesh::default();
        for i in 0..=n {
            for j in 0..=n {
                let theta = 0.3 + 2.5 * i as f32 / n as f32;
                let phi = std::f32::consts::TAU * j as f32 / n as f32;
                mesh.vertices
                    .push(0.1 * Vec3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos()));
            }
        }
        let at = |i: usize, j: usize| (i * (n + 1) + j) as u32;
        for i in 0..n {
            for j in 0..n {
                mesh.triangles.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
                mesh.triangles.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
            }
        }
        assert_eq!(mesh.triangles.len(), 2_000_000);
        let started = std::time::Instant::now();
        let o = prepare_object(loaded(mesh), &ObjectParams::default(), 1).unwrap();
        let seconds = started.elapsed().as_secs_f64();
        eprintln!(
            "2M-triangle open mesh prepared in {seconds:.2} s, hull of {} points",
            o.hulls[0].len()
        );
        assert!(!o.watertight);
        assert!(o.hulls[0].len() < 100_000, "hull points thinned: {}", o.hulls[0].len());
        assert!(o.volume_m3 > 0.0 && o.volume_m3 < 4.2e-3 * 1.01, "{}", o.volume_m3);
        assert!(seconds < 60.0, "took {seconds} s");
    }
}
