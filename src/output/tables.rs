//! The single-hand tables, built from one object's result:
//! `objects`, `grasps`, `contacts`, `enclosed_points`. Column names carry units.

use super::table::TableBuilder;
use crate::hand::HandPair;
use crate::pipeline::ObjectResult;
use arrow::array::RecordBatch;

/// Version of the table layout, written to the manifest. 2 (2026-12-24): penetration into the
/// physics shapes, the shapes' fit to the surface, the shake headroom; hull choice and the
/// solver changed with it, so a schema-1 dataset is not replayed by this version.
pub const SCHEMA_VERSION: u32 = 2;

fn flat3(v: impl IntoIterator<Item = crate::math::Vec3>) -> Vec<f32> {
    v.into_iter().flat_map(|p| p.to_array()).collect()
}

/// One row describing the prepared object.
pub fn objects_table(r: &ObjectResult, source: &str) -> RecordBatch {
    let o = &r.object;
    let count = |s: crate::hand::Side| r.grasps.iter().filter(|g| g.side == s).count() as u32;
    TableBuilder::new()
        .utf8("object_id", vec![o.id.clone()])
        .utf8("source_path", vec![source.to_string()])
        .f32("scale", vec![o.scale])
        .bool("watertight", vec![o.watertight])
        .f32_vectors("extent_m", 3, o.extent_m.to_array().to_vec())
        .f32_vectors(
            "centre_of_mass_file_frame_m",
            3,
            o.centre_of_mass_file_frame.to_array().to_vec(),
        )
        .f32_vectors("centre_of_mass_m", 3, o.centre_of_mass.to_array().to_vec())
        .f32("aligned_yaw_rad", vec![o.aligned_yaw_rad])
        .f32("volume_m3", vec![o.volume_m3])
        .f32("mass_kg", vec![o.mass_kg])
        .u32("triangle_count", vec![o.mesh.triangles.len() as u32])
        .u32("physics_hulls", vec![o.hulls.len() as u32])
        .f32("physics_gap_m", vec![o.physics_fit.gap_m()])
        .f32(
            "physics_surface_to_shapes_p95_m",
            vec![o.physics_fit.surface_to_physics_p95_m],
        )
        .f32(
            "physics_shapes_to_surface_p95_m",
            vec![o.physics_fit.physics_to_surface_p95_m],
        )
        .f32("physics_hausdorff_m", vec![o.physics_fit.hausdorff_m])
        .u32("cloud_points", vec![o.cloud.len() as u32])
        .u32("grasps_right", vec![count(crate::hand::Side::Right)])
        .u32("grasps_left", vec![count(crate::hand::Side::Left)])
        .finish()
}

/// One row per surviving single-hand grasp.
pub fn grasps_table(r: &ObjectResult, hands: &HandPair) -> RecordBatch {
    let mut t = TableBuilder::new();
    grasp_candidate_columns(&mut t, r, hands);
    grasp_pose_columns(&mut t, &r.grasps, hands);
    t.finish()
}

/// The grasps' candidate columns: ids, surface sample, C-shape and approach.
fn grasp_candidate_columns(t: &mut TableBuilder, r: &ObjectResult, hands: &HandPair) {
    let g = &r.grasps;
    t.utf8("grasp_id", g.iter().map(|x| x.grasp_id.clone()).collect())
        .utf8("object_id", vec![r.object.id.clone(); g.len()])
        .utf8("side", g.iter().map(|x| x.side.as_str().to_string()).collect())
        .u32("sample_index", g.iter().map(|x| x.key.sample).collect())
        .u32("surface_point_index", g.iter().map(|x| x.surface_point_index).collect())
        .f32_vectors(
            "surface_point_m",
            3,
            flat3(g.iter().map(|x| x.surface_point_object_frame)),
        )
        .f32_vectors("approach_normal", 3, flat3(g.iter().map(|x| x.surface_frame.normal)))
        .f32_vectors(
            "curvature_axis",
            3,
            flat3(g.iter().map(|x| x.surface_frame.curvature_axis)),
        )
        .u32("c_shape_config", g.iter().map(|x| x.c_shape_config as u32).collect())
        .f32(
            "c_shape_inner_radius_m",
            g.iter()
                .map(|x| hands.c_shapes[x.c_shape_config].inner_radius)
                .collect(),
        )
        .f32(
            "c_shape_outer_radius_m",
            g.iter()
                .map(|x| hands.c_shapes[x.c_shape_config].outer_radius)
                .collect(),
        )
        .u32(
            "c_shape_rotation_index",
            g.iter().map(|x| x.c_shape_rotation_index as u32).collect(),
        )
        .f32(
            "c_shape_rotation_rad",
            g.iter().map(|x| x.c_shape_rotation_rad).collect(),
        )
        .f32("approach_travel_m", g.iter().map(|x| x.approach_travel_m).collect())
        .u32(
            "enclosed_count",
            g.iter().map(|x| x.enclosed_points.len() as u32).collect(),
        );
}

