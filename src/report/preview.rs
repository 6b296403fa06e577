//! `bimanus hand preview`: a glTF scene of a profile before any run. Each C-shape
//! configuration gets a column: the right hand (upper row) and the left hand (lower row) at the
//! configuration's preshape, the C-shape's outline in its palm frame, the palm frame's axes,
//! and the hand surface points sampled on the contact links. Built with the exporter's parts;
//! the HTML report shows each side's row in its own viewer.

use super::gltf::{arrow, bar, scene_glb, Part, LEFT_HAND_COLOUR, RIGHT_HAND_COLOUR};
use crate::error::{Error, Result};
use crate::hand::model::collider_trimesh;
use crate::hand::{CShapeConfig, HandPair, Side};
use crate::math::{Pose, Vec3};
use crate::object::TriMesh;

const SHELL_COLOUR: [f32; 4] = [0.3, 0.8, 0.4, 1.0];
const OTHER_LINK_COLOUR: [f32; 4] = [0.45, 0.45, 0.45, 1.0];
const POINT_COLOUR: [f32; 4] = [0.95, 0.1, 0.6, 1.0];
const AXIS_COLOURS: [[f32; 4]; 3] = [[0.9, 0.1, 0.1, 1.0], [0.1, 0.8, 0.1, 1.0], [0.1, 0.2, 0.95, 1.0]];
/// Spacing of the columns and rows (m), palm axis length (m), point marker half edge (m).
const SPACING_M: f32 = 0.35;
const AXIS_M: f32 = 0.05;
const POINT_HALF_M: f32 = 0.0008;
const SHELL_SEGMENTS: usize = 24;
/// Thickness of the C-shape outline's bars (m).
const SHELL_BAR_M: f32 = 0.0015;

/// Half the angle, seen from the C's axis, that the shell leaves open toward the object: the
/// sector model's `opening_deg / 2`, else where the published forward slot (`|y| < inner cos φ`)
/// leaves the outer radius.
fn open_half_angle(c: &CShapeConfig) -> f32 {
    match c.opening_deg {
        Some(deg) => 0.5 * deg.to_radians(),
        None => (c.inner_radius * c.phi_rad.cos() / c.outer_radius)
            .clamp(0.0, 1.0)
            .asin(),
    }
}

/// The point of the C-shape's boundary at radius `r`, angle `phi` from the approach and
/// height `z` along its axis, in the palm frame (the axis runs `inner_radius` in front of the
/// palm origin, along palm z).
fn shell_point(c: &CShapeConfig, r: f32, phi: f32, z: f32) -> Vec3 {
    Vec3::new(c.inner_radius + r * phi.cos(), r * phi.sin(), z)
}

/// The C-shape's outline in the palm frame, as thin bars: the inner and outer arcs at both end
/// faces and the edges of the mouth, so the hand inside stays visible.
pub fn c_shape_shell(c: &CShapeConfig) -> TriMesh {
    let gap = open_half_angle(c);
    let span = std::f32::consts::TAU - 2.0 * gap;
    let angle = |i: usize| gap + span * i as f32 / SHELL_SEGMENTS as f32;
    let mut mesh = TriMesh::default();
    for z in [-0.5 * c.width, 0.5 * c.width] {
        for r in [c.inner_radius, c.outer_radius] {
            for i in 0..SHELL_SEGMENTS {
                let (a, b) = (shell_point(c, r, angle(i), z), shell_point(c, r, angle(i + 1), z));
                mesh.append(&bar(a, b, SHELL_BAR_M));
            }
        }
        for phi in [gap, -gap] {
            let (a, b) = (
                shell_point(c, c.inner_radius, phi, z),
                shell_point(c, c.outer_radius, phi, z),
            );
            mesh.append(&bar(a, b, SHELL_BAR_M));
        }
    }
    for phi in [gap, -gap] {
        for r in [c.inner_radius, c.outer_radius] {
            let (a, b) = (
                shell_point(c, r, phi, -0.5 * c.width),
                shell_point(c, r, phi, 0.5 * c.width),
            );
            mesh.append(&bar(a, b, SHELL_BAR_M));
        }
    }
    mesh
}

/// A regular tetrahedron in the cube of half edge `half` about `centre`, outward winding: the
/// point marker (a third of a cube's bytes, so a hand's thousands of points stay small).
fn tetrahedron(centre: Vec3, half: f32) -> TriMesh {
    let corners = [
        Vec3::ONE,
        Vec3::new(1.0, -1.0, -1.0),
        Vec3::new(-1.0, 1.0, -1.0),
        Vec3::new(-1.0, -1.0, 1.0),
    ];
    TriMesh {
        vertices: corners.iter().map(|c| centre + *c * half).collect(),
        triangles: vec![[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]],
    }
}

/// The palm frame's axes as arrows (x approach, y fingers, z across), one part each.
fn axes(world_from_palm: &Pose, name: &str) -> Vec<Part> {
    ["x_approach", "y_finger", "z_across"]
        .iter()
        .zip([Vec3::X, Vec3::Y, Vec3::Z])
        .zip(AXIS_COLOURS)
        .map(|((label, axis), colour)| Part {
            name: format!("{name}_palm_{label}"),
            colour,
            mesh: arrow(world_from_palm.translation, *world_from_palm * (axis * AXIS_M), 0.002),
        })
        .collect()
}

