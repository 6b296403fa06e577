//! A narrow phase that skips the ball-against-part queries an object part's supporting planes
//! prove empty. Most of a shake test's ball links near the object are more than rapier's
//! prediction distance from most parts whose bounding boxes they overlap; parry answers each of
//! those with a GJK projection on the part's hull, the costliest query of the test. A plane
//! test gives the same answer, an empty manifold, for a fraction of the cost, so the contacts
//! and the tables do not change.

use crate::math::{supporting_face_planes, Pose, Vec3};
use parry3d::query::details::NormalConstraints;
use parry3d::query::{
    ClosestPoints, Contact, ContactManifold, ContactManifoldsWorkspace, DefaultQueryDispatcher, NonlinearRigidMotion,
    PersistentQueryDispatcher, QueryDispatcher, ShapeCastHit, ShapeCastOptions, Unsupported,
};
use parry3d::shape::{ConvexPolyhedron, Shape};
use std::sync::Arc;

/// How much farther than the prediction distance a ball must be from a part's supporting plane
/// before its query is skipped (m): well above GJK's error, so that a ball parry would still
/// give a contact point is never skipped.
const CULL_MARGIN_M: f32 = 1e-4;

/// One object part: where its hull lives (to recognise it among a query's shapes), its
/// bounding sphere and its supporting face planes, in the part's frame.
#[derive(Debug)]
struct CulledPart {
    hull: *const ConvexPolyhedron,
    centre: Vec3,
    radius: f32,
    planes: Vec<(Vec3, f32)>,
}

// SAFETY: `hull` is only compared by address, never dereferenced.
unsafe impl Send for CulledPart {}
unsafe impl Sync for CulledPart {}

/// The supporting planes of an object's parts, shared by every test of the object.
#[derive(Debug, Default)]
pub struct PartPlanes {
    parts: Vec<CulledPart>,
}

impl PartPlanes {
    /// The planes of `hulls`, which must be the very hulls the object's colliders hold: a query
    /// on any other polyhedron is left to parry.
    pub fn new<'a>(hulls: impl IntoIterator<Item = &'a ConvexPolyhedron>) -> Self {
        let parts = hulls
            .into_iter()
            .map(|hull| {
                let points = hull.points();
                let centre = points.iter().copied().sum::<Vec3>() / points.len().max(1) as f32;
                let radius = points.iter().map(|p| p.distance(centre)).fold(0.0, f32::max);
                CulledPart {
                    hull: hull as *const ConvexPolyhedron,
                    centre,
                    radius,
                    planes: supporting_face_planes(hull),
                }
            })
            .collect();
        PartPlanes { parts }
    }

    /// Whether a ball of `radius` at `centre` (the part's frame) is provably farther than
    /// `reach` from the part `hull`; false for a hull not among the parts.
    fn ball_clear_of(&self, hull: &ConvexPolyhedron, centre: Vec3, reach: f32) -> bool {
        let Some(part) = self.parts.iter().find(|p| std::ptr::eq(p.hull, hull)) else {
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
    /// the parts farther apart than `prediction`, so that parry's manifold would be empty.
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
        self.ball_clear_of(hull, centre, ball.radius + prediction + CULL_MARGIN_M)
    }
}

/// parry's default dispatcher, with the ball-against-part queries that [`PartPlanes`] proves
/// empty answered without it. Its manifolds are the ones parry would give: for such a pair
/// parry clears the manifold's points and keeps the rest, and so does this.
#[derive(Clone, Debug)]
pub struct CullingDispatcher {
    pub planes: Arc<PartPlanes>,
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
        if self.planes.separated(pos12, g1, g2, prediction) {
            manifold.clear();
            return Ok(());
        }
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
    use super::*;
    use parry3d::shape::{Ball, Capsule, SharedShape};
    use rand::{Rng, SeedableRng};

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
            .contact_manifolds(pos12, g1, g2, 0.02, &mut parry, &mut None)
            .expect("supported");
        culling
            .contact_manifolds(pos12, g1, g2, 0.02, &mut culled, &mut None)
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

    /// On seeded random poses of a ball and a capsule about two hulls, the culling dispatcher's
    /// manifolds are bit for bit parry's, from an empty start and from a previous contact, in
    /// both shape orders; and it does skip: most far balls are culled, no touching one is.
    #[test]
    fn culled_queries_give_parrys_manifolds() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        let ball = Ball::new(0.008);
        let capsule = Capsule::new_y(0.006, 0.008);
        for (name, hull) in hulls() {
            let culling = CullingDispatcher {
                planes: Arc::new(PartPlanes::new(hull.as_convex_polyhedron())),
            };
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
                    .contact_manifolds(&hull_from_link, &*hull, &ball, 0.02, &mut start, &mut None)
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
                let skipped = culling.planes.separated(&hull_from_link, &*hull, &ball, 0.02);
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
        let culling = CullingDispatcher {
            planes: Arc::new(PartPlanes::new(hulls[0].1.as_convex_polyhedron())),
        };
        let far = Pose::translation(10.0, 0.0, 0.0);
        assert!(culling.planes.separated(&far, &*hulls[0].1, &Ball::new(0.01), 0.02));
        assert!(!culling.planes.separated(&far, &*hulls[1].1, &Ball::new(0.01), 0.02));
    }
}