/// The grasps' pose and refinement columns: final and initial palm pose and joints, method,
/// shape complementarity, penetration, PSO iterations, contact count.
fn grasp_pose_columns(t: &mut TableBuilder, g: &[crate::pipeline::GraspRecord], hands: &HandPair) {
    let palm = |f: &dyn Fn(&crate::pipeline::GraspRecord) -> crate::math::Pose| -> (Vec<f32>, Vec<f32>) {
        let poses: Vec<_> = g.iter().map(f).collect();
        (
            flat3(poses.iter().map(|p| p.translation)),
            poses.iter().flat_map(|p| p.rotation.to_array()).collect(),
        )
    };
    let (palm_t, palm_q) = palm(&|x| x.final_pose.world_from_palm);
    let (init_t, init_q) = palm(&|x| x.initial_pose.world_from_palm);
    let joints = |f: &dyn Fn(&crate::pipeline::GraspRecord) -> &Vec<f32>| -> Vec<Vec<f32>> {
        g.iter().map(|x| hands.hand(x.side).actuated_values(f(x))).collect()
    };
    t.f32_vectors("palm_position_m", 3, palm_t)
        .f32_vectors("palm_orientation_xyzw", 4, palm_q)
        .f32_lists("joint_values_rad", joints(&|x| &x.final_pose.joints))
        .f32_vectors("initial_palm_position_m", 3, init_t)
        .f32_vectors("initial_palm_orientation_xyzw", 4, init_q)
        .f32_lists("initial_joint_values_rad", joints(&|x| &x.initial_pose.joints))
        .utf8(
            "method",
            g.iter().map(|x| x.refinement.method.as_str().to_string()).collect(),
        )
        .f32(
            "shape_complementarity",
            g.iter().map(|x| x.refinement.shape_complementarity).collect(),
        )
        .f32(
            "shape_complementarity_initial",
            g.iter().map(|x| x.refinement.shape_complementarity_initial).collect(),
        )
        .f32("penetration_m", g.iter().map(|x| x.refinement.penetration_m).collect())
        .f32(
            "surface_penetration_m",
            g.iter().map(|x| x.refinement.surface_penetration_m).collect(),
        )
        .u32(
            "pso_iterations",
            g.iter().map(|x| x.refinement.pso_iterations).collect(),
        )
        .u32("contact_count", g.iter().map(|x| x.contacts.len() as u32).collect());
}

/// One row per contact point of every grasp; positions and normals as float64 so metrics can
/// be recomputed exactly from the table.
pub fn contacts_table(r: &ObjectResult, hands: &HandPair) -> RecordBatch {
    let mut t = (
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
    );
    for g in &r.grasps {
        let hand = hands.hand(g.side);
        for c in &g.contacts {
            t.0.push(g.grasp_id.clone());
            t.1.push(g.side.as_str().to_string());
            t.2.push(hand.model.links[c.link].name.clone());
            t.3.push(hand.finger_of_link[c.link].map_or("palm".to_string(), |f| hand.fingers[f].name.clone()));
            t.4.push(c.point);
            t.5.extend(c.position_object_frame.to_array().map(|v| v as f64));
            t.6.extend(c.normal_inward.to_array().map(|v| v as f64));
            t.7.push(c.signed_distance_m);
        }
    }
    let n = t.0.len();
    TableBuilder::new()
        .utf8("object_id", vec![r.object.id.clone(); n])
        .utf8("grasp_id", t.0)
        .utf8("side", t.1)
        .utf8("link", t.2)
        .utf8("finger", t.3)
        .u32("point_index", t.4)
        .f64_vectors("position_m", 3, t.5)
        .f64_vectors("normal_inward", 3, t.6)
        .f32("signed_distance_m", t.7)
        .finish()
}

