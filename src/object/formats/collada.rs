//! The COLLADA reader (`.dae`, through mesh-loader): one part per geometry.

use crate::error::{Error, Result};
use crate::math::Vec3;
use crate::object::mesh::TriMesh;
use std::path::Path;

/// Reads a COLLADA file's geometries, placed by its visual scene and scaled by its `<unit>`:
/// one part per geometry.
pub fn load_collada(path: &Path) -> Result<Vec<TriMesh>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let scene = mesh_loader::collada::from_slice(&bytes).map_err(|e| {
        Error::mesh(
            path,
            format!(
                "not a COLLADA file bimanus can read: {e}; convert it to .obj or .glb (e.g. with Blender or assimp)"
            ),
        )
    })?;
    Ok(scene
        .meshes
        .into_iter()
        .map(|m| TriMesh {
            vertices: m.vertices.into_iter().map(Vec3::from).collect(),
            triangles: m.faces,
        })
        .collect())
}
