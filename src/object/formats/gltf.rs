//! The glTF reader (`.glb`, `.gltf`, through the gltf crate): one part per placed triangle
//! primitive.

use crate::error::{Error, Result};
use crate::math::Vec3;
use crate::object::mesh::TriMesh;
use std::path::Path;

/// Deepest node hierarchy followed in a glTF scene (guards against cyclic node references).
const MAX_GLTF_DEPTH: usize = 64;

/// Reads every triangle primitive of a glTF file's default scene (or first scene, or every mesh
/// when there is no scene), placed by its node's world transform: one part per primitive.
pub fn load_gltf(path: &Path) -> Result<Vec<TriMesh>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let gltf = gltf::Gltf::from_slice(&bytes).map_err(|e| Error::mesh(path, format!("not a valid glTF file: {e}")))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut buffers = Vec::new();
    for buffer in gltf.buffers() {
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => gltf
                .blob
                .clone()
                .ok_or_else(|| Error::mesh(path, "the binary chunk the buffers refer to is missing"))?,
            gltf::buffer::Source::Uri(uri) if uri.starts_with("data:") => {
                return Err(Error::mesh(
                    path,
                    format!(
                        "buffer {} is embedded as a data: URI, which bimanus does not read; export the object as binary glTF (.glb)",
                        buffer.index()
                    ),
                ))
            }
            gltf::buffer::Source::Uri(uri) => {
                let file = dir.join(uri);
                crate::error::require_regular_file(&file, "the glTF buffer")?;
                std::fs::read(&file).map_err(|e| Error::io(&file, e))?
            }
        };
        if data.len() < buffer.length() {
            return Err(Error::mesh(
                path,
                format!(
                    "buffer {} holds {} bytes, the file declares {}",
                    buffer.index(),
                    data.len(),
                    buffer.length()
                ),
            ));
        }
        buffers.push(data);
    }
    let mut parts = Vec::new();
    match gltf.default_scene().or_else(|| gltf.scenes().next()) {
        Some(scene) => {
            for node in scene.nodes() {
                gltf_node_parts(path, &node, glam::Mat4::IDENTITY, &buffers, 0, &mut parts)?;
            }
        }
        None => {
            for mesh in gltf.meshes() {
                gltf_mesh_parts(path, &mesh, glam::Mat4::IDENTITY, &buffers, &mut parts)?;
            }
        }
    }
    Ok(parts)
}

fn gltf_node_parts(
    path: &Path,
    node: &gltf::Node,
    parent: glam::Mat4,
    buffers: &[Vec<u8>],
    depth: usize,
    out: &mut Vec<TriMesh>,
) -> Result<()> {
    if depth > MAX_GLTF_DEPTH {
        return Err(Error::mesh(
            path,
            format!("node hierarchy deeper than {MAX_GLTF_DEPTH} levels (a cycle?)"),
        ));
    }
    let world = parent * glam::Mat4::from_cols_array_2d(&node.transform().matrix());
    if let Some(mesh) = node.mesh() {
        gltf_mesh_parts(path, &mesh, world, buffers, out)?;
    }
    for child in node.children() {
        gltf_node_parts(path, &child, world, buffers, depth + 1, out)?;
    }
    Ok(())
}

fn gltf_mesh_parts(
    path: &Path,
    mesh: &gltf::Mesh,
    world: glam::Mat4,
    buffers: &[Vec<u8>],
    out: &mut Vec<TriMesh>,
) -> Result<()> {
    for primitive in mesh.primitives() {
        if primitive.mode() != gltf::mesh::Mode::Triangles {
            continue;
        }
        let reader = primitive.reader(|b| buffers.get(b.index()).map(|d| d.as_slice()));
        let vertices: Vec<Vec3> = reader
            .read_positions()
            .ok_or_else(|| {
                Error::mesh(
                    path,
                    format!(
                        "mesh {} primitive {} has no POSITION attribute",
                        mesh.index(),
                        primitive.index()
                    ),
                )
            })?
            .map(|p| world.transform_point3(Vec3::from(p)))
            .collect();
        let indices: Vec<u32> = match reader.read_indices() {
            Some(i) => i.into_u32().collect(),
            None => (0..vertices.len() as u32).collect(),
        };
        out.push(TriMesh {
            vertices,
            triangles: indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect(),
        });
    }
    Ok(())
}