/// One row per object point enclosed by a grasp's C-shape.
pub fn enclosed_points_table(r: &ObjectResult) -> RecordBatch {
    let (mut ids, mut idx, mut pos) = (Vec::new(), Vec::new(), Vec::new());
    for g in &r.grasps {
        for &i in &g.enclosed_points {
            ids.push(g.grasp_id.clone());
            idx.push(i);
            pos.extend(r.object.cloud.points[i as usize].to_array());
        }
    }
    TableBuilder::new()
        .utf8("object_id", vec![r.object.id.clone(); ids.len()])
        .utf8("grasp_id", ids)
        .u32("point_index", idx)
        .f32_vectors("position_m", 3, pos)
        .finish()
}

/// Columns the dataset-wide normalisation fills in (NaN until then).
pub const NORMALISED_COLUMNS: [&str; 4] = ["q_force_closure", "q_dexterity", "q_torque", "score"];

/// One row per kept bimanual pair: ids, distance, every metric raw (normalised columns NaN
/// until the dataset is finalised), the torque eigenvector, the contacts that build G, and
/// the shake test's figures.
pub fn pairs_table(r: &ObjectResult, shake_phases: &[String]) -> RecordBatch {
    let mut t = TableBuilder::new();
    pair_grasp_columns(&mut t, r);
    pair_metric_columns(&mut t, r);
    pair_shake_columns(&mut t, &r.pairs, shake_phases);
    t.finish()
}

/// The pairs' ids, palm distance and each hand's contact count and shape complementarity.
fn pair_grasp_columns(t: &mut TableBuilder, r: &ObjectResult) {
    let (p, g, n) = (&r.pairs, &r.grasps, r.pairs.len());
    t.utf8("pair_id", p.iter().map(|x| x.pair_id.clone()).collect())
        .utf8("object_id", vec![r.object.id.clone(); n])
        .utf8(
            "right_grasp_id",
            p.iter().map(|x| g[x.right].grasp_id.clone()).collect(),
        )
        .utf8("left_grasp_id", p.iter().map(|x| g[x.left].grasp_id.clone()).collect())
        .f32("palm_distance_m", p.iter().map(|x| x.palm_distance_m).collect())
        .f32(
            "penetration_m",
            p.iter()
                .map(|x| {
                    g[x.right]
                        .refinement
                        .penetration_m
                        .max(g[x.left].refinement.penetration_m)
                })
                .collect(),
        )
        .u32(
            "contacts_right",
            p.iter().map(|x| g[x.right].contacts.len() as u32).collect(),
        )
        .u32(
            "contacts_left",
            p.iter().map(|x| g[x.left].contacts.len() as u32).collect(),
        )
        .f32(
            "shape_complementarity_right",
            p.iter().map(|x| g[x.right].refinement.shape_complementarity).collect(),
        )
        .f32(
            "shape_complementarity_left",
            p.iter().map(|x| g[x.left].refinement.shape_complementarity).collect(),
        )
        .f32(
            "shape_complementarity",
            p.iter()
                .map(|x| g[x.right].refinement.shape_complementarity + g[x.left].refinement.shape_complementarity)
                .collect(),
        )
        .f32(
            "shape_complementarity_mean",
            p.iter()
                .map(|x| {
                    0.5 * (g[x.right].refinement.shape_complementarity + g[x.left].refinement.shape_complementarity)
                })
                .collect(),
        );
}

