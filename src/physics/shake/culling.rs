//! A narrow phase that skips the ball-against-part queries an object part's supporting planes
//! prove empty. Most of a shake test's ball links near the object are more than rapier's
//! prediction distance from most parts whose bounding boxes they overlap; parry answers each of
//! those with a GJK projection on the part's hull, the costliest query of the test. A plane
//! test gives the same answer, an empty manifold, for a fraction of the cost, so the contacts
//! and the tables do not change as long as every culled ball is beyond [`MIN_CULL_REACH_M`].
//! Only an object of one collider per part is culled: a compound's parts are queried by parry
//! itself.

use crate::math::{supporting_face_planes, Pose, Vec3};
use parry3d::query::details::NormalConstraints;
use parry3d::query::{
    ClosestPoints, Contact, ContactManifold, ContactManifoldsWorkspace, DefaultQueryDispatcher, NonlinearRigidMotion,
    PersistentQueryDispatcher, QueryDispatcher, ShapeCastHit, ShapeCastOptions, Unsupported,
};
use parry3d::shape::{ConvexPolyhedron, Shape, SharedShape};
use std::sync::Arc;

/// How much farther than its radius and the prediction distance a ball must be beyond a part's
/// supporting plane before its query is skipped (m): above the planes' rounding (about 1e-7 m).
const CULL_MARGIN_M: f32 = 1e-4;

/// No ball is culled at a smaller distance from a part than this (m). parry's point projection
/// can stall near a hull and call a point outside it inside, then give a deep phantom contact:
/// up to 9 to 11 mm from the hull on the skillet-lid part, a random cloud, a thin plate and a
/// round hull (a review's probes, 2026-12-25). Culling such a ball would drop that contact, so
/// culling starts well beyond. With rapier's 2 cm prediction every ball is past it.
pub const MIN_CULL_REACH_M: f32 = 0.02;

/// One object part: its shape (kept, so that its address stays its own), that address, its
/// bounding sphere and its supporting face planes, in the part's frame.
#[derive(Debug)]
struct CulledPart {
    _shape: SharedShape,
    address: usize,
    centre: Vec3,
    radius: f32,
    planes: Vec<(Vec3, f32)>,
}

/// The supporting planes of an object's parts, shared by every test of the object.
#[derive(Debug, Default)]
pub struct PartPlanes {
    parts: Vec<CulledPart>,
    /// Queries culled so far, for the tests that check culling happened.
    #[cfg(test)]
    pub(super) culled: std::sync::atomic::AtomicUsize,
}

impl PartPlanes {
    /// The planes of the convex polyhedra among `parts`, which must be the shapes the object's
    /// colliders hold: a query on any other polyhedron is left to parry.
    pub fn new<'a>(parts: impl IntoIterator<Item = &'a SharedShape>) -> Self {
        let parts = parts
            .into_iter()
            .filter_map(|shape| {
                let hull = shape.as_convex_polyhedron()?;
                let points = hull.points();
                let centre = points.iter().copied().sum::<Vec3>() / points.len().max(1) as f32;
                let radius = points.iter().map(|p| p.distance(centre)).fold(0.0, f32::max);
                Some(CulledPart {
                    _shape: shape.clone(),
                    address: address_of(hull),
                    centre,
                    radius,
                    planes: supporting_face_planes(hull),
                })
            })
            .collect();
        PartPlanes {
            parts,
            #[cfg(test)]
            culled: Default::default(),
        }
    }

    /// Whether a point at `centre` (the part's frame) is provably farther than `reach` from the
    /// part `hull`; false for a hull not among the parts.
    fn clear_of(&self, hull: &ConvexPolyhedron, centre: Vec3, reach: f32) -> bool {
        let address = address_of(hull);
        let Some(part) = self.parts.iter().find(|p| p.address == address) else {
            return false;
        };
        // The hull lies within its bounding sphere and behind each of its planes, so a centre
        // beyond either by more than `reach` is at least that far from every hull point.
        centre.distance(part.centre) - part.radius > reach
            || part
                .planes
                .iter()
                .any(|(normal, offset)| normal.dot(centre) - offset > reach)
    }

    /// Whether the pair (`g1`, `g2` with `g2` at `pos12` in `g1`'s frame) is a ball and one of
    /// the parts, the ball's centre more than its radius + `prediction` + [`CULL_MARGIN_M`] (and
    /// at least [`MIN_CULL_REACH_M`]) from the part's hull: then parry's manifold is empty.
    fn separated(&self, pos12: &Pose, g1: &dyn Shape, g2: &dyn Shape, prediction: f32) -> bool {
        let (ball, hull, centre) = match (
            g1.as_ball(),
            g2.as_convex_polyhedron(),
            g1.as_convex_polyhedron(),
            g2.as_ball(),
        ) {
            (Some(ball), Some(hull), _, _) => (ball, hull, pos12.inverse().translation),
            (_, _, Some(hull), Some(ball)) => (ball, hull, pos12.translation),
            _ => return false,
        };
        let reach = ball.radius + prediction + CULL_MARGIN_M;
        reach >= MIN_CULL_REACH_M && self.clear_of(hull, centre, reach)
    }
}

