//! Tests of the hand-object geometry: penetration, contacts, shape complementarity.

use super::*;
use crate::test_support::rh8d;

/// A flat wall of points at x = `x`, normal -x (facing the palm), 2 mm apart.
fn wall(x: f32) -> PointCloud {
    let mut pts = Vec::new();
    for i in -60..=60 {
        for j in -60..=60 {
            pts.push(Vec3::new(x, i as f32 * 0.002, j as f32 * 0.002));
        }
    }
    let n = vec![-Vec3::X; pts.len()];
    PointCloud::new(pts, n)
}

#[test]
fn palm_against_a_wall_has_contacts_on_the_palm_and_no_penetration() {
    let pair = rh8d();
    let hand = &pair.right;
    let q = hand.preshape_joints(0.0);
    let mut poses = Vec::new();
    hand.world_from_links(&Pose::IDENTITY, &q, &mut poses);
    // Palm frame x is the approach axis: a wall 1 mm in front of the palm surface.
    let cloud = wall(0.001);
    let contacts = find_contacts(hand, &poses, &cloud, 0.003);
    assert!(!contacts.is_empty());
    for c in &contacts {
        // Contacts lie on link geometry: within the tolerance of the link they name.
        let link_pose = poses[c.link];
        let d = hand.model.links[c.link]
            .colliders
            .iter()
            .map(|col| {
                col.shape
                    .distance_to_point(&(link_pose * col.link_from_shape), c.position_object_frame, true)
            })
            .fold(f32::INFINITY, f32::min);
        assert!(d <= 0.003 + 1e-5, "contact {c:?} is {d} m from its link");
    }
    let wall_far = wall(0.05);
    assert!(
        find_contacts(hand, &poses, &wall_far, 0.003)
            .iter()
            .all(|c| hand.finger_of_link[c.link].is_some()),
        "a wall 5 cm away can only touch fingers"
    );
    assert!(
        max_penetration(hand, &poses, &wall(0.03)) > 0.0,
        "knuckles reach 3 cm forward? got none"
    );
}

/// A slab of solid behind the face x = `x` (10 cm thick, 40 cm wide).
fn slab(x: f32) -> ObjectSolid {
    let corners = (0..8)
        .map(|i| {
            Vec3::new(
                x + 0.1 * (i & 1) as f32,
                0.2 * (((i >> 1) & 1) as f32 * 2.0 - 1.0),
                0.2 * (((i >> 2) & 1) as f32 * 2.0 - 1.0),
            )
        })
        .collect();
    ObjectSolid::new(&[corners])
}

/// Regression (issue 27): a link sank between the points of a sparse cloud unseen, and
/// into physics shapes fatter than the cloud. Against a wide slab the solid's exact depth is
/// how far the hand reaches past its face (the shortest way out is straight back).
#[test]
fn the_physics_solid_sees_links_sunk_between_sparse_surface_points() {
    let pair = rh8d();
    let hand = &pair.right;
    let mut poses = Vec::new();
    hand.world_from_links(&Pose::IDENTITY, &hand.preshape_joints(0.0), &mut poses);
    let face_x = 0.03;
    let reach_x = hand
        .model
        .links
        .iter()
        .enumerate()
        .flat_map(|(l, link)| link.colliders.iter().map(move |c| (l, c)))
        .map(|(l, c)| {
            let world_from_shape = poses[l] * c.link_from_shape;
            let support = c.shape.as_support_map().expect("hand colliders are convex");
            let local = support.local_support_point(world_from_shape.rotation.inverse() * Vec3::X);
            (world_from_shape * local).x
        })
        .fold(f32::NEG_INFINITY, f32::max);
    assert!(reach_x > face_x + 0.005, "the fingers reach past the face: {reach_x}");
    let solid = slab(face_x);
    let exact = solid_penetration(hand, &poses, &solid);
    assert!(
        (exact - (reach_x - face_x)).abs() < 1e-4,
        "solid depth {exact}, reach past the face {}",
        reach_x - face_x
    );
    let sparse = PointCloud::new(vec![Vec3::new(face_x, 0.3, 0.3)], vec![-Vec3::X]);
    let links: Vec<usize> = (0..poses.len()).collect();
    assert_eq!(max_penetration_of_links(hand, &links, &poses, &sparse, None), 0.0);
    let combined = max_penetration_of_links(hand, &links, &poses, &sparse, Some(&solid));
    assert_eq!(combined.to_bits(), exact.to_bits());
    let params = ShapeComplementarityParams::default();
    let (_, depth) = pose_quality(
        hand,
        &poses,
        &sparse,
        Some(&solid),
        &params,
        &LinkTerms::default(),
        None,
    );
    assert_eq!(
        depth.to_bits(),
        exact.to_bits(),
        "the refinement objective sees the solid"
    );
    assert_eq!(
        solid_penetration(hand, &poses, &slab(reach_x + 0.001)),
        0.0,
        "a face beyond the fingertips is not touched"
    );
}

