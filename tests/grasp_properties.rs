//! Properties every surviving grasp must have, checked independently of the figures the
//! pipeline stores: no penetration beyond the tolerance, contacts on the link they name,
//! contacts reproducible at the final pose, and PSO never lowering shape complementarity.

mod common;

use bimanus::config::RunConfig;
use bimanus::grasp::hand_object::{find_contacts, max_penetration, shape_complementarity};
use bimanus::grasp::pso::PsoPhases;
use bimanus::grasp::refine::CloseMethod;
use bimanus::hand::{Hand, HandPair, HandPose, Side};
use bimanus::math::Pose;
use bimanus::object::{load_object, PointCloud};
use bimanus::pipeline::{run_object, ObjectResult};
use common::{rh8d, root};
use std::sync::{Arc, OnceLock};

const SEED: u64 = 5;
const OBJECT: &str = "assets/objects/cylinder.obj";

fn hands() -> Arc<HandPair> {
    static HANDS: OnceLock<Arc<HandPair>> = OnceLock::new();
    HANDS.get_or_init(|| Arc::new(rh8d())).clone()
}

fn schedule(method: CloseMethod) -> RunConfig {
    let mut s = RunConfig::default();
    s.sample_points.points_per_side = 16;
    s.close_fingers.method = method;
    s.validate().unwrap();
    s
}

/// One run per method, shared by the tests.
fn result(method: CloseMethod) -> &'static ObjectResult {
    static PSO: OnceLock<ObjectResult> = OnceLock::new();
    static CLOSE: OnceLock<ObjectResult> = OnceLock::new();
    let cell = match method {
        CloseMethod::Pso => &PSO,
        CloseMethod::CloseUntilContact => &CLOSE,
    };
    cell.get_or_init(|| {
        let loaded = load_object(&root().join(OBJECT)).unwrap();
        let r = run_object(loaded, hands(), Arc::new(schedule(method)), SEED)
            .unwrap_or_else(|e| panic!("{method:?} on {OBJECT}: {e}"));
        for side in Side::BOTH {
            assert!(
                r.grasps.iter().any(|g| g.side == side),
                "{method:?} on {OBJECT}: no {side:?} grasp to check; {:?}",
                r.stats
            );
        }
        r
    })
}

const METHODS: [CloseMethod; 2] = [CloseMethod::Pso, CloseMethod::CloseUntilContact];

fn links_at(hand: &Hand, pose: &HandPose) -> Vec<Pose> {
    let mut links = Vec::new();
    hand.world_from_links(&pose.world_from_palm, &pose.joints, &mut links);
    links
}

/// Deepest cloud point inside any collider, by brute force over every point and collider
/// (no bounding-sphere culling, parry's own point queries).
fn brute_force_penetration(hand: &Hand, links: &[Pose], cloud: &PointCloud) -> (f32, String) {
    let mut worst = (0.0f32, String::new());
    for (l, pose) in links.iter().enumerate() {
        for c in &hand.model.links[l].colliders {
            let world_from_shape = *pose * c.link_from_shape;
            for (i, p) in cloud.points.iter().enumerate() {
                if c.shape.contains_point(&world_from_shape, *p) {
                    let d = c.shape.distance_to_point(&world_from_shape, *p, false);
                    if d > worst.0 {
                        worst = (d, format!("point {i} in link `{}`", hand.model.links[l].name));
                    }
                }
            }
        }
    }
    worst
}

#[test]
fn no_final_grasp_penetrates_beyond_the_tolerance() {
    for method in METHODS {
        let r = result(method);
        let params = schedule(method);
        let tol = params.close_fingers.penetration_tolerance_m;
        for g in &r.grasps {
            let hand = hands();
            let hand = hand.hand(g.side);
            let links = links_at(hand, &g.final_pose);
            let d = max_penetration(hand, &links, &r.object.cloud);
            let into_shapes = bimanus::grasp::hand_object::solid_penetration(hand, &links, &r.object.solid);
            assert_eq!(
                into_shapes.to_bits(),
                g.refinement.penetration_m.to_bits(),
                "{method:?} {}: the stored penetration is the depth into the physics shapes",
                g.grasp_id
            );
            assert!(
                into_shapes <= tol + 1e-6,
                "{method:?} {}: {into_shapes} m deep in the physics shapes > tolerance {tol} m",
                g.grasp_id
            );
            assert!(
                d <= tol,
                "{method:?} {}: max_penetration {d} m > tolerance {tol} m (stored {})",
                g.grasp_id,
                g.refinement.penetration_m
            );
            let (b, where_) = brute_force_penetration(hand, &links, &r.object.cloud);
            assert!(
                b <= tol + 1e-5,
                "{method:?} {}: {where_} is {b} m deep > tolerance {tol} m (max_penetration says {d})",
                g.grasp_id
            );
        }
    }
}