/// The parts of one hand at one configuration.
fn hand_parts(pair: &HandPair, side: Side, k: usize, world_from_palm: &Pose) -> Vec<Part> {
    let hand = pair.hand(side);
    let name = format!("c{k}_{}", side.as_str());
    let mut poses = Vec::new();
    hand.world_from_links(world_from_palm, &pair.preshape_joints(side, k), &mut poses);
    let (mut contact, mut other, mut points) = (TriMesh::default(), TriMesh::default(), TriMesh::default());
    for (l, link) in hand.model.links.iter().enumerate() {
        let target = if hand.contact_links.contains(&l) {
            &mut contact
        } else {
            &mut other
        };
        for c in &link.colliders {
            let mut m = collider_trimesh(c);
            m.map_vertices(|v| poses[l] * v);
            target.append(&m);
        }
    }
    for sp in &hand.surface_points {
        points.append(&tetrahedron(poses[sp.link] * sp.position_link_frame, POINT_HALF_M));
    }
    let mut shell = c_shape_shell(&pair.c_shapes[k]);
    shell.map_vertices(|v| *world_from_palm * v);
    let colour = match side {
        Side::Right => RIGHT_HAND_COLOUR,
        Side::Left => LEFT_HAND_COLOUR,
    };
    let mut parts = vec![
        Part {
            name: format!("{name}_contact_links"),
            colour,
            mesh: contact,
        },
        Part {
            name: format!("{name}_other_links"),
            colour: OTHER_LINK_COLOUR,
            mesh: other,
        },
        Part {
            name: format!("{name}_surface_points"),
            colour: POINT_COLOUR,
            mesh: points,
        },
        Part {
            name: format!("{name}_c_shape"),
            colour: SHELL_COLOUR,
            mesh: shell,
        },
    ];
    parts.extend(axes(world_from_palm, &name));
    parts
}

/// One side's row of the preview: configuration k in column k (world y), the row at world
/// z = −`row` × the spacing. Each palm stands with its fingers up (world z), its approach along
/// world y and the C's axis (palm z) along world x, so a z-up viewer looking along x sees each
/// C-shape's profile.
fn side_parts(pair: &HandPair, side: Side, row: usize) -> Vec<Part> {
    let world_from_palm_axes = crate::math::rotation_from_axes(Vec3::Y, Vec3::Z, Vec3::X);
    let mut parts = Vec::new();
    for k in 0..pair.c_shapes.len() {
        let at = Vec3::new(0.0, k as f32 * SPACING_M, -(row as f32) * SPACING_M);
        parts.extend(hand_parts(pair, side, k, &Pose::from_parts(at, world_from_palm_axes)));
    }
    parts
}

/// Every part of the preview: the right hands in row 0, the left hands in row 1.
pub fn preview_parts(pair: &HandPair) -> Vec<Part> {
    Side::BOTH
        .into_iter()
        .enumerate()
        .flat_map(|(row, side)| side_parts(pair, side, row))
        .collect()
}

fn glb(pair: &HandPair, parts: &[Part]) -> Result<Vec<u8>> {
    scene_glb(parts).map_err(|message| Error::Output {
        path: pair.profile_path.clone(),
        message: format!("preview: {message}"),
    })
}

/// The preview as a GLB (`bimanus hand preview`).
pub fn preview_glb(pair: &HandPair) -> Result<Vec<u8>> {
    glb(pair, &preview_parts(pair))
}

/// One side's row of the preview as a GLB (the report's hand section, one viewer per side).
pub fn side_preview_glb(pair: &HandPair, side: Side) -> Result<Vec<u8>> {
    glb(pair, &side_parts(pair, side, 0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn point_marker_faces_point_outward() {
        let centre = Vec3::new(0.1, -0.2, 0.3);
        let m = tetrahedron(centre, 0.001);
        for t in &m.triangles {
            let [a, b, c] = t.map(|i| m.vertices[i as usize]);
            let normal = (b - a).cross(c - a);
            assert!(normal.dot((a + b + c) / 3.0 - centre) > 0.0, "face {t:?} points inward");
        }
    }

    #[test]
    fn shell_vertices_lie_on_the_c_shape_boundary() {
        let c: CShapeConfig =
            toml::from_str("inner_radius = 0.03\nouter_radius = 0.05\nwidth = 0.08\npreshape = 0.0").unwrap();
        let mesh = c_shape_shell(&c);
        assert!(!mesh.triangles.is_empty());
        // Every bar vertex lies within its thickness of a radius and of an end face, or of a mouth edge.
        let near = |a: f32, b: f32| (a - b).abs() <= SHELL_BAR_M;
        for v in &mesh.vertices {
            // The C's axis is inner_radius in front of the palm origin.
            let local = *v - Vec3::new(c.inner_radius, 0.0, 0.0);
            let rho = (local.x * local.x + local.y * local.y).sqrt();
            let on_radius = near(rho, c.inner_radius) || near(rho, c.outer_radius);
            let on_face = near(local.z.abs(), 0.5 * c.width);
            let angle = local.y.atan2(local.x).abs();
            let on_mouth_edge = (angle - open_half_angle(&c)).abs() * rho <= SHELL_BAR_M;
            assert!(
                (on_radius && on_face) || (on_mouth_edge && (on_radius || on_face)),
                "vertex {v:?} at radius {rho}, z {}",
                local.z
            );
            assert!(
                angle * rho >= open_half_angle(&c) * rho - SHELL_BAR_M,
                "vertex {v:?} is in the mouth"
            );
        }
    }
}