#[test]
fn matched_contacts_pair_hand_points_one_to_one_within_the_radius() {
    let pair = rh8d();
    let hand = &pair.right;
    let mut poses = Vec::new();
    hand.world_from_links(&Pose::IDENTITY, &hand.preshape_joints(0.0), &mut poses);
    let cloud = wall(0.004);
    let contacts = matched_contacts(hand, &poses, &cloud, None, 0.01);
    assert!(!contacts.is_empty(), "the palm face is 4 mm from the wall");
    let mut seen = std::collections::BTreeSet::new();
    for c in &contacts {
        assert!(seen.insert(c.point), "object point {} matched twice", c.point);
        assert!(c.signed_distance_m <= 0.01, "{c:?} beyond the radius");
        assert!((c.normal_inward.length() - 1.0).abs() < 1e-4, "{c:?}: unit push normal");
    }
    // Palm-face points (outward normal +x, toward the wall) push into the wall along +x;
    // no matched palm point faces away from the wall (the palm box is thicker than 1 cm).
    let palm: Vec<_> = contacts.iter().filter(|c| c.link == hand.palm_link).collect();
    assert!(palm.iter().any(|c| c.normal_inward.x > 0.99), "no palm-face contact");
    let away = palm.iter().filter(|c| c.normal_inward.x < -1e-3).count();
    assert_eq!(away, 0, "{away} palm contacts push away from the wall");
    assert!(
        matched_contacts(hand, &poses, &wall(0.5), None, 0.01).is_empty(),
        "nothing within 1 cm"
    );
}

#[test]
fn one_to_one_matching_keeps_only_the_nearest_hand_point_of_a_shared_object_point() {
    let pair = rh8d();
    let hand = &pair.right;
    let mut poses = Vec::new();
    hand.world_from_links(&Pose::IDENTITY, &hand.preshape_joints(0.0), &mut poses);
    // One object point 3 mm in front of the palm's centre: many hand points reach it.
    let p = Vec3::new(0.003, 0.0, 0.0);
    let terms: Vec<(f32, f32)> = hand
        .surface_points
        .iter()
        .map(|sp| {
            let pose = &poses[sp.link];
            let d = (*pose * sp.position_link_frame).distance(p);
            (d, (-(pose.rotation * sp.normal_link_frame)).dot(-Vec3::X))
        })
        .filter(|(d, _)| *d <= 0.01)
        .collect();
    assert!(terms.len() > 3, "{} hand points within 1 cm", terms.len());
    let m = hand.surface_points.len() as f32;
    let nearest = terms
        .iter()
        .copied()
        .fold((f32::INFINITY, 0.0), |a, t| if t.0 < a.0 { t } else { a });
    for (normal, sign) in [(-Vec3::X, 1.0), (Vec3::X, -1.0)] {
        let cloud = PointCloud::new(vec![p], vec![normal]);
        let sc = |matching, clamp_at_zero| {
            let params = ShapeComplementarityParams {
                matching,
                clamp_at_zero,
                ..Default::default()
            };
            pose_quality(hand, &poses, &cloud, None, &params, &LinkTerms::default(), None).0
        };
        let all: f32 = terms.iter().map(|(d, e_n)| 0.01 - d + 0.5 * sign * e_n).sum::<f32>() / m;
        let one = (0.01 - nearest.0 + 0.5 * sign * nearest.1) / m;
        assert!(
            (sc(Matching::Nearest, false) - all).abs() < 1e-6,
            "normal {normal}: nearest"
        );
        assert!(
            (sc(Matching::OneToOne, false) - one).abs() < 1e-6,
            "normal {normal}: one to one"
        );
        let clamped = if one <= 0.0 { 0.0 } else { one };
        assert_eq!(sc(Matching::OneToOne, true), clamped, "normal {normal}: clamped");
    }
}

