//! `bimanus hand preview`: a glTF scene of a profile before any run. Each C-shape
//! configuration gets a column: the right hand (front row) and the left hand (back row) at the
//! configuration's preshape, the C-shape shell in its palm frame, the palm frame's axes, and
//! the hand surface points sampled on the contact links. Built with the exporter's parts.

use super::gltf::{arrow, cube, scene_glb, Part, LEFT_HAND_COLOUR, RIGHT_HAND_COLOUR};
use crate::error::{Error, Result};
use crate::hand::profile::collider_trimesh;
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

/// The C-shape shell of `c` in the palm frame: the sector between the radii about the C's
/// axis (z, through `inner_radius` in front of the palm origin), leaving out the mouth.
pub fn c_shape_shell(c: &CShapeConfig) -> TriMesh {
    let gap = open_half_angle(c);
    let span = std::f32::consts::TAU - 2.0 * gap;
    let n = SHELL_SEGMENTS;
    let mut mesh = TriMesh::default();
    for i in 0..=n {
        let phi = gap + span * i as f32 / n as f32;
        for (r, z) in [
            (c.inner_radius, -0.5 * c.width),
            (c.inner_radius, 0.5 * c.width),
            (c.outer_radius, 0.5 * c.width),
            (c.outer_radius, -0.5 * c.width),
        ] {
            mesh.vertices
                .push(Vec3::new(c.inner_radius + r * phi.cos(), r * phi.sin(), z));
        }
    }
    for i in 0..n as u32 {
        let (a, b) = (4 * i, 4 * (i + 1));
        for k in 0..4u32 {
            let (p, q) = (k, (k + 1) % 4);
            mesh.triangles.push([a + p, b + p, b + q]);
            mesh.triangles.push([a + p, b + q, a + q]);
        }
    }
    let last = 4 * n as u32;
    mesh.triangles.extend([
        [0, 2, 1],
        [0, 3, 2],
        [last, last + 1, last + 2],
        [last, last + 2, last + 3],
    ]);
    mesh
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
        points.append(&cube(poses[sp.link] * sp.position_link_frame, POINT_HALF_M));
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

/// Every part of the preview: configuration k in column k (world x), right hands in row 0,
/// left hands in row 1 (world y); palm frames aligned with the world axes.
pub fn preview_parts(pair: &HandPair) -> Vec<Part> {
    let mut parts = Vec::new();
    for k in 0..pair.c_shapes.len() {
        for (row, side) in Side::BOTH.into_iter().enumerate() {
            let at = Pose::from_translation(Vec3::new(k as f32 * SPACING_M, row as f32 * SPACING_M, 0.0));
            parts.extend(hand_parts(pair, side, k, &at));
        }
    }
    parts
}

/// The preview as a GLB.
pub fn preview_glb(pair: &HandPair) -> Result<Vec<u8>> {
    scene_glb(&preview_parts(pair)).map_err(|message| Error::Output {
        path: pair.profile_path.clone(),
        message: format!("preview: {message}"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shell_vertices_lie_on_the_c_shape_boundary() {
        let c: CShapeConfig =
            toml::from_str("inner_radius = 0.03\nouter_radius = 0.05\nwidth = 0.08\npreshape = 0.0").unwrap();
        let mesh = c_shape_shell(&c);
        for v in &mesh.vertices {
            // The C frame's origin is inner_radius in front of the palm origin.
            let local = *v - Vec3::new(c.inner_radius, 0.0, 0.0);
            let rho = (local.x * local.x + local.y * local.y).sqrt();
            assert!(
                (rho - c.inner_radius).abs() < 1e-5 || (rho - c.outer_radius).abs() < 1e-5,
                "vertex {v:?} at radius {rho}"
            );
            let angle = local.y.atan2(local.x).abs();
            assert!(angle >= open_half_angle(&c) - 1e-4, "vertex {v:?} is in the mouth");
        }
    }
}