#[test]
fn contacts_lie_on_the_link_they_name() {
    for method in METHODS {
        let r = result(method);
        let tol = schedule(method).contacts.tolerance_m;
        for g in &r.grasps {
            assert!(
                !g.contacts.is_empty(),
                "{method:?} {}: kept without contacts",
                g.grasp_id
            );
            let hand = hands();
            let hand = hand.hand(g.side);
            let links = links_at(hand, &g.final_pose);
            for c in &g.contacts {
                assert!(
                    hand.contact_links.contains(&c.link),
                    "{method:?} {}: contact {c:?} on a non-contact link",
                    g.grasp_id
                );
                assert_eq!(
                    r.object.cloud.points[c.point as usize], c.position_object_frame,
                    "{method:?} {}: contact position is not its cloud point",
                    g.grasp_id
                );
                let d = hand.model.links[c.link]
                    .colliders
                    .iter()
                    .map(|col| {
                        col.shape.distance_to_point(
                            &(links[c.link] * col.link_from_shape),
                            c.position_object_frame,
                            true,
                        )
                    })
                    .fold(f32::INFINITY, f32::min);
                assert!(
                    d <= tol + 1e-5,
                    "{method:?} {}: contact at point {} is {d} m from link `{}` (tolerance {tol})",
                    g.grasp_id,
                    c.point,
                    hand.model.links[c.link].name
                );
            }
        }
    }
}

#[test]
fn stored_contacts_equal_fresh_contacts_at_the_final_pose() {
    for method in METHODS {
        let r = result(method);
        let tol = schedule(method).contacts.tolerance_m;
        for g in &r.grasps {
            let hand = hands();
            let hand = hand.hand(g.side);
            let links = links_at(hand, &g.final_pose);
            let fresh = find_contacts(hand, &links, &r.object.cloud, tol);
            assert_eq!(
                g.contacts, fresh,
                "{method:?} {}: stored contacts differ from find_contacts at the final pose",
                g.grasp_id
            );
        }
    }
}

/// The PSO objective as the design states it: shape complementarity for a pose within the
/// penetration tolerance; any pose beyond it ranks below every pose within it.
fn pso_fitness(sc: f32, penetration: f32, tolerance: f32) -> f32 {
    if penetration <= tolerance {
        sc
    } else {
        -1.0 - (penetration - tolerance)
    }
}

/// Checks PSO's results in `r` (run with penetration tolerance `tol`); returns the number of
/// grasps whose initial pose was within the tolerance.
fn check_pso(case: &str, r: &ObjectResult, tol: f32) -> usize {
    let params = schedule(CloseMethod::Pso);
    let sc = &params.shape_complementarity;
    let (mut sum_initial, mut sum_final) = (0.0f64, 0.0f64);
    let mut feasible_starts = 0;
    for g in &r.grasps {
        let hand = hands();
        let hand = hand.hand(g.side);
        let (initial_links, final_links) = (links_at(hand, &g.initial_pose), links_at(hand, &g.final_pose));
        let initial = shape_complementarity(hand, &initial_links, &r.object.cloud, sc);
        let last = shape_complementarity(hand, &final_links, &r.object.cloud, sc);
        assert_eq!(
            (initial, last),
            (
                g.refinement.shape_complementarity_initial,
                g.refinement.shape_complementarity
            ),
            "{case} {}: stored shape complementarity differs from a recomputation",
            g.grasp_id
        );
        let initial_pen = max_penetration(hand, &initial_links, &r.object.cloud);
        let final_pen = max_penetration(hand, &final_links, &r.object.cloud);
        // Particle 0 of each phase starts at the current pose: the objective never falls.
        assert!(
            pso_fitness(last, final_pen, tol) >= pso_fitness(initial, initial_pen, tol),
            "{case} {}: PSO lowered its objective: sc {initial} (penetration {initial_pen} m) -> sc {last} (penetration {final_pen} m), tolerance {tol} m",
            g.grasp_id
        );
        // From a start within the tolerance that means shape complementarity never falls.
        // (From a start beyond it PSO rightly trades shape complementarity for feasibility.)
        if initial_pen <= tol {
            feasible_starts += 1;
            assert!(
                last >= initial,
                "{case} {}: PSO lowered shape complementarity from {initial} to {last} from a start within the tolerance (penetration {initial_pen} m, {} iterations)",
                g.grasp_id,
                g.refinement.pso_iterations
            );
        }
        sum_initial += initial as f64;
        sum_final += last as f64;
    }
    let n = r.grasps.len() as f64;
    eprintln!(
        "{case}: {n} grasps ({feasible_starts} from starts within the tolerance): mean shape complementarity {} -> {}",
        sum_initial / n,
        sum_final / n
    );
    assert!(
        sum_final / n > sum_initial / n,
        "{case}: PSO did not raise mean shape complementarity: {} -> {} over {n} grasps",
        sum_initial / n,
        sum_final / n
    );
    feasible_starts
}

/// A run of the swarm alone (`close_after_pso = false`): closing until contact afterwards may
/// rightly trade shape complementarity for touching, so the swarm's own guarantees are checked
/// on its own output.
fn pso_alone(tol: f32) -> ObjectResult {
    pso_alone_with(tol, PsoPhases::Sequential)
}