#[test]
fn matched_contacts_against_targets_use_only_those_points() {
    let pair = rh8d();
    let hand = &pair.right;
    let mut poses = Vec::new();
    hand.world_from_links(&Pose::IDENTITY, &hand.preshape_joints(0.0), &mut poses);
    let cloud = wall(0.004);
    let every = matched_contacts(hand, &poses, &cloud, None, 0.01);
    let targets: Vec<u32> = every.iter().map(|c| c.point).step_by(3).collect();
    let some = matched_contacts(hand, &poses, &cloud, Some(&targets), 0.01);
    assert!(!some.is_empty());
    assert!(
        some.iter().all(|c| targets.contains(&c.point)),
        "only target points are matched"
    );
    assert!(matched_contacts(hand, &poses, &cloud, Some(&[]), 0.01).is_empty());
}

/// A closed sphere of `radius` about `centre`: Fibonacci points with outward normals.
fn sphere(centre: Vec3, radius: f32, n: usize) -> PointCloud {
    let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
    let normals: Vec<Vec3> = (0..n)
        .map(|k| {
            let z = 1.0 - 2.0 * (k as f32 + 0.5) / n as f32;
            let r = (1.0 - z * z).sqrt();
            let a = golden * k as f32;
            Vec3::new(r * a.cos(), r * a.sin(), z)
        })
        .collect();
    PointCloud::new(normals.iter().map(|&u| centre + radius * u).collect(), normals)
}

/// Regression: a fingertip buried 6 cm deep in an object holds none of its surface points,
/// so the penetration measure saw nothing and such grasps were kept (a thumb link started
/// 18 mm inside the bundled cylinder in `cylinder/R0241-L0306`).
#[test]
fn a_link_buried_in_the_object_is_found_though_no_object_point_is_inside_it() {
    let pair = rh8d();
    let hand = &pair.right;
    let mut poses = Vec::new();
    hand.world_from_links(&Pose::IDENTITY, &hand.preshape_joints(0.0), &mut poses);
    // The finger link whose collider centre lies farthest from the palm: a fingertip.
    let palm = poses[hand.palm_link].translation;
    let centre_of = |l: usize| poses[l] * hand.model.links[l].colliders[0].bounding_centre_link_frame;
    let tip = (0..poses.len())
        .filter(|&l| hand.finger_of_link[l].is_some() && !hand.model.links[l].colliders.is_empty())
        .max_by(|&a, &b| centre_of(a).distance(palm).total_cmp(&centre_of(b).distance(palm)))
        .unwrap();
    let tip_centre = centre_of(tip);
    let buried = sphere(tip_centre, 0.06, 20_000);
    assert_eq!(
        max_penetration_of_links(hand, &[tip], &poses, &buried, None),
        0.0,
        "the blind spot"
    );
    let found = deepest_buried_link(hand, &poses, &buried, 0.002);
    let (link, depth) = found.expect("the fingertip is buried");
    assert_eq!(link, tip, "the deepest centre is the fingertip's");
    assert!((depth - 0.06).abs() < 2e-3, "depth {depth}");
    // The same sphere just clear of the fingertip's centre, and far away: nothing buried.
    let offset = (tip_centre - palm).normalize();
    let clear = sphere(tip_centre + offset * 0.061, 0.06, 20_000);
    assert_ne!(
        deepest_buried_link(hand, &poses, &clear, 0.002).map(|(l, _)| l),
        Some(tip)
    );
    let far = sphere(tip_centre + Vec3::new(0.5, 0.0, 0.0), 0.06, 2_000);
    assert_eq!(deepest_buried_link(hand, &poses, &far, 0.002), None);
}

#[test]
fn penetration_depth_matches_the_wall_offset() {
    let pair = rh8d();
    let hand = &pair.right;
    let q = hand.preshape_joints(0.0);
    let mut poses = Vec::new();
    hand.world_from_links(&Pose::IDENTITY, &q, &mut poses);
    let palm = vec![hand.palm_link];
    // The wall 4 mm behind the palm's front face (inside the palm box) penetrates by 4 mm.
    let d = max_penetration_of_links(hand, &palm, &poses, &wall(-0.004), None);
    assert!((d - 0.004).abs() < 1e-4, "depth {d}");
}

