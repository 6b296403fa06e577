//! A plain triangle mesh and the geometric facts derived from it: area, volume, centroid, closure.

use crate::math::Vec3;
use std::collections::HashMap;

/// An indexed triangle mesh, in metres, with counter-clockwise (outward) winding where known.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriMesh {
    pub vertices: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
}

impl TriMesh {
    /// The three corners of triangle `t`.
    pub fn corners(&self, t: usize) -> [Vec3; 3] {
        let [a, b, c] = self.triangles[t];
        [
            self.vertices[a as usize],
            self.vertices[b as usize],
            self.vertices[c as usize],
        ]
    }

    /// Twice-area-weighted normal (unnormalised cross product) of triangle `t`.
    pub fn scaled_normal(&self, t: usize) -> Vec3 {
        let [a, b, c] = self.corners(t);
        (b - a).cross(c - a)
    }

    /// Total surface area.
    pub fn area(&self) -> f32 {
        (0..self.triangles.len())
            .map(|t| 0.5 * self.scaled_normal(t).length())
            .sum()
    }

    /// Signed enclosed volume (positive for outward winding); meaningful only when closed.
    pub fn signed_volume(&self) -> f64 {
        (0..self.triangles.len())
            .map(|t| {
                let [a, b, c] = self.corners(t).map(|v| v.as_dvec3());
                a.dot(b.cross(c)) / 6.0
            })
            .sum()
    }

    /// Centroid of the enclosed solid; meaningful only when closed and the volume is non-zero.
    pub fn volume_centroid(&self) -> Option<Vec3> {
        let mut volume = 0.0f64;
        let mut moment = glam::DVec3::ZERO;
        for t in 0..self.triangles.len() {
            let [a, b, c] = self.corners(t).map(|v| v.as_dvec3());
            let v = a.dot(b.cross(c)) / 6.0;
            volume += v;
            moment += v * (a + b + c) / 4.0;
        }
        (volume.abs() > 1e-15).then(|| (moment / volume).as_vec3())
    }

    /// Centroid of the surface, each triangle weighted by its area.
    pub fn area_centroid(&self) -> Option<Vec3> {
        let mut area = 0.0f64;
        let mut moment = glam::DVec3::ZERO;
        for t in 0..self.triangles.len() {
            let [a, b, c] = self.corners(t).map(|v| v.as_dvec3());
            let w = 0.5 * (b - a).cross(c - a).length();
            area += w;
            moment += w * (a + b + c) / 3.0;
        }
        (area > 0.0).then(|| (moment / area).as_vec3())
    }

    /// True when every edge is shared by exactly two triangles traversing it in opposite
    /// directions, after merging vertices that coincide (scans often duplicate seam vertices).
    pub fn is_watertight(&self) -> bool {
        let welded = self.welded_indices();
        let mut directed: HashMap<(u32, u32), i32> = HashMap::with_capacity(self.triangles.len() * 3);
        for tri in &self.triangles {
            let t = tri.map(|i| welded[i as usize]);
            if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
                continue;
            }
            for k in 0..3 {
                *directed.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
            }
        }
        !directed.is_empty()
            && directed
                .iter()
                .all(|(&(a, b), &n)| n == 1 && directed.get(&(b, a)) == Some(&1))
    }

    /// For each vertex, the index of the first vertex at the same position (bitwise).
    fn welded_indices(&self) -> Vec<u32> {
        let mut first: HashMap<[u32; 3], u32> = HashMap::with_capacity(self.vertices.len());
        self.vertices
            .iter()
            .enumerate()
            .map(|(i, v)| {
                *first
                    .entry([v.x.to_bits(), v.y.to_bits(), v.z.to_bits()])
                    .or_insert(i as u32)
            })
            .collect()
    }

    /// Axis-aligned bounds `(min, max)`, or `None` for an empty mesh.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        let first = *self.vertices.first()?;
        Some(
            self.vertices
                .iter()
                .fold((first, first), |(lo, hi), &v| (lo.min(v), hi.max(v))),
        )
    }

    /// Applies `f` to every vertex.
    pub fn map_vertices(&mut self, f: impl Fn(Vec3) -> Vec3) {
        for v in &mut self.vertices {
            *v = f(*v);
        }
    }

    /// Appends `other`'s triangles to this mesh.
    pub fn append(&mut self, other: &TriMesh) {
        let offset = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.triangles
            .extend(other.triangles.iter().map(|t| t.map(|i| i + offset)));
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A unit cube centred at `centre`, outward winding.
    pub fn unit_cube(centre: Vec3) -> TriMesh {
        let vertices = (0..8)
            .map(|i| {
                centre
                    + Vec3::new(
                        (i & 1) as f32 - 0.5,
                        ((i >> 1) & 1) as f32 - 0.5,
                        ((i >> 2) & 1) as f32 - 0.5,
                    )
            })
            .collect();
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let triangles = quads
            .iter()
            .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
            .collect();
        TriMesh { vertices, triangles }
    }

    #[test]
    fn cube_volume_area_and_centroids() {
        let m = unit_cube(Vec3::new(1.0, 2.0, 3.0));
        assert!((m.signed_volume() - 1.0).abs() < 1e-9);
        assert!((m.area() - 6.0).abs() < 1e-5);
        assert!((m.volume_centroid().unwrap() - Vec3::new(1.0, 2.0, 3.0)).length() < 1e-5);
        assert!((m.area_centroid().unwrap() - Vec3::new(1.0, 2.0, 3.0)).length() < 1e-5);
        assert!(m.is_watertight());
    }

    #[test]
    fn open_mesh_is_not_watertight() {
        let mut m = unit_cube(Vec3::ZERO);
        m.triangles.pop();
        assert!(!m.is_watertight());
    }

    #[test]
    fn reversed_winding_gives_negative_volume() {
        let mut m = unit_cube(Vec3::ZERO);
        for t in &mut m.triangles {
            t.swap(1, 2);
        }
        assert!((m.signed_volume() + 1.0).abs() < 1e-9);
    }
}