/// A hull's address, to recognise a part among a query's shapes (compared, never followed).
fn address_of(hull: &ConvexPolyhedron) -> usize {
    hull as *const ConvexPolyhedron as usize
}

/// parry's default dispatcher, with the ball-against-part queries that [`PartPlanes`] proves
/// empty answered without it. Its manifolds are the ones parry would give: for such a pair
/// parry clears the manifold's points and keeps the rest, and so does this.
#[derive(Clone, Debug)]
pub struct CullingDispatcher {
    planes: Arc<PartPlanes>,
}

impl CullingDispatcher {
    /// The dispatcher for one object's parts.
    pub fn new(planes: Arc<PartPlanes>) -> Self {
        CullingDispatcher { planes }
    }
}

impl QueryDispatcher for CullingDispatcher {
    fn intersection_test(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
    ) -> Result<parry3d::query::ShapeIntersection, Unsupported> {
        DefaultQueryDispatcher.intersection_test(pos12, g1, g2)
    }

    fn distance(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
    ) -> Result<parry3d::query::ShapeDistance, Unsupported> {
        DefaultQueryDispatcher.distance(pos12, g1, g2)
    }

    fn contact(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        prediction: f32,
    ) -> Result<Option<Contact>, Unsupported> {
        DefaultQueryDispatcher.contact(pos12, g1, g2, prediction)
    }

    fn closest_points(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        max_dist: f32,
    ) -> Result<ClosestPoints, Unsupported> {
        DefaultQueryDispatcher.closest_points(pos12, g1, g2, max_dist)
    }

    fn cast_shapes(
        &self,
        pos12: &Pose,
        local_vel12: Vec3,
        g1: &dyn Shape,
        g2: &dyn Shape,
        options: ShapeCastOptions,
    ) -> Result<Option<ShapeCastHit>, Unsupported> {
        DefaultQueryDispatcher.cast_shapes(pos12, local_vel12, g1, g2, options)
    }

    fn cast_shapes_nonlinear(
        &self,
        motion1: &NonlinearRigidMotion,
        g1: &dyn Shape,
        motion2: &NonlinearRigidMotion,
        g2: &dyn Shape,
        start_time: f32,
        end_time: f32,
        stop_at_penetration: bool,
    ) -> Result<Option<ShapeCastHit>, Unsupported> {
        DefaultQueryDispatcher.cast_shapes_nonlinear(
            motion1,
            g1,
            motion2,
            g2,
            start_time,
            end_time,
            stop_at_penetration,
        )
    }
}