/// The pairs' raw metrics, the normalised columns (NaN until finalised) and the contacts
/// that build G.
fn pair_metric_columns(t: &mut TableBuilder, r: &ObjectResult) {
    use crate::grasp::pairing::{bimanual_contacts, flatten};
    let (p, g, n) = (&r.pairs, &r.grasps, r.pairs.len());
    let contacts: Vec<_> = p
        .iter()
        .map(|x| bimanual_contacts(&g[x.right].contacts, &g[x.left].contacts, r.moment_origin))
        .collect();
    let flat = |f: &dyn Fn(&crate::metrics::Contact) -> crate::math::DVec3| -> Vec<Vec<f64>> {
        contacts.iter().map(|c| flatten(c, f)).collect()
    };
    let m =
        |f: &dyn Fn(&crate::metrics::BimanualMetrics) -> f64| -> Vec<f64> { p.iter().map(|x| f(&x.metrics)).collect() };
    t.f64("fc_residual", m(&|x| x.fc_residual))
        .f64("fc_residual_sq", m(&|x| x.fc_residual_sq))
        .f64("ggt_min_eigenvalue", m(&|x| x.ggt_min_eigenvalue))
        .bool(
            "force_closure_ok",
            p.iter().map(|x| x.metrics.force_closure_ok).collect(),
        )
        .f64("sigma_min", m(&|x| x.sigma_min))
        .f64_vectors(
            "torque_eigenvector",
            6,
            p.iter().flat_map(|x| x.metrics.torque_eigenvector).collect(),
        )
        .f64("torque_t", m(&|x| x.torque_t))
        .f64("torque_t_sign_free", m(&|x| x.torque_t_sign_free))
        .f64_vectors(
            "torque_minor_eigenvector",
            6,
            p.iter().flat_map(|x| x.metrics.torque_minor_eigenvector).collect(),
        )
        .f64("torque_minor_t", m(&|x| x.torque_minor_t))
        .f64("torque_minor_t_sign_free", m(&|x| x.torque_minor_t_sign_free))
        .f64("inv_sigma_max", m(&|x| x.inv_sigma_max))
        .f64(NORMALISED_COLUMNS[0], vec![f64::NAN; n])
        .f64(NORMALISED_COLUMNS[1], vec![f64::NAN; n])
        .f64(NORMALISED_COLUMNS[2], vec![f64::NAN; n])
        .f64(NORMALISED_COLUMNS[3], vec![f64::NAN; n])
        .f64_lists("contact_positions_m", flat(&|c| c.position))
        .f64_lists("contact_normals_inward", flat(&|c| c.normal_inward));
}

/// The pairs' shake test verdicts and slips, overall and per phase (NaN where not shaken).
fn pair_shake_columns(t: &mut TableBuilder, p: &[crate::pipeline::run::PairRecord], shake_phases: &[String]) {
    let shake = |f: &dyn Fn(&crate::physics::ShakeResult) -> f32| -> Vec<f32> {
        p.iter().map(|x| x.shake.as_ref().map_or(f32::NAN, f)).collect()
    };
    let per_phase = |f: &dyn Fn(&crate::physics::PhaseResult) -> f32| -> Vec<Vec<f32>> {
        p.iter()
            .map(|x| {
                shake_phases
                    .iter()
                    .map(|name| {
                        x.shake
                            .as_ref()
                            .and_then(|s| s.phases.iter().find(|ph| &ph.name == name))
                            .map_or(f32::NAN, f)
                    })
                    .collect()
            })
            .collect()
    };
    t.bool("shake_tested", p.iter().map(|x| x.shake.is_some()).collect())
        .bool(
            "shake_passed",
            p.iter().map(|x| x.shake.as_ref().is_some_and(|s| s.passed)).collect(),
        )
        .f32("shake_max_translation_m", shake(&|s| s.max_translation_m))
        .f32("shake_max_rotation_rad", shake(&|s| s.max_rotation_rad))
        .f32("shake_headroom", shake(&|s| s.headroom))
        .f32_lists("shake_phase_max_translation_m", per_phase(&|ph| ph.max_translation_m))
        .f32_lists("shake_phase_max_rotation_rad", per_phase(&|ph| ph.max_rotation_rad));
}
