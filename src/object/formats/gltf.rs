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
    use gltf::accessor::{DataType, Dimensions};
    for primitive in mesh.primitives() {
        if primitive.mode() != gltf::mesh::Mode::Triangles {
            continue;
        }
        let at = format!("mesh {} primitive {}", mesh.index(), primitive.index());
        let positions = primitive
            .get(&gltf::Semantic::Positions)
            .ok_or_else(|| Error::mesh(path, format!("{at} has no POSITION attribute")))?;
        check_accessor(path, &at, "POSITION", &positions, &[DataType::F32], Dimensions::Vec3)?;
        let indices = primitive.indices();
        if let Some(indices) = &indices {
            let types = [DataType::U8, DataType::U16, DataType::U32];
            check_accessor(path, &at, "indices", indices, &types, Dimensions::Scalar)?;
        }
        let past_end = |what: &str, a: &gltf::Accessor| {
            Error::mesh(
                path,
                format!(
                    "{at}: the {what} accessor {} ({} items) has no buffer view or runs past the end of it; the file is truncated or corrupt, re-export it",
                    a.index(),
                    a.count()
                ),
            )
        };
        let reader = primitive.reader(|b| buffers.get(b.index()).map(|d| d.as_slice()));
        // The checks above leave gltf's reader little to assert on; what they miss (a sparse
        // accessor's index type) becomes this file's error, not a panic.
        let read = super::catch_reader_panic(|| -> Result<(Vec<Vec3>, Vec<u32>)> {
            let vertices: Vec<Vec3> = match positions.count() {
                0 => Vec::new(),
                _ => reader
                    .read_positions()
                    .ok_or_else(|| past_end("POSITION", &positions))?
                    .map(|p| world.transform_point3(Vec3::from(p)))
                    .collect(),
            };
            let indices: Vec<u32> = match &indices {
                Some(a) if a.count() == 0 => Vec::new(),
                Some(a) => reader
                    .read_indices()
                    .ok_or_else(|| past_end("indices", a))?
                    .into_u32()
                    .collect(),
                None => (0..vertices.len() as u32).collect(),
            };
            Ok((vertices, indices))
        });
        let (vertices, indices) = read.map_err(|panic| {
            Error::mesh(
                path,
                format!("{at}: cannot read its accessors ({panic}); re-export the file"),
            )
        })??;
        out.push(TriMesh {
            vertices,
            triangles: indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect(),
        });
    }
    Ok(())
}

/// Refuses an accessor gltf's reader would misread or assert on: a component type or
/// dimension other than `types` and `dims` (it reads POSITION as float VEC3 whatever the file
/// says), or a buffer view whose byteStride is shorter than one element.
fn check_accessor(
    path: &Path,
    at: &str,
    what: &str,
    accessor: &gltf::Accessor,
    types: &[gltf::accessor::DataType],
    dims: gltf::accessor::Dimensions,
) -> Result<()> {
    let (data_type, dimensions) = (accessor.data_type(), accessor.dimensions());
    if !types.contains(&data_type) || dimensions != dims {
        return Err(Error::mesh(
            path,
            format!(
                "{at}: the {what} accessor {} holds {data_type:?} {dimensions:?}; bimanus reads {what} as {} {dims:?} only (export without quantization or compression)",
                accessor.index(),
                types.iter().map(|t| format!("{t:?}")).collect::<Vec<_>>().join(" or ")
            ),
        ));
    }
    let size = accessor.size();
    let views = accessor
        .view()
        .into_iter()
        .chain(accessor.sparse().map(|s| s.values().view()));
    for view in views {
        if let Some(stride) = view.stride().filter(|&s| s < size) {
            return Err(Error::mesh(
                path,
                format!(
                    "{at}: buffer view {} has byteStride {stride}, less than the {size}-byte elements of the {what} accessor {}; the file is corrupt, re-export it",
                    view.index(),
                    accessor.index()
                ),
            ));
        }
    }
    Ok(())
}