/// Regression: a convex mesh palm measured with parry's projection was judged up to
/// millimetres deeper than it is; both penetration paths must give the true depth.
#[test]
fn a_convex_mesh_palm_measures_the_true_depth_of_points_inside() {
    use crate::hand::model::{Geometry, LinkCollider};
    use rand::{Rng, SeedableRng};
    let pair = rh8d();
    let mut hand = pair.right.clone();
    let palm = hand.palm_link;
    // The palm becomes one thin convex mesh box (4 x 2 x 1 cm, where parry's projection was
    // up to 9 mm off), placed where its first collider was.
    let half = Vec3::new(0.02, 0.01, 0.005);
    let link_from_box = hand.model.links[palm].colliders[0].link_from_shape;
    let vertices = (0..8)
        .map(|k| half * Vec3::new(pm(k & 1), pm(k & 2), pm(k & 4)))
        .collect();
    let mesh = LinkCollider::new(link_from_box, Geometry::Convex { vertices }).unwrap();
    hand.model.links[palm].colliders = vec![mesh];
    let mut poses = Vec::new();
    hand.world_from_links(&Pose::IDENTITY, &hand.preshape_joints(0.0), &mut poses);
    // Object points scattered through the box.
    let world_from_box = poses[palm] * link_from_box;
    let mut rng = rand_pcg::Pcg64::seed_from_u64(4);
    for trial in 0..20 {
        let inside: Vec<Vec3> = (0..50)
            .map(|_| (Vec3::new(rng.random(), rng.random(), rng.random()) * 1.8 - 0.9) * half)
            .collect();
        let expected = inside
            .iter()
            .map(|p| (half - p.abs()).min_element())
            .fold(0.0, f32::max);
        let points: Vec<Vec3> = inside.iter().map(|p| world_from_box * *p).collect();
        let cloud = PointCloud::new(points.clone(), vec![Vec3::X; points.len()]);
        let through_links = max_penetration_of_links(&hand, &[palm], &poses, &cloud, None);
        let deepest = link_penetration(&hand, palm, &poses[palm], &cloud);
        for (path, d) in [("signed distance", through_links), ("depth inside", deepest)] {
            assert!(
                (d - expected).abs() < 1e-5,
                "trial {trial}, {path}: {d} m, truly {expected} m"
            );
        }
    }
}

fn pm(bit: usize) -> f32 {
    if bit == 0 {
        -1.0
    } else {
        1.0
    }
}

/// Shape complementarity by its definition: every hand point against every object point.
fn brute_force_shape_complementarity(
    hand: &Hand,
    poses: &[Pose],
    cloud: &PointCloud,
    params: &ShapeComplementarityParams,
) -> f64 {
    let r = params.radius_m as f64;
    let mut sum = 0.0f64;
    for sp in &hand.surface_points {
        let pose = &poses[sp.link];
        let h = *pose * sp.position_link_frame;
        let nearest = (0..cloud.len())
            .map(|i| (i, cloud.points[i].distance(h) as f64))
            .filter(|&(_, d)| d <= r)
            .min_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((q, d)) = nearest {
            let normal = pose.rotation * sp.normal_link_frame;
            sum += r - d + params.normal_weight as f64 * (-normal).dot(cloud.normals[q]) as f64;
        }
    }
    sum / hand.surface_points.len() as f64
}

#[test]
fn shape_complementarity_matches_its_brute_force_definition() {
    use rand::{Rng, SeedableRng};
    let pair = rh8d();
    let hand = &pair.right;
    let params = ShapeComplementarityParams::default();
    // A sphere of 6 cm radius, points about 4 mm apart, outward normals.
    let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
    let (points, normals) = sphere_points(&mut rng);
    let cloud = PointCloud::new(points.clone(), normals.clone());
    let mut with_table = PointCloud::new(points, normals);
    let reach = clearance_reach(params.radius_m, hand.max_surface_group_radius());
    with_table.build_lookups(params.radius_m, reach);
    assert!(with_table.nearest_by_table(params.radius_m).is_some());
    assert!(with_table.clearance(reach).is_some());
    let mut poses = Vec::new();
    let (mut touching, mut penetrating) = (0, 0);
    for trial in 0..12 {
        let q = hand.preshape_joints(trial as f32 / 12.0);
        let palm = Pose::from_parts(
            Vec3::new(rng.random::<f32>() * 0.02, rng.random::<f32>() * 0.02 - 0.01, 0.0),
            crate::math::Quat::from_rotation_z(rng.random::<f32>() * 0.4 - 0.2),
        );
        hand.world_from_links(&palm, &q, &mut poses);
        let fast = shape_complementarity(hand, &poses, &cloud, &params) as f64;
        let brute = brute_force_shape_complementarity(hand, &poses, &cloud, &params);
        touching += usize::from(brute > 0.0);
        assert!((fast - brute).abs() < 1e-5, "trial {trial}: {fast} against {brute}");
        let looked_up = shape_complementarity(hand, &poses, &with_table, &params) as f64;
        assert_eq!(
            looked_up.to_bits(),
            fast.to_bits(),
            "trial {trial}: the table path differs"
        );
        let depth = max_penetration(hand, &poses, &cloud);
        penetrating += usize::from(depth > 0.0);
        assert_eq!(
            max_penetration(hand, &poses, &with_table).to_bits(),
            depth.to_bits(),
            "trial {trial}: the clearance skip changed the penetration"
        );
    }
    assert!(touching >= 8, "only {touching} of 12 poses reach the sphere");
    assert!(
        penetrating >= 1,
        "no pose penetrates the sphere: the penetration check tests nothing"
    );
}