/// [`pso_alone`] with the swarms' phases `phases`.
fn pso_alone_with(tol: f32, phases: PsoPhases) -> ObjectResult {
    let mut params = schedule(CloseMethod::Pso);
    params.close_fingers.pso.phases = phases;
    params.close_fingers.penetration_tolerance_m = tol;
    params.close_fingers.close_after_pso = false;
    let loaded = load_object(&root().join(OBJECT)).unwrap();
    run_object(loaded, hands(), Arc::new(params), SEED).unwrap()
}

#[test]
fn pso_never_lowers_its_objective() {
    let tol = schedule(CloseMethod::Pso).close_fingers.penetration_tolerance_m;
    check_pso("PSO, default tolerance", &pso_alone(tol), tol);
}

/// Alternating swarms score each one's best against the other's current best, so the pair's
/// pose never falls either (the Kiatos code's `SplitPSO` order).
#[test]
fn alternating_swarms_never_lower_their_objective() {
    let tol = schedule(CloseMethod::Pso).close_fingers.penetration_tolerance_m;
    let alternating = pso_alone_with(tol, PsoPhases::Alternating);
    check_pso("PSO, alternating phases", &alternating, tol);
    let sequential = pso_alone(tol);
    assert!(
        alternating
            .grasps
            .iter()
            .zip(&sequential.grasps)
            .any(|(a, s)| a.final_pose != s.final_pose),
        "alternating phases gave every grasp the sequential phases' pose: the option does nothing"
    );
}

#[test]
fn pso_never_lowers_shape_complementarity_from_feasible_starts() {
    // The C-shape's initial hand poses penetrate by a few millimetres; with a tolerance above
    // that every start is feasible and shape complementarity itself must never fall.
    let tol = 0.01;
    let r = pso_alone(tol);
    let feasible = check_pso("PSO, 1 cm tolerance", &r, tol);
    assert!(
        feasible * 2 >= r.grasps.len() && feasible > 0,
        "only {feasible} of {} PSO grasps start within a 1 cm tolerance: the check is nearly vacuous",
        r.grasps.len()
    );
}

/// The deepest any collider of `grasp` sits inside any of the physics `parts`, by parry's
/// contact query on every collider and part, with no culling (an independent computation of
/// the stored `penetration_m`).
fn brute_force_solid_depth(
    hand: &Hand,
    grasp: &bimanus::pipeline::GraspRecord,
    parts: &[parry3d::shape::ConvexPolyhedron],
) -> f32 {
    let mut deepest = 0.0f32;
    for (l, pose) in links_at(hand, &grasp.final_pose).iter().enumerate() {
        for c in &hand.model.links[l].colliders {
            for part in parts {
                let contact = parry3d::query::contact(
                    &(*pose * c.link_from_shape),
                    c.shape.as_ref(),
                    &Pose::IDENTITY,
                    part,
                    0.0,
                );
                if let Ok(Some(contact)) = contact {
                    deepest = deepest.max(-contact.dist);
                }
            }
        }
    }
    deepest
}

/// No stored grasp has a collider deeper inside a physics part than the tolerance allows, by a
/// contact query on every collider and part without culling. Regression: parry gave one part
/// of the YCB skillet lid (at 0.4 m) a face whose normal was not the face's, and the culling
/// plane through that face's first vertex took 30 of its 98 grasps, with colliders 2 to 50 mm
/// inside that part, for clear of it (stored at 0 mm; both engines' shake tests found them
/// there). parry's GJK on that part is itself not exact (it reports a cylinder 1.8 mm inside it
/// whose bounding sphere a supporting plane separates from every vertex), so the bound is the
/// tolerance plus 1 mm rather than equality.
#[test]
fn no_stored_grasp_sits_in_a_physics_part_deeper_than_the_tolerance() {
    let skillet =
        common::shared_dir("no_stored_grasp_sits_in_a_physics_part_deeper_than_the_tolerance").map(|shared| {
            let mut s = RunConfig::default();
            s.object.target_extent_m = Some(0.4);
            s.shake_test.enabled = false;
            let loaded = load_object(&shared.join("objects/ycb/skillet_lid.urdf")).unwrap();
            run_object(loaded, hands(), Arc::new(s), 7).unwrap()
        });
    let mut cases: Vec<(&str, &ObjectResult)> = vec![("cylinder (bundled)", result(CloseMethod::Pso))];
    if let Some(r) = &skillet {
        cases.push(("YCB skillet lid at 0.4 m", r));
    }
    let tolerance = RunConfig::default().close_fingers.penetration_tolerance_m;
    for (case, r) in cases {
        assert!(!r.grasps.is_empty(), "{case}: no grasp to check");
        let parts: Vec<_> = r
            .object
            .hulls
            .iter()
            .filter_map(|h| parry3d::shape::ConvexPolyhedron::from_convex_hull(h))
            .collect();
        for g in &r.grasps {
            let brute = brute_force_solid_depth(hands().hand(g.side), g, &parts);
            assert!(
                brute <= tolerance + 1e-3,
                "{case} {}: stored {} m deep in the physics parts, a contact query on every part finds {brute} m",
                g.grasp_id,
                g.refinement.penetration_m
            );
        }
    }
}