impl<ManifoldData, ContactData> PersistentQueryDispatcher<ManifoldData, ContactData> for CullingDispatcher
where
    ManifoldData: Default + Clone + Send + Sync,
    ContactData: Default + Copy + Send + Sync,
{
    fn contact_manifolds(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        prediction: f32,
        manifolds: &mut Vec<ContactManifold<ManifoldData, ContactData>>,
        workspace: &mut Option<ContactManifoldsWorkspace>,
    ) -> Result<(), Unsupported> {
        if self.planes.separated(pos12, g1, g2, prediction) {
            #[cfg(test)]
            self.planes.culled.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            // parry's path for two convex shapes: one manifold, its points cleared.
            if manifolds.is_empty() {
                manifolds.push(ContactManifold::new());
            }
            manifolds[0].clear();
            return Ok(());
        }
        DefaultQueryDispatcher.contact_manifolds(pos12, g1, g2, prediction, manifolds, workspace)
    }

    fn contact_manifold_convex_convex(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        normal_constraints1: Option<&dyn NormalConstraints>,
        normal_constraints2: Option<&dyn NormalConstraints>,
        prediction: f32,
        manifold: &mut ContactManifold<ManifoldData, ContactData>,
    ) -> Result<(), Unsupported> {
        // Nothing is culled here: rapier calls only `contact_manifolds`, and parry's composite
        // shapes recurse through its own dispatcher.
        DefaultQueryDispatcher.contact_manifold_convex_convex(
            pos12,
            g1,
            g2,
            normal_constraints1,
            normal_constraints2,
            prediction,
            manifold,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::super::sim::CONTACT_PREDICTION_M as PREDICTION;
    use super::*;
    use parry3d::shape::{Ball, Capsule};
    use rand::{Rng, SeedableRng};

    /// The smallest ball of the bundled RH8D's links (m).
    const SMALLEST_RH8D_BALL_M: f32 = 0.0055;

    /// The YCB skillet-lid part on which parry gives a face a wrong normal, and a random cloud.
    fn hulls() -> Vec<(&'static str, SharedShape)> {
        let lid = crate::test_support::skillet_lid_part();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
        let cloud: Vec<Vec3> = (0..300)
            .map(|_| {
                Vec3::new(
                    rng.random_range(-0.05..0.05),
                    rng.random_range(-0.03..0.03),
                    rng.random_range(-0.02..0.02),
                )
            })
            .collect();
        [("skillet lid part", lid), ("random cloud", cloud)]
            .into_iter()
            .map(|(name, points)| (name, SharedShape::convex_hull(&points).expect("a hull")))
            .collect()
    }

    /// The manifolds of parry's own dispatcher and of the culling one, each from a copy of
    /// `start`, for `g2` at `pos12` in `g1`'s frame.
    fn both(
        culling: &CullingDispatcher,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        start: &[ContactManifold<(), ()>],
    ) -> [Vec<ContactManifold<(), ()>>; 2] {
        let (mut parry, mut culled) = (start.to_vec(), start.to_vec());
        DefaultQueryDispatcher
            .contact_manifolds(pos12, g1, g2, PREDICTION, &mut parry, &mut None)
            .expect("supported");
        culling
            .contact_manifolds(pos12, g1, g2, PREDICTION, &mut culled, &mut None)
            .expect("supported");
        [parry, culled]
    }

    /// Everything a manifold holds that the solver reads, as bits.
    fn key(manifolds: &[ContactManifold<(), ()>]) -> Vec<Vec<u32>> {
        manifolds
            .iter()
            .map(|m| {
                let mut bits: Vec<u32> = [m.local_n1, m.local_n2]
                    .iter()
                    .flat_map(|v| v.to_array())
                    .map(f32::to_bits)
                    .collect();
                for p in &m.points {
                    bits.extend(
                        [p.local_p1, p.local_p2]
                            .iter()
                            .flat_map(|v| v.to_array())
                            .map(f32::to_bits),
                    );
                    bits.push(p.dist.to_bits());
                }
                bits
            })
            .collect()
    }

    /// On seeded random poses of a ball and a capsule about two hulls, both parts of one
    /// object, the culling dispatcher's manifolds are bit for bit parry's, from an empty start
    /// and from a previous contact, in both shape orders; and it does skip: most far balls are
    /// culled, no touching one is.
    #[test]
    fn culled_queries_give_parrys_manifolds() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        let ball = Ball::new(0.008);
        let capsule = Capsule::new_y(0.006, 0.008);
        let hulls = hulls();
        let shapes: Vec<SharedShape> = hulls.iter().map(|(_, hull)| hull.clone()).collect();
        let culling = CullingDispatcher::new(Arc::new(PartPlanes::new(&shapes)));
        for (name, hull) in hulls {
            let aabb = hull.compute_local_aabb();
            let (mut culled, mut far, mut touching) = (0, 0, 0);
            for case in 0..2000 {
                let centre = Vec3::new(
                    rng.random_range(aabb.mins.x - 0.04..aabb.maxs.x + 0.04),
                    rng.random_range(aabb.mins.y - 0.04..aabb.maxs.y + 0.04),
                    rng.random_range(aabb.mins.z - 0.04..aabb.maxs.z + 0.04),
                );
                let turn = Vec3::new(
                    rng.random_range(-3.0..3.0),
                    rng.random_range(-3.0..3.0),
                    rng.random_range(-3.0..3.0),
                );
                let hull_from_link = Pose::new(centre, turn);
                let mut start = vec![ContactManifold::<(), ()>::new()];
                DefaultQueryDispatcher
                    .contact_manifolds(&hull_from_link, &*hull, &ball, PREDICTION, &mut start, &mut None)
                    .unwrap();
                let distance = parry3d::query::distance(&Pose::IDENTITY, &*hull, &hull_from_link, &ball)
                    .unwrap()
                    .distance;
                for link in [&ball as &dyn Shape, &capsule] {
                    for (order, (pos12, g1, g2)) in
                        [(hull_from_link, &*hull, link), (hull_from_link.inverse(), link, &*hull)]
                            .into_iter()
                            .enumerate()
                    {
                        for from in [&[][..], &start[..]] {
                            let [parry, culled_manifolds] = both(&culling, &pos12, g1, g2, from);
                            assert_eq!(
                                key(&parry),
                                key(&culled_manifolds),
                                "{name}, case {case}, order {order}"
                            );
                        }
                    }
                }
                let skipped = culling.planes.separated(&hull_from_link, &*hull, &ball, PREDICTION);
                culled += skipped as usize;
                if distance > 0.03 {
                    far += 1;
                }
                if distance < 0.001 {
                    touching += 1;
                    assert!(
                        !skipped,
                        "{name}, case {case}: a ball {distance} m from the part was culled"
                    );
                }
            }
            assert!(
                touching > 50 && far > 200,
                "{name}: {touching} touching, {far} far cases"
            );
            assert!(culled * 10 > far * 7, "{name}: {culled} culled of {far} far balls");
        }
    }

    /// A polyhedron that is not one of the object's parts is left to parry.
    #[test]
    fn other_hulls_are_not_culled() {
        let hulls = hulls();
        let culling = CullingDispatcher::new(Arc::new(PartPlanes::new(std::slice::from_ref(&hulls[0].1))));
        let far = Pose::translation(10.0, 0.0, 0.0);
        assert!(culling
            .planes
            .separated(&far, &*hulls[0].1, &Ball::new(0.01), PREDICTION));
        assert!(!culling
            .planes
            .separated(&far, &*hulls[1].1, &Ball::new(0.01), PREDICTION));
    }

    /// Nothing is culled nearer than [`MIN_CULL_REACH_M`], where parry can call a point outside a
    /// hull inside it: a small ball with no prediction is left to parry however far it is.
    #[test]
    fn no_ball_is_culled_within_the_minimum_reach() {
        let hulls = hulls();
        let culling = CullingDispatcher::new(Arc::new(PartPlanes::new(std::slice::from_ref(&hulls[0].1))));
        let far = Pose::translation(10.0, 0.0, 0.0);
        assert!(!culling.planes.separated(&far, &*hulls[0].1, &Ball::new(0.004), 0.0));
        assert!(culling
            .planes
            .separated(&far, &*hulls[0].1, &Ball::new(0.004), PREDICTION));
    }

    /// The RH8D's smallest ball straight in front of every face of both hulls, from 1 mm inside
    /// the culling distance to 1 mm beyond it, with the simulation's prediction: the culling
    /// dispatcher's manifolds are parry's, and the balls beyond the distance are culled.
    #[test]
    fn balls_at_the_culling_distance_get_parrys_manifolds() {
        let ball = Ball::new(SMALLEST_RH8D_BALL_M);
        let reach = SMALLEST_RH8D_BALL_M + PREDICTION + CULL_MARGIN_M;
        for (name, hull) in hulls() {
            let culling = CullingDispatcher::new(Arc::new(PartPlanes::new(std::slice::from_ref(&hull))));
            let polyhedron = hull.as_convex_polyhedron().expect("a polyhedron");
            let planes = supporting_face_planes(polyhedron);
            let (mut culled, mut beyond) = (0, 0);
            for (face, (normal, offset)) in polyhedron.faces().iter().zip(&planes) {
                let first = polyhedron.vertices_adj_to_face()[face.first_vertex_or_edge as usize] as usize;
                let on_plane = polyhedron.points()[first] + *normal * (offset - normal.dot(polyhedron.points()[first]));
                for off in [-1e-3, -1e-4, 1e-4, 1e-3] {
                    let at = Pose::from_translation(on_plane + *normal * (reach + off));
                    let [parry, culled_manifolds] = both(&culling, &at, &*hull, &ball, &[]);
                    assert_eq!(key(&parry), key(&culled_manifolds), "{name}, offset {off}");
                    if off > 0.0 {
                        beyond += 1;
                        culled += culling.planes.separated(&at, &*hull, &ball, PREDICTION) as usize;
                    }
                }
            }
            assert_eq!(culled, beyond, "{name}: every ball beyond the distance is culled");
        }
    }
}