#[test]
fn reused_link_terms_give_the_fresh_quality_bit_for_bit() {
    let pair = rh8d();
    let hand = &pair.right;
    let params = ShapeComplementarityParams::default();
    let cloud = wall(0.004);
    let (mut at_a, mut at_b) = (Vec::new(), Vec::new());
    let palm = Pose::from_translation(Vec3::new(0.0, 0.003, 0.001));
    hand.world_from_links(&palm, &hand.preshape_joints(0.1), &mut at_a);
    let mut recorded = LinkTerms::default();
    let fresh_a = pose_quality(
        hand,
        &at_a,
        &cloud,
        None,
        &params,
        &LinkTerms::default(),
        Some(&mut recorded),
    );
    assert_eq!(
        fresh_a,
        (
            shape_complementarity(hand, &at_a, &cloud, &params),
            max_penetration(hand, &at_a, &cloud)
        )
    );
    // The same palm with the fingers moved (a joint-phase particle), and a moved palm.
    let moved_palm = palm * Pose::from_translation(Vec3::new(0.002, 0.0, 0.0));
    for (case, world_from_palm, closing) in [("fingers moved", palm, 0.7), ("palm moved", moved_palm, 0.1)] {
        hand.world_from_links(&world_from_palm, &hand.preshape_joints(closing), &mut at_b);
        let fresh = pose_quality(hand, &at_b, &cloud, None, &params, &LinkTerms::default(), None);
        let reused = pose_quality(hand, &at_b, &cloud, None, &params, &recorded, None);
        assert_eq!(
            reused.0.to_bits(),
            fresh.0.to_bits(),
            "{case}: {reused:?} against {fresh:?}"
        );
        assert_eq!(
            reused.1.to_bits(),
            fresh.1.to_bits(),
            "{case}: {reused:?} against {fresh:?}"
        );
        assert_ne!(fresh, fresh_a, "{case}: the pose change must change the quality");
    }
    assert!(
        recorded.at(hand.palm_link, &at_a[hand.palm_link]),
        "the palm share was recorded"
    );
}

/// The swarm's shortcut: within the depth bound it is [`pose_quality`] bit for bit, with
/// and without reused terms; beyond it, the same depth and no shape complementarity.
#[test]
fn quality_within_a_depth_bound_is_the_full_quality_or_the_depth_alone() {
    let pair = rh8d();
    let hand = &pair.right;
    let params = ShapeComplementarityParams::default();
    let mut links = Vec::new();
    let mut branches = [0, 0];
    // A wall 1 mm in front of the palm (no penetration) and one 3 cm in (the knuckles).
    for wall_x in [0.001, 0.03] {
        let cloud = wall(wall_x);
        let mut recorded = LinkTerms::default();
        hand.world_from_links(&Pose::IDENTITY, &hand.preshape_joints(0.0), &mut links);
        pose_quality(
            hand,
            &links,
            &cloud,
            None,
            &params,
            &LinkTerms::default(),
            Some(&mut recorded),
        );
        for closing in [0.0, 0.05] {
            hand.world_from_links(&Pose::IDENTITY, &hand.preshape_joints(closing), &mut links);
            for reuse in [&LinkTerms::default(), &recorded] {
                let (sc, depth) = pose_quality(hand, &links, &cloud, None, &params, reuse, None);
                for bound in [0.0, 0.002, 0.01, 1.0] {
                    let case = format!("wall at {wall_x} m, closing {closing}, bound {bound} m, depth {depth} m");
                    let within = pose_quality_within(hand, &links, &cloud, None, &params, reuse, bound);
                    assert_eq!(within.1.to_bits(), depth.to_bits(), "{case}: the depth");
                    if depth > bound {
                        assert_eq!(within.0, None, "{case}");
                        branches[1] += 1;
                    } else {
                        assert_eq!(within.0.map(f32::to_bits), Some(sc.to_bits()), "{case}");
                        branches[0] += 1;
                    }
                }
            }
        }
    }
    assert!(
        branches.iter().all(|&n| n > 0),
        "both branches must be reached: {branches:?}"
    );
}

#[test]
fn shape_complementarity_rises_as_the_palm_nears_a_facing_wall() {
    let pair = rh8d();
    let hand = &pair.right;
    let q = hand.preshape_joints(0.0);
    let mut poses = Vec::new();
    hand.world_from_links(&Pose::IDENTITY, &q, &mut poses);
    let params = ShapeComplementarityParams::default();
    let far = shape_complementarity(hand, &poses, &wall(0.2), &params);
    let near = shape_complementarity(hand, &poses, &wall(0.002), &params);
    assert_eq!(far, 0.0);
    assert!(near > 0.0, "near {near}");
    // By hand, a palm point 2 mm from the wall with its normal facing it scores
    // (0.01 - 0.002) + 0.5 * 1 = 0.508; the mean over all M points is at most that.
    assert!(near < 0.508, "near {near}");
}

/// One-to-one matching as an ordered map from object point to the (distance, hand point,
/// normal) that keeps it, folded in hand-point order: the reference the scratch-vector
/// version must equal.
fn reference_matches(candidates: &[Match]) -> std::collections::BTreeMap<usize, (f32, usize, Vec3)> {
    let mut best = std::collections::BTreeMap::new();
    for m in candidates {
        let candidate = (m.distance, m.hand_point, m.normal);
        let e = best.entry(m.point).or_insert(candidate);
        if (candidate.0, candidate.1) < (e.0, e.1) {
            *e = candidate;
        }
    }
    best
}

/// The reference's matches as [`Match`]es, by object point.
fn reference_as_matches(candidates: &[Match]) -> Vec<Match> {
    reference_matches(candidates)
        .into_iter()
        .map(|(point, (distance, hand_point, normal))| Match {
            point,
            distance,
            hand_point,
            normal,
        })
        .collect()
}

#[test]
fn keeping_the_nearest_per_object_point_is_the_ordered_map_fold_ties_and_nan_included() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_pcg::Pcg64::seed_from_u64(17);
    let mut scratch = Vec::new();
    for case in 0..500 {
        // Few object points and few distances, so shared points and tied distances are common;
        // now and then a NaN distance, which the fold never replaces with nor by.
        let n = rng.random_range(0..40);
        let candidates: Vec<Match> = (0..n)
            .map(|k| Match {
                point: rng.random_range(0..8),
                distance: match rng.random_range(0..10) {
                    0 => f32::NAN,
                    d => d as f32 * 1e-3,
                },
                hand_point: k,
                normal: Vec3::new(rng.random(), rng.random(), rng.random()),
            })
            .collect();
        let expected = reference_as_matches(&candidates);
        scratch.clear();
        scratch.extend_from_slice(&candidates);
        keep_nearest_per_point(&mut scratch);
        let same = scratch.len() == expected.len()
            && scratch.iter().zip(&expected).all(|(a, b)| {
                a.point == b.point
                    && a.hand_point == b.hand_point
                    && a.distance.to_bits() == b.distance.to_bits()
                    && a.normal == b.normal
            });
        assert!(
            same,
            "case {case}: candidates {candidates:?}\nkept {scratch:?}\nreference {expected:?}"
        );
    }
}

/// Every hand point's nearest object point within `radius` (among `targets` where given), in
/// hand-point order, before one-to-one matching drops the shared ones.
fn reference_candidates(
    hand: &Hand,
    poses: &[Pose],
    cloud: &PointCloud,
    targets: Option<&[u32]>,
    radius: f32,
) -> Vec<Match> {
    let mut candidates = Vec::new();
    for (k, sp) in hand.surface_points.iter().enumerate() {
        let pose = &poses[sp.link];
        let h = *pose * sp.position_link_frame;
        let nearest = match targets {
            None => cloud.nearest_within(h, radius),
            Some(targets) => nearest_among(cloud, targets, h, radius),
        };
        if let Some((q, d)) = nearest {
            candidates.push(Match {
                point: q,
                distance: d,
                hand_point: k,
                normal: pose.rotation * sp.normal_link_frame,
            });
        }
    }
    candidates
}

/// One-to-one shape complementarity as first written: the reference map summed in object-point
/// order.
fn reference_one_to_one_shape_complementarity(
    hand: &Hand,
    poses: &[Pose],
    cloud: &PointCloud,
    params: &ShapeComplementarityParams,
) -> f32 {
    let m = hand.surface_points.len();
    if m == 0 {
        return 0.0;
    }
    let candidates = reference_candidates(hand, poses, cloud, None, params.radius_m);
    let sum: f32 = reference_matches(&candidates)
        .into_iter()
        .map(|(q, (d, _, normal))| position_term(params, d) + params.normal_weight * (-normal).dot(cloud.normals[q]))
        .sum();
    sum / m as f32
}

#[test]
fn one_to_one_matching_is_the_ordered_map_reference_bit_for_bit() {
    use rand::{Rng, SeedableRng};
    let pair = rh8d();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(23);
    // A 6.5 cm sphere of random points within the hand's reach, outward normals.
    let (points, normals) = sphere_points(&mut rng);
    let cloud = PointCloud::new(points, normals);
    let targets: Vec<u32> = (0..cloud.len() as u32).step_by(3).collect();
    let mut poses = Vec::new();
    let mut matched = 0;
    for case in 0..24 {
        let hand = if case % 2 == 0 { &pair.right } else { &pair.left };
        let params = ShapeComplementarityParams {
            radius_m: [0.005, 0.01, 0.02][case % 3],
            position_term: [PositionTerm::RadiusMinusDistance, PositionTerm::Distance][case / 3 % 2],
            matching: Matching::OneToOne,
            ..Default::default()
        };
        let palm = Pose::from_parts(
            Vec3::new(rng.random::<f32>() * 0.03, rng.random::<f32>() * 0.02 - 0.01, 0.0),
            crate::math::Quat::from_rotation_z(rng.random::<f32>() * 0.6 - 0.3),
        );
        hand.world_from_links(&palm, &hand.preshape_joints(rng.random::<f32>()), &mut poses);
        let what = format!("case {case} ({:?} hand, {params:?}, palm {palm:?})", hand.side);
        let fast = one_to_one_shape_complementarity(hand, &poses, &cloud, &params);
        let reference = reference_one_to_one_shape_complementarity(hand, &poses, &cloud, &params);
        assert_eq!(
            fast.to_bits(),
            reference.to_bits(),
            "{what}: shape complementarity {fast} against {reference}"
        );
        for against in [None, Some(targets.as_slice())] {
            let contacts = matched_contacts(hand, &poses, &cloud, against, params.radius_m);
            let expected = reference_as_matches(&reference_candidates(hand, &poses, &cloud, against, params.radius_m));
            matched += contacts.len();
            let same = contacts.len() == expected.len()
                && contacts.iter().zip(&expected).all(|(c, m)| {
                    c.point as usize == m.point
                        && c.link == hand.surface_points[m.hand_point].link
                        && c.signed_distance_m.to_bits() == m.distance.to_bits()
                        && c.normal_inward == m.normal
                        && c.position_object_frame == cloud.points[m.point]
                });
            assert!(
                same,
                "{what}, targets {}: contacts {contacts:?}\nreference {expected:?}",
                against.is_some()
            );
        }
    }
    assert!(matched > 100, "only {matched} matches in all: the cases test little");
}

/// 3000 random points of `rng` on a 6.5 cm sphere within the RH8D's reach, outward normals.
fn sphere_points(rng: &mut impl rand::Rng) -> (Vec<Vec3>, Vec<Vec3>) {
    let (mut points, mut normals) = (Vec::new(), Vec::new());
    for _ in 0..3000 {
        let n = Vec3::new(
            rng.random::<f32>() - 0.5,
            rng.random::<f32>() - 0.5,
            rng.random::<f32>() - 0.5,
        )
        .normalize_or(Vec3::X);
        points.push(Vec3::new(0.07, 0.0, 0.0) + 0.065 * n);
        normals.push(n);
    }
    (points, normals)
}
